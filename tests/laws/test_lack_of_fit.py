"""Each law's lack of fit and the t degrees of freedom of the laws' errors: the group lines held
at τ² = 0 (laws.CARRIED) until Cochran's Q rejects them, the Hartung–Knapp t carried to every
test, and both in constants.json."""

import math

import numpy as np
import pandas as pd
import pytest

from washfit.design.fisher import synthetic_runs
from washfit.laws.fit import (
    CARRIED,
    LACK_OF_FIT_ALPHA,
    _pooled_fit,
    fit_campaign,
    fit_chi,
    fit_omega_c_law,
)
from washfit.stats import distributions, meta


def _chi_runs(rng, n=8, spread=0.02):
    se = np.exp(rng.uniform(np.log(1e-3), np.log(1e-2), n))
    return pd.DataFrame(
        {
            "chi": 0.9 + spread * rng.standard_normal(n) + se * rng.standard_normal(n),
            "chi_stderr": se,
            "velocity": np.linspace(0.3, 1.2, n),
            "wavenumber": np.linspace(12, 90, n)[::-1],
            "omega": 1.0,
        }
    )


def test_chi_slope_tests_are_hartung_knapp_t_tests():
    # the runs' chi carry no run effects: the random-effects pool's own error (modified
    # Hartung-Knapp below 30 df), not a plain "re" one, with p from t on k - 2 df
    t = _chi_runs(np.random.default_rng(3))
    r = fit_chi(t)
    for name, col in (("velocity_test", "velocity"), ("wavenumber_test", "wavenumber")):
        test = r[name]
        assert test["df"] == len(t) - 2
        assert test["p_value"] == distributions.two_sided_p(test["z"], len(t) - 2)
        x = t[col].to_numpy(float)
        X = np.column_stack([np.ones_like(x), x - x.mean()])
        p = meta.pool(t["chi"], t["chi_stderr"], X)
        assert p.stderr_method == "mhk"
        assert test["stderr"] == pytest.approx(p.stderr[1], rel=1e-12)
    # the pooled chi itself: a plain stderr with its t df
    assert r["chi_stderr_df"] == len(t) - 1
    w = fit_chi(t, "weighted")
    assert w["velocity_test"]["df"] is None and w["chi_stderr_df"] is None


def _groups(rng, offsets, noise=0.01):
    """(<M>, v) groups on the omega_c law, each group's omega_c off by `offsets` (in its se)."""
    v = np.array([0.3, 0.45, 0.6, 0.8, 1.0, 1.2, 1.5])[: len(offsets)]
    M = np.full(v.size, 0.5)
    wc = (v + 0.1) / np.sqrt(0.09 * M)
    se = noise * wc
    wc = wc + se * (np.asarray(offsets) + rng.standard_normal(v.size))
    return pd.DataFrame(
        {"velocity": v, "plowed_mass": M, "omega_c": wc, "omega_c_stderr": se, "flags": ""}
    )


def test_carried_law_held_at_tau2_zero_until_its_q_rejects_it():
    rng = np.random.default_rng(12)
    ok = fit_omega_c_law(_groups(rng, [0.0] * 6), pooling=CARRIED)
    lof = ok["lack_of_fit"]
    assert lof["p_value"] >= LACK_OF_FIT_ALPHA and not lof["inflated"]
    assert lof["inflation"] == "none" and ok["df"] is None
    assert ok["heterogeneity"]["tau2_method"] == "fixed"
    assert lof["stderr_factor"] == {"C0": 1.0, "v0": 1.0}
    # the same design with groups off the law by several of their errors
    g = _groups(rng, [4.0, -5.0, 3.0, -4.0, 5.0, -3.0])
    bad = fit_omega_c_law(g, pooling=CARRIED)
    lof = bad["lack_of_fit"]
    assert lof["p_value"] < LACK_OF_FIT_ALPHA and lof["inflated"]
    assert "REML" in lof["inflation"] and bad["df"] == len(g) - 2
    assert bad["heterogeneity"]["tau2"] > 0 and bad["heterogeneity"]["tau2_method"] == "reml"
    assert lof["Q"] == pytest.approx(bad["heterogeneity"]["Q"]) and lof["df"] == len(g) - 2
    held = fit_omega_c_law(g, pooling="weighted")  # Birge-scaled: its own inflation, named
    assert held["lack_of_fit"]["inflation"].startswith("Birge")
    assert all(f > 2 for f in lof["stderr_factor"].values())


@pytest.mark.slow
def test_lack_of_fit_gate_keeps_coverage_when_the_law_holds_and_restores_much_of_it_when_not():
    """Lines over 7 points whose errors carry the runs' sand. Law right: the gate opens in 5 %
    of the pools and the t interval of the slope covers 68 %. Law off by a scatter the size of
    the errors: the plain fit covers about half the time, the gated one most of the way back."""
    rng = np.random.default_rng(7)
    k, n = 7, 800
    x = np.linspace(0.3, 1.5, k)
    X = np.column_stack([np.ones(k), x])
    level = meta.ONE_SIGMA_LEVEL
    out = {}
    for tau in (0.0, 1.0):
        cover = plain = opened = 0
        for _ in range(n):
            se = np.exp(rng.uniform(np.log(0.5), np.log(2.0), k))
            y = 1 + 2 * x + tau * rng.standard_normal(k) + se * rng.standard_normal(k)
            f = _pooled_fit(X, y, se, CARRIED)
            opened += f.lack_of_fit["inflated"]
            half = meta.interval_factor(level, f.df) * math.sqrt(f.cov[1, 1])
            cover += abs(f.coef[1] - 2) < half
            g = meta.pool(y, se, X, method="fixed")
            plain += abs(g.estimate[1] - 2) < g.stderr[1]
        out[tau] = (cover / n, plain / n, opened / n)
    sd = math.sqrt(level * (1 - level) / n)
    cover0, plain0, opened0 = out[0.0]
    assert abs(opened0 - LACK_OF_FIT_ALPHA) < 0.025
    assert abs(cover0 - level) < 3 * sd and abs(plain0 - level) < 3 * sd
    cover1, plain1, opened1 = out[1.0]
    assert opened1 > 0.25 and plain1 < 0.55 and cover1 > plain1 + 0.08


@pytest.mark.parametrize("tier", ["fast", "accurate"])
def test_constants_carry_df_interval_and_each_laws_lack_of_fit(tier):
    runs = synthetic_runs(rel_noise=0.05, chi_stderr=0.01, mu_rel=0.01, seed=4)
    c = fit_campaign(runs, tier=tier, profile=False).constants
    level = meta.ONE_SIGMA_LEVEL
    for name in ("B0", "C0", "v0", "chi", "mu", "rho", "P"):
        e = c[name]
        if e["value"] is None or e["stderr"] is None:
            continue
        lo, hi = e["interval_68"]
        half = meta.interval_factor(level, e["df"]) * e["stderr"]
        assert hi - e["value"] == pytest.approx(half, rel=1e-9)
        assert e["value"] - lo == pytest.approx(half, rel=1e-9)
    het = c["fit_statistics"]["heterogeneity"]["chi"]
    assert c["chi"]["df"] == het["stderr_df"]
    assert {"I2_Q", "I2_tau2"} <= set(het) and "I2" not in het
    lack = c["laws"]["lack_of_fit"]
    sets = {k: v["constants"] for k, v in lack.items()}
    if tier == "accurate":
        assert sets["H_law"] == ["B0", "C0", "v0", "P"]
        assert sets["b_law"] == sets["omega_c_law"] == []
    else:
        assert "H_law" not in lack
        assert sets["b_law"] == ["B0"] and sets["omega_c_law"] == ["C0", "v0"]
        assert sets["P_groups"] == ["P"]
    for rec in lack.values():
        assert rec["p_value"] == pytest.approx(distributions.chi2_sf(rec["Q"], rec["df"]))
        assert rec["inflated"] == (rec["inflation"] != "none")
