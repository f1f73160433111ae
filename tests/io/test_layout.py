"""A lab's own files read with a layout file and a logbook (washfit.io.layout / logbook).

The truth: the simulator writes the same runs twice, in washfit's layout and in a foreign one
(other names, millivolts, calibrations only in the layout, conditions in a logbook in km/h,
grams, Hz and mm; TDMS, CSV and .mat); both must give the same datasets, and the same constants
and stability. Every mapping mistake is refused with the file, the line and the key named.
"""

import json
import shutil

import numpy as np
import pytest

from washfit.campaign.runner import CampaignError, analyze_campaign
from washfit.core.errors import RunSchemaError
from washfit.io import read_run
from washfit.io.layout import LayoutError, load_layout, read_mapped
from washfit.io.logbook import campaign_files, load_logbook
from washfit.simulate import simulate_campaign
from washfit.simulate.foreign import write_foreign_campaign

CONFIG = {
    "campaign": {"name": "twin_campaign", "seed": 5},
    "truth": {"mu": 0.56, "chi": 0.9, "B0": 560.0, "C0": 0.087, "v0": 0.10, "rho": 180.0},
    "rig": {
        "track_length": 5.0,
        "plow_width": 0.145,
        "plow_angle": 45.0,
        "telemeter_front_offset": 0.05,
        "telemeter_rear_offset": 0.08,
        "arm_length": 0.5,
        "start_position": 1.0,
    },
    "defaults": {"sample_rate": 100.0, "min_periods": 8, "min_duration": 20.0},
    "group": [
        {
            "scene": "imposed_flat",
            "velocity": v,
            "plowed_mass": m,
            "omega_over_omega_c": [0.5, 1.0, 2.0],
            "snap": "laps",
        }
        for v, m in ((0.3, 0.58), (0.6, 0.58), (0.6, 1.0))
    ],
}


@pytest.fixture(scope="module")
def twins(tmp_path_factory):
    root = tmp_path_factory.mktemp("twins")
    simulate_campaign(CONFIG, root / "own")
    write_foreign_campaign(CONFIG, root / "foreign")
    return root


def _copy(twins, tmp_path):
    dst = tmp_path / "foreign"
    shutil.copytree(twins / "foreign", dst)
    return dst


def test_foreign_campaign_has_foreign_names_and_units(twins):
    f = twins / "foreign"
    kinds = sorted(p.suffix for p in f.iterdir() if p.stem.startswith("IF-"))
    assert kinds.count(".tdms") == kinds.count(".csv") == kinds.count(".mat") == 3
    head = (f / "logbook.csv").read_text().splitlines()[0]
    assert "velocity [km h-1]" in head and "sand [g]" in head and "frequency [Hz]" in head
    csv = next(p for p in f.iterdir() if p.suffix == ".csv" and p.stem.startswith("IF-"))
    assert csv.read_text().splitlines()[0].startswith("Time [ms],Force 1 [mV]")
    # No washfit name nor calibration in the runs themselves.
    with pytest.raises(Exception, match="group 'daq'"):
        read_run(next(p for p in f.iterdir() if p.suffix == ".tdms"))


def test_each_format_reads_as_its_twin(twins):
    layout = load_layout(twins / "foreign" / "layout.toml")
    book, files = campaign_files(twins / "foreign" / "logbook.csv", layout)
    assert len(files) == 9
    for f in files:
        ds = read_mapped(f, layout, book)
        own = next(p for p in (twins / "own").glob(f"{f.stem}.*") if p.suffix != ".json")
        ref = read_run(own)
        assert ds.attrs["reader"] == f.suffix[1:] and ds.attrs["layout_file"] == "layout.toml"
        assert list(ds.data_vars) == list(ref.data_vars)
        np.testing.assert_array_equal(ds["time"].values, ref["time"].values)
        np.testing.assert_array_equal(ds["lap"].values, ref["lap"].values)
        for var in ref.data_vars:
            scale = np.nanmax(np.abs(ref[var].values))
            np.testing.assert_allclose(ds[var].values, ref[var].values, rtol=0, atol=1e-12 * scale)
        for key in (
            "velocity",
            "plowed_mass",
            "track_length",
            "plow_width",
            "plow_angle",
            "telemeter_front_offset",
            "telemeter_rear_offset",
            "excitation_amplitude",
            "sample_rate",
            "scene",
            "run_id",
            "campaign",
        ):
            assert ds.attrs[key] == ref.attrs[key], key  # km/h, g, cm, mm: exact decimals
        assert ds.attrs["excitation_wavenumber"] == pytest.approx(
            ref.attrs["excitation_wavenumber"], rel=1e-15
        )


def _numbers(doc, prefix=""):
    # Every number of a JSON document, by its path.
    if isinstance(doc, dict):
        out = {}
        for k, v in doc.items():
            out.update(_numbers(v, f"{prefix}/{k}"))
        return out
    if isinstance(doc, list):
        out = {}
        for i, v in enumerate(doc):
            out.update(_numbers(v, f"{prefix}/{i}"))
        return out
    if isinstance(doc, (int, float)) and not isinstance(doc, bool):
        return {prefix: float(doc)}
    return {}


def test_foreign_campaign_gives_the_constants_of_its_twin(twins, tmp_path):
    own = analyze_campaign(twins / "own", tmp_path / "own", tier="fast", report=False)
    foreign = analyze_campaign(
        twins / "foreign" / "logbook.csv",
        tmp_path / "foreign",
        tier="fast",
        report=False,
        layout=twins / "foreign" / "layout.toml",
    )
    assert foreign.summary.counts["ok"] == own.summary.counts["ok"] == 9
    for name in ("constants.json", "stability.json"):
        a = _numbers(json.loads((tmp_path / "foreign" / name).read_text()))
        b = _numbers(json.loads((tmp_path / "own" / name).read_text()))
        assert a.keys() == b.keys()
        assert len(a) > 10
        for key in a:
            # Equal but for float rounding (the twins differ by ~1e-13 in the signals; a
            # finite-difference stderr such as k_star_stderr amplifies that to ~1e-9).
            assert a[key] == pytest.approx(b[key], rel=1e-7, abs=1e-12), (name, key)
    est = json.loads((tmp_path / "foreign" / "constants.json").read_text())
    assert est["B0"]["unit"] == "kg m-1 s-1" and est["B0"]["value"] > 0
    # The layout and the logbook are inputs of every run: the runs are keyed by them.
    summary = json.loads((tmp_path / "foreign" / "summary.json").read_text())
    assert "layout.toml" not in summary.get("ignored_files", [])


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def _line(path, needle):
    return next(i for i, s in enumerate(path.read_text().splitlines(), 1) if needle in s)


def test_missing_channel_names_file_line_and_key(twins, tmp_path):
    f = _copy(twins, tmp_path)
    _edit(f / "layout.toml", 'tdms = "Untitled/Force 1"', 'tdms = "Untitled/Force 9"')
    line = _line(f / "layout.toml", "Untitled/Force 9")
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".tdms")
    with pytest.raises(RunSchemaError) as err:
        read_mapped(run, layout, book)
    msg = str(err.value)
    assert run.name in msg and f"layout.toml line {line} [channels.force_a.tdms]" in msg
    assert "no such signal" in msg and "'Untitled/Force 1'" in msg  # what the file has


def test_wrong_unit_in_layout_names_line_and_key(twins, tmp_path):
    f = _copy(twins, tmp_path)
    text = (f / "layout.toml").read_text()
    start = text.index("[channels.force_a]")
    i = text.index('unit = "N"', start)
    (f / "layout.toml").write_text(text[:i] + 'unit = "mm"' + text[i + len('unit = "N"') :])
    line = _line(f / "layout.toml", 'unit = "mm"')
    with pytest.raises(LayoutError) as err:
        load_layout(f / "layout.toml")
    msg = str(err.value)
    assert f"line {line} [channels.force_a.unit]" in msg and "'mm'" in msg and "'N'" in msg


def test_raw_unit_contradicting_the_file_is_refused(twins, tmp_path):
    f = _copy(twins, tmp_path)
    text = (f / "layout.toml").read_text()
    start = text.index("[channels.force_b]")
    i = text.index('raw_unit = "mV"', start)
    (f / "layout.toml").write_text(text[:i] + 'raw_unit = "V"' + text[i + len('raw_unit = "mV"') :])
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".tdms")  # declares mV
    with pytest.raises(RunSchemaError, match=r"declares signal 'Untitled/Force 2' in 'mV'.*'V'"):
        read_mapped(run, layout, book)


def test_logbook_unit_of_the_wrong_dimension_names_the_column(twins, tmp_path):
    f = _copy(twins, tmp_path)
    _edit(f / "logbook.csv", "velocity [km h-1]", "velocity [g]")
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".mat")
    with pytest.raises(
        RunSchemaError, match=r"logbook.csv column 'velocity': 'g' is kg, not m s-1"
    ):
        read_mapped(run, layout, book)


def test_needed_condition_missing_names_line_and_column(twins, tmp_path):
    f = _copy(twins, tmp_path)
    lines = (f / "logbook.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[3] = ""  # sand [g] of the run on line 4
    lines[3] = ",".join(cells)
    (f / "logbook.csv").write_text("\n".join(lines) + "\n")
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    with pytest.raises(RunSchemaError, match=r"'plowed_mass'.*logbook.csv line 4 column 'sand'"):
        read_mapped(f / cells[0], layout, book)


def test_logbook_and_folder_mismatches_all_listed(twins, tmp_path):
    f = _copy(twins, tmp_path)
    lines = (f / "logbook.csv").read_text().splitlines()
    gone = lines[1].split(",")[0]
    (f / gone).rename(tmp_path / gone)  # row without its file (line 2)
    lines.append(lines[2])  # two rows for one file (line 11 repeats line 3)
    orphan = lines.pop(5).split(",")[0]  # a file without its row
    (f / "logbook.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(LayoutError) as err:
        campaign_files(f / "logbook.csv", f / "layout.toml")
    msg = str(err.value)
    assert f"line 2: no such file {gone!r}" in msg
    assert "line 10" in msg and "already has a row (line 3)" in msg
    assert f"{orphan}: a run file without its row in logbook logbook.csv" in msg
    # analyze refuses the campaign before reading any run: nothing half-read, nothing written.
    with pytest.raises(CampaignError, match="3 problem"):
        analyze_campaign(f / "logbook.csv", tmp_path / "out", layout=f / "layout.toml")
    assert not (tmp_path / "out").exists()


def test_layout_errors_name_lines(tmp_path):
    p = tmp_path / "layout.toml"
    p.write_text(
        "[channels.force_z]\ntdms = 'a/b'\nraw_unit = 'mV'\nunit = 'N'\nslope = 1.0\n\n"
        "[properties]\nvelocity = { logbook = 'v', constant = 1.0 }\n"
        "[rig]\ntrack_length = { value = 5, unit = 'kg' }\n"
    )
    with pytest.raises(LayoutError) as err:
        load_layout(p)
    msg = str(err.value)
    assert "line 1 [channels.force_z]" in msg and "force_a" in msg
    assert "line 8 [properties.velocity]" in msg and "found constant, logbook" in msg
    assert "line 10 [rig.track_length]" in msg and "'kg'" in msg
    p.write_text("[channels\n")
    with pytest.raises(LayoutError, match="not valid TOML.*line 1"):
        load_layout(p)


def test_velocity_in_the_wrong_unit_contradicts_the_lap_pulses(twins, tmp_path):
    # km/h values under a header that says m/s: every value is in range, the laps are not.
    f = _copy(twins, tmp_path)
    _edit(f / "logbook.csv", "velocity [km h-1]", "velocity [m s-1]")
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".csv" and p.stem.startswith("IF"))
    with pytest.raises(RunSchemaError) as err:
        read_mapped(run, layout, book)
    msg = str(err.value)
    assert "lap pulses" in msg and "x 3.6 or 1/3.6: a unit slip? km h-1" in msg
    assert "[properties.velocity]" in msg


def test_cli_with_layout_and_logbook(twins, tmp_path, capsys):
    from washfit.cli import main

    f = twins / "foreign"
    assert main(["validate", str(f / "logbook.csv"), "--layout", str(f / "layout.toml")]) == 0
    assert "9 of 9 run(s) valid" in capsys.readouterr().out
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".mat")
    args = ["inspect", str(run), "--layout", str(f / "layout.toml")]
    assert main(args) == 1  # the conditions are in the logbook
    assert "give the logbook" in capsys.readouterr().err
    assert main(args + ["--logbook", str(f / "logbook.csv")]) == 0
    out = capsys.readouterr().out
    assert "plowed_mass" in out and "logbook_line" in out
    conv = ["convert", str(f / "logbook.csv"), "--layout", str(f / "layout.toml")]
    assert main(conv + ["--out", str(tmp_path / "nc"), "--quiet"]) == 0
    ds = read_run(tmp_path / "nc" / f"{run.stem}.nc")
    assert ds.attrs["layout_file"] == "layout.toml" and ds.attrs["raw_reader"] == "mat"
    # analyze: a logbook without --layout, a folder with --layout: usage errors.
    assert main(["analyze", str(f / "logbook.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "--layout" in capsys.readouterr().err
    assert (
        main(["analyze", str(f), "--layout", str(f / "layout.toml"), "--out", str(tmp_path / "o")])
        == 2
    )
    assert "give the logbook" in capsys.readouterr().err


def test_pattern_matching_two_signals_is_refused(twins, tmp_path):
    f = _copy(twins, tmp_path)
    _edit(
        f / "layout.toml", 'tdms = "Untitled/Force 1"', 'tdms = { pattern = "Untitled/Force .*" }'
    )
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".tdms")
    with pytest.raises(RunSchemaError, match=r"matches 2 signals.*'Untitled/Force 2'"):
        read_mapped(run, layout, book)


def test_missing_time_column_names_its_line(twins, tmp_path):
    f = _copy(twins, tmp_path)
    _edit(f / "layout.toml", 'csv = "Time"', 'csv = "Zeit"')
    line = _line(f / "layout.toml", 'csv = "Zeit"')
    layout = load_layout(f / "layout.toml")
    book = load_logbook(f / "logbook.csv", layout)
    run = next(p for p in sorted(f.iterdir()) if p.suffix == ".csv" and p.stem.startswith("IF"))
    with pytest.raises(RunSchemaError) as err:
        read_mapped(run, layout, book)
    assert f"time: layout layout.toml line {line} [time.csv] = 'Zeit': no such signal" in str(
        err.value
    )
