"""washfit profiles end to end: known wavelength and growth rate from simulated scans, the checks.

The simulator (:mod:`washfit.simulate.scans`) writes scans with a known ripple mode (wavelength
L / j0) and growth rate σ per lap over fixed track unevenness, fresh bed roughness and sensor
noise; the numbers are checked against that truth, against an FFT of the uniform grid done
here independently, and (Monte-Carlo) the error bars against their coverage.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pandas as pd
import pytest

from washfit.cli import main
from washfit.profiles.analysis import ScanResult
from washfit.profiles.outputs import SCAN_COLUMNS, SERIES_COLUMNS
from washfit.profiles.series import analyze_series
from washfit.profiles.spectrum import mode_figures, scan_modes
from washfit.simulate.scans import (
    LAYOUTS,
    ScanSeriesSpec,
    format_scan,
    scan_heights,
    write_scan_campaign,
)

ISSUE_SCAN_COLUMNS = [
    "file",
    "series",
    "lap",
    "status",
    "reason",
    "track_length",
    "dominant_mode",
    "dominant_wavenumber",
    "dominant_wavelength",
    "dominant_amplitude",
    "band_rms",
    "total_rms",
    "unevenness_rms",
    "second_mode",
    "near_tie",
    "seam_jump",
    "coverage",
    "flags",
]
ISSUE_SERIES_COLUMNS = [
    "series",
    "velocity",
    "plow_mass",
    "first_lap",
    "last_lap",
    "n_scans",
    "sigma_band",
    "sigma_band_stderr",
    "sigma_mode",
    "sigma_mode_stderr",
    "wavelength_first",
    "wavelength_last",
    "fixed_modes",
    "flags",
]


def _run(*args):
    try:
        return main(["profiles", *map(str, args), "--quiet"])
    except SystemExit as exc:  # argparse's usage errors
        return exc.code


def _csv(path):
    frame = pd.read_csv(path, dtype={"flags": str, "reason": str, "fixed_modes": str})
    for col in ("flags", "reason", "fixed_modes"):
        if col in frame:
            frame[col] = frame[col].fillna("")
    return frame


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Six series, one per layout, laps 5 and 12, modes 8-13, σ 0.03-0.08 per lap."""
    root = tmp_path_factory.mktemp("scans")
    specs = [
        ScanSeriesSpec(
            series=f"v{0.5 + 0.5 * i:.1f}",
            layout=lay,
            mode=9 + i,
            sigma=0.03 + 0.01 * i,
            velocity=0.5 + 0.5 * i,
            laps=(5, 12),
            n_points=6000,
            extra={"operator": "sim"},
        )
        for i, lay in enumerate(sorted(LAYOUTS))
    ]
    truth = write_scan_campaign(root / "in", specs, seed=11)
    code = _run(root / "in", "--out", root / "out", "--no-report")
    return root, truth, code


def test_known_wavelength_and_growth_in_every_layout(campaign):
    root, truth, code = campaign
    assert code == 0
    scans = _csv(root / "out" / "scans.csv")
    series = _csv(root / "out" / "series.csv").set_index("series")
    assert len(scans) == 12 and set(scans["status"]) <= {"ok", "warn"}
    for t in truth:
        rows = scans[scans["series"] == t["series"]]
        assert (rows["dominant_mode"] == t["mode"]).all(), t
        np.testing.assert_allclose(rows["dominant_wavelength"], t["wavelength"], rtol=1e-6)
        s = series.loc[t["series"]]
        assert (s["first_lap"], s["last_lap"], s["n_scans"]) == (5, 12, 2)
        assert s["velocity"] == t["velocity"] and s["plow_mass"] == t["plow_mass"]
        for col in ("sigma_band", "sigma_mode"):
            assert abs(s[col] - t["sigma"]) < 4 * s[f"{col}_stderr"], (
                t["series"],
                col,
                s[col],
                t["sigma"],
            )
            # Two scans 7 laps apart, ripple 50 roughness floors high: σ to about ±0.003 per lap.
            assert 0.0005 < s[f"{col}_stderr"] < 0.005
        # series.csv's plain growth is the one a lab computes from scans.csv's band_rms.
        by_lap = rows.sort_values("lap")
        plain = np.log(by_lap["band_rms"].iloc[-1] / by_lap["band_rms"].iloc[0]) / 7
        assert s["sigma_band_rms"] == pytest.approx(plain, rel=1e-6)  # CSV digits
        assert s["fixed_modes"] == "1;3"  # the simulated track unevenness
        assert s["wavelength_last"] == pytest.approx(t["wavelength"])
        assert s["operator"] == "sim"  # a manifest column carried through


def test_columns_are_the_issue_s_in_order_and_units_documented(campaign):
    root, _, _ = campaign
    scans = _csv(root / "out" / "scans.csv")
    series = _csv(root / "out" / "series.csv")
    assert list(scans.columns[: len(ISSUE_SCAN_COLUMNS)]) == ISSUE_SCAN_COLUMNS
    assert list(series.columns[: len(ISSUE_SERIES_COLUMNS)]) == ISSUE_SERIES_COLUMNS
    assert scans.columns[-1] == "operator" and list(scans.columns[:-1]) == SCAN_COLUMNS
    summary = json.loads((root / "out" / "profiles.json").read_text())
    assert set(summary["units"]["scans.csv"]) == set(SCAN_COLUMNS)
    assert set(summary["units"]["series.csv"]) == set(SERIES_COLUMNS)
    assert summary["units"]["scans.csv"]["dominant_wavenumber"] == "m-1"
    assert summary["counts"] == {
        "ok": int((scans.status == "ok").sum()),
        "warn": int((scans.status == "warn").sum()),
        "failed": 0,
    }


def test_modes_agree_with_an_independent_fft_of_the_uniform_grid(tmp_path):
    # A uniform closed lap: its modes are the plain DFT of the samples, with no binning at all.
    spec = ScanSeriesSpec(n_points=16384, mode=17, amplitude0=4e-4, sigma=0.0)
    x, h = scan_heights(spec, 0, np.random.default_rng(5))
    f = tmp_path / "exp" / "Vuelta3.txt"
    f.parent.mkdir()
    f.write_text(format_scan(x, h, "tab_m_mm"))
    assert (
        _run(
            f.parent, "--out", tmp_path / "out", "--no-report", "--track-length", spec.track_length
        )
        == 0
    )
    row = _csv(tmp_path / "out" / "scans.csv").iloc[0]
    A = np.fft.rfft(np.round(h * 1e8) / 1e8) * 2 / h.size
    k = 2 * np.pi * np.arange(A.size) / spec.track_length
    band = (k >= 10) & (k <= 125)
    j = int(np.flatnonzero(band)[np.argmax(np.abs(A[band]))])
    assert row["dominant_mode"] == j == 17
    # A uniform closed lap is analysed by its own DFT: the same numbers to rounding.
    assert row["band_rms"] == pytest.approx(math.sqrt(np.sum(np.abs(A[band]) ** 2) / 2), rel=1e-6)
    assert row["dominant_amplitude"] == pytest.approx(abs(A[j]), rel=1e-6)
    assert row["total_rms"] == pytest.approx(np.std(h), rel=1e-6)


@pytest.mark.parametrize("n", [3000, 17000])
def test_binned_scans_agree_with_the_dft(n):
    # The same lap with 3 % of its samples missing is binned: dominant mode identical, band rms
    # within 0.3 % (3000 points, 2-3 samples per bin) and 0.05 % (17 000 points).
    spec = ScanSeriesSpec(n_points=n, mode=13, amplitude0=4e-4, sigma=0.0)
    x, h = scan_heights(spec, 0, np.random.default_rng(8))
    k, A, _, cov = scan_modes(x, h, spec.track_length)
    assert cov == 1.0
    keep = np.random.default_rng(9).random(n) > 0.03
    kb, Ab, _, covb = scan_modes(x[keep], h[keep], spec.track_length)
    assert covb > 0.9 and kb.size < k.size  # the binned path
    direct, binned = mode_figures(k, A, (10.0, 125.0)), mode_figures(kb, Ab, (10.0, 125.0))
    assert direct["dominant_mode"] == binned["dominant_mode"] == 13
    tol = 3e-3 if n < 5000 else 5e-4
    assert binned["band_rms"] == pytest.approx(direct["band_rms"], rel=tol)


def _series_folder(tmp_path, name="exp", **kw):
    spec = ScanSeriesSpec(series=name, n_points=5000, **kw)
    write_scan_campaign(tmp_path / "in", [spec], seed=3, manifest=None)
    return tmp_path / "in"


def test_heights_in_the_wrong_unit_fail_naming_the_figures(tmp_path):
    # mm values under a header that says m: a 1.4 m "ripple" on a 0.4 m wavelength.
    spec = ScanSeriesSpec(n_points=4000, amplitude0=2e-3, sigma=0.0, mode=11)
    x, h = scan_heights(spec, 0, np.random.default_rng(0))
    f = tmp_path / "exp" / "Vuelta5.txt"
    f.parent.mkdir()
    f.write_text(format_scan(x, h, dict(sep="\t", dec=".", header="x [m]\tz [m]", pu=1.0, hu=1e-3)))
    assert _run(f.parent, "--out", tmp_path / "out", "--no-report") == 1
    row = _csv(tmp_path / "out" / "scans.csv").iloc[0]
    assert row["status"] == "failed"
    assert "band rms 1.4" in row["reason"] and "of the dominant wavelength 0.405" in row["reason"]
    assert "in mm they would give 0.001414 m" in row["reason"] and "--height-unit" in row["reason"]
    # The fix it names.
    assert _run(f.parent, "--out", tmp_path / "out2", "--no-report", "--height-unit", "mm") == 0


def test_gaps_are_coverage_and_refused_below_the_limit(tmp_path):
    ok = _series_folder(tmp_path / "a", dropout=0.02)
    assert _run(ok, "--out", tmp_path / "oa", "--no-report") == 0
    s = _csv(tmp_path / "oa" / "scans.csv")
    assert (s["coverage"] < 1).all() and (s["coverage"] > 0.95).all()
    assert s["flags"].str.contains("gaps_interpolated").all()
    assert (s["dominant_mode"] == 11).all()
    bad = _series_folder(tmp_path / "b", dropout=0.4)
    assert _run(bad, "--out", tmp_path / "ob", "--no-report") == 1
    s = _csv(tmp_path / "ob" / "scans.csv")
    assert (s["status"] == "failed").all()
    assert (
        s["reason"]
        .str.contains(
            r"coverage \d+\.\d%: only that share of the track holds heights.*limit is 90%"
        )
        .all()
    )


def test_near_tie_and_second_mode(tmp_path):
    spec = ScanSeriesSpec(
        n_points=4000, sigma=0.0, mode=11, amplitude0=3e-4, unevenness=((14, 2.9e-4, 0.2),)
    )
    x, h = scan_heights(spec, 0, np.random.default_rng(1))
    k, A, _, _ = scan_modes(x, h, spec.track_length)
    fig = mode_figures(k, A, (10.0, 125.0))
    assert (fig["dominant_mode"], fig["second_mode"]) == (11, 14)
    assert fig["near_tie"] and 0.8 < fig["second_power_ratio"] < 1.0
    spec.unevenness = ((14, 2.0e-4, 0.2),)
    x, h = scan_heights(spec, 0, np.random.default_rng(1))
    fig = mode_figures(*scan_modes(x, h, spec.track_length)[:2], (10.0, 125.0))
    assert not fig["near_tie"] and fig["second_mode"] == 14


def test_a_seam_jump_is_flagged(tmp_path):
    spec = ScanSeriesSpec(n_points=5000, sigma=0.0)
    x, h = scan_heights(spec, 0, np.random.default_rng(2))
    d = tmp_path / "exp"
    d.mkdir()
    (d / "Vuelta1.txt").write_text(format_scan(x, h, "tab_m_mm"))
    (d / "Vuelta2.txt").write_text(
        format_scan(x, h + 5e-4 * x / spec.track_length, "tab_m_mm")
    )  # drift
    assert _run(d, "--out", tmp_path / "out", "--no-report") == 0
    s = _csv(tmp_path / "out" / "scans.csv").set_index("lap")
    # Bed roughness alone moves the measured step by ~1e-4 m: not flagged; a 0.5 mm drift is.
    assert "seam_jump" not in s.loc[1, "flags"] and abs(s.loc[1, "seam_jump"]) < 1.5e-4
    assert "seam_jump" in s.loc[2, "flags"] and s.loc[2, "seam_jump"] == pytest.approx(
        -5e-4, abs=1.5e-4
    )


def test_lap_numbers_as_given_and_saturation_flagged(tmp_path):
    # The issue's experiment: scans after lap 5 and lap 80. No "h_0" skip, no too_few_laps.
    far = _series_folder(tmp_path / "far", laps=(5, 80), sigma=0.03, amplitude0=3e-5)
    assert _run(far, "--out", tmp_path / "of", "--no-report") == 0
    s = _csv(tmp_path / "of" / "series.csv").iloc[0]
    assert (s["first_lap"], s["last_lap"]) == (5, 80)
    assert s["sigma_mode"] == pytest.approx(0.03, abs=4 * s["sigma_mode_stderr"])
    assert "growth_likely_saturated" in s["flags"]
    near = _series_folder(tmp_path / "near", laps=(5, 12), sigma=0.03)
    assert _run(near, "--out", tmp_path / "on", "--no-report") == 0
    s = _csv(tmp_path / "on" / "series.csv").iloc[0]
    assert "growth_likely_saturated" not in s["flags"]


def test_a_dominant_fixed_mode_is_called_unevenness(tmp_path):
    # Track unevenness at mode 12 stronger than a ripple that does not grow.
    d = _series_folder(
        tmp_path, sigma=0.0, amplitude0=1e-4, unevenness=((1, 1e-3, 0.0), (12, 5e-4, 1.0))
    )
    assert _run(d, "--out", tmp_path / "out", "--no-report") == 0
    s = _csv(tmp_path / "out" / "series.csv").iloc[0]
    assert s["dominant_mode"] == 12 and s["fixed_modes"].split(";") == ["1", "11", "12"]
    assert "dominant_mode_fixed" in s["flags"]


def _digest(folder):
    return {
        p.relative_to(folder).as_posix(): (
            hashlib.sha256(p.read_bytes()).hexdigest(),
            p.stat().st_mtime_ns,
        )
        for p in sorted(folder.rglob("*"))
    }


def test_bad_files_fail_alone_and_raw_files_are_untouched(tmp_path):
    d = _series_folder(tmp_path, laps=(5, 9, 14)) / "exp"
    (d / "Vuelta9_filtered.txt").write_text((d / "Vuelta9.txt").read_text())
    (d / "Vuelta9.xlsx").write_bytes(b"PK\x03\x04")
    (d / "Vuelta14_2.txt").write_text((d / "Vuelta14.txt").read_text())
    (d / "Vuelta20.txt").write_text("x [m]\th [mm]\n0\t1\n0.1\t2\t3\n")
    for p in d.iterdir():
        p.chmod(0o444)
    before = _digest(d)
    assert _run(d, "--out", tmp_path / "out") == 1
    assert _digest(d) == before
    s = _csv(tmp_path / "out" / "scans.csv").set_index("file")
    assert set(s.index) == {
        "Vuelta5.txt",
        "Vuelta9.txt",
        "Vuelta14.txt",
        "Vuelta14_2.txt",
        "Vuelta20.txt",
    }
    assert (
        s.loc["Vuelta14_2.txt", "status"] == "failed"
        and "two candidate" in s.loc["Vuelta14_2.txt", "reason"]
    )
    assert (
        s.loc["Vuelta20.txt", "status"] == "failed"
        and "line 3: 3 field(s)" in s.loc["Vuelta20.txt", "reason"]
    )
    summary = json.loads((tmp_path / "out" / "profiles.json").read_text())
    assert {f["file"] for f in summary["ignored"]} == {"Vuelta9_filtered.txt", "Vuelta9.xlsx"}
    ser = _csv(tmp_path / "out" / "series.csv").iloc[0]
    assert ser["n_scans"] == 3 and ser["n_failed"] == 2 and "scans_failed" in ser["flags"]
    assert (tmp_path / "out" / "report.html").is_file() and (
        tmp_path / "out" / "report.pdf"
    ).is_file()


def test_usage_errors_exit_2(tmp_path, capsys):
    d = _series_folder(tmp_path)
    assert _run(tmp_path / "nope", "--out", tmp_path / "o") == 2
    assert _run(d, "--out", tmp_path / "o", "--band", "125", "10") == 2
    assert _run(d, "--out", tmp_path / "o", "--lap-pattern", "(") == 2
    assert _run(d, "--out", tmp_path / "o", "--position-unit", "furlong") == 2
    assert _run(d, "--out", d / "exp" / "out") == 2  # never beside the raw scans
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "README.md").write_text("nothing")
    assert _run(empty, "--out", tmp_path / "o") == 2
    err = capsys.readouterr().err
    assert "no scan found" in err and "README.md" in err
    assert not (tmp_path / "o").exists()


def _in_memory_series(spec, seed):
    rng = np.random.default_rng(seed)
    res = []
    for lap in spec.laps:
        x, h = scan_heights(spec, lap, rng)
        k, A, prof, _cov = scan_modes(x, h, spec.track_length)
        f = mode_figures(k, A, (10.0, 125.0))
        row = dict(
            f,
            lap=lap,
            status="ok",
            track_length=spec.track_length,
            velocity=1.0,
            plow_mass=0.25,
            dominant_wavelength=2 * math.pi / f["dominant_wavenumber"],
        )
        res.append(ScanResult(row, k, A, prof))
    return analyze_series("mc", res, (10.0, 125.0))


@pytest.mark.slow
@pytest.mark.parametrize("roughness", [5e-5, 2e-4])
def test_error_bars_cover_the_truth(roughness):
    # 300 two-scan series: z = (σ - truth) / stderr should be N(0, 1): 68 % within ±1.
    spec = ScanSeriesSpec(n_points=4000, laps=(5, 12), mode=10, sigma=0.05, roughness=roughness)
    z = np.array(
        [
            [
                (r["sigma_band"] - 0.05) / r["sigma_band_stderr"],
                (r["sigma_mode"] - 0.05) / r["sigma_mode_stderr"],
            ]
            for r in (_in_memory_series(spec, s) for s in range(300))
        ]
    )
    cover = np.mean(np.abs(z) < 1, axis=0)
    assert np.all((cover > 0.62) & (cover < 0.80)), cover
    assert np.all(np.abs(z.mean(axis=0)) < 0.2), z.mean(axis=0)
    assert np.all((z.std(axis=0) > 0.8) & (z.std(axis=0) < 1.15)), z.std(axis=0)


def test_bench_profiles_measures_the_truth():
    from washfit.bench.profiles import bench

    r = bench(n_scans=4, n_points=3000, repeat=1)
    assert r["scans"] == 4 and r["points"] == 3000
    assert r["sigma_mode_error"] < 3  # mean |σ - truth| / stderr over the two series
    assert r["analyse_seconds"] > 0 and r["bytes"] > 4 * 3000 * 10


def test_inspect_and_validate_know_a_scan(tmp_path, capsys):
    spec = ScanSeriesSpec(n_points=3000, mode=11, sigma=0.0)
    x, h = scan_heights(spec, 0, np.random.default_rng(4))
    good, bad = tmp_path / "Vuelta5.txt", tmp_path / "Vuelta6.dat"
    good.write_text(format_scan(x, h, "tab_m_mm"))
    bad.write_text(format_scan(x, h, "whitespace_noheader_mm_um"))
    assert main(["inspect", str(good)]) == 0
    out = capsys.readouterr().out
    assert "lab profile scan Vuelta5.txt" in out and "tab-separated" in out and "lap      5" in out
    assert "dominant j = 11 (λ = 0.4055 m" in out
    assert main(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert (
        f"{good}: ok" in out
        and f"{bad}: INVALID" in out
        and "unit of the position column is unknown" in out
    )


def test_wavelength_change_in_metres_and_modes(campaign):
    """The simulated series keep their mode: no change, not significant. A peak that moves by
    three modes and stands above the noise is a change; by one mode, or lost in the noise, not."""
    from washfit.profiles.series import wavelength_change

    root, truth, _ = campaign
    series = _csv(root / "out" / "series.csv").set_index("series")
    for t in truth:
        s = series.loc[t["series"]]
        assert s["wavelength_change"] == 0 and s["wavelength_change_modes"] == 0
        assert not s["wavelength_change_significant"]
    rng = np.random.default_rng(0)
    L = 5.0

    def spectrum(j, amp):
        A = 1e-5 * (rng.standard_normal(60) + 1j * rng.standard_normal(60))
        A[j] = amp
        return A

    def row(j):
        return {"dominant_mode": j, "dominant_wavelength": L / j, "near_tie": False}

    r = wavelength_change(row(24), row(21), spectrum(24, 1e-3), spectrum(21, 1e-3))
    assert r["wavelength_change"] == pytest.approx(L / 21 - L / 24)
    assert r["wavelength_change_modes"] == 3 and r["wavelength_change_significant"] == "True"
    assert r["wavelength_change_spacing"] == pytest.approx(L / 24 / 25)
    one = wavelength_change(row(24), row(23), spectrum(24, 1e-3), spectrum(23, 1e-3))
    assert one["wavelength_change_significant"] == "False"
    noisy = wavelength_change(row(24), row(21), spectrum(24, 1e-3), spectrum(21, 2e-5))
    assert noisy["wavelength_change_significant"] == "False"
