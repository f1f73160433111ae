"""washfit.free.ladder: the measured critical velocity from a ladder of velocities (its hard
regime, ladder by ladder: tests/benchmarks/test_ladder_cells.py)."""

import numpy as np
import pytest

from washfit.free.ladder import ladder_critical_velocity, pool_replicates

VC = 0.97


def _sigma(v):
    # a growth curve shaped like the model's near v_c (m = 0.25 kg): slope 0.25 per m/s, bending
    return 0.25 * (v - VC) - 0.3 * (v - VC) ** 2


def _score(make, trials, truth, seed):
    """1-sigma coverage of the ladders that give an interval (an unbounded side reaches past the
    truth; a ladder that only bounds v_c or does not locate it claims no interval and is left
    out), and the median bias over the median half-width of the closed intervals."""
    rng = np.random.default_rng(seed)
    hits, bias, half = [], [], []
    for _ in range(trials):
        v, s, e = make(rng)
        r = ladder_critical_velocity(v, s, e)
        if r["status"] not in ("measured", "bounded"):
            continue
        lo = r["v_c_low"] if np.isfinite(r["v_c_low"]) else -np.inf
        hi = r["v_c_high"] if np.isfinite(r["v_c_high"]) else np.inf
        hits.append(lo <= truth <= hi)
        if r["status"] == "measured":
            bias.append(r["v_c"] - truth)
            half.append((hi - lo) / 2)
    return np.mean(hits), np.median(bias) / np.median(half)


def test_the_model_curve_on_nine_rungs():
    """The curved model sigma(v) on 9 rungs 0.1 m/s apart, errors 0.003: coverage 68 +- 6 %."""

    def make(rng):
        v = np.arange(0.6, 1.45, 0.1) + rng.uniform(0, 0.1)
        e = np.full(v.size, 0.003)
        return v, _sigma(v) + e * rng.standard_normal(v.size), e

    cov, bias = _score(make, 600, VC, seed=1)
    assert 0.62 <= cov <= 0.74 and abs(bias) <= 0.3


def test_exact_quadratic_is_found_exactly():
    v = np.array([0.8, 0.9, 1.0, 1.1])
    r = ladder_critical_velocity(v, _sigma(v), np.full(4, 1e-9))
    assert r["v_c"] == pytest.approx(VC, abs=1e-9) and r["method"] == "wls_quadratic"
    assert r["v_c_low"] <= VC <= r["v_c_high"] and r["v_c_high"] - r["v_c_low"] < 1e-6


def test_two_rungs_fit_a_line():
    r = ladder_critical_velocity([0.9, 1.0], [-0.02, 0.02], [0.001, 0.001])
    assert r["method"] == "wls_line" and r["v_c"] == pytest.approx(0.95)
    # Fieller's half-width for two rungs: sqrt(2) e / 2 / slope = 0.0018 m/s
    assert r["v_c_high"] - r["v_c"] == pytest.approx(0.001 * np.sqrt(2) / 2 / 0.4, rel=0.02)


def test_an_interval_reaching_the_end_of_the_rungs_is_a_bound():
    # Two noisy rungs barely crossing: the interval runs past the rungs on both sides.
    r = ladder_critical_velocity([0.9, 1.0], [-0.01, 0.01], [0.02, 0.02])
    assert r["status"] == "bounded" and np.isfinite(r["v_c"])
    assert np.isnan(r["v_c_low"]) and np.isnan(r["v_c_high"]) and "a bound" in r["reason"]


def test_a_ladder_that_never_crosses_gives_a_bound():
    below = ladder_critical_velocity([0.5, 0.6, 0.7], [-0.1, -0.06, -0.001], [0.01, 0.01, 0.01])
    assert below["status"] == "above_ladder" and below["method"] == "bound"
    assert np.isnan(below["v_c"]) and below["v_c_low"] == 0.6 and np.isnan(below["v_c_high"])
    above = ladder_critical_velocity([1.2, 1.3], [0.02, 0.05], [0.001, 0.001])
    assert above["status"] == "below_ladder" and above["v_c_high"] == 1.2
    assert np.isnan(above["v_c_low"])
    one = ladder_critical_velocity([1.0], [0.1], [0.01])
    assert one["status"] == "too_few_velocities" and "two" in one["reason"]


def test_a_decreasing_ladder_is_unresolved():
    r = ladder_critical_velocity([0.8, 0.9, 1.0], [0.02, 0.0, -0.02], [0.001] * 3)
    assert r["status"] == "unresolved" and np.isnan(r["v_c"])


def test_replicates_are_pooled_by_their_weights():
    v, s, e, n = pool_replicates(
        [1.0, 1.0, 0.9, 1.0], [0.01, 0.03, -0.02, np.nan], [1e-3, 2e-3, 1e-3, 1e-3]
    )
    assert v.tolist() == [0.9, 1.0] and n.tolist() == [1, 2]
    assert s[1] == pytest.approx((0.01 / 1e-6 + 0.03 / 4e-6) / (1 / 1e-6 + 1 / 4e-6))
    assert e[1] == pytest.approx((1 / 1e-6 + 1 / 4e-6) ** -0.5)


def test_lengths_must_agree():
    with pytest.raises(ValueError, match="differ in length"):
        ladder_critical_velocity([1.0, 2.0], [0.1], [0.1, 0.1])


def test_of_several_modes_at_a_velocity_the_fastest_is_the_rung():
    _, s, _, n = pool_replicates(
        [1.2, 1.2, 1.2, 1.2], [0.02, 0.05, 0.06, 0.03], [1e-3] * 4, mode=["a", "b", "b", "c"]
    )
    assert s.tolist() == [pytest.approx(0.055)] and n.tolist() == [2]


def test_precise_rungs_give_the_analytic_interval():
    # sigma = 0.3 (v - 1) exactly, rung errors 1e-5: the quadratic through the five rungs is the
    # line, its next order adds nothing, and the 1-sigma interval is v_c +- sd(fit at v_c) / 0.3
    # (about 5e-5 m/s, a hundredth of the grid over the rungs).
    v = np.array([0.8, 0.9, 1.0, 1.1, 1.2]) + 0.013
    e = np.array([3.0, 1.0, 2.0, 1.5, 1.0]) * 1e-5
    r = ladder_critical_velocity(v, 0.3 * (v - 1.0), e)
    w = 1.0 / e**2
    A = np.vander(v - 1.0, 3, increasing=True)
    sd = np.sqrt(np.linalg.inv(A.T @ (A * w[:, None]))[0, 0])
    assert r["v_c"] == pytest.approx(1.0, abs=1e-12)
    assert r["v_c_low"] == pytest.approx(1.0 - sd / 0.3, rel=0, abs=1e-3 * sd / 0.3)
    assert r["v_c_high"] == pytest.approx(1.0 + sd / 0.3, rel=0, abs=1e-3 * sd / 0.3)


def test_lack_of_fit_is_tested_about_the_next_order():
    # a cubic sigma(v) on precise rungs: the quadratic misfits (chi^2 >> its 2 dof), which the
    # next-order term already holds; the rungs fit the cubic, so no chi^2 widening on top.
    v = np.array([0.8, 0.9, 1.0, 1.1, 1.2])
    x = v - 1.0
    r = ladder_critical_velocity(v, 0.3 * x + 0.5 * x**2 + 2.0 * x**3, np.full(5, 1e-4))
    assert r["fit_chi2"] > 20
    assert r["error_scale"] == 1.0
    assert r["v_c_low"] < 1.0 < r["v_c_high"]
