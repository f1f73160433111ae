"""σ(k) and v_c (washfit.model.stability) at the extremes: the exact value, a flagged status, or a
clear StabilityError; never a silent NaN or inf in stability.json.

Already covered in tests/model/test_stability.py (not repeated): σ against a high-precision
reference for m from 1 g to 100 kg, σ(0) = 0 and evenness, small-k cancellation, k -> ∞, χ -> 1 and
beyond, v -> 0 (down to 1e-150), σ with B0, C0, ρ scaled by 10^±6, v + v0 -> 0 for σ, bad inputs,
the long-wave branch and the domain; tests/test_properties.py checks σ and v_c under the rescaling
(m, B0, ρ, C0) -> (λm, λB0, λρ, C0/λ). This module adds v_c and k* over m from 1 g to 100 kg, v_c at
v + v0 -> 0, χ -> 1 and χ -> 0, k ranges of 10^±6, and stability.json from extreme masses,
velocities and uncertainties.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from washfit.core.errors import StabilityError
from washfit.model import stability as S

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)
DOMAIN = S.Domain.from_any(None)
STATUSES = {"inside", "edge", "extrapolated", "stable"}


def max_sigma(m, v, c, k_range=DOMAIN.wavenumber, n=4001, k_hint=None):
    """max of σ over a k grid of the range, refined around `k_hint` (narrow peaks at small χ)."""
    k = np.linspace(*k_range, n)
    if k_hint is not None and np.isfinite(k_hint):
        k = np.concatenate([k, np.clip(np.linspace(0.98 * k_hint, 1.02 * k_hint, 20001), *k_range)])
    # As chi -> 0 the peak narrows to a relative width ~chi around k^2 = B0/(m v), where
    # beta k - k^3 = 0 (and it moves with v): its ulps are swept, no grid can hit it.
    kc = math.sqrt(c["B0"] / (m * v))
    k = np.concatenate([k, np.clip(kc + np.arange(-64, 65) * np.spacing(kc), *k_range)])
    return float(np.max(S.growth_rate(k, m, v, **c)))


MASSES = [1e-3, 1e-2, 0.1, 0.25, 1.0, 2.0, 10.0, 100.0]


@pytest.mark.parametrize("m", MASSES)
def test_critical_velocity_over_five_decades_of_mass(m):
    r = S.critical_velocity(m, **PAPER, extrapolate=True, track_length=5.0)
    status = str(r["status"])
    vc = float(r["v_c"])
    assert status in STATUSES
    if status == "stable":
        assert math.isnan(vc) and math.isnan(float(r["k_star"]))
        # nothing grows anywhere up to the extrapolation limit
        assert max_sigma(m, 10 * DOMAIN.velocity[1], PAPER) <= 0
        return
    assert math.isfinite(vc) and vc > 0
    lo, hi = DOMAIN.velocity
    k_star = float(r["k_star"])
    assert DOMAIN.wavenumber[0] <= k_star <= DOMAIN.wavenumber[1]
    if status == "inside":
        assert lo < vc <= hi and not bool(r["extrapolated"])
        # the definition: max_k σ crosses zero at v_c (to the root finder's 1e-13, far below 1e-6)
        assert (
            max_sigma(m, vc * (1 - 1e-6), PAPER, k_hint=k_star)
            < 0
            < max_sigma(m, vc * (1 + 1e-6), PAPER, k_hint=k_star)
        )
    elif status == "edge":
        assert vc == lo and bool(r["on_edge"])
    else:
        assert vc > hi and bool(r["extrapolated"])
        assert max_sigma(m, vc * (1 + 1e-6), PAPER, k_hint=k_star) > 0


# (case, constant changes, expectation)
EDGES = [
    ("v_plus_v0_is_0_at_the_domain_edge", dict(v0=-0.2), "error"),
    ("v_plus_v0_to_0_above_the_edge", dict(v0=-0.2 + 1e-9), "finite"),
    ("chi_is_1", dict(chi=1.0), "edge"),
    ("chi_1e-2", dict(chi=1e-2), "finite"),
    ("chi_1e-3", dict(chi=1e-3), "finite"),
    ("chi_1e-6", dict(chi=1e-6), "finite"),
    ("chi_1e-8", dict(chi=1e-8), "finite"),
    ("chi_1e-12", dict(chi=1e-12), "finite"),
    ("B0_to_0", dict(B0=1e-12), "finite"),
    ("C0_to_0", dict(C0=1e-12), "finite"),
    ("all_scaled_1e6", dict(B0=560e6, C0=0.087e-6, rho=180e6), "finite"),
]


@pytest.mark.parametrize("case,change,expect", EDGES)
def test_critical_velocity_at_the_edges_of_the_constants(case, change, expect):
    c = dict(PAPER, **change)
    m = 0.25 * (1e6 if case == "all_scaled_1e6" else 1.0)
    if expect == "error":
        with pytest.raises(StabilityError, match="v0"):
            S.critical_velocity(m, **c)
        return
    r = S.critical_velocity(m, **c, extrapolate=True)
    status = str(r["status"])
    assert status in STATUSES
    if expect == "edge":
        assert status == "edge" and float(r["v_c"]) == DOMAIN.velocity[0]
        return
    vc = float(r["v_c"])
    if status == "stable":
        assert math.isnan(vc)
        return
    assert math.isfinite(vc) and math.isfinite(float(r["k_star"]))
    ks = float(r["k_star"])
    if status == "inside":
        assert (
            max_sigma(m, vc * (1 - 1e-6), c, k_hint=ks)
            < 0
            < max_sigma(m, vc * (1 + 1e-6), c, k_hint=ks)
        )
    else:  # extrapolated: unstable just above it
        assert max_sigma(m, vc * (1 + 1e-6), c, k_hint=ks) > 0
    if case == "all_scaled_1e6":
        ref = S.critical_velocity(0.25, **PAPER)
        assert vc == pytest.approx(float(ref["v_c"]), rel=1e-9)


@pytest.mark.parametrize("k_range", [(1e-6, 1e6), (1e-6, 1e-3), (1e3, 1e6)])
def test_fastest_mode_over_extreme_k_ranges(k_range):
    r = S.fastest_mode(0.25, 1.2, **PAPER, k_range=k_range)
    k, s = float(r["k_star"]), float(r["sigma_star"])
    assert k_range[0] <= k <= k_range[1] and math.isfinite(s)
    grid = np.geomspace(*k_range, 20001)
    assert s >= float(np.max(S.growth_rate(grid, 0.25, 1.2, **PAPER))) - 1e-9


def _constants(rel_err):
    return {n: {"value": v, "stderr": rel_err * v, "unit": "-"} for n, v in PAPER.items()}


@pytest.mark.parametrize("rel_err", [1e-12, 0.01, 0.5, 5.0])
def test_stability_json_is_strict_json_at_extreme_masses_velocities_and_errors(rel_err):
    rep = S.stability_report(
        _constants(rel_err), [1e-3, 0.25, 100.0], velocities=[1e-3, 1.0, 50.0], n_samples=60
    )
    json.dumps(rep, allow_nan=False)  # no NaN or inf anywhere: None with a reason instead
    for e in rep["critical_velocity"]:
        assert e["status"] in STATUSES and e["reason"]
        if e["status"] == "stable":
            assert e["v_c"] is None
        else:
            assert e["v_c"] > 0
            if e["status"] in ("inside", "extrapolated") and rel_err > 0:
                assert e["v_c_stderr"] is not None and e["v_c_stderr"] >= 0
    for e in rep["fastest_modes"]:
        assert e["k_star"] is None or DOMAIN.wavenumber[0] <= e["k_star"] <= DOMAIN.wavenumber[1]
        assert e["extrapolated"] == (not DOMAIN.velocity[0] <= e["velocity"] <= DOMAIN.velocity[1])
