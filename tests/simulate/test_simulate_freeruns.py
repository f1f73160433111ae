"""Simulator: the saturating free plow and noise-driven free_flat beds."""

import tomllib

import numpy as np
import pytest

from washfit.core.errors import ConfigError
from washfit.free import growth as gr
from washfit.io import read_run
from washfit.simulate import load_config, simulate_run, write_simulated_run
from washfit.simulate.freeplow import imprint, integrate_free_plow, lap_amplitudes, samples_per_lap
from washfit.simulate.truth import sigma_delay

L = 5.0


def _base(example_config):
    with open(example_config, "rb") as fh:
        return tomllib.load(fh)


def test_imprint_zero_saturation_is_the_linear_model_bit_for_bit():
    y = np.random.default_rng(0).standard_normal(1000) * 1e-3
    assert np.array_equal(imprint(y, 0.9), 0.9 * y)
    h = imprint(y, 0.9, 2e-3)
    assert np.all(np.abs(h) < 2e-3) and np.all(np.sign(h) == np.sign(y))
    with pytest.raises(ValueError, match="saturation"):
        imprint(y, 0.9, -1.0)


def test_saturating_ripple_stops_growing_where_the_describing_function_says():
    """m = 0.25 kg, v = 1.2 m/s, j = 24 (sigma = 0.0563): from 1 mm with A_s = 4 mm the ripple
    grows at first by sigma per lap and stops near chi a = A_s (32 sigma / 5)^(1/4)."""
    v, j, m, a_s = 1.2, 24, 0.25, 4e-3
    k = 2 * np.pi * j / L
    n = samples_per_lap(L, v, 2000.0)
    x = np.arange(n) * L / n
    _, beds = integrate_free_plow(1e-3 * np.cos(k * x), m, v, L, 120, saturation=a_s)
    a = np.abs(lap_amplitudes(beds, j))
    g = np.diff(np.log(a))
    sigma = sigma_delay(k, m, v, L)[0]
    assert g[1] == pytest.approx(sigma, abs=2e-3)  # linear at first ((5/32)(0.225)^4 = 4e-4)
    assert abs(g[-1]) < 2e-3  # stopped
    predicted = a_s * (32 * sigma / 5) ** 0.25  # the bed's amplitude chi a
    assert a[-1] == pytest.approx(predicted, rel=0.15)
    _, lin = integrate_free_plow(1e-3 * np.cos(k * x), m, v, L, 120)
    assert np.array_equal(
        integrate_free_plow(1e-3 * np.cos(k * x), m, v, L, 120, saturation=0.0)[1], lin
    )


def test_saturation_amplitude_in_the_config(example_config):
    cfg = _base(example_config)
    cfg["defaults"]["saturation_amplitude"] = 0.005
    cfg["group"] = [
        dict(scene="free_growth", velocity=1.2, plow_mass=0.25, modes=[24], n_laps=5),
        dict(scene="free_flat", velocity=1.2, plow_mass=0.25, n_laps=5, saturation_amplitude=0.002),
    ]
    runs = load_config(cfg).runs
    assert [r.saturation_amplitude for r in runs] == [0.005, 0.002]
    cfg["group"][1]["saturation_amplitude"] = -1.0
    with pytest.raises(ConfigError, match="saturation_amplitude"):
        load_config(cfg)
    assert all(
        r.saturation_amplitude == 0.0 for r in load_config(_base(example_config)).runs
    )  # the default


def _floor(example_config, force, rough, tmp_path, laps=24, seed=1):
    cfg = _base(example_config)
    cfg["sensors"].update(free_force_rms=force, bed_roughness=rough)
    cfg["group"] = [dict(scene="free_flat", velocity=0.6, plow_mass=0.25, n_laps=laps)]
    cfg = load_config(cfg)
    path = write_simulated_run(simulate_run(cfg.runs[0], cfg, seed=seed), tmp_path)[0]
    ds = read_run(str(path))
    xi, _ = gr.unwrap_position(ds["x"].values, ds["lap"].values, L)
    _, Z = gr.window_amplitudes(xi, ds["bed_behind"].values, L, np.arange(8, 100))
    return np.sqrt(np.mean(np.abs(Z[:-1]) ** 2, axis=1))  # rms over the band, per window


def test_below_v_c_the_bed_settles_at_a_floor_set_by_the_force_noise(example_config, tmp_path):
    """v = 0.6 m/s, m = 0.25 kg (every mode decays): without force noise the initial roughness
    decays lap after lap; with it the band's rms settles at a floor proportional to the force's
    rms and independent of the initial roughness."""
    quiet = _floor(example_config, 0.0, 5e-5, tmp_path)
    assert quiet[-1] < 0.4 * quiet[1]
    f1 = _floor(example_config, 0.02, 5e-5, tmp_path)
    f1_smooth = _floor(example_config, 0.02, 5e-6, tmp_path)
    f2 = _floor(example_config, 0.04, 5e-6, tmp_path)
    late = slice(12, None)
    assert np.mean(f1_smooth[late]) == pytest.approx(np.mean(f1[late]), rel=0.1)
    assert np.mean(f2[late]) / np.mean(f1_smooth[late]) == pytest.approx(2.0, rel=0.1)
    assert f1_smooth[1] < 0.95 * np.mean(f1_smooth[late])  # a smooth start relaxes *up* to it


def test_drift_switch_stops_the_pattern_and_keeps_its_growth():
    """m = 0.25 kg, v = 1.2 m/s, j = 24: with the drift the mode's phase moves by the delay
    system's arg lambda a lap (-0.283 rad); switched off it stays (< 3e-3 rad a lap) while the
    mode still grows by about sigma."""
    v, j, m = 1.2, 24, 0.25
    k = 2 * np.pi * j / L
    n = samples_per_lap(L, v, 2000.0)
    x = np.arange(n) * L / n
    sigma, phase = sigma_delay(k, m, v, L)
    for drift in (True, False):
        _, beds = integrate_free_plow(1e-3 * np.cos(k * x), m, v, L, 12, drift=drift)
        a = lap_amplitudes(beds, j)
        step = np.angle(a[4:] / a[3:-1])
        if drift:
            np.testing.assert_allclose(step, phase, atol=1e-3)  # (the one-lap DFT wobbles)
        else:
            assert np.max(np.abs(step)) < 3e-3
        assert np.mean(np.diff(np.log(np.abs(a)))[3:]) == pytest.approx(sigma, abs=8e-3)


def test_truth_lists_the_drift_and_the_config_its_switch(example_config, tmp_path):
    cfg = _base(example_config)
    cfg["group"] = [
        dict(scene="free_growth", velocity=1.2, plow_mass=0.25, modes=[24], n_laps=4),
        dict(
            scene="free_growth",
            velocity=1.2,
            plow_mass=0.25,
            modes=[24],
            n_laps=4,
            drift=False,
            prefix="NODRIFT",
        ),
    ]
    c = load_config(cfg)
    assert [r.drift for r in c.runs] == [True, False]
    on, off = (simulate_run(r, c, seed=1).truth for r in c.runs)
    k = 2 * np.pi * 24 / L
    assert on["drift"] == pytest.approx(-sigma_delay(k, 0.25, 1.2, L)[1] / k)
    assert on["drift"] > 0 and not on["drift_switched_off"]
    assert off["drift"] == 0.0 and off["drift_switched_off"]
    assert on["drift_k_star_track"] > 0 and off["drift_k_star_track"] == 0.0
    cfg["group"][1]["drift"] = "no"
    with pytest.raises(ConfigError, match="drift"):
        load_config(cfg)
