"""Tests of the synthetic rig (washfit.simulate): physics against the paper's formulas, sensor
effects against their parameters, files against data_schema/ACQUISITION.md (read back with
npTDMS)."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from nptdms import TdmsFile

from washfit.core.errors import ConfigError
from washfit.simulate import load_config, simulate_campaign, simulate_run
from washfit.simulate.freeplow import integrate_free_plow, lap_amplitudes, samples_per_lap
from washfit.simulate.truth import (
    PAPER_CONSTANTS,
    omega_c,
    sigma_delay,
    sigma_paper,
    transfer_G,
    transfer_H,
)

L = 5.0


def _paper_sigma_formula(sigma_naive, k, m, v, c=PAPER_CONSTANTS):
    # eq. growth exactly as printed in the paper (the sigma_naive fixture)
    return sigma_naive(k, m, v, c.B0, c.C0, c.v0, c.chi, c.mu, c.rho, c.g)


def _config(scene_groups, sensors=None, fmt="tdms", seed=7):
    cfg = {
        "campaign": {"name": "t", "seed": seed},
        "group": scene_groups,
        "defaults": {"format": fmt},
    }
    if sensors is not None:
        cfg["sensors"] = sensors
    return cfg


OFF = {
    "granular_relative_scatter": 0.0,
    "free_force_rms": 0.0,
    "electronic_noise": 0.0,
    "lap_disturbance": 0.0,
    "sand_loss_rate": 0.0,
    "quantization_bits": 0,
    "dropout_rate": 0.0,
    "bed_roughness": 0.0,
}


def _read_physical(path):
    """Physical channels of a TDMS run, by npTDMS directly (independent of washfit.io)."""
    f = TdmsFile.read(path)
    out = {}
    for ch in f["daq"].channels():
        p = ch.properties
        out[ch.name] = p["calibration_slope"] * ch.data.astype(np.float64) + p["calibration_offset"]
    t = ch.properties["wf_start_offset"] + np.arange(len(ch.data)) * ch.properties["wf_increment"]
    return t, out, dict(f.properties), f


def _amplitude(t, x, omega):
    """Complex amplitude A of x = Re(A e^{i omega t}) + const, least squares."""
    X = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(X, x, rcond=None)
    return c[0] - 1j * c[1]


# ---------------------------------------------------------------- truth formulas


def test_truth_matches_paper_formulas(sigma_naive):
    k = np.linspace(5, 125, 50)
    for m, v in [(0.1, 0.5), (0.25, 1.2), (2.0, 2.0)]:
        np.testing.assert_allclose(
            sigma_paper(k, m, v),
            _paper_sigma_formula(sigma_naive, k, m, v),
            rtol=1e-9,
            atol=1e-12,
        )
    c = PAPER_CONSTANTS
    # omega_c: H real there, and equal to (v + v0) / sqrt(C0 <M>)
    wc = omega_c(0.3, 0.58)
    assert abs(transfer_H(wc, 0.3, 0.58).imag) < 1e-9 * c.B0
    assert wc == pytest.approx(1.78, abs=0.01)  # (0.3 + 0.10) / sqrt(0.087 * 0.58) = 1.781 rad/s
    G = transfer_G(2.0, 1.5, 1.0)
    assert G.real == pytest.approx(c.B0 * 1.5)


# ---------------------------------------------------------------- free plow vs sigma(k)

SIGMA_CASES = [  # (m, v, j): both sides of threshold
    (0.25, 0.8, 24),  # stable
    (0.25, 1.2, 24),  # unstable, near k*
    (0.25, 1.2, 16),  # unstable
    (0.1, 0.6, 20),  # stable, light plow
    (1.0, 1.0, 15),  # stable, heavy plow
    (0.25, 1.0, 24),  # marginal (sigma ~ +0.005)
    (0.5, 1.6, 20),  # unstable, heavier plow
]


@pytest.mark.parametrize("m,v,j", SIGMA_CASES)
def test_free_plow_growth_matches_paper_sigma(m, v, j):
    k = 2 * np.pi * j / L
    n = samples_per_lap(L, v, 2000.0)
    x = np.arange(n) * L / n
    _, beds = integrate_free_plow(1e-3 * np.cos(k * x + 0.3), m, v, L, 30)
    per_lap = np.diff(np.log(np.abs(lap_amplitudes(beds, j))))
    after = per_lap[3:]  # the first laps' transient (the release) left out
    sp = float(sigma_paper(k, m, v))
    tol = max(0.02 * abs(sp), 0.002)
    assert np.all(np.abs(after - sp) <= tol), (sp, after.min(), after.max())
    # and the lap-to-lap eigenvalue (the exact delay-system growth) even more closely on average
    assert abs(after.mean() - sigma_delay(k, m, v, L)[0]) < 1e-3


def test_cross_check_covers_both_sides_of_threshold():
    s = [sigma_paper(2 * np.pi * j / L, m, v) for m, v, j in SIGMA_CASES]
    assert sum(x > 0 for x in s) >= 2 and sum(x < 0 for x in s) >= 2


def test_integrator_step_is_second_order():
    # foh: per-lap gain error ~ (omega dt)^2 / 12; 5x smaller step -> ~25x smaller error
    m, v, j = 0.25, 1.2, 24
    k = 2 * np.pi * j / L
    ref = sigma_delay(k, m, v, L)[0]
    errs = []
    for rate in (200.0, 1000.0):
        n = samples_per_lap(L, v, rate)
        _, beds = integrate_free_plow(1e-3 * np.cos(k * np.arange(n) * L / n), m, v, L, 20)
        errs.append(abs(np.mean(np.diff(np.log(np.abs(lap_amplitudes(beds, j))))[3:]) - ref))
    assert errs[0] == pytest.approx((v * k / 200.0) ** 2 / 12, rel=0.3)
    assert 12 < errs[0] / errs[1] < 50


# ---------------------------------------------------------------- stage scenes, noiseless


def test_imposed_flat_noiseless_file_gives_exact_H_and_chi(tmp_path):
    cfg = _config(
        [
            {
                "scene": "imposed_flat",
                "velocity": 0.6,
                "plowed_mass": 0.58,
                "omega_over_omega_c": [0.5, 2.0],
            }
        ],
        sensors=OFF,
    )
    truth = simulate_campaign(cfg, tmp_path)
    for rid, tr in truth["runs"].items():
        t, ch, props, _ = _read_physical(tmp_path / f"{rid}.tdms")
        w = tr["omega"]
        Y = _amplitude(t, ch["stage_command"], w)
        F = _amplitude(t, ch["force_a"] + ch["force_b"], w)
        assert Y == pytest.approx(complex(tr["Y_re"], tr["Y_im"]), rel=1e-5)
        assert F / Y == pytest.approx(complex(tr["H_re"], tr["H_im"]), rel=1e-4)
        # rear telemeter: distance = standoff - chi y(t - d/v)
        R = -_amplitude(t, ch["telemeter_rear"], w)
        d = props["telemeter_rear_offset"]
        assert R / Y == pytest.approx(0.9 * np.exp(-1j * w * d / props["velocity"]), rel=1e-4)
        # mean lift = mu g <M> (the mass balance's offset is taken into <M>)
        assert np.mean(ch["force_a"] + ch["force_b"]) == pytest.approx(tr["mean_lift"], rel=1e-3)


def test_imposed_flat_mass_balance_is_integrated_not_steady():
    # the lift carries mu g dM with dM = -rho v chi int y dt from the start of motion: its
    # quadrature part is the P v / omega term of H
    cfg = load_config(
        _config(
            [{"scene": "imposed_flat", "velocity": 0.3, "plowed_mass": 0.58, "wavenumbers": [3.0]}],
            sensors=OFF,
        )
    )
    run = simulate_run(cfg.runs[0], cfg)
    rec, tr = run.physical, run.truth
    c = PAPER_CONSTANTS
    b, cc = tr["b"], tr["c"]
    t = rec.time
    w = tr["omega"]
    A = complex(tr["Y_re"], tr["Y_im"])
    ydot = np.real(1j * w * A * np.exp(1j * w * t))
    mass_part = rec.lift + b * rec.plow_height + cc * ydot  # = mu g M(t)
    M = mass_part / (c.mu * c.g)
    dM_expected = -c.rho * 0.3 * c.chi * np.real(A * np.exp(1j * w * t) / (1j * w))
    np.testing.assert_allclose(M - M.mean(), dM_expected - dM_expected.mean(), atol=1e-9)


def test_rippled_horizontal_noiseless_file_gives_exact_G(tmp_path):
    cfg = _config(
        [{"scene": "rippled_horizontal", "velocity": 1.5, "plowed_mass": 1.0, "modes": [5, 13]}],
        sensors=OFF,
    )
    truth = simulate_campaign(cfg, tmp_path)
    for rid, tr in truth["runs"].items():
        t, ch, props, _ = _read_physical(tmp_path / f"{rid}.tdms")
        w = tr["omega"]
        F = _amplitude(t, ch["force_a"] + ch["force_b"], w)
        Hp = complex(tr["Hprev_re"], tr["Hprev_im"])
        assert F / Hp == pytest.approx(complex(tr["G_re"], tr["G_im"]), rel=1e-4)
        # the front telemeter sees the bed d_front / v before the tip does
        Hf = -_amplitude(t, ch["telemeter_front"], w)
        d = props["telemeter_front_offset"]
        assert Hf * np.exp(-1j * w * d / props["velocity"]) == pytest.approx(Hp, rel=1e-4)
        assert np.ptp(ch["stage_command"]) == 0.0


# ---------------------------------------------------------------- free scenes, files


def test_free_growth_file_sigma_from_angle_sensor(tmp_path):
    cfg = _config(
        [{"scene": "free_growth", "velocity": 1.2, "plow_mass": 0.25, "modes": [24], "n_laps": 20}],
        sensors=OFF,
    )
    truth = simulate_campaign(cfg, tmp_path)
    ((rid, tr),) = truth["runs"].items()
    t, ch, props, _ = _read_physical(tmp_path / f"{rid}.tdms")
    y = props["arm_length"] * np.sin(ch["angle"])
    pulses = np.asarray(tr["lap_passages"])
    w = tr["omega"]
    amps = []
    for a, b in itertools.pairwise(pulses):
        sel = (t >= a) & (t < b)
        amps.append(abs(_amplitude(t[sel], y[sel], w)))
    per_lap = np.diff(np.log(amps))[3:]
    assert np.all(np.abs(per_lap - tr["sigma"]) <= max(0.02 * abs(tr["sigma"]), 0.002))
    # the rear telemeter sees h_n = chi y, d_rear / v later
    from scipy.interpolate import CubicSpline

    h_rear = props["telemeter_rear_offset"] * 0 + (0.118 - ch["telemeter_rear"])
    # away from the lap seams (the input of a lap jumps there, y has a kink the 100 Hz spline of
    # this test cannot follow; the simulator interpolates on its 2 kHz grid)
    seams = np.arange(1, 21) * L / props["velocity"]  # the tip back at its start position
    late = (t > 1.0) & (np.min(np.abs(t[:, None] - seams[None, :]), axis=1) > 0.2)
    y_then = CubicSpline(t, y)(t[late] - props["telemeter_rear_offset"] / props["velocity"])
    np.testing.assert_allclose(h_rear[late], 0.9 * y_then, atol=2e-6)


def test_free_flat_truth_direction():
    cfg = load_config(
        _config(
            [
                {"scene": "free_flat", "velocity": 1.2, "plow_mass": 0.25, "n_laps": 10},
                {"scene": "free_flat", "velocity": 0.6, "plow_mass": 0.25, "n_laps": 10},
            ]
        )
    )
    grew = simulate_run(cfg.runs[0], cfg).truth
    decayed = simulate_run(cfg.runs[1], cfg).truth
    assert grew["growth"] == "grew" and grew["sigma_max_track"] > 0
    assert decayed["growth"] == "decayed" and decayed["sigma_max_track"] < 0
    assert 10 <= grew["k_star_track"] <= 125


# ---------------------------------------------------------------- sensor effects


def _one_imposed(sensors, seed=3, k=4.0):
    cfg = load_config(
        _config(
            [
                {
                    "scene": "imposed_flat",
                    "velocity": 0.6,
                    "plowed_mass": 0.58,
                    "wavenumbers": [k],
                    "snap": "none",
                }
            ],
            sensors=sensors,
            seed=seed,
        )
    )
    return simulate_run(cfg.runs[0], cfg)


def test_granular_noise_gives_the_papers_scatter():
    # |H| scatters by ~15 % and arg H by ~0.15 rad (5 % of pi) from run to run
    only = {**OFF, "granular_relative_scatter": 0.15}
    est = []
    for seed in range(40):
        run = _one_imposed(only, seed=seed)
        r = run.physical
        w = run.truth["omega"]
        est.append(_amplitude(r.time, r.lift, w) / _amplitude(r.time, r.plow_height, w))
    est = np.array(est)
    H = complex(run.truth["H_re"], run.truth["H_im"])
    rel = np.std(np.abs(est)) / abs(H)
    dphi = np.std(np.angle(est / H))
    assert 0.11 < rel < 0.20
    assert 0.11 < dphi < 0.20
    assert np.sqrt(np.mean(np.abs(est - H) ** 2) / 2) == pytest.approx(
        run.truth["H_stderr_expected"], rel=0.25
    )


def test_each_effect_is_off_able_and_does_what_it_says():
    base = _one_imposed(OFF)
    for name, value in [
        ("granular_relative_scatter", 0.15),
        ("lap_disturbance", 0.03),
        ("sand_loss_rate", 1e-4),
        ("bed_roughness", 5e-5),
    ]:
        on = _one_imposed({**OFF, name: value})
        diff = on.physical.lift - base.physical.lift
        assert np.std(diff) > 0, name
        if name == "sand_loss_rate":
            slope = np.polyfit(on.physical.time, diff, 1)[0]
            assert slope == pytest.approx(-0.56 * 9.81 * 1e-4, rel=1e-6)
    # electronic noise, quantisation and dropouts only touch the volts
    on = _one_imposed(
        {**OFF, "electronic_noise": 1e-3, "quantization_bits": 16, "dropout_rate": 0.5}
    )
    np.testing.assert_array_equal(on.physical.lift, base.physical.lift)
    dv = on.volts["stage_command"].astype(float) - base.volts["stage_command"].astype(float)
    assert np.std(dv) == pytest.approx(1e-3, rel=0.15)


def test_lap_disturbance_is_phase_locked_to_the_track():
    res = []
    for v in (0.3, 1.0):
        cfg_on = load_config(
            _config(
                [
                    {
                        "scene": "imposed_flat",
                        "velocity": v,
                        "plowed_mass": 0.58,
                        "wavenumbers": [4.0],
                        "snap": "none",
                    }
                ],
                sensors={**OFF, "lap_disturbance": 0.05},
            )
        )
        cfg_off = load_config(
            _config(
                [
                    {
                        "scene": "imposed_flat",
                        "velocity": v,
                        "plowed_mass": 0.58,
                        "wavenumbers": [4.0],
                        "snap": "none",
                    }
                ],
                sensors=OFF,
            )
        )
        on, off = simulate_run(cfg_on.runs[0], cfg_on), simulate_run(cfg_off.runs[0], cfg_off)
        d = on.physical.lift - off.physical.lift
        x = np.mod(1.0 + v * on.physical.time, L)
        res.append((x, d - d.mean(), on.physical.pulse_times, on.physical.time))
    # the same force profile f(x) at both velocities
    xs = np.linspace(0.1, 4.9, 50)
    f1 = np.interp(xs, *_sorted(res[0][0], res[0][1]))
    f2 = np.interp(xs, *_sorted(res[1][0], res[1][1]))
    np.testing.assert_allclose(f1 - f1.mean(), f2 - f2.mean(), atol=2e-3)
    assert np.std(f1) == pytest.approx(0.05, rel=0.3)


def _sorted(x, y):
    i = np.argsort(x)
    return x[i], y[i]


def test_quantisation_dropouts_and_lap_pulse():
    run = _one_imposed({"dropout_rate": 0.5, "dropout_duration": 0.05})
    lsb = 20.0 / 2**16
    for name, v in run.volts.items():
        codes = v.astype(np.float64) / lsb
        np.testing.assert_array_equal(codes, np.round(codes), err_msg=name)
        assert np.all(np.abs(v) <= 10.0)
    for name in ("telemeter_front", "telemeter_rear"):
        level = run.channel_properties[name]["error_level"]
        at_level = np.abs(run.volts[name] - level) < 5e-3
        assert at_level.sum() == run.truth["dropped_samples"][name] > 0
    # the 2.5 V crossing of lap_index, interpolated, is the exact passage of x = 0
    t, lap = run.physical.time, run.volts["lap_index"].astype(float)
    up = np.flatnonzero((lap[:-1] < 2.5) & (lap[1:] >= 2.5))
    tc = t[up] + (2.5 - lap[up]) / (lap[up + 1] - lap[up]) * (t[1] - t[0])
    np.testing.assert_allclose(
        tc, run.physical.pulse_times, atol=1e-3 * (t[1] - t[0])
    )  # noise-limited
    xr = np.mod(1.0 + 0.6 * tc, L)
    np.testing.assert_allclose(np.minimum(xr, L - xr), 0, atol=1e-5)


def test_imposed_runs_avoid_lap_harmonics_and_hold_enough_periods():
    cfg = load_config(
        _config(
            [
                {
                    "scene": "imposed_flat",
                    "velocity": v,
                    "plowed_mass": 0.58,
                    "omega_over_omega_c": [0.333, 0.6, 1.0, 1.8, 3.0],
                }
                for v in (0.3, 0.6, 1.0)
            ]
        )
    )
    for r in cfg.runs:
        n_laps = r.duration * r.velocity / L
        assert abs(n_laps - round(n_laps)) < 1e-9 and round(n_laps) >= 4
        periods = r.velocity * r.wavenumber * r.duration / (2 * math.pi)
        assert periods >= 8 - 1e-9 and abs(periods - round(periods)) < 1e-6
        # distance to the nearest lap harmonic, in frequency resolutions
        dist = (
            abs(r.wavenumber - round(r.wavenumber * L / (2 * np.pi)) * 2 * np.pi / L)
            * r.velocity
            * r.duration
            / (2 * np.pi)
        )
        assert dist >= 2 - 1e-6


# ---------------------------------------------------------------- determinism, formats


def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path):
    groups = [
        {
            "scene": "imposed_flat",
            "velocity": 0.6,
            "plowed_mass": 0.58,
            "wavenumbers": [4.0],
            "format": "csv",
        },
        {"scene": "rippled_horizontal", "velocity": 1.5, "plowed_mass": 1.0, "modes": [6]},
        {"scene": "free_growth", "velocity": 1.2, "plow_mass": 0.25, "modes": [24], "n_laps": 5},
        {"scene": "free_flat", "velocity": 1.2, "plow_mass": 0.25, "n_laps": 5},
    ]
    cfg = _config(groups)
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    simulate_campaign(cfg, a)
    simulate_campaign(cfg, b)
    simulate_campaign(cfg, c, seed=8)
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    assert len(names) == 1 + 2 + 1 + 1 + 1  # truth + csv/json + 3 tdms
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
        if n != "truth.json":
            assert (a / n).read_bytes() != (c / n).read_bytes(), n
    side = json.loads((a / f"{load_config(cfg).runs[0].run_id}.json").read_text())
    assert side["scene"] == "imposed_flat" and set(side["channels"]) == {
        "force_a",
        "force_b",
        "stage_command",
        "telemeter_front",
        "telemeter_rear",
        "lap_index",
    }
    assert side["channels"]["telemeter_rear"]["error_level"] == 10.0
    header = (a / f"{load_config(cfg).runs[0].run_id}.csv").read_text().splitlines()[0]
    assert header.split(",")[0] == "time"


def test_tdms_layout_follows_acquisition_md(tmp_path):
    cfg = _config(
        [{"scene": "free_growth", "velocity": 0.8, "plow_mass": 0.25, "modes": [20], "n_laps": 3}]
    )
    simulate_campaign(cfg, tmp_path)
    (path,) = tmp_path.glob("*.tdms")
    f = TdmsFile.read(path)
    props = dict(f.properties)
    for key in (
        "run_id",
        "campaign",
        "scene",
        "velocity",
        "track_length",
        "plow_width",
        "plow_angle",
        "telemeter_front_offset",
        "telemeter_rear_offset",
        "sample_rate",
        "plow_mass",
        "arm_length",
        "excitation_amplitude",
        "excitation_wavenumber",
    ):
        assert key in props, key
    assert [g.name for g in f.groups()] == ["daq"]
    names = [c.name for c in f["daq"].channels()]
    assert names == ["telemeter_front", "telemeter_rear", "angle", "lap_index"]
    for c in f["daq"].channels():
        assert c.data.dtype == np.float32
        for key in (
            "wf_increment",
            "wf_start_offset",
            "unit_string",
            "calibration_slope",
            "calibration_offset",
            "physical_unit",
        ):
            assert key in c.properties, (c.name, key)
        assert c.properties["wf_increment"] == pytest.approx(0.01)


# ---------------------------------------------------------------- config errors


@pytest.mark.parametrize(
    "mutate,field",
    [
        (lambda c: c.setdefault("sensors", {}).update(granular_noise=0.1), "granular_noise"),
        (lambda c: c["group"][0].update(scene="imposed_wavy"), "scene"),
        (lambda c: c["group"][0].pop("velocity"), "velocity"),
        (lambda c: c["group"][0].update(velocity=-1.0), "velocity"),
        (lambda c: c.setdefault("truth", {}).update(chi=1.5), "chi"),
        (lambda c: c["group"][0].update(format="hdf5"), "format"),
    ],
)
def test_config_errors_name_the_file_and_field(tmp_path, mutate, field):
    cfg = _config(
        [{"scene": "imposed_flat", "velocity": 0.6, "plowed_mass": 0.58, "wavenumbers": [4.0]}]
    )
    mutate(cfg)
    with pytest.raises(ConfigError, match=field):
        load_config(cfg)
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign\nname=")
    with pytest.raises(ConfigError, match="bad.toml"):
        load_config(bad)
