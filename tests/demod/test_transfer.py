"""Per-run transfer functions (H, G, chi, mu) against known truth."""

from __future__ import annotations

import json
import math
import sys
import tomllib

import numpy as np
import pytest
import xarray as xr

from washfit import io, simulate
from washfit.core.errors import DemodulationError
from washfit.core.tiers import TierError
from washfit.demod import lockin as L
from washfit.demod.transfer import ROW_KEYS, analyze_run, ratio, rows_to_dataset


def z(est, true, se):
    return max(abs((est - true).real), abs((est - true).imag)) / se


@pytest.mark.parametrize("tier", L.TIERS)
def test_imposed_flat_recovers_H_chi_mu(stage_run, tier):
    H, chi = -150 + 80j, 0.9
    ds = stage_run(
        "imposed_flat", H=H, chi=chi, k=15.5 * 2 * np.pi / 5.0, seed=1, lap_amp=0.02, drift=0.05
    )
    row = analyze_run(ds, tier=tier)
    assert set(ROW_KEYS) <= set(row)
    assert row["status"] == "ok", row["reason"]
    assert row["omega"] == pytest.approx(0.3 * 15.5 * 2 * np.pi / 5.0)
    assert z(complex(row["H_re"], row["H_im"]), H, row["H_stderr"]) < 4
    assert row["H_stderr"] < 2.0  # a measurement, not a shrug
    assert abs(row["chi"] - chi) < 4 * row["chi_stderr"]
    assert abs(row["chi_phase"]) < 4 * row["chi_phase_stderr"]
    # The drift (0.05 N over the run) adds half of itself to the mean lift.
    mu_true = (0.56 * 0.58 * 9.81 + 0.025) / (0.58 * 9.81)
    assert abs(row["mu"] - mu_true) < 4 * row["mu_stderr"]
    assert row["mean_lift"] == pytest.approx(mu_true * 0.58 * 9.81, rel=1e-3)
    assert math.isnan(row["G_re"]) and row["tier"] == tier
    json.dumps(row)  # plain values only


@pytest.mark.parametrize("tier", L.TIERS)
def test_rippled_horizontal_recovers_G(stage_run, tier):
    G = 160 - 60j
    # A ripple shaped on the circular track: k = 2πj/L exactly, which is not a confusion.
    ds = stage_run(
        "rippled_horizontal", G=G, k=16 * 2 * np.pi / 5.0, seed=2, nan_frac=0.02, lap_amp=0.02
    )
    row = analyze_run(ds, tier=tier)
    assert row["status"] == "ok", row["reason"]
    assert "confounded_lap_harmonic" not in row["flags"]
    assert "masked_samples" in row["notes"] and "masked_samples" not in row["flags"]  # a note
    assert z(complex(row["G_re"], row["G_im"]), G, row["G_stderr"]) < 4
    assert math.isnan(row["H_re"]) and math.isnan(row["chi"])


def test_ratio_uses_the_cross_covariance():
    # F and Y share a noise (a stage vibration seen by both, with another gain): the ratio's
    # error is (δF − H δY)/Y, not the quadrature sum of the two channels' errors.
    rng = np.random.default_rng(8)
    n, dt, omega = 4096, 1e-2, 2 * np.pi * 1.3
    t = np.arange(n) * dt
    H, Hc, Ay = -150 + 20j, -150.0, 1e-3  # the lift follows the actual stage position
    common = 2e-4 * rng.standard_normal((500, n))
    y = np.real(Ay * np.exp(1j * omega * t)) + common
    f = (
        np.real(H * Ay * np.exp(1j * omega * t))
        + Hc.real * common
        + 0.005 * rng.standard_normal((500, n))
    )
    res = L.demodulate_fast(np.stack([f, y], axis=1), omega, dt)
    zs, naive = [], []
    amp = np.ravel(res.amplitude)
    for i in range(500):
        value, se = ratio(res, 2 * i, 2 * i + 1)
        d = value - H
        zs += [d.real / se, d.imag / se]
        se_f, se_y = np.ravel(res.stderr)[2 * i], np.ravel(res.stderr)[2 * i + 1]
        se_naive = math.hypot(se_f, abs(value) * se_y) / abs(amp[2 * i + 1])
        naive += [d.real / se_naive, d.imag / se_naive]
    rms = float(np.sqrt(np.mean(np.square(zs))))
    assert 0.9 < rms < 1.1
    assert float(np.sqrt(np.mean(np.square(naive)))) < 0.5  # ignoring it is badly wrong


def test_no_signal_in_the_denominator_is_a_failed_row_not_a_blow_up(stage_run):
    ds = stage_run("imposed_flat", seed=3)
    ds["plow_height"] = ds["plow_height"] * 0.0
    for tier in L.TIERS:
        row = analyze_run(ds, tier=tier)
        assert row["status"] == "failed"
        assert "no signal" in row["reason"]
        assert math.isnan(row["H_re"]) and math.isnan(row["H_stderr"])
    with pytest.raises(DemodulationError, match="no signal"):
        res = L.demodulate_fast(np.zeros((2, 1000)), 10.0, 1e-2)
        ratio(res)


def test_bad_runs_give_failed_rows_naming_the_problem(stage_run):
    ds = stage_run("imposed_flat", seed=4)
    row = analyze_run(ds.drop_vars("lift"))
    assert row["status"] == "failed" and "'lift'" in row["reason"]
    short = ds.isel(time=slice(0, 20))
    row = analyze_run(short)
    assert row["status"] == "failed" and "period" in row["reason"]
    bad = ds.copy()
    del bad.attrs["excitation_wavenumber"]
    row = analyze_run(bad)
    assert row["status"] == "failed" and "excitation_wavenumber" in row["reason"]
    odd = ds.copy()
    odd.attrs["scene"] = "moon_walk"
    assert analyze_run(odd)["status"] == "failed"
    with pytest.raises(TierError, match="unknown tier 'turbo'"):
        analyze_run(ds, tier="turbo")
    row = analyze_run(ds.drop_vars("bed_behind"))
    assert row["status"] == "warn" and "no_bed_behind" in row["flags"]
    assert math.isnan(row["chi"]) and math.isfinite(row["H_re"])


def test_excitation_on_a_lap_harmonic_is_flagged_never_confident(stage_run):
    k = 16 * 2 * np.pi / 5.0  # imposed trajectory exactly on the 16th lap harmonic
    ds = stage_run("imposed_flat", k=k, seed=5, lap_amp=0.05)
    acc = analyze_run(ds, tier="accurate")
    assert acc["status"] == "failed" and "unidentifiable" in acc["flags"]
    assert math.isnan(acc["H_re"])
    fast = analyze_run(ds, tier="fast")
    assert fast["status"] == "warn" and "confounded_lap_harmonic" in fast["flags"]


def test_refined_omega_from_the_stage_command(stage_run):
    ds = stage_run("imposed_flat", seed=6, height_noise=0.0)
    # The metadata say 1 % slower than the motor ran: refine from plow_height.
    ds.attrs["velocity"] = 0.3 / 1.002
    row = analyze_run(ds, tier="fast", refine=True)
    assert row["omega"] == pytest.approx(6.0, rel=1e-5)
    assert row["omega_nominal"] == pytest.approx(6.0 / 1.002)
    assert z(complex(row["H_re"], row["H_im"]), -150 + 80j, row["H_stderr"]) < 4


def test_free_scene_without_freeplow_module(stage_run, monkeypatch):
    ds = stage_run("imposed_flat", seed=7)
    ds.attrs["scene"] = "free_growth"
    monkeypatch.setitem(sys.modules, "washfit.free.freeplow", None)
    row = analyze_run(ds)
    assert row["status"] == "failed"
    assert row["reason"] == "free-plow analysis not available"
    assert row["scene"] == "free_growth" and set(ROW_KEYS) <= set(row)


def test_rows_to_dataset_round_trips_netcdf(stage_run, tmp_path):
    rows = [analyze_run(stage_run("imposed_flat", seed=s), tier="fast") for s in (1, 2)]
    ds = rows_to_dataset(rows)
    assert ds.sizes["run"] == 2 and ds["H_re"].attrs["units"] == "N m-1"
    ds.to_netcdf(tmp_path / "runs.nc")
    back = xr.load_dataset(tmp_path / "runs.nc")
    xr.testing.assert_allclose(back["H_re"], ds["H_re"])
    assert list(back["run_id"].values) == [r["run_id"] for r in rows]


def test_example_campaign_against_simulator_truth(example_campaign):
    if not (example_campaign / "truth.json").exists():
        pytest.skip("no example campaign")
    truth = json.loads((example_campaign / "truth.json").read_text())["runs"]
    zs = {"fast": [], "accurate": []}
    chi_z, phase_z = [], []
    n = 0
    for path in io.list_runs(example_campaign):
        ds = io.read_run(path)
        scene = ds.attrs["scene"]
        if scene not in ("imposed_flat", "rippled_horizontal"):
            continue
        tr = truth[ds.attrs["run_id"]]
        key = "H" if scene == "imposed_flat" else "G"
        true = complex(tr[f"{key}_re"], tr[f"{key}_im"])
        for tier in zs:
            row = analyze_run(ds, tier=tier)
            assert row["status"] in ("ok", "warn"), row["reason"]
            assert row["omega"] == pytest.approx(tr["omega"], rel=1e-9)
            d = complex(row[f"{key}_re"], row[f"{key}_im"]) - true
            zs[tier] += [d.real / row[f"{key}_stderr"], d.imag / row[f"{key}_stderr"]]
            if key == "H" and tier == "accurate":
                chi_z.append((row["chi"] - tr["chi"]) / row["chi_stderr"])
                phase_z.append((row["chi_phase"] - tr["chi_phase"]) / row["chi_phase_stderr"])
        n += 1
    assert n >= 10
    for tier, values in zs.items():
        rms = float(np.sqrt(np.mean(np.square(values))))
        assert 0.6 < rms < 1.5, (tier, rms)
        assert max(np.abs(values)) < 4.5
    assert max(np.abs(chi_z)) < 4.5 and max(np.abs(phase_z)) < 4.5


def test_simulated_campaign_with_strong_drift_and_lap_disturbance(example_config, tmp_path):
    # The simulator's own rig effects, turned up: the accurate tier models them (tighter errors
    # that still cover the truth); a ripple sitting next to a disturbed lap harmonic is flagged
    # and its error includes the inseparable disturbance instead of a confident wrong number.
    cfg = tomllib.loads(example_config.read_text())
    cfg["campaign"]["name"] = "disturbed"
    cfg["sensors"].update(lap_disturbance=0.5, sand_loss_rate=0.003, granular_relative_scatter=0.02)
    cfg["group"] = [
        {
            "scene": "imposed_flat",
            "velocity": 0.3,
            "plowed_mass": 0.58,
            "omega_over_omega_c": [0.333, 0.5, 0.75, 1.0, 1.4, 2.0, 3.0],
            "snap": "laps",
        },
        {
            "scene": "rippled_horizontal",
            "velocity": 0.6,
            "plowed_mass": 0.58,
            "omega_over_omega_c": [0.3, 0.5, 0.75, 1.0, 2.0],
        },
    ]
    simulate.simulate_campaign(cfg, tmp_path, seed=3)
    truth = json.loads((tmp_path / "truth.json").read_text())["runs"]
    zs, zs_fast, ratio_se, flagged = [], [], [], 0
    for path in io.list_runs(tmp_path):
        ds = io.read_run(path)
        tr = truth[ds.attrs["run_id"]]
        key = "H" if ds.attrs["scene"] == "imposed_flat" else "G"
        true = complex(tr[f"{key}_re"], tr[f"{key}_im"])
        acc, fast = analyze_run(ds, "accurate"), analyze_run(ds, "fast")
        d = complex(acc[f"{key}_re"], acc[f"{key}_im"]) - true
        zs += [d.real / acc[f"{key}_stderr"], d.imag / acc[f"{key}_stderr"]]
        d = complex(fast[f"{key}_re"], fast[f"{key}_im"]) - true
        zs_fast += [d.real / fast[f"{key}_stderr"], d.imag / fast[f"{key}_stderr"]]
        if key == "H":
            ratio_se.append(acc["H_stderr"] / fast["H_stderr"])
        else:
            j = round(ds.attrs["excitation_wavenumber"] * 5.0 / (2 * np.pi))
            if j <= 3:  # on one of the disturbed harmonics 1..3
                for row in (acc, fast):
                    assert "lap_disturbance_at_signal" in row["flags"] and row["status"] == "warn"
                flagged += 1
    assert flagged >= 1
    assert max(np.abs(zs)) < 4 and max(np.abs(zs_fast)) < 4
    assert 0.4 < float(np.sqrt(np.mean(np.square(zs)))) < 1.5
    assert float(np.median(ratio_se)) < 0.5  # modelling the nuisance pays


def _ar1_plus_white(rng, n, a, white):
    from scipy import signal

    e = rng.standard_normal(n)
    x0 = rng.standard_normal() / math.sqrt(1 - a * a)
    x, _ = signal.lfilter([1.0], [1.0, -a], e, zi=[a * x0])
    return x + white * rng.standard_normal(n)


def test_mean_lift_stderr_counts_the_granular_noise_correlation():
    # low-pass granular noise (AR(1), corner 1 Hz at 100 Hz: a = 0.939) plus white electronic
    # noise, 10 s records: the mean's error must be calibrated, |z| = |mean| / stderr with the
    # median of |t_15| / sqrt(15/13) (0.64: the error has 15 degrees of freedom and is scaled to
    # an RMS z of 1); plain batch means of 16 segments (the former estimate) are too small, so
    # their |z| runs high
    from washfit.demod.transfer import _mean_stderr

    rng = np.random.default_rng(21)
    a = math.exp(-2 * math.pi / 100)
    z_new, z_old = [], []
    for _ in range(1000):
        x = _ar1_plus_white(rng, 1000, a, 0.3)
        z_new.append(x.mean() / _mean_stderr(x - x.mean()))
        b = np.array([s.mean() for s in np.array_split(x, 16)])
        z_old.append(x.mean() / (b.std(ddof=1) / 4))
    med_new, med_old = np.median(np.abs(z_new)), np.median(np.abs(z_old))
    assert 0.59 < med_new < 0.70, med_new
    assert 0.9 < math.sqrt(np.mean(np.square(z_new))) < 1.1
    assert med_old > 0.75, med_old
