"""Accuracy of the campaign fit against the Cramér–Rao bound, calibration of its stderr.

Synthetic runs tables from the paper's constants and a design like the paper's (5 velocities at
<M> = 0.58 kg, 4 masses at v = 0.5 m/s, 6 frequencies per group over omega_c/3..3 omega_c,
Gaussian complex noise with per-component stderr 15 % of |H|).
"""

import numpy as np
import pytest

from washfit.core.errors import FitError
from washfit.design.fisher import (
    PAPER_TRUTH,
    accuracy_study,
    crb,
    fisher_information,
    paper_design,
    summarize_accuracy,
    synthetic_runs,
    truth_P,
)
from washfit.laws.fit import fit_campaign

N_CAMPAIGNS = 160  # RMS estimated to ~5.6 %; ~20 s for both tiers


@pytest.fixture(scope="module")
def summary():
    study = accuracy_study(N_CAMPAIGNS, seed=2026)
    assert study["campaign"].nunique() == N_CAMPAIGNS  # no campaign failed
    s = summarize_accuracy(study)
    print("\n" + s.to_string())
    return s


def test_fisher_inverse_is_the_fit_covariance_on_exact_data():
    # At the truth, with noise-free data, lmfit's covariance is the inverse Fisher information.
    runs = synthetic_runs(rel_noise=0.15, seed=1)
    h = runs[runs["scene"] == "imposed_flat"].copy()
    t = PAPER_TRUTH
    from washfit.model.models import H_law

    H = H_law(h["omega"], h["velocity"], h["plowed_mass"], t["B0"], t["C0"], t["v0"], truth_P(t))
    h["H_re"], h["H_im"] = H.real, H.imag
    fit = fit_campaign(h, tier="accurate", profile=False)
    bound = crb(runs)
    for name in ("B0", "C0", "v0", "P"):
        assert fit.value(name) == pytest.approx(dict(t, P=truth_P(t))[name], rel=1e-8)
        # exact data: chi-square 0, no scale factor, stderr = sqrt(diag F^-1)
        assert fit.stderr(name) == pytest.approx(bound[name], rel=1e-6)


def test_fisher_singular_design_raises():
    d = paper_design(velocities=(0.5,), masses=(0.58,))
    runs = synthetic_runs(design=d, seed=2)
    F = fisher_information(
        runs["omega"][:6],
        runs["velocity"][:6],
        runs["plowed_mass"][:6],
        runs["H_stderr"][:6],
        560,
        0.087,
        0.1,
        890,
    )
    assert np.linalg.cond(F) > 1e12  # one (v, <M>): C0 and v0 are degenerate
    with pytest.raises(FitError, match="singular"):
        crb(runs.iloc[:6].assign(H_stderr=runs["H_stderr"][:6]))


@pytest.mark.parametrize("name", ["B0", "C0", "v0", "P", "chi", "mu", "rho"])
def test_accurate_tier_reaches_the_cramer_rao_bound(summary, name):
    row = summary.loc[("accurate", name)]
    assert row["n"] == N_CAMPAIGNS
    # within 1.2x of the bound, and not suspiciously below it
    assert 0.8 < row["ratio"] < 1.2, row


@pytest.mark.parametrize("name", ["B0", "C0", "v0", "P", "chi", "mu", "rho"])
def test_accurate_tier_stderr_calibrated(summary, name):
    assert 0.8 < summary.loc[("accurate", name), "rms_z"] < 1.25


@pytest.mark.parametrize("name", ["C0", "v0"])
def test_two_stage_route_is_worse_on_C0_and_v0(summary, name):
    acc = summary.loc[("accurate", name), "rms_error"]
    fast = summary.loc[("fast", name), "rms_error"]
    phase = summary.loc[("fast_phase", name), "rms_error"]
    # same campaigns for every tier: the differences are paired, not sampling noise
    assert fast > 1.03 * acc
    assert phase > fast  # the paper's phase-crossing omega_c is worse still


def test_b_law_alike_in_both_tiers(summary):
    # b = B0 v only involves Re H. With inverse-variance weights both tiers solve the same linear
    # problem (test_laws: identical values); with random effects the two-stage route also pools
    # its groups' b with a between-group tau2 (REML, usually 0 here), so they agree closely.
    assert summary.loc[("fast", "B0"), "rms_error"] == pytest.approx(
        summary.loc[("accurate", "B0"), "rms_error"], rel=0.03
    )
