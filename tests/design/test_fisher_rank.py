"""fisher.crb judges the rank from the scaled Jacobian; chi = 0 leaves rho and G undefined."""

from __future__ import annotations

import numpy as np
import pytest

from washfit.core.errors import FitError
from washfit.design.fisher import PAPER_TRUTH, crb, fisher_information, synthetic_runs, truth_P


def test_one_group_of_many_frequencies_names_the_unseparable_constants():
    # six frequencies of one (v, <M>): inv() of this Fisher matrix returns (garbage) finite bounds
    runs = synthetic_runs(rel_noise=1e-6, chi_stderr=1e-7, mu_rel=1e-7, seed=1).iloc[:6]
    assert runs[["velocity", "plowed_mass"]].drop_duplicates().shape[0] == 1
    with pytest.raises(FitError, match=r"singular.*C0, v0"):
        crb(runs)


@pytest.mark.parametrize("use_g", [False, True])
def test_bound_is_the_inverse_fisher_information_of_a_sound_design(use_g):
    runs = synthetic_runs(seed=3)
    t = PAPER_TRUTH
    h = runs[np.isfinite(runs["H_re"])]
    F = fisher_information(
        h["omega"],
        h["velocity"],
        h["plowed_mass"],
        h["H_stderr"],
        t["B0"],
        t["C0"],
        t["v0"],
        truth_P(t),
    )
    got = crb(runs, use_g=use_g)
    ref = np.sqrt(np.diag(np.linalg.inv(F)))
    for name, r in zip(("B0", "C0", "v0", "P"), ref):
        if use_g:  # G rows only add information
            assert got[name] < r
        else:
            assert got[name] == pytest.approx(r, rel=1e-9)


@pytest.mark.parametrize("tier", ["fast", "accurate"])
def test_chi_zero_with_g_runs_leaves_g_out_and_rho_null(tier):
    # chi divides in rho = P/(mu g chi) and in G = b + i(c w - P v/(chi w)): neither computed
    from washfit.laws.fit import fit_campaign

    runs = synthetic_runs(rel_noise=1e-6, chi_stderr=1e-7, mu_rel=1e-7, seed=1)
    runs["chi"] = np.where(runs["scene"] == "imposed_flat", 0.0, np.nan)
    fit = fit_campaign(runs, tier=tier, profile=False, use_g=True)
    c = fit.constants
    assert c["chi"]["value"] == 0.0
    assert c["P"]["value"] == pytest.approx(truth_P(PAPER_TRUTH), rel=1e-4)
    assert c["rho"]["value"] is None and "chi = 0" in c["rho"]["reason"]
    assert len(fit.g_check) == 0
