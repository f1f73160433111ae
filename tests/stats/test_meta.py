"""washfit.stats.meta: random-effects pooling against analytic cases, brute-force likelihoods and
simulated coverage."""

import math

import numpy as np
import pytest
from scipy import optimize, stats

from washfit.stats import meta


def _restricted_nll(t2, y, se, X):
    """−log restricted likelihood of y ~ N(Xβ, diag(se² + τ²)), up to a constant (by hand)."""
    V = se**2 + t2
    W = np.diag(1 / V)
    A = X.T @ W @ X
    beta = np.linalg.solve(A, X.T @ W @ y)
    r = y - X @ beta
    return 0.5 * (np.sum(np.log(V)) + np.linalg.slogdet(A)[1] + r @ W @ r)


def test_equal_stderr_all_estimators_give_sample_variance_minus_s2():
    # with s_i = s for all i, REML, PM and DL all reduce to S² − s² (S² with ddof = 1)
    rng = np.random.default_rng(3)
    y = rng.normal(10.0, 2.0, 9)
    s = np.full(9, 0.7)
    want = np.var(y, ddof=1) - 0.49
    assert want > 0
    for f in (meta.tau2_reml, meta.tau2_pm, meta.tau2_dl):
        assert f(y, s) == pytest.approx(want, rel=1e-8)
    p = meta.pool(y, s, stderr="re")
    # with equal weights the estimate is the plain mean and its variance (s² + τ²)/k = S²/k
    assert p.estimate[0] == pytest.approx(y.mean(), rel=1e-12)
    assert p.stderr[0] == pytest.approx(math.sqrt(np.var(y, ddof=1) / 9), rel=1e-8)


def test_cochran_q_by_hand():
    y = np.array([1.0, 2.0, 4.0])
    se = np.array([1.0, 0.5, 2.0])
    w = 1 / se**2
    m = np.sum(w * y) / w.sum()
    Q = np.sum(w * (y - m) ** 2)
    got = meta.cochran_q(y, se)
    assert got[0] == pytest.approx(Q, rel=1e-12)
    assert got[1] == 2
    assert got[2] == pytest.approx(stats.chi2.sf(Q, 2), rel=1e-12)
    assert got[3] == pytest.approx(max(0.0, (Q - 2) / Q), rel=1e-12)


def test_dersimonian_laird_by_hand():
    y = np.array([0.3, 1.9, -0.4, 2.5, 1.1])
    se = np.array([0.2, 0.5, 0.3, 1.0, 0.4])
    w = 1 / se**2
    m = np.sum(w * y) / w.sum()
    Q = np.sum(w * (y - m) ** 2)
    want = (Q - 4) / (w.sum() - np.sum(w**2) / w.sum())
    assert meta.tau2_dl(y, se) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("line", [False, True])
def test_reml_is_the_restricted_likelihood_maximum(line):
    rng = np.random.default_rng(11)
    k = 12
    x = np.linspace(0.2, 2.0, k)
    se = rng.uniform(0.2, 1.5, k)
    y = 1.0 + 2.0 * x + rng.normal(0, np.sqrt(se**2 + 0.8**2))
    X = np.column_stack([np.ones(k), x]) if line else np.ones((k, 1))
    best = optimize.minimize_scalar(
        _restricted_nll, bounds=(0, 50), args=(y, se, X), method="bounded", options={"xatol": 1e-10}
    )
    got = meta.tau2_reml(y, se, X)
    assert got > 0
    assert got == pytest.approx(best.x, rel=1e-5)


def test_paule_mandel_solves_generalised_q():
    rng = np.random.default_rng(5)
    se = rng.uniform(0.1, 1.0, 10)
    y = rng.normal(0, np.sqrt(se**2 + 0.5**2))
    t2 = meta.tau2_pm(y, se)
    w = 1 / (se**2 + t2)
    m = np.sum(w * y) / w.sum()
    assert np.sum(w * (y - m) ** 2) == pytest.approx(9.0, rel=1e-8)


def test_homogeneous_pool_has_no_spread_and_is_the_weighted_mean():
    se = np.array([0.1, 0.2, 0.4, 0.8])
    y = np.array([5.0, 5.01, 4.98, 5.05])  # Q far below its 3 degrees of freedom
    for method in meta.TAU2_METHODS:
        p = meta.pool(y, se, method=method, stderr="re")
        assert p.tau2 == 0.0
        w = 1 / se**2
        assert p.estimate[0] == pytest.approx(np.sum(w * y) / w.sum(), rel=1e-12)
        assert p.stderr[0] == pytest.approx(1 / math.sqrt(w.sum()), rel=1e-12)
        assert p.tau_interval[0] == 0.0
        assert math.isnan(p.tau_stderr)


def test_line_through_origin_equals_weighted_least_squares_at_tau0():
    v = np.array([0.2, 0.5, 1.0, 1.5])
    se = np.array([3.0, 5.0, 9.0, 12.0])
    b = 560 * v + np.array([1.0, -2.0, 3.0, -4.0])
    p = meta.pool(b, se, X=v[:, None], method="fixed")
    w = 1 / se**2
    assert p.estimate[0] == pytest.approx(np.sum(w * v * b) / np.sum(w * v**2), rel=1e-12)
    assert p.stderr[0] == pytest.approx(1 / math.sqrt(np.sum(w * v**2)), rel=1e-12)


def test_q_profile_interval_brackets_tau_and_solves_its_equations():
    rng = np.random.default_rng(8)
    se = rng.uniform(0.2, 0.6, 15)
    y = rng.normal(0, np.sqrt(se**2 + 1.0))
    p = meta.pool(y, se)
    lo, hi = p.tau_interval
    assert lo < p.tau < hi
    for t, q in ((lo, stats.norm.cdf(1.0)), (hi, stats.norm.sf(1.0))):
        w = 1 / (se**2 + t**2)
        m = np.sum(w * y) / w.sum()
        assert np.sum(w * (y - m) ** 2) == pytest.approx(stats.chi2.ppf(q, 14), rel=1e-6)
    assert p.tau_stderr > 0
    assert p.heterogeneity()["I2_Q"] > 0.5 and p.heterogeneity()["I2_tau2"] > 0.5


@pytest.mark.slow
def test_variance_components_recover_two_known_components():
    # datum i has extra variance a_i1 τ1² + a_i2 τ2² (a known), as in the global fit
    rng = np.random.default_rng(21)
    n = 1200
    A = np.column_stack([rng.uniform(0, 1, n), rng.uniform(0, 1, n)]) ** 2
    se = rng.uniform(0.5, 1.0, n)
    t2 = np.array([4.0, 1.0])
    y = 3.0 + rng.normal(0, np.sqrt(se**2 + A @ t2))
    got, cov = meta.variance_components(y, se, A=A)
    err = np.sqrt(np.diag(cov))
    assert np.all(np.abs(got - t2) < 4 * err)
    assert np.all(err < 0.5 * t2)
    # a component that is not there is estimated at (or next to) 0
    y0 = 3.0 + rng.normal(0, np.sqrt(se**2 + A[:, 0] * 4.0))
    got0, _ = meta.variance_components(y0, se, A=A)
    assert got0[1] < 0.3


def _dense_reml_parts(y, v, X, A, tau2):
    """The REML projection P formed as an n x n matrix (the former code): the oracle."""
    w = 1 / (v + A @ tau2)
    W = np.diag(w)
    P = W - W @ X @ np.linalg.inv(X.T @ W @ X) @ X.T @ W
    return np.diag(P), P @ y, 0.5 * (A.T @ (P**2) @ A)


@pytest.mark.parametrize("n, p, m", [(12, 1, 1), (300, 4, 3), (41, 2, 2)])
def test_reml_parts_without_the_n_by_n_projection_equal_the_dense_form(n, p, m):
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, p))
    A = rng.uniform(0, 2, size=(n, m))
    v = rng.uniform(0.5, 2, n)
    y = rng.normal(size=n) * np.sqrt(v + A @ np.full(m, 0.3))
    tau2 = rng.uniform(0, 0.5, m)
    for got, want in zip(
        meta._reml_parts(y, v, X, A, tau2), _dense_reml_parts(y, v, X, A, tau2), strict=True
    ):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14 * np.max(np.abs(want)))


@pytest.mark.parametrize(
    "bad",
    [
        dict(y=[1.0, 2.0], se=[1.0, 0.0]),
        dict(y=[1.0, np.nan], se=[1.0, 1.0]),
        dict(y=[1.0, 2.0, 3.0], se=[1.0, 1.0]),
    ],
)
def test_bad_input_is_refused(bad):
    with pytest.raises(ValueError):
        meta.pool(bad["y"], bad["se"])


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method"):
        meta.pool([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], method="ml")
    with pytest.raises(ValueError, match="stderr"):
        meta.pool([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], stderr="birge")


def _coverage(k, tau, n, rng, **kw):
    z = []
    for _ in range(n):
        se = np.exp(rng.uniform(np.log(0.3), np.log(3.0), k))
        y = rng.normal(0.0, np.sqrt(se**2 + tau**2))
        if kw.get("birge"):
            w = 1 / se**2
            m = np.sum(w * y) / w.sum()
            s = math.sqrt(max(1.0, np.sum(w * (y - m) ** 2) / (k - 1)) / w.sum())
        else:  # the 1 sigma interval's half-width: t_df(0.8413) stderr for a Hartung-Knapp one
            p = meta.pool(y, se, **kw)
            m, s = p.estimate[0], p.stderr[0] * p.quantile()
        z.append(m / s)
    z = np.asarray(z)
    return np.mean(np.abs(z) < 1), math.sqrt(np.mean(z**2))


@pytest.mark.slow
def test_default_stderr_covers_where_the_birge_scaled_mean_does_not():
    # 7 estimates, errors unequal by up to 10x, between-run spread about the median error:
    # the weighted mean's Birge-scaled error covers about half the time; the default covers
    # 0.66-0.68 (measured over 800 pools; 400 here, binomial sd 0.023)
    rng = np.random.default_rng(2026)
    cov_re, rms_re = _coverage(7, 1.0, 400, rng)
    cov_fe, rms_fe = _coverage(7, 1.0, 400, rng, birge=True)
    assert 0.61 <= cov_re <= 0.75
    assert 0.9 <= rms_re <= 1.3
    assert cov_fe < 0.58 and rms_fe > 1.4
    # homogeneous pools of 30: every route is calibrated
    cov0, rms0 = _coverage(31, 0.0, 300, rng)
    assert 0.62 <= cov0 <= 0.76 and 0.85 <= rms0 <= 1.1


def test_paule_mandel_tau2_error_is_its_own():
    # equal errors s: every estimator is S^2 - s^2 with variance 2 (s^2 + tau^2)^2/(k - 1)
    rng = np.random.default_rng(4)
    k = 11
    y = rng.normal(0.0, 1.5, k)
    s = np.full(k, 0.6)
    for method in meta.TAU2_METHODS:
        p = meta.pool(y, s, method=method)
        want = (0.36 + p.tau2) * math.sqrt(2 / (k - 1))
        assert p.tau2_stderr == pytest.approx(want, rel=1e-6), method
    # unequal errors: metafor's sqrt(2 k^2 / (k - p)) / sum w at PM's own tau^2
    s = rng.uniform(0.2, 1.5, k)
    y = rng.normal(0.0, np.sqrt(s**2 + 1.0))
    p = meta.pool(y, s, method="pm")
    assert p.tau2 > 0
    want = math.sqrt(2 * k**2 / (k - 1)) / np.sum(1 / (s**2 + p.tau2))
    assert p.tau2_stderr == pytest.approx(want, rel=1e-12)
    assert p.tau2_stderr != pytest.approx(meta.pool(y, s).tau2_stderr, rel=1e-3)


@pytest.mark.slow
def test_each_tau2_error_follows_its_estimators_scatter():
    # k = 20, tau^2 = 1, errors 0.3-3 (600 pools): the RMS reported error of each estimator is
    # its own tau^2's scatter within 15 % (PM's scatter is larger than REML's, and so is its
    # error; the former code gave PM and DL REML's)
    rng = np.random.default_rng(9)
    k, n = 20, 600
    est = {m: [] for m in meta.TAU2_METHODS}
    err = {m: [] for m in meta.TAU2_METHODS}
    for _ in range(n):
        s = np.exp(rng.uniform(math.log(0.3), math.log(3.0), k))
        y = rng.normal(0.0, np.sqrt(s**2 + 1.0))
        for m in meta.TAU2_METHODS:
            p = meta.pool(y, s, method=m)
            est[m].append(p.tau2)
            err[m].append(p.tau2_stderr)
    rms = {m: math.sqrt(np.nanmean(np.square(err[m]))) for m in err}
    for m in meta.TAU2_METHODS:
        assert rms[m] == pytest.approx(np.std(est[m]), rel=0.15), m
    assert rms["pm"] > 1.05 * rms["reml"] and rms["dl"] > 1.05 * rms["reml"]
