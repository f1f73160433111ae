"""The coarsening rate against known truth: the simulator's coarsening bed and its error bar."""

import math

import numpy as np
import pytest

from washfit.core.errors import ConfigError
from washfit.free import saturation as sat
from washfit.simulate import freeplow as sfp


def test_coarsen_hands_a_share_of_each_modes_power_one_mode_down():
    rng = np.random.default_rng(3)
    n = 512
    U = np.zeros(n // 2 + 1, complex)
    U[20:41] = rng.standard_normal(21) + 1j * rng.standard_normal(21)
    u = np.fft.irfft(U, n) + 0.3  # a mean level, which must stay
    kappa = 0.2
    V = np.fft.rfft(sfp.coarsen(u, kappa))
    P, Q = np.abs(U) ** 2, np.abs(V) ** 2
    j = np.arange(P.size)
    assert V[0].real == pytest.approx(np.fft.rfft(u)[0].real, rel=1e-12)
    np.testing.assert_allclose(
        Q[1:], (1 - kappa) * P[1:] + kappa * np.append(P[2:], 0.0), atol=1e-9
    )
    # the power is kept and its mean mode falls by kappa exactly (nothing at j = 1 to lose)
    assert Q[1:].sum() == pytest.approx(P[1:].sum(), rel=1e-12)
    mean_j = (j[1:] * P[1:]).sum() / P[1:].sum()
    assert (j[1:] * Q[1:]).sum() / Q[1:].sum() == pytest.approx(mean_j - kappa, abs=1e-9)
    on = P > 0
    np.testing.assert_allclose(np.angle(V[on]), np.angle(U[on]), atol=1e-9)
    with pytest.raises(ValueError, match="kappa"):
        sfp.coarsen(u, 0.5)


def test_combine_readings_means_and_differences():
    bed, lam, n_read, diff = sat.combine_readings(
        [([1, 2, 3], [0.20, 0.21, np.nan]), ([2, 3, 4], [0.23, 0.22, 0.24])]
    )
    np.testing.assert_array_equal(bed, [1, 2, 3, 4])
    np.testing.assert_allclose(lam, [0.20, 0.22, 0.22, 0.24])
    np.testing.assert_array_equal(n_read, [1, 2, 1, 1])
    np.testing.assert_allclose(diff[1], -0.02)
    assert np.isnan(diff[[0, 2, 3]]).all()
    with pytest.raises(ValueError, match="length"):
        sat.combine_readings([([1, 2], [0.2])])


def test_coarsening_error_covers_the_true_slope_on_a_curved_trajectory():
    """Two telemeters (noise 1 and 2 mm, one bed in five read by one of them) on a pattern whose
    wavelength grows and bends: the error from the readings covers the slope of the true
    trajectory over the same beds 68 % of the time; the residuals' error, which counts the bend,
    would cover far more."""
    rng = np.random.default_rng(11)
    b = np.arange(20.0, 60.0)
    true = 0.20 + 1e-3 * (b - 20) - 2e-5 * (b - 40) ** 2
    t_slope = np.polyfit(b, true, 1)[0]
    hits, hits_res, n = 0, 0, 1500
    for _ in range(n):
        front = true + 1e-3 * rng.standard_normal(b.size)
        rear = true + 2e-3 * rng.standard_normal(b.size)
        front[rng.random(b.size) < 0.2] = np.nan
        bed, lam, nr, d = sat.combine_readings([(b, front), (b, rear)])
        r = sat.coarsening(bed, lam, n_read=nr, difference=d)
        assert r["coarsening_error"] in ("telemeters", "second differences")
        hits += abs(r["coarsening_rate"] - t_slope) <= r["coarsening_rate_stderr"]
        fit = np.polyfit(bed, lam, 1, cov=True)
        hits_res += abs(fit[0][0] - t_slope) <= math.sqrt(fit[1][0, 0])
    se = math.sqrt(0.683 * 0.317 / n)
    assert abs(hits / n - 0.683) <= 3 * se + 0.01
    assert hits_res / n > 0.9


def test_a_jumping_pattern_gets_the_residuals_error():
    b = np.arange(10.0, 40.0)
    lam = np.where(b < 25, 0.25 + 1e-3 * (b - 10), 0.21 + 1e-3 * (b - 25))
    r = sat.coarsening(b, lam, n_read=np.full(b.size, 2), difference=np.full(b.size, 1e-4))
    assert r["coarsening_jumps"] == 1 and r["coarsening_error"] == "residuals"
    bc = b - b.mean()
    res = lam - np.polyval(np.polyfit(b, lam, 1), b)
    assert r["coarsening_rate_stderr"] == pytest.approx(
        math.sqrt(np.sum(res**2) / (b.size - 2) / np.sum(bc**2)), rel=1e-9
    )


def test_the_config_takes_a_coarsening_bed_only_with_a_saturation():
    from benchmarks.coarsening import coarsening_config

    cfg = coarsening_config(1.6, 0.3, n_laps=5)
    assert cfg.runs[0].coarsening == 0.3
    with pytest.raises(ConfigError, match="coarsening.*saturation_amplitude"):
        coarsening_config(1.6, 0.3, sat=0.0, n_laps=5)
    with pytest.raises(ConfigError, match=r"'coarsening' must be a number in \[0, 0.5\)"):
        coarsening_config(1.6, 0.6, n_laps=5)


def _analysed(kappa, seed, tmp_path):
    from benchmarks.coarsening import coarsening_config, true_rate
    from washfit.free.freeplow import analyze_free_run
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    cfg = coarsening_config(1.6, kappa)
    run = simulate_run(cfg.runs[0], cfg, seed=seed)
    r = analyze_free_run(read_run(str(write_simulated_run(run, tmp_path)[0])))
    return r, run.truth, true_rate(run.truth, r["coarsening_first"], r["coarsening_last"])


def test_a_simulated_coarsening_bed_is_measured_at_its_true_rate(tmp_path):
    """v 1.6 m/s, m 0.25 kg, A_s 1 mm, 80 laps through the rig's TDMS file: the pattern's
    wavelength grows once the bed is half saturated; the measured rate is the noiseless beds'
    (truth.json) within 10 % and 3 errors. The same run without the coarsening grows slower."""
    r, truth, t = _analysed(0.3, 2, tmp_path / "c")
    assert truth["coarsening"] == 0.3 and 0 < truth["coarsening_onset_lap"] < 40
    assert len(truth["bed_wavelength_centroid"]) == 81
    assert truth["bed_wavelength_centroid"][0] is None  # lap 0 is before the first pulse
    assert r["coarsening_first"] > r["growth_window_last"]
    assert t > 2e-4  # [m per lap]: it coarsens
    assert r["coarsening_rate"] == pytest.approx(t, rel=0.10)
    assert abs(r["coarsening_rate"] - t) <= 3 * r["coarsening_rate_stderr"]
    r0, truth0, t0 = _analysed(0.0, 2, tmp_path / "n")
    assert "coarsening" not in truth0
    assert t0 < t / 2 and abs(r0["coarsening_rate"] - t0) < abs(t - t0) / 3


def test_readings_whose_slopes_differ_widen_the_error_by_half_the_difference():
    """Noiseless readings, the front one with a slope 2e-5 m per lap steeper (its own spot on
    the bed): the mean's slope is off by 1e-5, and the error holds it (the per-bed variances
    alone, ~1e-5 / sqrt(n), would not)."""
    b = np.arange(30.0, 70.0)
    true = 0.22 + 8e-4 * (b - 30) + 1e-6 * (b - 50) ** 2
    delta = 2e-5
    front = true + delta * (b - b.mean())
    bed, lam, nr, d = sat.combine_readings([(b, front), (b, true)])
    r = sat.coarsening(bed, lam, n_read=nr, difference=d)
    t_slope = np.polyfit(b, true, 1)[0]
    assert r["coarsening_rate"] - t_slope == pytest.approx(delta / 2, rel=1e-6)
    bc = b - b.mean()
    per_bed = np.sum((bc / np.sum(bc**2)) ** 2 * d**2 / 4)  # each bed's own d^2 / 4
    assert r["coarsening_rate_stderr"] ** 2 == pytest.approx(per_bed + delta**2 / 4, rel=1e-6)


def test_a_reading_with_a_gap_gives_way_to_the_whole_one():
    """A dropout leaves an interpolated gap in one telemeter's lap: where the other read the bed
    whole, only the whole reading is kept (and no difference is taken there)."""
    _, lam, n_read, diff = sat.combine_readings(
        [
            ([1, 2, 3], [0.20, 0.27, 0.22], [1.0, 0.94, 0.95]),
            ([1, 2, 3], [0.21, 0.21, 0.23], [1.0, 1.0, 0.95]),
        ]
    )
    np.testing.assert_allclose(lam, [0.205, 0.21, 0.225])
    np.testing.assert_array_equal(n_read, [2, 1, 2])
    np.testing.assert_allclose(diff, [-0.01, np.nan, -0.01])
