"""washfit.laws.randeff: the run-to-run random effects of the laws (variance coefficients against
finite differences, REML recovery of the sand's spread, the χ phase check)."""

import math

import numpy as np
import pytest

from washfit.laws import randeff
from washfit.model.models import G_law, H_law

TRUTH = dict(B0=560.0, C0=0.087, v0=0.10, P=0.56 * 9.81 * 180.0 * 0.9)


def _design(repeat=1):
    rows = []
    for v, M in [(0.3, 0.58), (0.6, 0.58), (1.0, 0.58), (0.6, 0.3), (0.6, 1.0), (1.5, 0.58)]:
        wc = (v + TRUTH["v0"]) / math.sqrt(TRUTH["C0"] * M)
        rows += [(r * wc, v, M) for r in (0.333, 0.5, 0.75, 1.0, 1.4, 2.0, 3.0)] * repeat
    return (np.array(c) for c in zip(*rows))


def test_coefficients_are_the_squared_first_order_effects():
    w, v, M = _design()
    n = w.size
    is_g = np.arange(n) % 5 == 0
    chi = 0.9
    A = randeff.effect_coefficients(w, v, M, **TRUTH, is_g=is_g, chi=chi)

    def flat(**kw):
        p = dict(TRUTH, **kw)
        H = H_law(w, v, M, p["B0"], p["C0"], p["v0"], p["P"])
        G = G_law(w, v, M, chi, p["B0"], p["C0"], p["v0"], p["P"])
        z = np.where(is_g, G, H)
        return np.concatenate([z.real, z.imag])

    eps = 1e-7
    base = flat()
    for col, name in enumerate(randeff.RUN_EFFECTS):
        d = (flat(**{name: TRUTH[name] * (1 + eps)}) - base) / eps  # per unit relative change
        np.testing.assert_allclose(A[:, col], d**2, rtol=1e-5, atol=1e-9 * np.max(d**2))
    assert np.all(A[:n, 1:] == 0) and np.all(A[n:, 0] == 0)


def _campaign(rng, sd, noise=0.05, repeat=4):
    w, v, M = _design(repeat)
    n = w.size
    u = {k: rng.normal(0, s, n) for k, s in zip(randeff.RUN_EFFECTS, sd)}
    H = H_law(
        w,
        v,
        M,
        TRUTH["B0"] * (1 + u["B0"]),
        TRUTH["C0"] * (1 + u["C0"]),
        TRUTH["v0"],
        TRUTH["P"] * (1 + u["P"]),
    )
    se = noise * np.abs(H)
    return w, v, M, H + se * (rng.normal(size=n) + 1j * rng.normal(size=n)), se


def test_reml_recovers_the_sand_spread():
    rng = np.random.default_rng(17)
    sd = (0.10, 0.15, 0.06)
    w, v, M, H, se = _campaign(rng, sd)
    res = randeff.global_random_effects(w, v, M, H, se, start=TRUTH)
    err = np.sqrt(np.diag(res["tau2_covar"]))
    for i, k in enumerate(randeff.RUN_EFFECTS):
        assert abs(res["tau2"][k] - sd[i] ** 2) < 3.5 * err[i], k
    # the heterogeneity test sees it
    assert res["heterogeneity"]["p_value"] < 1e-6 and res["heterogeneity"]["I2_Q"] > 0.5
    for i, k in enumerate(res["names"]):
        assert abs(res["values"][k] - TRUTH[k]) < 4 * math.sqrt(res["covar"][i, i]), k


def test_without_spread_it_is_the_weighted_fit():
    rng = np.random.default_rng(3)
    w, v, M, H, se = _campaign(rng, (0, 0, 0), repeat=1)
    res = randeff.global_random_effects(w, v, M, H, se, start=TRUTH)
    y = np.concatenate([H.real, H.imag])
    fe, J, _ = randeff._gauss_newton(w, v, M, y, np.tile(se, 2) ** 2, TRUTH, list(TRUTH), None, 1.0)
    cov = np.linalg.inv(J.T @ (J / np.tile(se, 2)[:, None] ** 2))
    tau = np.sqrt(np.array(list(res["tau2"].values())))
    assert np.all(tau < 0.03)  # REML at or near its boundary
    for i, k in enumerate(TRUTH):
        # the estimate moves by a small part of its error, and the error grows by at most a few %
        assert abs(res["values"][k] - fe[k]) < 0.2 * math.sqrt(cov[i, i])
        assert 1.0 <= math.sqrt(res["covar"][i, i] / cov[i, i]) < 1.1


def test_relative_spread():
    s, se = randeff.relative_spread(500.0, 5.0, 0.01, 1e-6)
    assert s == pytest.approx(50.0)
    assert se == pytest.approx(math.hypot(1e-3 / 0.2 * 500.0, 0.1 * 5.0))
    assert randeff.relative_spread(500.0, 5.0, 0.0, float("nan")) == (0.0, None)


def test_pool_runs_gives_the_runs_spread():
    rng = np.random.default_rng(5)
    se = rng.uniform(1e-4, 1e-3, 40)
    x = 0.9 + rng.normal(0, 0.02, 40) + se * rng.normal(size=40)
    r = randeff.pool_runs(x, se)
    assert abs(r["value"] - 0.9) < 3 * r["stderr"]
    assert r["stderr"] == pytest.approx(0.02 / math.sqrt(40), rel=0.3)
    assert r["spread"] == pytest.approx(0.02, rel=0.3)
    lo, hi = r["spread_interval_68"]
    assert lo < r["spread"] < hi


@pytest.mark.parametrize("offset, flagged", [(0.0, False), (0.05, True), (math.pi, True)])
def test_phase_check(offset, flagged):
    rng = np.random.default_rng(9)
    se = np.full(30, 0.01)
    ph = np.angle(np.exp(1j * (offset + se * rng.normal(size=30))))
    r = randeff.phase_check(ph, se)
    assert (r["flag"] == "chi_phase_not_zero") is flagged
    assert abs(np.angle(np.exp(1j * (r["mean"] - offset)))) < 4 * r["stderr"]
    assert randeff.phase_check([0.1], [0.01])["mean"] is None
