"""Campaign laws: recovery of known truth, constants format, identifiability, extremes, saving."""

import json
import math

import lmfit
import numpy as np
import pandas as pd
import pytest

from washfit.core.errors import FitError
from washfit.design.fisher import PAPER_TRUTH, paper_design, synthetic_runs, truth_P
from washfit.laws.fit import CONSTANTS, fit_campaign, g_check, phase_crossing, select_runs
from washfit.laws.fitmodels import HLawModel, HModel
from washfit.model.models import H_model

TRUTH = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))
UNITS = {
    "B0": "kg m-1 s-1",
    "C0": "m2 kg-1",
    "v0": "m s-1",
    "chi": "1",
    "mu": "1",
    "rho": "kg m-2",
    "P": "N m-2",
}
TIERS = ("fast", "accurate")


def _no_nan(obj):
    """Every float in a JSON-like structure is finite (NaN must be None)."""
    if isinstance(obj, dict):
        return all(_no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_no_nan(v) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


@pytest.fixture(scope="module")
def quiet_runs():
    # Noise 1e-5 of |H|: estimates must hit the truth to ~1e-4.
    return synthetic_runs(rel_noise=1e-5, chi_stderr=1e-6, mu_rel=1e-6, seed=11)


@pytest.mark.parametrize("tier", TIERS)
def test_recovers_truth_on_quiet_data(quiet_runs, tier):
    fit = fit_campaign(quiet_runs, tier=tier)
    for name in CONSTANTS:
        assert fit.value(name) == pytest.approx(TRUTH[name], rel=2e-4), name
        assert 0 < fit.stderr(name) < 1e-3 * abs(TRUTH[name])
    g = fit.groups
    wc = (g["velocity"] + TRUTH["v0"]) / np.sqrt(TRUTH["C0"] * g["plowed_mass"])
    np.testing.assert_allclose(g["omega_c"], wc, rtol=1e-4)
    np.testing.assert_allclose(g["b"], TRUTH["B0"] * g["velocity"], rtol=1e-4)
    # the phase crossing is an interpolation between frequencies: close, not exact
    np.testing.assert_allclose(g["omega_c_phase"], wc, rtol=0.15)


@pytest.mark.parametrize("tier", TIERS)
def test_constants_format(quiet_runs, tier):
    c = fit_campaign(quiet_runs, tier=tier).constants
    assert _no_nan(c)
    json.dumps(c, allow_nan=False)
    for name, unit in UNITS.items():
        assert set(c[name]) >= {"value", "stderr", "unit"}
        assert c[name]["unit"] == unit
    assert c["tier"] == tier
    assert {"method", "fit_statistics", "correlation", "laws", "g_check"} <= set(c)
    corr = np.array(c["correlation"]["matrix"])
    np.testing.assert_allclose(corr, corr.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(corr), 1.0, atol=1e-12)
    if tier == "accurate":
        # the global fit's four, and chi, mu with their covariance through the runs' sand
        assert c["correlation"]["names"] == ["B0", "C0", "v0", "P", "chi", "mu"]
        lo, hi = c["v0"]["profile_interval"]["1sigma"]
        assert lo < c["v0"]["value"] < hi


def test_laws_tests_agree_with_the_paper():
    # The paper's claims hold in its own model: b independent of <M>, c proportional to <M>,
    # chi independent of v and k.
    laws = fit_campaign(synthetic_runs(seed=12), tier="fast").constants["laws"]
    assert laws["b_vs_mass"]["significant"] is False
    assert laws["c_vs_mass"]["consistent_with_1"] is True
    assert abs(laws["c_vs_mass"]["exponent"] - 1) < 4 * laws["c_vs_mass"]["stderr"]
    assert laws["chi_vs_velocity"]["significant"] is False
    assert laws["chi_vs_wavenumber"]["significant"] is False


def test_law_tests_detect_violations():
    # b that grows with <M>, and chi that grows with v, are detected.
    runs = synthetic_runs(rel_noise=0.03, seed=13)
    h = runs["scene"] == "imposed_flat"
    runs.loc[h, "H_re"] -= 300.0 * (runs.loc[h, "plowed_mass"] - 0.58) * runs.loc[h, "velocity"]
    runs.loc[h, "chi"] += 0.05 * runs.loc[h, "velocity"]
    laws = fit_campaign(runs, tier="fast").constants["laws"]
    assert laws["b_vs_mass"]["significant"] is True
    assert laws["chi_vs_velocity"]["significant"] is True


def test_only_ok_and_warn_rows_are_used(quiet_runs):
    bad = quiet_runs.iloc[:5].copy()
    bad["status"] = "failed"
    bad[["H_re", "H_im", "chi", "mu"]] = [1e9, -1e9, 50.0, 9.0]
    warn = quiet_runs.copy()
    warn.loc[warn.index[::3], "status"] = "warn"
    a = fit_campaign(pd.concat([warn, bad]), tier="fast").constants
    b = fit_campaign(quiet_runs, tier="fast").constants
    for name in CONSTANTS:
        assert a[name]["value"] == pytest.approx(b[name]["value"], rel=1e-12)


@pytest.mark.parametrize("tier", TIERS)
def test_single_velocity_cannot_separate_v0_from_C0(tier):
    d = paper_design(velocities=(0.5,), masses=(0.3, 0.58, 1.0))
    c = fit_campaign(synthetic_runs(design=d, seed=14), tier=tier).constants
    for name in ("C0", "v0"):
        assert c[name]["value"] is None and c[name]["stderr"] is None
        assert "single velocity" in c[name]["reason"]
    assert c["B0"]["value"] == pytest.approx(TRUTH["B0"], rel=0.15)
    assert c["P"]["value"] == pytest.approx(TRUTH["P"], rel=0.3)


@pytest.mark.parametrize("tier", TIERS)
def test_single_mass_cannot_test_c_proportional_to_M(tier):
    d = paper_design(masses=(0.58,))
    c = fit_campaign(synthetic_runs(design=d, seed=15), tier=tier).constants
    assert c["laws"]["c_vs_mass"]["exponent"] is None
    assert "single plowed mass" in c["laws"]["c_vs_mass"]["reason"]
    assert c["laws"]["b_vs_mass"]["slope"] is None
    # C0 and v0 are still identifiable from several velocities at one mass
    assert c["C0"]["value"] == pytest.approx(TRUTH["C0"], abs=4 * c["C0"]["stderr"])
    assert c["v0"]["value"] == pytest.approx(TRUTH["v0"], abs=4 * c["v0"]["stderr"])


def test_single_frequency_per_group():
    # One frequency per group (generic ratios to omega_c): groups give b only; the fast tier
    # cannot give P, C0, v0; the global fit may, if the design determines them.
    rng = np.random.default_rng(16)
    d = paper_design(n_omega=1, span=1)
    d["omega"] *= rng.uniform(0.4, 2.5, len(d))
    runs = synthetic_runs(design=d, rel_noise=0.02, seed=16)
    fast = fit_campaign(runs, tier="fast")
    assert (fast.groups["flags"] == "single_frequency").all()
    assert fast.groups["c"].isna().all()
    for name in ("P", "C0", "v0", "rho"):
        assert fast.constants[name]["value"] is None and fast.constants[name]["reason"]
    assert fast.value("B0") == pytest.approx(TRUTH["B0"], rel=0.02)
    acc = fit_campaign(runs, tier="accurate").constants
    assert _no_nan(acc)
    for name in ("B0", "C0", "v0", "P"):
        e = acc[name]
        if e["value"] is None:
            assert e["reason"]
        else:
            assert abs(e["value"] - TRUTH[name]) < 5 * e["stderr"], name


def test_single_frequency_at_the_same_omega_over_omega_c_is_degenerate():
    # Every group at 1.7 omega_c: (P, C0) trade off exactly; the global fit must say so.
    d = paper_design(n_omega=1, span=1)
    d["omega"] *= 1.7
    c = fit_campaign(synthetic_runs(design=d, rel_noise=0.05, seed=17), tier="accurate").constants
    for name in ("P", "C0", "v0", "rho"):
        assert c[name]["value"] is None and c[name]["reason"], name
    assert c["B0"]["value"] == pytest.approx(TRUTH["B0"], rel=0.1)


def test_all_omega_equal():
    d = paper_design()
    d["omega"] = 2.0
    runs = synthetic_runs(design=d, rel_noise=0.01, seed=18)
    fast = fit_campaign(runs, tier="fast").constants
    assert fast["P"]["value"] is None and fast["C0"]["value"] is None
    acc = fit_campaign(runs, tier="accurate").constants
    # each run at its own (v, <M>) still determines the laws globally
    for name in ("B0", "C0", "v0", "P"):
        assert abs(acc[name]["value"] - TRUTH[name]) < 5 * acc[name]["stderr"], name


@pytest.mark.parametrize("tier", TIERS)
def test_c_to_zero(tier):
    # No damping (C0 = 0): H never turns real, omega_c is undefined; v0 must not be reported.
    truth = dict(PAPER_TRUTH, C0=0.0)
    runs = synthetic_runs(truth, design=paper_design(), seed=19)
    fit = fit_campaign(runs, tier=tier)
    c = fit.constants
    assert _no_nan(c)
    assert c["v0"]["value"] is None and c["v0"]["reason"]
    if c["C0"]["value"] is not None:
        assert abs(c["C0"]["value"]) < 3 * c["C0"]["stderr"]
    assert c["B0"]["value"] == pytest.approx(TRUTH["B0"], rel=0.1)
    assert c["P"]["value"] == pytest.approx(TRUTH["P"], rel=0.2)
    g = fit.groups
    undefined = g["omega_c"].isna()
    assert (g.loc[undefined, "flags"].str.contains("omega_c_undefined")).all()
    # every group says why its omega_c cannot be trusted
    assert g["flags"].str.contains("omega_c_undefined|c_not_significant").all()


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_wildly_scaled_units(tier, scale):
    # H in N/m x scale (B0, P scale, C0 and v0 do not); masses x scale (C0 / scale).
    runs = synthetic_runs(seed=20)
    ref = fit_campaign(runs, tier=tier).constants
    s = runs.copy()
    for col in ("H_re", "H_im", "H_stderr", "G_re", "G_im", "G_stderr"):
        s[col] *= scale
    s["plowed_mass"] *= scale
    c = fit_campaign(s, tier=tier).constants
    expect = {"B0": scale, "P": scale, "C0": 1 / scale, "v0": 1.0, "chi": 1.0}
    for name, f in expect.items():
        assert c[name]["value"] == pytest.approx(ref[name]["value"] * f, rel=1e-6), name
        assert c[name]["stderr"] == pytest.approx(ref[name]["stderr"] * f, rel=1e-5), name


def test_collinear_frequencies_are_flagged_not_nan():
    # Two frequencies that differ by 1e-15 relative: c and P cannot be separated in the group.
    runs = synthetic_runs(seed=21)
    h = runs.index[(runs["scene"] == "imposed_flat") & (runs["velocity"] == 0.3)]
    runs.loc[h, "omega"] = 1.7 * (1 + 1e-15 * np.arange(len(h)))
    fit = fit_campaign(runs, tier="fast")
    row = fit.groups[fit.groups["velocity"] == 0.3].iloc[0]
    assert row["flags"] == "single_frequency" and math.isnan(row["c"])
    assert _no_nan(fit.constants)
    assert fit.constants["v0"]["value"] is not None  # the other groups still determine it


def test_clear_errors():
    runs = synthetic_runs(seed=22)
    with pytest.raises(ValueError, match="tier"):
        fit_campaign(runs, tier="medium")
    with pytest.raises(FitError, match="omega"):
        fit_campaign(runs.drop(columns=["omega"]))
    with pytest.raises(FitError, match="no usable imposed_flat run"):
        fit_campaign(runs.assign(status="failed"))
    with pytest.raises(FitError, match="DataFrame"):
        fit_campaign(runs.to_dict())


def test_phase_crossing_interpolates_arg_H():
    w = np.geomspace(0.5, 8, 7)
    H = H_model(w, 280.0, 60.0, 890.0, 0.5)
    wc = math.sqrt(890 * 0.5 / 60)
    est, se, flag = phase_crossing(w, H, np.full(7, 1.0))
    assert flag == "" and est == pytest.approx(wc, rel=0.05) and se > 0
    dense = np.geomspace(0.5, 8, 400)
    est, _, _ = phase_crossing(dense, H_model(dense, 280.0, 60.0, 890.0, 0.5), np.ones(400))
    assert est == pytest.approx(wc, rel=1e-4)
    assert phase_crossing(w[:2], H[:2], np.ones(2))[2] == "no_phase_crossing"


def test_g_check_follows_the_laws_and_detects_a_wrong_b():
    runs = synthetic_runs(seed=23)
    fit = fit_campaign(runs, tier="accurate")
    g = fit.g_check
    assert len(g) == (runs["scene"] == "rippled_horizontal").sum()
    assert {"run_id", "omega", "G_re", "G_im", "G_stderr", "G_pred_re", "G_pred_im", "z"} <= set(g)
    assert fit.constants["g_check"]["p_value"] > 0.001
    vals = {k: fit.value(k) for k in ("B0", "C0", "v0", "P", "chi")}
    sel = select_runs(runs)["G"]
    _, summ = g_check(sel, dict(vals, B0=1.5 * vals["B0"]))
    assert summ["p_value"] < 1e-6


@pytest.mark.parametrize("tier", TIERS)
def test_save_roundtrip(tmp_path, quiet_runs, tier):
    fit = fit_campaign(quiet_runs, tier=tier)
    written = fit.save(tmp_path / "out")
    out = tmp_path / "out"
    assert json.loads((out / "constants.json").read_text()) == fit.constants
    groups = pd.read_csv(out / "groups.csv")
    np.testing.assert_allclose(groups["b"], fit.groups["b"])
    assert len(pd.read_csv(out / "gcheck.csv")) == len(fit.g_check)
    assert {p.name for p in (out / "fits").iterdir()} == {f"{k}.json" for k in fit.fits}
    assert all(p.exists() for p in written)
    assert not list(out.glob(".*tmp"))  # no temporary files left
    if tier == "accurate":
        rec = lmfit.model.ModelResult(HLawModel(), lmfit.Parameters()).loads(
            (out / "fits" / "global.json").read_text()
        )
        assert rec.params["v0"].value == pytest.approx(fit.value("v0"), rel=1e-12)
        name = next(k for k in fit.fits if k.startswith("group_"))
        grp = lmfit.model.ModelResult(HModel(), lmfit.Parameters()).loads(fit.fits[name])
        assert grp.params["b"].value > 0
    else:
        p = lmfit.Parameters().loads(fit.fits["constants_fast"])
        assert p["B0"].value == pytest.approx(fit.value("B0"))


def test_save_writes_lmfits_own_json_with_each_callable_encoded_once(tmp_path, quiet_runs):
    # save() reuses one encoding per callable of the fits' symbol tables (dill's lookups cost
    # ~60 ms a Parameters): the files must hold exactly what lmfit's own dumps writes.
    fit = fit_campaign(quiet_runs, tier="accurate")
    plain = {k: v.dumps() for k, v in fit.fits._items.items()}  # lmfit's path, no reuse
    encode = lmfit.parameter.encode4js
    fit.save(tmp_path)
    assert lmfit.parameter.encode4js is encode  # lmfit's own encoder is back
    assert len(plain) >= 3
    for name, text in plain.items():
        assert (tmp_path / "fits" / f"{name}.json").read_text() == text + "\n", name
    assert '"__class__": "Callable"' in plain["global"]


def test_global_fit_with_G_runs():
    runs = synthetic_runs(rel_noise=1e-5, chi_stderr=1e-6, mu_rel=1e-6, seed=24)
    fit = fit_campaign(runs, tier="accurate", use_g=True)
    c = fit.constants
    assert c["method"]["G_runs_in_fit"] is True
    assert c["fit_statistics"]["n_g_runs"] == (runs["scene"] == "rippled_horizontal").sum()
    for name in ("B0", "C0", "v0", "P"):
        assert c[name]["value"] == pytest.approx(TRUTH[name], rel=2e-4), name
    assert "not independent" in c["g_check"]["note"]
    # G adds information: the stderr of B0 shrinks against the H-only fit
    h_only = fit_campaign(runs, tier="accurate").constants
    assert c["B0"]["stderr"] < h_only["B0"]["stderr"]


def test_weighted_pooling_b_law_is_the_same_problem_in_both_tiers():
    # b = B0 v involves Re H only: with inverse-variance weights the two-stage line over the
    # groups' b and the global fit solve the same linear least squares
    runs = synthetic_runs(rel_noise=0.15, seed=31)
    fast = fit_campaign(runs, tier="fast", pooling="weighted").constants
    acc = fit_campaign(runs, tier="accurate", profile=False, pooling="weighted").constants
    assert fast["B0"]["value"] == pytest.approx(acc["B0"]["value"], rel=1e-6)
    assert "spread" not in fast["B0"] and "spread" not in acc["chi"]
    assert acc["method"]["pooling"] == "weighted"


def test_fast_record_is_lmfit_parameters_json_without_lmfit():
    # laws._params_json writes what lmfit.Parameters.dumps writes, less lmfit's default symbols
    import subprocess
    import sys

    from washfit.laws.fit import _params_json

    values = {"B0": 553.19, "C0": 0.1023, "v0": 0.1231, "P": float("nan"), "chi": None}
    stderr = {"B0": 24.4, "C0": 0.0132, "v0": None}
    ours = lmfit.Parameters().loads(_params_json(values, stderr))
    ref = lmfit.Parameters()
    for k in ("B0", "C0", "v0"):
        ref.add(k, value=values[k], vary=False)
        ref[k].stderr = stderr[k]
    theirs = lmfit.Parameters().loads(ref.dumps())
    assert list(ours) == list(theirs) == ["B0", "C0", "v0"]
    for k in ours:
        assert ours[k].__getstate__() == theirs[k].__getstate__()
    assert json.loads(_params_json(values, stderr))["params"] == json.loads(ref.dumps())["params"]
    # the fast tier's laws stage imports neither lmfit nor scipy.stats / scipy.optimize
    # and the runner's background import brings lmfit in for the accurate tier only
    code = (
        "import sys; from washfit.campaign import runner; h = ('lmfit', 'scipy.stats', "
        "'scipy.optimize'); runner._import_campaign_stages('fast'); "
        "print(sorted(m for m in h if m in sys.modules)); "
        "runner._import_campaign_stages('accurate'); "
        "print(sorted(m for m in h if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "['lmfit', 'scipy.optimize', 'scipy.stats']"]
