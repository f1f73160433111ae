"""The simulator's own limits: integration step, ADC range, the arm's reach.

Each limit is either refused by the config (a ConfigError naming the field and the value that
would work) or chosen for the user, and what is chosen is checked against the exact physics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.core.errors import ConfigError
from washfit.simulate import load_config, simulate_run
from washfit.simulate.freeplow import (
    STEP_TOLERANCE,
    integrate_free_plow,
    lap_amplitudes,
    lap_gain_error,
    samples_per_lap,
)
from washfit.simulate.truth import sigma_delay

L = 5.0
QUIET = {"free_force_rms": 0.0, "bed_roughness": 0.0, "lap_disturbance": 0.0, "sand_loss_rate": 0.0}


def _free(v=1.2, internal=None, scene="free_growth", modes=(24,), m=0.25, n_laps=8, rate=100.0):
    g = {"scene": scene, "velocity": v, "plow_mass": m, "n_laps": n_laps, "sample_rate": rate}
    if scene == "free_growth":
        g["modes"] = list(modes)
    if internal is not None:
        g["internal_rate"] = internal
    return {"campaign": {"name": "limits", "seed": 3}, "sensors": dict(QUIET), "group": [g]}


# ------------------------------------------------------------------------- integration step
@pytest.mark.parametrize("rate,method", [(100.0, "foh"), (200.0, "foh"), (100.0, "zoh")])
def test_lap_gain_error_is_the_integrated_growth_error(rate, method):
    # the step check's error is what a 12-lap integration is off by (delay-system truth)
    m, v, j = 0.25, 1.2, 24
    k = 2 * math.pi * j / L
    n = samples_per_lap(L, v, rate)
    _, beds = integrate_free_plow(
        1e-3 * np.cos(k * np.arange(n) * L / n), m, v, L, 12, method=method
    )
    sim = float(np.mean(np.diff(np.log(np.abs(lap_amplitudes(beds, j))))[3:]))
    err = float(lap_gain_error(m, v, k, L / v / n, method=method)[0])
    assert abs((sim - sigma_delay(k, m, v, L)[0]) - err) < 1e-3, (sim, err)
    if method == "foh":
        assert err == pytest.approx(-((v * k * L / v / n) ** 2) / 12, rel=0.02)


def test_too_coarse_an_internal_rate_names_the_rate_that_works():
    with pytest.raises(
        ConfigError, match=r"internal_rate 200 Hz is too coarse.*internal_rate >= \d+"
    ) as exc:
        load_config(_free(internal=200.0))
    needed = float(exc.value.args[0].rsplit(">= ", 1)[1].split()[0])
    cfg = _free(internal=needed, n_laps=12)
    run = simulate_run(load_config(cfg).runs[0], cfg)
    t = run.truth
    assert abs(t["sigma_simulated"] - t["sigma_delay"]) < 2 * STEP_TOLERANCE


@pytest.mark.parametrize("v,scene", [(5.0, "free_flat"), (2.0, "free_flat"), (5.0, "free_growth")])
def test_default_internal_rate_is_raised_to_keep_the_growth_error_small(v, scene):
    spec = load_config(_free(v=v, scene=scene)).runs[0]
    assert spec.internal_rate >= 2000.0
    dt = L / v / samples_per_lap(L, v, spec.internal_rate)
    ks = (
        np.array([spec.wavenumber]) if scene == "free_growth" else 2 * np.pi * np.arange(8, 100) / L
    )
    assert np.abs(lap_gain_error(0.25, v, ks, dt)).max() <= STEP_TOLERANCE
    if scene == "free_flat" and v == 5.0:
        assert spec.internal_rate > 2000.0  # 2 kHz alone would be 8e-3 per lap at k = 125 m-1


def test_free_growth_mode_near_the_daq_nyquist_names_sample_rate():
    # j = 60 at 1.2 m/s is 14.4 Hz; at a 30 Hz DAQ that is 0.48 of the rate
    with pytest.raises(ConfigError, match="sample_rate"):
        load_config(_free(modes=(60,), rate=30.0))


# ------------------------------------------------------------------------- the ADC's +-10 V
def _stage_run(**group):
    g = {"scene": "imposed_flat", "velocity": 0.3, "plowed_mass": 0.58, "omega_over_omega_c": [1.0]}
    g.update(group)
    cfg = {"campaign": {"name": "adc", "seed": 5}, "group": [g]}
    return simulate_run(load_config(cfg).runs[0], cfg)


@pytest.mark.parametrize(
    "group,channel", [({"plowed_mass": 5.0}, "force_a"), ({"amplitude": 0.011}, "stage_command")]
)
def test_a_run_beyond_the_adc_range_is_refused_before_any_file(tmp_path, group, channel):
    from washfit.simulate import simulate_campaign

    g = {"scene": "imposed_flat", "velocity": 0.3, "plowed_mass": 0.58, "omega_over_omega_c": [1.0]}
    with pytest.raises(
        ConfigError, match=f"channel '{channel}' would reach .* beyond the ADC range"
    ):
        simulate_campaign({"group": [{**g, **group}]}, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_noise_peaks_at_the_rails_are_refused_when_rendered():
    # mean force_a 8.6 V + 2 V of electronic noise: the mean is in range, the noise's tails are not
    with pytest.raises(ConfigError, match=r"run IF-M3\.00.*channel 'force_a' reaches \+1\d\.\d+ V"):
        cfg = {
            "campaign": {"name": "adc", "seed": 5},
            "sensors": {"electronic_noise": 0.5},
            "group": [
                {
                    "scene": "imposed_flat",
                    "velocity": 0.3,
                    "plowed_mass": 3.0,
                    "omega_over_omega_c": [1.0],
                }
            ],
        }
        simulate_run(load_config(cfg).runs[0], cfg)


@pytest.mark.parametrize("fmt", ["tdms", "csv"])
def test_reader_fails_a_needed_channel_at_the_rails(tmp_path, fmt):
    from washfit.core.errors import RunSchemaError
    from washfit.io import read_run
    from washfit.simulate import write_simulated_run
    from washfit.simulate.sensors import quantise

    run = _stage_run(format=fmt)
    # the force as a mis-set gain would record it: 4x, clipped by the 16-bit ADC
    run.volts["force_a"] = quantise(4.0 * run.volts["force_a"].astype(float), 16).astype(np.float32)
    clipped = int(np.sum(run.volts["force_a"] >= 10 - 1e-3))
    assert 0 < clipped < run.volts["force_a"].size
    path = write_simulated_run(run, tmp_path)[0]
    with pytest.raises(
        RunSchemaError,
        match=rf"channel 'force_a'.* {clipped} of "
        rf"{run.volts['force_a'].size} .* at the rail \+10 V",
    ):
        read_run(path)


def test_reader_flags_and_counts_an_extra_channel_at_the_rails(tmp_path):
    from washfit.core.qc import qc_flags
    from washfit.io import read_run
    from washfit.simulate import write_simulated_run

    run = _stage_run()
    n = run.volts["force_a"].size
    temp = np.linspace(-12.0, 3.0, n).clip(-10.0, 10.0).astype(np.float32)  # clipped below -10 V
    run.volts["temperature"] = temp
    run.channel_properties["temperature"] = {
        "calibration_slope": 10.0,
        "calibration_offset": 20.0,
        "physical_unit": "degC",
    }
    ds = read_run(write_simulated_run(run, tmp_path)[0])
    assert "saturated_temperature" in qc_flags(ds)
    assert ds.attrs["qc_saturated_samples"] == int(np.sum(temp <= -10 + 1e-3)) > 0
    assert "saturated_force_a" not in qc_flags(ds)


def test_telemeter_error_level_at_10V_is_masked_not_saturated(tmp_path):
    from washfit.core.qc import qc_flags
    from washfit.io import read_run
    from washfit.simulate import write_simulated_run

    cfg = {
        "campaign": {"name": "adc", "seed": 5},
        "sensors": {"dropout_rate": 2.0},
        "group": [
            {
                "scene": "imposed_flat",
                "velocity": 0.3,
                "plowed_mass": 0.58,
                "omega_over_omega_c": [1.0],
            }
        ],
    }
    run = simulate_run(load_config(cfg).runs[0], cfg)
    assert run.truth["dropped_samples"]["telemeter_rear"] > 0
    ds = read_run(write_simulated_run(run, tmp_path)[0])
    assert ds.attrs["qc_masked_samples"] > 0 and ds.attrs["qc_saturated_samples"] == 0
    assert not [f for f in qc_flags(ds) if f.startswith("saturated")]


# -------------------------------------------------------------------- a ripple outgrowing the rig
def _growing(n_laps=20, **rig):
    cfg = {
        "campaign": {"name": "grow", "seed": 1},
        "group": [
            {
                "scene": "free_growth",
                "velocity": 1.5,
                "plow_mass": 0.1,
                "modes": [40],
                "n_laps": n_laps,
            }
        ],
    }
    if rig:
        cfg["rig"] = rig
    return cfg, simulate_run(load_config(cfg).runs[0], cfg)


def _check_stopped(run, cause, n_laps=20):
    L, v = 5.0, 1.5
    keep = run.spec.n_laps
    assert 2 <= keep < n_laps
    assert run.properties["n_laps"] == keep and run.properties["n_laps_requested"] == n_laps
    assert run.properties["simulator_stopped"].startswith(f"stopped after lap {keep} of {n_laps}: ")
    assert cause in run.properties["simulator_stopped"]
    # whole laps only, every sample finite and inside the ADC range
    assert run.truth["n_samples"] == math.ceil(keep * L / v * 100.0 - 1e-6)
    for name, volts in run.volts.items():
        assert np.isfinite(volts).all() and np.abs(volts).max() < 10 - 1e-3, name
    # the next lap would have broken the limit: the ripple's growth says by how much
    amps = np.asarray(run.truth["amplitude_per_lap"])
    assert amps[-1] * math.exp(run.truth["sigma_delay"]) > amps[-1] * 1.2
    return keep


def test_a_ripple_outgrowing_the_telemeters_stops_the_run_at_the_last_whole_lap(tmp_path):
    from washfit.io import read_run
    from washfit.simulate import write_simulated_run

    _, run = _growing()
    keep = _check_stopped(run, "beyond the ADC range")
    # the bed's amplitude at the stop is near the telemeters' +-4 cm range (0.004 m/V)
    assert 0.01 < run.truth["amplitude_per_lap"][-1] < 0.04
    ds = read_run(write_simulated_run(run, tmp_path)[0])
    assert int(ds.attrs["n_laps"]) == keep and int(ds.attrs["n_laps_requested"]) == 20
    assert "stopped after lap" in ds.attrs["simulator_stopped"]


def test_a_tip_beyond_the_arm_stops_the_run_and_never_writes_nan_angles():
    # a wide-range rig (1 m/V): only the arm (0.5 m) limits the tip
    wide = {
        "calibrations": {c: {"slope": 1.0} for c in ("telemeter_front", "telemeter_rear", "angle")}
    }
    _, run = _growing(**wide)
    _check_stopped(run, "the ripple outgrew the arm")
    assert np.abs(run.physical.plow_height).max() < 0.5


def test_a_run_outgrowing_the_rig_within_two_laps_is_a_config_error():
    cfg = {
        "campaign": {"name": "grow", "seed": 1},
        "group": [
            {
                "scene": "free_growth",
                "velocity": 1.5,
                "plow_mass": 0.1,
                "modes": [40],
                "n_laps": 10,
                "amplitude": 0.03,
            }
        ],
    }
    with pytest.raises(ConfigError, match=r"FG-m0\.10-v1\.50-j40.*fewer than 2 whole laps"):
        simulate_run(load_config(cfg).runs[0], cfg)
