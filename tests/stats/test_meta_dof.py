"""Random-effects pools with estimated within-run variances (runs.csv's *_stderr_dof).

Each s_i² is drawn as σ_i² χ²_ν/ν, as the lock-in's noise estimate is; the tests score τ̂², Q,
the τ interval and the pooled mean against the truth, and check that treating s_i as exact
(or REML's τ² with s² ν/(ν − 4), the former mixed convention) fails the same test.
"""

import math

import numpy as np
import pytest

from washfit.laws import randeff
from washfit.model.models import H_law
from washfit.stats import meta

K = 36


def _sets(rng, n, nu, tau, k=K):
    for _ in range(n):
        sig = np.exp(rng.uniform(math.log(0.5), math.log(2.0), k))
        s = sig * np.sqrt(rng.chisquare(nu, k) / nu)
        y = tau * rng.standard_normal(k) + sig * rng.standard_normal(k)
        yield y, sig, s


def test_dof_factor():
    assert meta.dof_factor(None) == 1.0
    np.testing.assert_allclose(meta.dof_factor([40.0, np.nan, np.inf], 3), [40 / 38, 1, 1])
    np.testing.assert_allclose(meta.dof_factor(12.0, 2), [1.2, 1.2])
    with pytest.raises(ValueError, match="> 2"):
        meta.dof_factor([2.0], 1)
    with pytest.raises(ValueError, match="entries"):
        meta.dof_factor([10.0, 10.0], 3)


def test_without_dof_nothing_changes():
    rng = np.random.default_rng(1)
    y, _, s = next(_sets(rng, 1, 20, 0.5))
    a, b = meta.pool(y, s), meta.pool(y, s, dof=np.full(K, np.nan))
    assert a.estimate[0] == b.estimate[0] and a.tau2 == b.tau2 and a.stderr[0] == b.stderr[0]
    assert a.Q == b.Q and b.within_dof is None
    c = meta.pool(y, s, dof=np.full(K, 20.0))
    assert c.within_dof == 20.0
    # the same as the pool of the inflated errors s² ν/(ν − 2), in every step and every estimator
    for method in ("reml", "pm", "dl"):
        d = meta.pool(y, s * math.sqrt(20 / 18), method=method)
        e = meta.pool(y, s, dof=np.full(K, 20.0), method=method)
        assert e.tau2 == pytest.approx(d.tau2, rel=1e-9) and e.Q == pytest.approx(d.Q, rel=1e-12)
        assert e.stderr[0] == pytest.approx(d.stderr[0], rel=1e-12)
        assert e.tau_interval == pytest.approx(d.tau_interval, rel=1e-9)
        assert e.I2_tau2 == pytest.approx(d.I2_tau2, rel=1e-9)
    assert c.tau2 == pytest.approx(meta.tau2_reml(y, s * math.sqrt(20 / 18)), rel=1e-6)


@pytest.mark.parametrize("nu", [12, 40])
def test_homogeneous_sets_q_and_tau2_are_centred(nu):
    """Under homogeneity E[Q] = k − 1 and the PM τ̂² is that of known variances; s as exact fails."""
    rng = np.random.default_rng(nu)
    n = 1500 if nu == 40 else 600
    q_new, q_old, pm_new, pm_old, pm_known = [], [], [], [], []
    for y, sig, s in _sets(rng, n, nu, 0.0):
        dof = np.full(K, float(nu))
        q_new.append(meta.cochran_q(y, s, dof=dof)[0])
        q_old.append(meta.cochran_q(y, s)[0])
        pm_new.append(meta.tau2_pm(y, s, dof=dof))
        pm_old.append(meta.tau2_pm(y, s))
        pm_known.append(meta.tau2_pm(y, sig))
    df = K - 1
    # sd of a mean Q over n sets: sqrt(2 df / n) (more with the weights' noise)
    tol = 3.5 * math.sqrt(2 * df / n) * 1.2
    assert abs(np.mean(q_new) - df) < tol
    assert np.mean(q_old) - df > df * 2 / (nu - 2) - tol  # the excess ν/(ν − 2) the old route has
    # τ̂² (truncated at 0): with the correction as with known variances, within noise
    se_pm = np.std(pm_known) / math.sqrt(n)
    assert abs(np.mean(pm_new) - np.mean(pm_known)) < 4 * se_pm
    assert np.mean(pm_old) - np.mean(pm_known) > 4 * se_pm


def test_pooled_mean_covers_and_spread_is_recovered():
    """τ = 0.3 σ-ish between runs, s from ν = 40: the pool's τ̂² is that of known variances within
    0.02 (the old route is 0.03 high), and its mean covers."""
    rng = np.random.default_rng(8)
    nu, tau, n = 40, 0.3, 500
    z_new, t_new, t_old, t_known = [], [], [], []
    for y, sig, s in _sets(rng, n, nu, tau):
        p = meta.pool(y, s, dof=np.full(K, float(nu)))
        z_new.append(p.estimate[0] / p.stderr[0])
        t_new.append(p.tau2)
        t_old.append(meta.pool(y, s).tau2)
        t_known.append(meta.pool(y, sig).tau2)
    z_new = np.array(z_new)
    assert 0.63 < np.mean(np.abs(z_new) < 1) < 0.73
    assert 0.92 < math.sqrt(np.mean(z_new**2)) < 1.08
    d_new = np.mean(t_new) - np.mean(t_known)
    d_old = np.mean(t_old) - np.mean(t_known)
    assert abs(d_new) < 0.02 and d_old > 0.02
    # REML's τ̂², truncated at 0, is above τ² on average at this τ with known variances too
    assert np.mean(t_known) > tau**2


TRUTH = dict(B0=560.0, C0=0.087, v0=0.10, P=0.56 * 9.81 * 180.0 * 0.9)


def _design():
    rows = []
    for v, M in [(0.3, 0.58), (0.6, 0.58), (1.0, 0.58), (0.6, 0.3), (0.6, 1.0), (1.5, 0.58)]:
        wc = (v + TRUTH["v0"]) / math.sqrt(TRUTH["C0"] * M)
        rows += [(r * wc, v, M) for r in (0.333, 0.5, 1.0, 2.0, 3.0)]
    return (np.array(c) for c in zip(*rows))


def test_global_fit_without_sand_removes_most_of_the_spurious_spread_with_dof():
    """Sand-free campaigns whose H errors are estimated from ν = 16 dof. With the runs' dof
    (s² ν/(ν − 2) in every step) the spreads of B0, C0 and P exceed those of the exact errors by
    well under half of what taking the estimated errors as exact adds; what is left is REML's
    second-order excess (its score weighs r² by 1/v², and E[1/s⁴] > E[1/s²]²), which the one
    convention of the Q-profile interval and the weights accepts."""
    rng = np.random.default_rng(21)
    w, v, M = _design()
    H0 = H_law(w, v, M, TRUTH["B0"], TRUTH["C0"], TRUTH["v0"], TRUTH["P"])
    nu, n = 16.0, 120
    b = {"known": [], "new": [], "old": []}
    for _ in range(n):
        sig = 0.15 * np.abs(H0)
        H = H0 + sig * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size))
        s = sig * np.sqrt(rng.chisquare(nu, w.size) / nu)
        for key, se, dof in (
            ("known", sig, None),
            ("new", s, np.full(w.size, nu)),
            ("old", s, None),
        ):
            t2 = randeff.global_random_effects(w, v, M, H, se, start=TRUTH, dof=dof)["tau2"]
            b[key].append([math.sqrt(t2[k]) for k in randeff.RUN_EFFECTS])
    mean = {k: np.mean(x, axis=0) for k, x in b.items()}
    excess_new = np.sum(mean["new"] - mean["known"])
    excess_old = np.sum(mean["old"] - mean["known"])
    assert excess_old > 0 and excess_new < 0.6 * excess_old
    pos = {k: np.mean(np.array(x) > 0, axis=0) for k, x in b.items()}
    assert np.all(pos["new"] <= pos["old"]) and pos["new"].sum() < pos["old"].sum() - 0.2


def _reml_old(y, s, nu):
    """REML τ̂² of the former mixed convention: s² ν/(ν − 4) in its score only."""
    return meta.tau2_reml(y, s * math.sqrt(nu / (nu - 4)))


@pytest.mark.slow
def test_reml_tau_lies_in_its_own_interval():
    """k = 8, ν = 6, τ² = 0.3: with one convention REML's τ̂ falls outside its own 68 % Q-profile
    interval in a handful of pools (REML is not the Q-profile's centre, Paule–Mandel is), with
    the former mixed one (s² ν/(ν − 4) in REML's score only) in about a tenth."""
    rng = np.random.default_rng(2026)
    n, nu, tau2, k = 400, 6.0, 0.3, 8
    dof = np.full(k, nu)
    outside = outside_old = 0
    for y, _, s in _sets(rng, n, nu, math.sqrt(tau2), k=k):
        p = meta.pool(y, s, dof=dof)
        lo, hi = p.tau_interval
        outside += not lo <= p.tau <= hi
        outside_old += not lo <= math.sqrt(_reml_old(y, s, nu)) <= hi
    assert outside <= 0.03 * n and outside_old >= 0.07 * n


@pytest.mark.slow
def test_tau_interval_covers_as_often_as_it_says():
    """k = 8, ν = 16, τ² = 0.3: the 68 % Q-profile interval of τ from errors estimated from ν
    dof covers the true τ 68 % of the time, within the binomial noise of 600 pools."""
    rng = np.random.default_rng(68)
    n, nu, tau2, k = 600, 16.0, 0.3, 8
    cover = 0
    for y, _, s in _sets(rng, n, nu, math.sqrt(tau2), k=k):
        lo, hi = meta.pool(y, s, dof=np.full(k, nu)).tau_interval
        cover += lo <= math.sqrt(tau2) <= hi
    level = meta.ONE_SIGMA_LEVEL
    assert abs(cover / n - level) < 3 * math.sqrt(level * (1 - level) / n)


@pytest.mark.slow
def test_reml_tau2_unbiased_where_tau2_is_the_noise_variance():
    """k = 36, ν = 16, τ² = σ² (the median σ_i): REML's τ̂² with s² ν/(ν − 2) is that of known
    variances within noise; with s² ν/(ν − 4) in its score it is about a tenth low."""
    rng = np.random.default_rng(16)
    n, nu = 400, 16.0
    dof = np.full(K, nu)
    new, old, known = [], [], []
    for y, sig, s in _sets(rng, n, nu, 1.0):
        new.append(meta.pool(y, s, dof=dof).tau2)
        old.append(_reml_old(y, s, nu))
        known.append(meta.tau2_reml(y, sig))
    new, old, known = (np.array(x) for x in (new, old, known))
    sd = np.std(new - known) / math.sqrt(n)
    assert abs(np.mean(new - known)) < 4 * sd
    assert abs(np.mean(new) - 1.0) < 4 * np.std(new) / math.sqrt(n)
    assert np.mean(old - known) < -0.07 and np.mean(old - known) < -8 * sd
