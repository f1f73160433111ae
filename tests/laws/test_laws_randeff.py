"""The laws with the sand's run-to-run variation: coverage of χ and of the global fit's constants
against truth on simulated runs tables, the spread in constants.json, the G check's spread."""

import math

import numpy as np
import pytest

from washfit.design.fisher import PAPER_TRUTH, synthetic_runs, truth_P
from washfit.laws.fit import fit_campaign, fit_chi, g_check
from washfit.model.models import G_law, H_law
from washfit.stats import meta


def _chi_runs(rng, n=30, spread=0.02):
    # per-run errors tiny and unequal (1e-5 .. 1e-3), like the telemeter's; each run its own sand
    se = np.exp(rng.uniform(np.log(1e-5), np.log(1e-3), n))
    x = 0.9 + spread * rng.standard_normal(n) + se * rng.standard_normal(n)
    import pandas as pd

    return pd.DataFrame(
        {
            "chi": x,
            "chi_stderr": se,
            "velocity": rng.uniform(0.2, 1.2, n),
            "wavenumber": rng.uniform(10, 120, n),
            "omega": 1.0,
            "chi_phase": 1e-4 * rng.standard_normal(n),
            "chi_phase_stderr": 1e-4,
        }
    )


@pytest.mark.slow
def test_chi_coverage_with_run_to_run_spread():
    rng = np.random.default_rng(14)
    z = {"random_effects": [], "weighted": []}
    spreads = []
    for _ in range(200):
        t = _chi_runs(rng)
        for pooling, zs in z.items():
            r = fit_chi(t, pooling)
            # in units of the 1 sigma half-width (t on chi_stderr_df df when Hartung-Knapp)
            one_sigma = r["chi_stderr"] * meta.interval_factor(df=r["chi_stderr_df"])
            zs.append((r["chi"] - 0.9) / one_sigma)
            if pooling == "random_effects":
                spreads.append(r["spread"])
    re, fe = np.array(z["random_effects"]), np.array(z["weighted"])
    assert 0.62 < np.mean(np.abs(re) < 1) < 0.75
    assert 0.88 < math.sqrt(np.mean(re**2)) < 1.12
    # the Birge-scaled weighted mean leans on the most precise runs: far too confident
    assert np.mean(np.abs(fe) < 1) < 0.35 and math.sqrt(np.mean(fe**2)) > 2.0
    assert np.mean(spreads) == pytest.approx(0.02, rel=0.1)


def test_phase_check_in_fit_chi():
    rng = np.random.default_rng(2)
    t = _chi_runs(rng)
    assert fit_chi(t)["phase"]["flag"] == ""
    t["chi_phase"] += 0.01  # a telemeter offset: every run lags by 10 mrad
    r = fit_chi(t)["phase"]
    assert r["flag"] == "chi_phase_not_zero" and r["mean"] == pytest.approx(0.01, abs=1e-4)


def _sand_runs(rng, sd=(0.05, 0.08, 0.05), rel_noise=0.05, chi_spread=0.02):
    runs = synthetic_runs(rel_noise=rel_noise, seed=rng)
    h = runs["scene"] == "imposed_flat"
    n = int(h.sum())
    t = PAPER_TRUTH
    uB, uC, uP = (s * rng.standard_normal(n) for s in sd)
    w, v, M = (runs.loc[h, c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    Ht = H_law(w, v, M, t["B0"] * (1 + uB), t["C0"] * (1 + uC), t["v0"], truth_P(t) * (1 + uP))
    se = rel_noise * np.abs(Ht)
    Hm = Ht + se * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    runs.loc[h, "H_re"], runs.loc[h, "H_im"], runs.loc[h, "H_stderr"] = Hm.real, Hm.imag, se
    runs.loc[h, "chi"] = (
        t["chi"] + chi_spread * rng.standard_normal(n) + 0.002 * rng.standard_normal(n)
    )
    runs.loc[h, "chi_stderr"] = 0.002
    return runs


def test_spread_in_constants_and_its_absence_when_weighted():
    rng = np.random.default_rng(8)
    runs = _sand_runs(rng, sd=(0.10, 0.15, 0.10))
    c = fit_campaign(runs, tier="accurate", profile=False).constants
    for name in ("B0", "C0", "P", "chi", "mu"):
        sp = c[name]["spread"]
        assert set(sp) >= {"value", "stderr", "unit"} and sp["unit"] == c[name]["unit"], name
    assert c["B0"]["spread"]["value"] == pytest.approx(0.10 * 560, rel=0.5)
    assert c["chi"]["spread"]["value"] == pytest.approx(0.02, rel=0.35)
    assert c["method"]["pooling"] == "random_effects"
    het = c["fit_statistics"]["heterogeneity"]
    assert het["chi"]["p_value"] < 1e-6 and het["chi"]["I2_Q"] > 0.9 and het["chi"]["I2_tau2"] > 0.9
    assert het["runs_H"]["p_value"] < 1e-3
    w = fit_campaign(runs, tier="accurate", profile=False, pooling="weighted").constants
    assert all("spread" not in w[n] for n in ("B0", "C0", "P", "chi", "mu"))


@pytest.mark.slow
def test_global_fit_coverage_with_sand():
    # 80 campaigns, 10 % per-run noise, sand B0 5 %, C0 8 %, P 5 %: the random-effects global fit
    # covers the population values; the sand is in the stderr (measured 0.64-0.76 over 4 constants)
    rng = np.random.default_rng(99)
    truth = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))
    z = []
    for _ in range(80):
        c = fit_campaign(_sand_runs(rng, rel_noise=0.10), tier="accurate", profile=False).constants
        z.append([(c[n]["value"] - truth[n]) / c[n]["stderr"] for n in ("B0", "C0", "v0", "P")])
    z = np.array(z)
    cov = np.mean(np.abs(z) < 1, axis=0)
    assert np.all((cov > 0.55) & (cov < 0.82)), cov
    assert np.all(np.sqrt(np.mean(z**2, axis=0)) < 1.25)


def test_g_check_counts_one_runs_sand():
    rng = np.random.default_rng(4)
    t = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))
    n = 40
    w = rng.uniform(5, 40, n)
    v, M = np.full(n, 1.5), np.full(n, 1.0)
    u = 0.1 * rng.standard_normal((3, n))
    G = G_law(
        w, v, M, t["chi"], t["B0"] * (1 + u[0]), t["C0"] * (1 + u[1]), t["v0"], t["P"] * (1 + u[2])
    )
    se = 0.01 * np.abs(G)
    import pandas as pd

    runs = pd.DataFrame(
        {
            "run_id": [f"g{i}" for i in range(n)],
            "omega": w,
            "velocity": v,
            "plowed_mass": M,
            "G_re": G.real,
            "G_im": G.imag,
            "G_stderr": se,
        }
    )
    vals = {k: t[k] for k in ("B0", "C0", "v0", "P", "chi")}
    _, without = g_check(runs, vals)
    _, with_sand = g_check(runs, vals, tau2={"B0": 0.01, "C0": 0.01, "P": 0.01})
    assert without["redchi"] > 20  # a single run's sand is far outside its own 1 % error
    assert 0.6 < with_sand["redchi"] < 1.5


@pytest.mark.slow
@pytest.mark.parametrize("tier", ["accurate", "fast"])
def test_shared_sand_correlates_P_with_chi_as_reported(tier):
    # each run's chi draw is in its P as well (P = mu g rho chi): over campaigns the errors of P
    # and chi are correlated; the reported correlation (constants.json) matches the measured one,
    # in the global fit and in the two-stage route (its P's gain over the runs' Im H)
    rng = np.random.default_rng(31)
    t = PAPER_TRUTH
    errs, reported = [], []
    for _ in range(60):
        runs = synthetic_runs(rel_noise=0.03, seed=rng)
        h = runs["scene"] == "imposed_flat"
        n = int(h.sum())
        dchi = 0.05 * rng.standard_normal(n)
        w, v, M = (runs.loc[h, c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
        Ht = H_law(w, v, M, t["B0"], t["C0"], t["v0"], truth_P(t) * (1 + dchi / t["chi"]))
        se = 0.03 * np.abs(Ht)
        Hm = Ht + se * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        runs.loc[h, "H_re"], runs.loc[h, "H_im"], runs.loc[h, "H_stderr"] = Hm.real, Hm.imag, se
        runs.loc[h, "chi"] = t["chi"] + dchi + 0.002 * rng.standard_normal(n)
        runs.loc[h, "chi_stderr"] = 0.002
        c = fit_campaign(runs, tier=tier, profile=False).constants
        errs.append((c["P"]["value"] - truth_P(t), c["chi"]["value"] - t["chi"]))
        names = c["correlation"]["names"]
        reported.append(c["correlation"]["matrix"][names.index("P")][names.index("chi")])
    measured = np.corrcoef(np.array(errs).T)[0, 1]
    assert np.mean(reported) > 0.3  # the sand dominates both errors here
    # measured 0.70 against 0.65 reported (60 campaigns; the sd of a correlation of 60 pairs ~0.07)
    assert abs(measured - np.mean(reported)) < 0.2, (measured, np.mean(reported))


def test_spread_goes_through_the_results_layer_and_its_schema():
    import json

    import jsonschema

    from washfit.records.results import Constants, ResultsError, schema_path

    rng = np.random.default_rng(12)
    c = fit_campaign(_sand_runs(rng), tier="accurate", profile=False).constants
    rec = Constants.from_json(c)
    assert rec.estimates["chi"].spread.value == c["chi"]["spread"]["value"] > 0
    assert rec.to_json() == c
    schema = json.loads(schema_path("constants").read_text())
    assert not list(jsonschema.Draft202012Validator(schema).iter_errors(c))
    bad = json.loads(json.dumps(c))
    bad["chi"]["spread"]["value"] = -0.01
    assert not jsonschema.Draft202012Validator(schema).is_valid(bad)
    with pytest.raises(ResultsError, match="spread.value"):
        Constants.from_json(bad)


def test_two_stage_groups_carry_the_runs_sand():
    # b enters Re H alone, so with the runs' random effects in the groups' errors and no extra
    # variance between the groups the two-stage line b = B0 v is the global fit's B0, error and
    # all; a REML tau2 between the groups on top would move it (and over-cover: laws.CARRIED)
    from washfit.laws.fit import CARRIED

    rng = np.random.default_rng(5)
    runs = _sand_runs(rng)
    acc = fit_campaign(runs, tier="accurate", profile=False).constants
    fast = fit_campaign(runs, tier="fast", profile=False).constants
    assert fast["B0"]["value"] == pytest.approx(acc["B0"]["value"], rel=1e-6)
    assert fast["B0"]["stderr"] == pytest.approx(acc["B0"]["stderr"], rel=1e-4)
    het = fast["fit_statistics"]["heterogeneity"]["b_law"]
    assert het["tau2"] == 0 and het["tau2_method"] == "fixed" and het["Q"] > 0
    assert "tau2 0 between groups" in fast["B0"]["method"] and CARRIED == "carried"
    # the correlation of P with chi and mu through the shared runs, as the global fit has it
    names_f, R_f = fast["correlation"]["names"], np.array(fast["correlation"]["matrix"])
    names_a, R_a = acc["correlation"]["names"], np.array(acc["correlation"]["matrix"])
    for other in ("chi", "mu"):
        r_f = R_f[names_f.index("P"), names_f.index(other)]
        r_a = R_a[names_a.index("P"), names_a.index(other)]
        assert r_f == pytest.approx(r_a, abs=0.03), other
