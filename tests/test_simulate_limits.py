"""The simulator's own limits: integration step, ADC range, the arm's reach.

Each limit is either refused by the config (a ConfigError naming the field and the value that
would work) or chosen for the user, and what is chosen is checked against the exact physics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.errors import ConfigError
from washfit.simulate import load_config, simulate_run
from washfit.simulate.freeplow import (STEP_TOLERANCE, integrate_free_plow, lap_amplitudes,
                                       lap_gain_error, samples_per_lap)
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
    _, beds = integrate_free_plow(1e-3 * np.cos(k * np.arange(n) * L / n), m, v, L, 12, method=method)
    sim = float(np.mean(np.diff(np.log(np.abs(lap_amplitudes(beds, j))))[3:]))
    err = float(lap_gain_error(m, v, k, L / v / n, method=method)[0])
    assert abs((sim - sigma_delay(k, m, v, L)[0]) - err) < 1e-3, (sim, err)
    if method == "foh":
        assert err == pytest.approx(-(v * k * L / v / n) ** 2 / 12, rel=0.02)


def test_too_coarse_an_internal_rate_names_the_rate_that_works():
    with pytest.raises(ConfigError, match=r"internal_rate 200 Hz is too coarse.*internal_rate >= (\d+)") as exc:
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
    ks = np.array([spec.wavenumber]) if scene == "free_growth" else 2 * np.pi * np.arange(8, 100) / L
    assert np.abs(lap_gain_error(0.25, v, ks, dt)).max() <= STEP_TOLERANCE
    if scene == "free_flat" and v == 5.0:
        assert spec.internal_rate > 2000.0  # 2 kHz alone would be 8e-3 per lap at k = 125 m-1


def test_free_growth_mode_near_the_daq_nyquist_names_sample_rate():
    # j = 60 at 1.2 m/s is 14.4 Hz; at a 30 Hz DAQ that is 0.48 of the rate
    with pytest.raises(ConfigError, match="sample_rate"):
        load_config(_free(modes=(60,), rate=30.0))
