"""Random-effects pools with estimated within-run variances (runs.csv's *_stderr_dof).

Each s_i² is drawn as σ_i² χ²_ν/ν, as the lock-in's noise estimate is; the tests score τ̂², Q
and the pooled mean against the truth, and check that treating s_i as exact (the old route)
fails the same test.
"""

import math

import numpy as np
import pytest

from washfit.laws import randeff
from washfit.model.models import H_law
from washfit.stats import meta

K = 36


def _sets(rng, n, nu, tau):
    for _ in range(n):
        sig = np.exp(rng.uniform(math.log(0.5), math.log(2.0), K))
        s = sig * np.sqrt(rng.chisquare(nu, K) / nu)
        y = tau * rng.standard_normal(K) + sig * rng.standard_normal(K)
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
    # the same as the pool of the inflated errors: s² ν/(ν − 2), and s² ν/(ν − 4) in REML's τ²
    d = meta.pool(y, s * math.sqrt(20 / 18), method="pm")
    e = meta.pool(y, s, dof=np.full(K, 20.0), method="pm")
    assert e.tau2 == pytest.approx(d.tau2, rel=1e-9) and c.Q == pytest.approx(d.Q, rel=1e-12)
    assert e.stderr[0] == pytest.approx(d.stderr[0], rel=1e-12)
    assert c.tau2 == pytest.approx(meta.tau2_reml(y, s * math.sqrt(20 / 16)), rel=1e-6)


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
    assert np.mean(t_new) == pytest.approx(tau**2, rel=0.35)  # REML's own small-k excess


TRUTH = dict(B0=560.0, C0=0.087, v0=0.10, P=0.56 * 9.81 * 180.0 * 0.9)


def _design():
    rows = []
    for v, M in [(0.3, 0.58), (0.6, 0.58), (1.0, 0.58), (0.6, 0.3), (0.6, 1.0), (1.5, 0.58)]:
        wc = (v + TRUTH["v0"]) / math.sqrt(TRUTH["C0"] * M)
        rows += [(r * wc, v, M) for r in (0.333, 0.5, 1.0, 2.0, 3.0)]
    return (np.array(c) for c in zip(*rows))


def test_global_fit_without_sand_reports_no_spread_with_dof():
    """Sand-free campaigns whose H errors are estimated from ν = 16 dof: B0's spread is as often
    positive, and as large, with the runs' dof as with the exact errors; taken as exact, the
    estimated errors give a spread in most campaigns."""
    rng = np.random.default_rng(21)
    w, v, M = _design()
    H0 = H_law(w, v, M, TRUTH["B0"], TRUTH["C0"], TRUTH["v0"], TRUTH["P"])
    nu, n = 16.0, 60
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
            t2 = randeff.global_random_effects(w, v, M, H, se, start=TRUTH, dof=dof)["tau2"]["B0"]
            b[key].append(math.sqrt(t2))
    pos = {k: np.mean(np.array(x) > 0) for k, x in b.items()}
    mean = {k: np.mean(x) for k, x in b.items()}
    assert pos["new"] < pos["known"] + 0.1 and mean["new"] < 1.2 * mean["known"]
    assert pos["old"] > pos["known"] + 0.15 and mean["old"] > 1.5 * mean["known"]
