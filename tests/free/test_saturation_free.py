"""Past the linear window: saturation amplitude and coarsening rate against known truth."""

import math

import numpy as np
import pytest
import xarray as xr

from washfit.free import freeplow as fp
from washfit.free import saturation as sat

L = 5.0


def _richards(n, A, a0, s, nu):
    return A / (1 + ((A / a0) ** nu - 1) * np.exp(-nu * s * n)) ** (1 / nu)


def test_logistic_kept_only_when_it_beats_one_exponential():
    rng = np.random.default_rng(0)
    n = np.arange(30) + 1.5
    a = _richards(n, 3e-3, 5e-4, 0.08, 2.0) * np.exp(0.01 * rng.standard_normal(n.size))
    r = sat.saturation_fit(n, a)
    assert r["saturated"] and r["saturation_delta_aic"] >= sat.SATURATION_DAIC
    se = r["saturation_amplitude_stderr"]
    assert r["saturation_amplitude"] == pytest.approx(3e-3, abs=4 * se)
    # where a = 0.9 A_s on the true curve
    nu, c = 2.0, (3e-3 / 5e-4) ** 2 - 1
    lap = math.log(c / (0.9**-nu - 1)) / (nu * 0.08)
    assert r["saturation_lap"] == pytest.approx(lap, abs=max(4 * r["saturation_lap_stderr"], 0.5))
    e = sat.saturation_fit(n, 5e-4 * np.exp(0.05 * n) * np.exp(0.01 * rng.standard_normal(n.size)))
    assert not e["saturated"] and math.isnan(e["saturation_amplitude"])
    assert e["saturation_delta_aic"] < sat.SATURATION_DAIC
    with pytest.raises(ValueError, match="length"):
        sat.saturation_fit(n, a[:-1])


def test_simulated_saturating_run_reaches_the_clips_plateau(tmp_path):
    """m = 0.25 kg, v = 1.2 m/s, j = 24, A_s = 2 mm from a 1 mm ripple: the fitted saturation
    amplitude is the plateau the imprint's describing function sets (truth.json), within 5 %."""
    from benchmarks.growth import free_growth_config
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    cfg = free_growth_config(1.2, 24, 2e-3, 1e-3, 25, {})
    run = simulate_run(cfg.runs[0], cfg, seed=5)
    truth = run.truth["saturated_bed_amplitude"]
    r = fp.analyze_free_run(read_run(str(write_simulated_run(run, tmp_path)[0])))
    assert r["saturated"] == "True", r["saturation_delta_aic"]
    assert r["saturation_amplitude"] == pytest.approx(truth, rel=0.05)
    assert 1 < r["saturation_lap"] < 25
    # a linear bed does not coarsen: the rate is 0 within its error
    assert abs(r["coarsening_rate"]) < max(4 * r["coarsening_rate_stderr"], 1e-5)
    assert len(r["window_wavelength"]) == len(r["window_wavelength_bed"]) == r["n_laps"]


def _coarsening_run(rate, n_laps=12, v=1.0, fs=100.0, lam0=0.20):
    """A free_flat run whose pattern (a packet of track modes) grows its wavelength by `rate` a
    lap: the packet's centre k_c(n) = 2 pi / (lam0 + rate n)."""
    T = L / v
    t = np.arange(0.0, n_laps * T, 1 / fs)
    lap = np.floor(t / T).astype(int) + 1
    x = np.mod(v * t, L)
    j = np.arange(1, 160)
    kj = 2 * np.pi * j / L

    def bed(n):
        out = np.empty(t.size)
        for b in np.unique(n):
            kc = 2 * np.pi / (lam0 + rate * b)
            w = np.exp(-0.5 * ((kj - kc) / (0.08 * kc)) ** 2)
            sel = n == b
            out[sel] = (1e-3 * w * np.cos(kj * x[sel, None] + 0.7 * j)).sum(axis=1)
        return out

    data = {"bed_ahead": bed(lap - 1), "bed_behind": bed(lap)}
    return xr.Dataset(
        {n: ("time", a, {"units": "m"}) for n, a in data.items()},
        coords={"time": t, "x": ("time", x), "lap": ("time", lap.astype(np.int32))},
        attrs={"scene": "free_flat", "track_length": L, "velocity": v, "plow_mass": 0.25},
    ), lam0


@pytest.mark.parametrize("rate", [3e-3, 0.0])
def test_coarsening_rate_of_a_pattern_whose_wavelength_grows(rate):
    ds, lam0 = _coarsening_run(rate)
    r = fp.analyze_free_run(ds)
    assert r["coarsening_rate"] == pytest.approx(rate, abs=max(0.1 * rate, 2e-4))
    cen = np.array(r["window_wavelength_centroid"], float)
    beds = np.array(r["window_wavelength_bed"], float)
    np.testing.assert_allclose(cen, lam0 + rate * beds, rtol=0.03)
