"""fisher.crb judges the rank of the design from the scaled Jacobian, not from np.linalg.inv."""

from __future__ import annotations

import numpy as np
import pytest

from washfit.errors import FitError
from washfit.fisher import PAPER_TRUTH, crb, fisher_information, synthetic_runs, truth_P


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
    F = fisher_information(h["omega"], h["velocity"], h["plowed_mass"], h["H_stderr"],
                           t["B0"], t["C0"], t["v0"], truth_P(t))
    got = crb(runs, use_g=use_g)
    ref = np.sqrt(np.diag(np.linalg.inv(F)))
    for name, r in zip(("B0", "C0", "v0", "P"), ref):
        if use_g:  # G rows only add information
            assert got[name] < r
        else:
            assert got[name] == pytest.approx(r, rel=1e-9)
