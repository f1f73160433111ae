"""washfit.free.ladder: the measured critical velocity from a ladder of velocities."""

import numpy as np
import pytest

from washfit.free.ladder import best_per_velocity, ladder_critical_velocity

VC = 0.97


def _sigma(v):
    # a growth curve shaped like the model's near v_c (m = 0.25 kg): slope 0.25 per m/s, bending
    return 0.25 * (v - VC) - 0.3 * (v - VC) ** 2


def test_interval_covers_the_true_v_c_68_percent():
    """600 synthetic ladders (9 rungs 0.1 m/s apart, random offset, errors 0.003): the 1-sigma
    interval holds v_c 68 +- 6 % of the time (binomial stderr 0.019)."""
    rng = np.random.default_rng(1)
    hits = []
    for _ in range(600):
        v = np.arange(0.6, 1.45, 0.1) + rng.uniform(0, 0.1)
        e = np.full(v.size, 0.003)
        r = ladder_critical_velocity(v, _sigma(v) + e * rng.standard_normal(v.size), e)
        assert r["status"] == "measured" and r["method"] == "quadratic"
        hits.append(r["v_c_low"] <= VC <= r["v_c_high"])
    assert 0.62 <= np.mean(hits) <= 0.74


def test_exact_quadratic_is_found_exactly():
    v = np.array([0.8, 0.9, 1.0, 1.1])
    r = ladder_critical_velocity(v, _sigma(v), np.full(4, 1e-9))
    assert r["v_c"] == pytest.approx(VC, abs=1e-9)
    assert r["v_c_low"] <= VC <= r["v_c_high"] and r["v_c_high"] - r["v_c_low"] < 1e-6


def test_two_rungs_interpolate_a_line():
    r = ladder_critical_velocity([0.9, 1.0], [-0.02, 0.02], [0.001, 0.001])
    assert r["method"] == "linear" and r["v_c"] == pytest.approx(0.95)
    assert r["v_c_low"] < 0.95 < r["v_c_high"]


def test_a_ladder_that_never_crosses_gives_a_bound():
    below = ladder_critical_velocity([0.5, 0.6, 0.7], [-0.1, -0.06, -0.001], [0.01, 0.01, 0.01])
    assert below["status"] == "above_ladder" and below["method"] == "bound"
    assert np.isnan(below["v_c"]) and below["v_c_low"] == 0.6 and np.isnan(below["v_c_high"])
    above = ladder_critical_velocity([1.2, 1.3], [0.02, 0.05], [0.001, 0.001])
    assert (
        above["status"] == "below_ladder"
        and above["v_c_high"] == 1.2
        and np.isnan(above["v_c_low"])
    )
    one = ladder_critical_velocity([1.0], [0.1], [0.01])
    assert one["status"] == "too_few_velocities" and "two" in one["reason"]


def test_the_fastest_run_of_a_rung_counts():
    v, s, _, n = best_per_velocity([1.0, 1.0, 0.9, 1.0], [0.01, 0.03, -0.02, np.nan], [1e-3] * 4)
    assert v.tolist() == [0.9, 1.0] and s.tolist() == [-0.02, 0.03] and n.tolist() == [1, 2]


def test_lengths_must_agree():
    with pytest.raises(ValueError, match="differ in length"):
        ladder_critical_velocity([1.0, 2.0], [0.1], [0.1, 0.1])


def test_interval_holds_the_true_v_c_68_percent_of_the_time():
    """400 ladders of five rungs 0.1 m/s apart on a curved sigma(v) with Gaussian errors of
    5e-3 (v_c known to ~0.02 m/s, a fifth of the rung spacing): the 1-sigma interval holds the
    true zero 68 +- 5 % of the time."""
    rng = np.random.default_rng(4)
    vc, e = 1.0, 5e-3

    def sigma(v):
        return 0.25 * (v - vc) - 0.3 * (v - vc) ** 2

    hits = []
    for _ in range(400):
        v = vc - 0.2 - rng.uniform(0, 0.1) + 0.1 * np.arange(5)
        rec = ladder_critical_velocity(v, sigma(v) + e * rng.standard_normal(5), np.full(5, e))
        assert rec["status"] == "measured"
        # a side the rule leaves unbounded (NaN: the interval reaches past the neighbour rung)
        lo = rec["v_c_low"] if np.isfinite(rec["v_c_low"]) else -np.inf
        hi = rec["v_c_high"] if np.isfinite(rec["v_c_high"]) else np.inf
        hits.append(lo <= vc <= hi)
    assert 0.63 <= np.mean(hits) <= 0.73
