"""The simulator (washfit.simulate) at the extremes: the right physics, a clear ConfigError, or
a run the analysis flags; never silently wrong files.

Already covered in tests/simulate/test_simulate.py (not repeated): σ against the paper for five
(m, v, k) on both sides of the threshold, the foh step's second-order error, noiseless H, G and χ
exact, determinism, every effect off-able, config errors naming the field. This module adds stiff
free plows (m from 1 g to 100 kg, integration steps down to the DAQ rate), χ -> 1 and χ -> 0,
v -> 0, excitations at Nyquist, sub-LSB and saturating signals.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.core.errors import ConfigError
from washfit.simulate import load_config, simulate_campaign, simulate_run
from washfit.simulate.freeplow import integrate_free_plow, lap_amplitudes, samples_per_lap
from washfit.simulate.truth import sigma_delay

L = 5.0


def lap_sigma(m, v, j, rate, method="foh", laps=12):
    k = 2 * math.pi * j / L
    n = samples_per_lap(L, v, rate)
    _, beds = integrate_free_plow(
        1e-3 * np.cos(k * np.arange(n) * L / n), m, v, L, laps, method=method
    )
    assert np.isfinite(beds).all()
    amps = np.abs(lap_amplitudes(beds, j))
    return float(np.mean(np.diff(np.log(amps))[3:])), sigma_delay(k, m, v, L)[0]


# (case, m [kg], v [m/s], track mode j, step rate [Hz], method, tolerance on sigma per lap)
STIFF = [
    ("m_1g_2kHz_foh", 1e-3, 1.2, 24, 2000.0, "foh", 1e-4),
    ("m_1g_2kHz_zoh", 1e-3, 1.2, 24, 2000.0, "zoh", 1e-4),
    ("m_10g_2kHz_foh", 1e-2, 1.2, 24, 2000.0, "foh", 1e-4),
    ("m_10kg_2kHz_foh", 10.0, 1.2, 24, 2000.0, "foh", 2e-4),
    ("m_100kg_2kHz_foh", 100.0, 1.2, 24, 2000.0, "foh", 2e-4),
    ("m_100kg_2kHz_zoh", 100.0, 1.2, 24, 2000.0, "zoh", 1e-4),
    ("v_1cm_per_s_100Hz", 0.25, 0.01, 24, 100.0, "foh", 1e-4),
    ("coarse_200Hz", 0.25, 1.2, 24, 200.0, "foh", 4e-3),  # (omega dt)^2/12 = 2.7e-3
]


@pytest.mark.parametrize("case,m,v,j,rate,method,tol", STIFF, ids=[c[0] for c in STIFF])
def test_stiff_free_plow_keeps_the_lap_growth_rate(case, m, v, j, rate, method, tol):
    sim, exact = lap_sigma(m, v, j, rate, method)
    assert abs(sim - exact) < tol, (sim, exact)


def _free_config(v, rate, internal, modes=(24,), n_laps=8, **truth):
    return {
        "campaign": {"name": "stiff", "seed": 2},
        "truth": truth,
        "sensors": {"free_force_rms": 0.0, "bed_roughness": 0.0, "lap_disturbance": 0.0},
        "group": [
            {
                "scene": "free_growth",
                "velocity": v,
                "plow_mass": 0.25,
                "modes": list(modes),
                "n_laps": n_laps,
                "sample_rate": rate,
                "internal_rate": internal,
            }
        ],
    }


def test_too_coarse_a_free_plow_step_is_refused_or_refined():
    cfg = _free_config(5.0, 100.0, 100.0)
    try:
        run = simulate_run(load_config(cfg).runs[0], cfg)
    except ConfigError as exc:
        assert "internal_rate" in str(exc) or "sample_rate" in str(exc)
        return
    t = run.truth
    assert abs(t["sigma_simulated"] - t["sigma_delay"]) < 0.01, (
        t["sigma_simulated"],
        t["sigma_delay"],
    )


@pytest.mark.parametrize("chi", [1.0, 0.5, 1e-6])
def test_free_plow_with_chi_towards_one_and_zero_writes_finite_files(chi):
    cfg = _free_config(1.2, 100.0, 2000.0, chi=chi)
    run = simulate_run(load_config(cfg).runs[0], cfg)
    assert all(np.isfinite(v).all() for v in run.volts.values())
    assert math.isfinite(run.truth["sigma"])
    if chi >= 0.5:
        assert abs(run.truth["sigma_simulated"] - run.truth["sigma_delay"]) < 2e-3
    else:
        # the bed is wiped each pass: the paper's sigma ~ ln chi, the shaped mode gone in one lap
        assert run.truth["sigma"] < math.log(chi) + 1


def _stage(tmp_path, **group):
    g = {"scene": "imposed_flat", "velocity": 0.3, "plowed_mass": 0.58, "omega_over_omega_c": [1.0]}
    g.update(group)
    simulate_campaign({"campaign": {"name": "x", "seed": 4}, "group": [g]}, tmp_path)
    from washfit.demod.transfer import analyze_run
    from washfit.io import list_runs, read_run

    (path,) = list_runs(tmp_path)
    return analyze_run(read_run(path), tier="fast"), path


def test_v_towards_zero_gives_a_capped_record_with_enough_periods(tmp_path):
    row, _ = _stage(tmp_path, velocity=1e-3)
    cfg = load_config(
        {
            "group": [
                {
                    "scene": "imposed_flat",
                    "velocity": 1e-3,
                    "plowed_mass": 0.58,
                    "omega_over_omega_c": [1.0],
                }
            ]
        }
    )
    assert cfg.runs[0].duration <= 300.0
    assert row["status"] in ("ok", "warn") and row["n_periods"] >= 8
    H_true = complex(-560 * 1e-3, 0.0)  # at omega_c, H = -b (the imaginary part vanishes)
    assert abs(complex(row["H_re"], row["H_im"]) - H_true) < 5 * row["H_stderr"] + 0.05 * abs(
        H_true
    )


@pytest.mark.parametrize("fraction", [0.81, 1.0, 1.5])
def test_excitation_at_or_near_nyquist_is_a_config_error(fraction):
    # the simulator keeps 20 % below Nyquist (0.4 of the sample rate)
    k = fraction * math.pi * 100.0 / 0.3  # omega = fraction * Nyquist at 100 Hz
    with pytest.raises(ConfigError, match="Nyquist"):
        load_config(
            {
                "group": [
                    {
                        "scene": "imposed_flat",
                        "velocity": 0.3,
                        "plowed_mass": 0.58,
                        "wavenumbers": [k],
                        "snap": "none",
                    }
                ]
            }
        )


def test_sub_lsb_excitation_gives_a_failed_row_not_a_number(tmp_path):
    # 1e-9 m is 1/300 of the stage channel's 16-bit step: no signal at omega survives quantisation
    row, _ = _stage(tmp_path, amplitude=1e-9)
    assert row["status"] == "failed" and "no signal" in row["reason"]
    assert math.isnan(row["H_re"])


@pytest.mark.parametrize("mass", [1e-3, 0.01, 1.0])
def test_plowed_masses_from_1g_give_the_truth(tmp_path, mass):
    row, _ = _stage(tmp_path, plowed_mass=mass)
    from washfit.simulate.truth import transfer_H

    H = complex(transfer_H(row["omega"], 0.3, mass))
    assert row["status"] in ("ok", "warn")
    assert abs(complex(row["H_re"], row["H_im"]) - H) < 5 * row["H_stderr"]


def test_saturating_force_channels_are_refused_or_flagged(tmp_path):
    # <M> = 5 kg: a mean lift of 27 N at ~1 N/V is beyond the ADC's +-10 V
    from washfit.core.errors import WashfitError

    try:
        row, _ = _stage(tmp_path, plowed_mass=5.0)
    except (ConfigError, WashfitError) as exc:
        assert "10 V" in str(exc) or "saturat" in str(exc) or "rail" in str(exc), str(exc)
        return
    assert row["status"] == "failed" or "saturated" in row["flags"]


def test_plowed_mass_of_100kg_is_a_clear_error_when_read(tmp_path):
    from washfit.core.errors import WashfitError

    with pytest.raises(WashfitError, match="force_a"):
        _stage(tmp_path, plowed_mass=100.0)
