"""washfit.free.freeplow and washfit.profiles: growth rates lap by lap, emerging wavenumber,
scans."""

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from washfit.core.errors import RunFormatError
from washfit.free import freeplow as fp
from washfit.model import stability as st
from washfit.profiles import header_unit, read_profile, read_profile_scans

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)
L = 5.0


def _lap_clock(v, n_laps, fs, lead):
    """Lap period T [s], time t [s] from `lead` laps before the first pulse, lap counter, x [m]."""
    T = L / v
    t = np.arange(-lead * T, n_laps * T, 1 / fs)
    lap = np.floor(t / T).astype(int) + 1
    lap[lap < 0] = 0
    return T, t, lap, np.mod(v * t, L)


def _run(
    sigma=0.05,
    n_laps=15,
    v=1.0,
    fs=200.0,
    j=24,
    A0=1e-3,
    noise=3e-5,
    rough=2e-5,
    seed=0,
    transient=1.0,
    rear_gain=1.0,
    dropout=0.0,
    scene="free_growth",
    sources=("bed_ahead", "bed_behind", "plow_height"),
):
    """A canonical free run: bed h_n = A0 e^{sigma n} cos(k x + phi) (x transient at n = 1) +
    roughness."""
    rng = np.random.default_rng(seed)
    _T, t, lap, x = _lap_clock(v, n_laps, fs, lead=0.4)
    k0 = 2 * np.pi * j / L
    # Roughness: a fixed random profile per bed, evolving with the bed index.
    jj = np.arange(1, 200)
    rough_c = rough * rng.standard_normal((n_laps + 2, jj.size, 2)) / math.sqrt(jj.size / 2)

    def bed(n):
        a = A0 * np.exp(sigma * n) * np.where(n == 1, transient, 1.0)
        kx = 2 * np.pi * jj[None, :] / L * x[:, None]
        r = (rough_c[n, :, 0] * np.cos(kx) + rough_c[n, :, 1] * np.sin(kx)).sum(axis=1)
        return a * np.cos(k0 * x + 0.3) + r

    n = lap
    data = {}
    if "bed_ahead" in sources:
        data["bed_ahead"] = bed(np.maximum(n - 1, 0)) + noise * rng.standard_normal(t.size)
    if "bed_behind" in sources:
        data["bed_behind"] = rear_gain * bed(n) + noise * rng.standard_normal(t.size)
    if "plow_height" in sources:
        data["plow_height"] = bed(n) / 0.9 + noise * rng.standard_normal(t.size)
    if dropout:
        for name in ("bed_ahead", "bed_behind"):
            if name in data:
                starts = rng.choice(t.size, int(dropout * t.size / 20), replace=False)
                for s0 in starts:
                    data[name][s0 : s0 + 20] = np.nan
    ds = xr.Dataset(
        {k: ("time", v_, {"units": "m"}) for k, v_ in data.items()},
        coords={"time": t, "x": ("time", x), "lap": ("time", lap.astype(np.int32))},
        attrs={
            "scene": scene,
            "track_length": L,
            "velocity": v,
            "plow_mass": 0.25,
            "excitation_wavenumber": k0,
            "run_id": f"synthetic-{seed}",
        },
    )
    return ds


# ---------------------------------------------------------------- free_growth on built datasets


@pytest.mark.parametrize("sigma", [0.05, -0.04, 0.0])
def test_growth_rate_recovered(sigma):
    r = fp.analyze_free_run(_run(sigma=sigma))
    assert r["sigma"] == pytest.approx(sigma, abs=max(4 * r["sigma_stderr"], 1e-4))
    assert r["sigma_stderr"] < 2e-3
    assert r["sigma_angle"] == pytest.approx(sigma, abs=max(4 * r["sigma_angle_stderr"], 1e-4))
    assert r["k_dominant"] == pytest.approx(2 * np.pi * 24 / L)
    assert r["wavenumber"] == pytest.approx(2 * np.pi * 24 / L)
    if sigma:
        assert r["growth"] == ("grew" if sigma > 0 else "decayed")
    assert r["n_laps"] == 15
    # amplitudes per two-lap window (beds n, n+1 at n + 1/2) from beds 1..15 (h_0 is not the
    # plow's output); the window starts at 1.5 and holds every one (no departure from one
    # exponential)
    assert r["amplitude_bed"] == [b + 0.5 for b in range(1, 15)]
    assert r["growth_window_first"] == 1.5 and r["growth_window_last"] == 14.5
    assert r["amplitude"][0] == pytest.approx(1e-3 * np.exp(1.5 * sigma), rel=0.05)
    json.dumps(r)  # JSON-able as is


def test_transient_left_out_by_the_stated_criterion():
    """A bed h_1 1.5x too high (a release transient): the windows holding it leave the linear
    window (its test of departure from one exponential), and sigma is right without them."""
    ds = _run(sigma=0.03, transient=1.5)
    r = fp.analyze_free_run(ds)
    assert r["growth_window_first"] >= 2.5
    assert r["sigma"] == pytest.approx(0.03, abs=4 * r["sigma_stderr"])
    assert "|z| <=" in r["criterion"]


def test_dropouts_and_unequal_telemeter_gains():
    r = fp.analyze_free_run(_run(sigma=0.04, dropout=0.05, rear_gain=0.8, seed=3))
    assert r["sigma"] == pytest.approx(0.04, abs=4 * r["sigma_stderr"])


def test_angle_sensor_alone():
    r = fp.analyze_free_run(_run(sigma=-0.02, sources=("plow_height",), seed=4))
    assert r["source"] == "plow_height"
    assert r["sigma"] == pytest.approx(-0.02, abs=4 * r["sigma_stderr"])


@pytest.mark.slow
def test_stderr_is_calibrated_over_simulated_runs(tmp_path):
    """24 simulated free_growth runs (m = 0.25 kg, v = 1.2 m/s, j = 24, the example's sensors):
    RMS of (sigma - exact discrete growth) / stderr within 0.6-1.5 (the bench over 240 runs and
    8 cases: reports/free_growth_coverage.md)."""
    from benchmarks.growth import free_growth_config, trial

    cfg = free_growth_config(1.2, 24, 0.0, 1e-3)
    z = []
    for seed in range(24):
        r = trial(cfg, 700 + seed, tmp_path)
        z.append((r["sigma"] - r["truth"]) / r["sigma_stderr"])
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.6 < rms < 1.5, rms


def test_errors_name_the_run():
    ds = _run().drop_vars(["bed_ahead", "bed_behind", "plow_height"])
    with pytest.raises(fp.FreePlowError, match="synthetic-0"):
        fp.analyze_free_run(ds)
    ds = _run(n_laps=3)
    r = fp.analyze_free_run(ds)
    assert "too_few_laps" in r["flags"] and r["status"] == "warn" and math.isnan(r["sigma"])
    ds = _run()
    del ds.attrs["excitation_wavenumber"]
    with pytest.raises(fp.FreePlowError, match="excitation_wavenumber"):
        fp.analyze_free_run(ds)


# ---------------------------------------------------------------- free_flat on built datasets


def _flat_run(v, n_laps=20, seed=0, fs=100.0, rough=3e-4, noise=2e-5):
    """Beds from a rough start, every track mode growing by its sigma_th(k) per lap."""
    rng = np.random.default_rng(seed)
    _T, t, lap, x = _lap_clock(v, n_laps, fs, lead=0.3)
    jj = np.arange(1, 200)
    kk = 2 * np.pi * jj / L
    sig = st.growth_rate(kk, 0.25, v, **PAPER)
    c0 = (
        rough
        * (rng.standard_normal(jj.size) + 1j * rng.standard_normal(jj.size))
        / math.sqrt(jj.size)
    )
    phase = np.exp(1j * kk[None, :] * x[:, None])
    h = np.real((c0[None, :] * np.exp(sig[None, :] * lap[:, None]) * phase).sum(axis=1))
    ds = xr.Dataset(
        {"bed_behind": ("time", h + noise * rng.standard_normal(t.size))},
        coords={"time": t, "x": ("time", x), "lap": ("time", lap.astype(np.int32))},
        attrs={
            "scene": "free_flat",
            "track_length": L,
            "velocity": v,
            "plow_mass": 0.25,
            "run_id": f"flat-{v}",
        },
    )
    amp_final = np.abs(c0) * np.exp(sig * n_laps)
    band = (kk >= 10) & (kk <= 125)
    return ds, kk[band][np.argmax(amp_final[band])]


@pytest.mark.parametrize("v,grew", [(1.2, True), (0.6, False)])
def test_free_flat_dominant_mode_and_growth(v, grew):
    ds, k_expected = _flat_run(v)
    r = fp.analyze_free_run(ds)
    assert r["growth"] == ("grew" if grew else "decayed")
    if grew:  # a decayed bed ends at the noise floor: its "dominant" mode is noise
        assert r["k_dominant"] == pytest.approx(k_expected)
        assert r["sigma"] == pytest.approx(
            float(st.growth_rate(k_expected, 0.25, v, **PAPER)), abs=0.01
        )
    else:
        assert r["sigma_rms"] < 0
    json.dumps(r)


# ---------------------------------------------------------------- profile scans


def test_profile_scans_read_and_analysed_like_the_record(tmp_path):
    # 20 laps: over 12, one telemeter's scans left sigma = 0.03 +- 0.024 (undetermined)
    ds, k_expected = _flat_run(1.2, n_laps=20)
    x = (np.arange(400) + 0.5) * L / 400
    # Beds after laps 1..20 sampled on the scanner's grid, in mm and micrometres.
    from washfit.free.freeplow import lap_profiles

    laps, prof, _ = lap_profiles(
        ds["x"].values, ds["bed_behind"].values, ds["lap"].values, L, n_bins=400
    )
    paths = []
    scan_dir = tmp_path / "scans"
    scan_dir.mkdir()
    for n, p in zip(laps, prof):
        if n < 1:
            continue
        f = scan_dir / f"scan_lap{n:02d}.csv"
        lines = ["# laser scan", "position [mm],height (um)"] + [
            f"{a * 1e3:.4f},{b * 1e6:.5f}" for a, b in zip(x, p)
        ]
        f.write_text("\n".join(lines) + "\n")
        paths.append(f)
    scans = read_profile_scans(scan_dir, velocity=1.2, plow_mass=0.25)
    assert scans.attrs["track_length"] == pytest.approx(L)
    assert sorted(set(scans["lap"].values.tolist())) == list(range(1, 21))
    r = fp.analyze_free_run(scans)
    assert r["k_dominant"] == pytest.approx(k_expected)
    assert r["growth"] == "grew"
    ref = fp.analyze_free_run(ds)
    # two estimates of one bed, each with its own error (the scans: one telemeter, 400 bins)
    tol = 3 * math.hypot(ref["sigma_stderr"], r["sigma_stderr"])
    assert r["sigma"] == pytest.approx(ref["sigma"], abs=tol)


def test_profile_units_from_header_or_flags(tmp_path):
    assert header_unit("x [mm]") == 1e-3 and header_unit("height (µm)") == 1e-6
    assert (
        header_unit("h_cm") == 1e-2
        and header_unit("z / um") == 1e-6
        and header_unit("position in m") == 1.0
    )
    assert header_unit("height") is None
    f = tmp_path / "lap1.txt"
    f.write_text("x\th\n0\t1\n1\t2\n2\tnan\n")
    with pytest.raises(RunFormatError, match=r"lap1.txt.*unit of the position"):
        read_profile(f)
    x, h, _ = read_profile(f, position_unit="cm", height_unit="mm")
    np.testing.assert_allclose(x, [0, 0.01, 0.02])
    np.testing.assert_allclose(h[:2], [1e-3, 2e-3]) and np.isnan(h[2])
    g = tmp_path / "bad.csv"
    g.write_text("x [mm],h [mm]\n0,1\n1,oops\n")
    with pytest.raises(RunFormatError, match=r"bad.csv: line 3"):
        read_profile(g)
    with pytest.raises(RunFormatError, match="unknown length unit"):
        read_profile(f, position_unit="furlong", height_unit="mm")


# ---------------------------------------------------------------- simulated runs through the loader


@pytest.fixture(scope="module")
def simulated(example_config, tmp_path_factory):
    from washfit.simulate import simulate_campaign

    cfg = tomllib.loads(example_config.read_text())
    cfg["campaign"]["name"] = "freeplow_test"
    cfg["group"] = [
        {"scene": "free_growth", "velocity": 0.8, "plow_mass": 0.25, "modes": [20], "n_laps": 14},
        {
            "scene": "free_growth",
            "velocity": 1.2,
            "plow_mass": 0.25,
            "modes": [24, 32],
            "n_laps": 14,
        },
        {"scene": "free_growth", "velocity": 1.0, "plow_mass": 0.5, "modes": [16], "n_laps": 14},
        {
            "scene": "free_growth",
            "velocity": 1.5,
            "plow_mass": 0.1,
            "modes": [40],
            "n_laps": 14,
            "format": "csv",
        },
        {"scene": "free_flat", "velocity": 1.2, "plow_mass": 0.25, "n_laps": 24},
        {"scene": "free_flat", "velocity": 0.6, "plow_mass": 0.25, "n_laps": 16},
    ]
    out = tmp_path_factory.mktemp("freesim")
    truth = simulate_campaign(cfg, out, seed=11)
    return out, truth


def test_measured_sigma_agrees_with_theory_on_simulated_runs(simulated):
    from washfit.io import list_runs, read_run

    out, truth = simulated
    runs = truth.get("runs", truth)
    rows = []
    for path in list_runs(out):
        ds = read_run(path)
        if ds.attrs["scene"] != "free_growth":
            continue
        r = fp.analyze_free_run(ds)
        tr = runs[ds.attrs["run_id"]]
        k = float(ds.attrs["excitation_wavenumber"])
        s_th = float(st.growth_rate(k, ds.attrs["plow_mass"], ds.attrs["velocity"], **PAPER))
        assert abs(r["sigma"] - s_th) < 0.01, (ds.attrs["run_id"], r["sigma"], s_th)
        assert abs(r["sigma"] - tr["sigma"]) < 0.01
        assert r["growth"] == ("grew" if s_th > 0 else "decayed")
        rows.append(
            {
                "run_id": ds.attrs["run_id"],
                "scene": "free_growth",
                "velocity": ds.attrs["velocity"],
                "plow_mass": ds.attrs["plow_mass"],
                "wavenumber": k,
                "sigma": r["sigma"],
                "sigma_stderr": r["sigma_stderr"],
            }
        )
    assert len(rows) == 5
    tab = fp.growth_table(pd.DataFrame(rows), {n: {"value": x} for n, x in PAPER.items()})
    assert len(tab) == 5 and tab["in_domain"].all()
    assert (tab["residual"].abs() < 0.01).all()
    np.testing.assert_allclose(tab["wavelength"], 2 * np.pi / tab["wavenumber"])


def test_wavenumber_table_against_fastest_mode():
    rows = pd.DataFrame(
        [
            {
                "run_id": "a",
                "scene": "free_flat",
                "velocity": 1.2,
                "plow_mass": 0.25,
                "k_dominant": 30.16,
                "growth": "grew",
            },
            {
                "run_id": "b",
                "scene": "free_flat",
                "velocity": 1.6,
                "plow_mass": 0.5,
                "k_dominant": 18.85,
                "growth": "grew",
            },
            {
                "run_id": "c",
                "scene": "imposed_flat",
                "velocity": 1.0,
                "plow_mass": np.nan,
                "k_dominant": np.nan,
            },
        ]
    )
    tab = fp.wavenumber_table(rows, PAPER)
    assert list(tab["run_id"]) == ["a", "b"]
    fm = st.fastest_mode([0.25, 0.5], [1.2, 1.6], **PAPER, track_length=5.0)
    np.testing.assert_allclose(tab["k_th"], fm["k_star"])
    np.testing.assert_allclose(tab["k_th_track"], fm["k_star_track"])
    assert tab["unstable_th"].all()
    np.testing.assert_allclose(tab["ratio"], tab["k_exp"] / tab["k_th"])
    with pytest.raises(fp.FreePlowError, match="rho"):
        fp.wavenumber_table(rows, {n: {"value": x} for n, x in PAPER.items() if n != "rho"})


def test_free_flat_on_simulated_runs(simulated):
    from washfit.io import list_runs, read_run

    out, truth = simulated
    runs = truth.get("runs", truth)
    seen = 0
    for path in list_runs(out):
        ds = read_run(path)
        if ds.attrs["scene"] != "free_flat":
            continue
        seen += 1
        r = fp.analyze_free_run(ds)
        tr = runs[ds.attrs["run_id"]]
        # the verdict never contradicts the truth: a decaying bed may be "undetermined" (a
        # stationary floor measured over 20 laps), never "grew"
        allowed = {"grew": ("grew",), "decayed": ("decayed", "undetermined")}[tr["growth"]]
        assert r["growth"] in allowed, (ds.attrs["run_id"], r["sigma"], r["sigma_stderr"])
        if tr["growth"] == "grew":
            # the simulator's own periodogram of the exact final bed
            assert r["k_dominant"] == pytest.approx(tr["k_dominant_simulated"], rel=1e-9)
            s_th = float(st.growth_rate(r["k_dominant"], 0.25, ds.attrs["velocity"], **PAPER))
            assert abs(r["sigma"] - s_th) < 0.01
    assert seen == 2
