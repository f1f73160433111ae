"""The law fits (washfit.laws.fit.fit_campaign, washfit.design.fisher) at the extremes: the truth
recovered, a constant reported null with its reason, or a clear FitError; never a NaN or inf in
constants.json.

Already covered in tests/laws/test_laws.py (not repeated): a single frequency per group, the same
ω/ω_c in every group, all ω equal, c -> 0, inputs scaled by 10^±6, collinear frequencies, a single
velocity (v0 and C0 not separable), a single mass (c ∝ ⟨M⟩ untestable), bad tables; in
tests/model/test_models.py: WLS with scaled units, single or equal frequencies, bad stderr; in
tests/laws/test_accuracy.py: a singular Fisher information. This module adds single-point and
two-point campaigns, frequencies from 10^-3 to 10^3 ω_c (k -> 0 and k -> ∞), v -> 0, v + v0 -> 0,
plowed masses from 1 g to 100 kg, χ -> 1 and χ -> 0, and non-finite rows.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from washfit.core.errors import FitError
from washfit.design.fisher import PAPER_TRUTH, crb, paper_design, synthetic_runs, truth_P
from washfit.laws.fit import fit_campaign

TIERS = ("fast", "accurate")
NAMES = ("B0", "C0", "v0", "chi", "mu", "rho", "P")


def quiet(truth=None, design=None, seed=1, **kw):
    kw.setdefault("rel_noise", 1e-6)
    kw.setdefault("chi_stderr", 1e-7)
    kw.setdefault("mu_rel", 1e-7)
    return synthetic_runs(truth, design, seed=seed, **kw)


def json_safe(constants):
    """constants.json must be strict JSON: no NaN, no inf."""
    json.dumps(constants, allow_nan=False)


def assert_recovers(fit, truth, z_max=6.0):
    t = dict(truth, P=truth_P(truth))
    for name in NAMES:
        e = fit.constants[name]
        assert e["value"] is not None, (name, e.get("reason"))
        assert math.isfinite(e["value"]) and e["stderr"] is not None and e["stderr"] > 0, name
        assert abs(e["value"] - t[name]) < z_max * e["stderr"] + 1e-9 * abs(t[name]), (
            name,
            e["value"],
            t[name],
            e["stderr"],
        )


# (case, truth changes, design keywords)
RECOVER = [
    ("omega_1e-3_to_1e3_omega_c", {}, dict(span=1e3, n_omega=9)),
    ("v_to_0", {}, dict(velocities=(1e-4, 2e-4, 5e-4, 1e-3), velocity_at_masses=1e-3)),
    ("v_plus_v0_to_0", {"v0": -0.199}, dict(velocities=(0.2, 0.3, 0.5, 0.8, 1.2))),
    ("mass_1g_to_100kg", {}, dict(masses=(1e-3, 1e-2, 1.0, 100.0), mass_at_velocities=1e-3)),
    ("chi_to_1", {"chi": 1.0}, {}),
    ("chi_1e-6", {"chi": 1e-6}, {}),  # P -> 0 takes c = C0 <M> P v/(v + v0)^2 with it
    ("constants_scaled_1e6", {"B0": 560e6, "C0": 0.087e-6, "rho": 180e6}, {}),
]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("case,change,design", RECOVER, ids=[c[0] for c in RECOVER])
def test_truth_recovered_at_the_extremes(tier, case, change, design):
    truth = dict(PAPER_TRUTH, **change)
    d = paper_design(truth=truth, **design)
    runs = quiet(truth, d, chi_stderr=1e-7 * truth["chi"])
    fit = fit_campaign(runs, tier=tier, profile=False)
    json_safe(fit.constants)
    if case == "chi_1e-6" and fit.constants["v0"]["value"] is None:
        # c is then buried under b: the two-stage route may say so instead of giving a number
        assert "C0" in fit.constants["v0"]["reason"]
        fit.constants["v0"] = {"value": truth["v0"], "stderr": 1.0}
    assert_recovers(fit, truth)


@pytest.mark.parametrize("n_runs", [1, 2])
def test_single_and_two_point_campaigns(n_runs):
    runs = quiet().iloc[:n_runs]
    fast = fit_campaign(runs, tier="fast", profile=False).constants
    json_safe(fast)
    # B0 from b = -Re H is defined by one run; C0, v0 (and with one frequency P, rho) are not
    assert fast["B0"]["value"] == pytest.approx(PAPER_TRUTH["B0"], rel=1e-5)
    for name in ("C0", "v0"):
        assert fast[name]["value"] is None and fast[name]["reason"]
    if n_runs == 1:
        assert fast["P"]["value"] is None and fast["rho"]["value"] is None and fast["rho"]["reason"]
    with pytest.raises(FitError, match="cannot determine"):
        fit_campaign(runs, tier="accurate", profile=False)


@pytest.mark.parametrize("n_runs", [1, 2, 3])
def test_cramer_rao_bound_of_too_small_a_design_is_a_clear_error(n_runs):
    # 4 constants (B0, C0, v0, P) from 2 n_runs real numbers of one (v, <M>): never determined
    with pytest.raises(FitError, match="singular"):
        crb(quiet().iloc[:n_runs])


@pytest.mark.parametrize("tier", TIERS)
def test_non_finite_rows_are_left_out_not_propagated(tier):
    runs = quiet()
    dropped = runs.copy()
    dropped.loc[[3, 7], ["H_re", "H_im", "H_stderr"]] = np.nan
    ref = fit_campaign(dropped, tier=tier, profile=False).constants
    bad = runs.copy()
    bad.loc[3, "H_re"] = np.inf
    bad.loc[7, "H_stderr"] = np.nan
    got = fit_campaign(bad, tier=tier, profile=False).constants
    json_safe(got)
    for name in NAMES:
        assert got[name]["value"] == pytest.approx(ref[name]["value"], rel=1e-9), name


@pytest.mark.parametrize("tier", TIERS)
def test_chi_exactly_zero_gives_rho_null_with_a_reason(tier):
    runs = quiet()
    runs["chi"] = np.where(runs["scene"] == "imposed_flat", 0.0, np.nan)
    c = fit_campaign(runs, tier=tier, profile=False).constants
    json_safe(c)
    assert c["rho"]["value"] is None and "chi" in c["rho"]["reason"]
