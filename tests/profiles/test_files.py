"""washfit.profiles: reading the labs' scan files, their units and geometry, and their lap names.

Every file is written to tmp_path by the test or by washfit's scan simulator (no fixtures
committed); adversarial files are the ones the issue lists: wrong units, duplicate laps, derived
files, gaps, shuffled rows, no header, decimal comma, a ragged line.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from washfit.core.errors import RunFormatError
from washfit.profiles import naming
from washfit.profiles.geometry import to_scan
from washfit.profiles.reader import read_table
from washfit.simulate.scans import LAYOUTS, ScanSeriesSpec, format_scan, scan_heights

L = 4.46


def _scan(n=4000, mode=11, amp=1e-3, seed=0):
    spec = ScanSeriesSpec(n_points=n, mode=mode, amplitude0=amp, sigma=0.0, track_length=L)
    return scan_heights(spec, 0, np.random.default_rng(seed))


# ----------------------------------------------------------------------------- reader


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_every_layout_reads_back_in_metres(tmp_path, layout):
    x, h = _scan()
    f = tmp_path / "Vuelta5.txt"
    f.write_text(format_scan(x, h, layout), encoding="utf-8")
    lay = LAYOUTS[layout]
    t = read_table(f)
    units = (
        {}
        if lay["header"] and "centred" not in lay["header"]
        else {"position_unit": lay["pu"], "height_unit": lay["hu"]}
    )
    s = to_scan(t, **units)
    assert t.delimiter == {"\t": "tab", ";": "semicolon", ",": "comma"}.get(
        lay["sep"], "whitespace"
    )
    assert t.decimal == lay["dec"]
    assert (t.header is None) == (lay["header"] is None)
    # Written to 1 µm in position and 10 nm in height.
    np.testing.assert_allclose(s.x, x, atol=1e-6)
    np.testing.assert_allclose(s.h, h, atol=1e-8)
    assert s.track_length == pytest.approx(L, rel=1e-6)


def test_header_units_in_their_usual_spellings(tmp_path):
    for head, pu, hu in [
        ("position [m]\theight [mm]", 1.0, 1e-3),
        ("X(mm)\tZ(µm)", 1e-3, 1e-6),
        ("x / mm\tz / um", 1e-3, 1e-6),
        ("x_m\th_mm", 1.0, 1e-3),
    ]:
        f = tmp_path / "s.txt"
        f.write_text(f"{head}\n0\t1\n1\t2\n")
        t = read_table(f)
        assert (t.position_header_unit, t.height_header_unit) == (pu, hu), head


def test_units_on_a_line_of_their_own_and_comments(tmp_path):
    f = tmp_path / "s.txt"
    f.write_text("# scanner export\n% operator: A\nx;z\n[mm];[um]\n0;1\n# pause\n1;2\n\n2;nan\n")
    t = read_table(f)
    assert (t.position_header_unit, t.height_header_unit) == (1e-3, 1e-6)
    np.testing.assert_array_equal(t.position, [0, 1, 2])
    assert np.isnan(t.height[2]) and t.first_data_line == 5


def test_crlf_latin1_and_empty_height_cells(tmp_path):
    f = tmp_path / "s.csv"
    f.write_bytes("pos [mm];h [µm]\r\n0,5;1,25\r\n1,5;\r\n2,5;-3\r\n".encode("cp1252"))
    t = read_table(f)
    assert t.height_header_unit == 1e-6 and t.decimal == ","
    np.testing.assert_array_equal(t.position, [0.5, 1.5, 2.5])
    assert t.height[0] == 1.25 and np.isnan(t.height[1]) and t.height[2] == -3


def test_a_ragged_line_is_refused_naming_the_line(tmp_path):
    f = tmp_path / "s.txt"
    f.write_text("x [m]\th [mm]\n0\t1\n0.1\t2\t7\n0.2\t3\n")
    with pytest.raises(RunFormatError, match=r"s.txt: line 3: 3 field\(s\) where the table has 2"):
        read_table(f)
    g = tmp_path / "t.txt"
    g.write_text("0 1\n0.1 2\n0.2\n0.3 4\n")
    with pytest.raises(RunFormatError, match=r"t.txt: line 3: 1 field\(s\) where the table has 2"):
        read_table(g)


def test_a_cell_that_is_not_a_number_is_named(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("x [mm],h [mm]\n0,1\n1,oops\n")
    with pytest.raises(RunFormatError, match=r"s.csv: line 3: not a number: 'oops'"):
        read_table(f)
    g = tmp_path / "g.csv"
    g.write_text("x [mm],h [mm]\n0,1\nnan,2\n")
    with pytest.raises(
        RunFormatError, match=r"g.csv \[position\]: line 3: the position is missing"
    ):
        read_table(g)


def test_spreadsheets_binary_and_empty_files_are_refused_with_the_fix(tmp_path):
    x = tmp_path / "Vuelta5.xlsx"
    x.write_bytes(b"PK\x03\x04 not really a workbook")
    with pytest.raises(
        RunFormatError, match=r"spreadsheet \(.xlsx\) is not read: export the sheet as CSV or TXT"
    ):
        read_table(x)
    b = tmp_path / "b.dat"
    b.write_bytes(b"\x00\x01\x02" * 10)
    with pytest.raises(RunFormatError, match="binary"):
        read_table(b)
    e = tmp_path / "e.txt"
    e.write_text("position [m]\theight [mm]\n")
    with pytest.raises(RunFormatError, match="no data rows"):
        read_table(e)


def test_the_file_is_opened_read_only(tmp_path):
    x, h = _scan()
    f = tmp_path / "Vuelta5.txt"
    f.write_text(format_scan(x, h, "tab_m_mm"))
    f.chmod(0o444)
    before = (f.read_bytes(), f.stat().st_mtime_ns)
    read_table(f)
    assert (f.read_bytes(), f.stat().st_mtime_ns) == before


# ----------------------------------------------------------------------------- geometry


def _write(tmp_path, text, name="Vuelta5.txt"):
    f = tmp_path / name
    f.write_text(text)
    return read_table(f)


def test_header_mm_over_a_metre_span_names_both_figures(tmp_path):
    # The issue's case: 'X(mm)' over a 4.46-unit span.
    x, h = _scan()
    body = format_scan(x, h, dict(sep="\t", dec=".", header="X(mm)\tZ(mm)", pu=1.0, hu=1e-3))
    t = _write(tmp_path, body)
    with pytest.raises(RunFormatError) as exc:
        to_scan(t)
    msg = str(exc.value)
    assert "inferred track length 0.00446 m" in msg and "0.3-100 m" in msg
    assert "mm (header 'X(mm)')" in msg and "in m they would make a 4.46 m track" in msg
    # With the track length given, both numbers again.
    with pytest.raises(
        RunFormatError,
        match=r"positions span 0.004458.* m .*less than half of the track "
        r"length 4.46 m.*in m they would make a 4.46 m track",
    ):
        to_scan(t, track_length=L)
    # The fix the message names works.
    assert to_scan(t, position_unit="m").track_length == pytest.approx(L)


def test_track_length_tolerance_is_relative(tmp_path):
    # A scan spanning 4.461 m on a nominal 4.46 m track (0.02 % over) is accepted...
    xs = np.linspace(0.0, 4.461, 4462)
    t = _write(tmp_path, "x [m]\th [mm]\n" + "\n".join(f"{a:.6f}\t0.1" for a in xs))
    s = to_scan(t, track_length=4.46)
    assert s.track_length == 4.46 and s.x.max() < 4.46
    # ...one 1 % over is refused, naming both figures.
    with pytest.raises(
        RunFormatError,
        match=r"positions span 4.461 m .* more than the track length 4.416 m "
        r"\(tolerance 0.1%\)",
    ):
        to_scan(t, track_length=4.416)


def test_a_position_unit_named_nowhere(tmp_path):
    x, h = _scan()
    t = _write(tmp_path, format_scan(x, h, "whitespace_noheader_mm_um"))
    with pytest.raises(RunFormatError) as exc:
        to_scan(t, height_unit="um")
    msg = str(exc.value)
    assert "[position unit]" in msg and "no header" in msg and "as mm a 4.46 m track" in msg
    assert "--position-unit" in msg
    # A given track length that only millimetres fit: deduced, and flagged.
    s = to_scan(t, height_unit="um", track_length=L)
    assert s.position_unit.startswith("mm") and "position_unit_from_track_length" in s.flags
    with pytest.raises(
        RunFormatError, match=r"\[height unit\].*unit of the height column is unknown"
    ):
        to_scan(t, position_unit="mm")


def test_given_unit_overrides_the_header_and_says_so(tmp_path):
    x, h = _scan()
    t = _write(tmp_path, format_scan(x, h, "tab_m_mm"))
    s = to_scan(t, height_unit="um")
    assert "height_unit_overrides_header" in s.flags
    np.testing.assert_allclose(s.h, h * 1e-3, atol=1e-11)
    with pytest.raises(RunFormatError, match="unknown length unit 'furlong'"):
        to_scan(t, position_unit="furlong")


def test_shuffled_rows_give_the_same_scan(tmp_path):
    x, h = _scan()
    perm = np.random.default_rng(3).permutation(x.size)
    a = to_scan(_write(tmp_path, format_scan(x, h, "tab_m_mm"), "a.txt"))
    b = to_scan(_write(tmp_path, format_scan(x[perm], h[perm], "tab_m_mm"), "b.txt"))
    assert "rows_not_sorted" in b.flags and "rows_not_sorted" not in a.flags
    assert a.track_length == b.track_length
    np.testing.assert_array_equal(np.sort(a.x), np.sort(b.x))


# ----------------------------------------------------------------------------- lap names


def _touch(folder, *names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_text("x [m]\th [mm]\n0\t0\n")


def _by_file(disc):
    return {e.file: e for e in disc.entries}


def test_the_issue_folder_is_never_renumbered(tmp_path):
    d = tmp_path / "v1.5"
    _touch(
        d,
        "Vuelta5.txt",
        "Vuelta80.txt",
        "Vuelta80_filtered.txt",
        "Vuelta80_2.txt",
        "Vuelta80.xlsx",
        "notes.md",
    )
    disc = naming.discover([d])
    e = _by_file(disc)
    assert (e["Vuelta5.txt"].lap, e["Vuelta80.txt"].lap) == (5, 80)
    assert not e["Vuelta5.txt"].refused and not e["Vuelta80.txt"].refused
    assert e["Vuelta80.txt"].series == "v1.5"
    assert e["Vuelta80_2.txt"].lap is None
    assert "two candidate lap numbers in the name (80, 2)" in e["Vuelta80_2.txt"].refused
    assert "--lap-pattern" in e["Vuelta80_2.txt"].refused
    ignored = dict(disc.ignored)
    assert "derived file" in ignored["Vuelta80_filtered.txt"]
    assert "spreadsheet twin" in ignored["Vuelta80.xlsx"]
    assert "notes.md" in ignored


def test_two_files_for_one_lap_and_names_without_a_lap_are_refused(tmp_path):
    d = tmp_path / "exp"
    _touch(d, "scan_lap05.csv", "Vuelta5.txt", "profile.txt")
    e = _by_file(naming.discover([d]))
    for f in ("scan_lap05.csv", "Vuelta5.txt"):
        assert "2 files for lap 5 of series 'exp' (Vuelta5.txt, scan_lap05.csv)" in e[f].refused
    assert "no lap number in the name" in e["profile.txt"].refused


def test_a_lone_spreadsheet_is_refused_with_the_export_fix(tmp_path):
    d = tmp_path / "exp"
    _touch(d, "Vuelta5.xlsx")
    (e,) = naming.discover([d]).entries
    assert "export it as CSV or TXT" in e.refused


def test_lap_pattern_replaces_the_default(tmp_path):
    d = tmp_path / "exp"
    _touch(
        d, "2024-05-03_run7_after80.txt", "2024-05-03_run7_after5.txt", "2024-05-03_run7_raw.txt"
    )
    disc = naming.discover([d], lap_pattern=r"after(?P<lap>\d+)$")
    assert sorted(e.lap for e in disc.entries) == [5, 80]
    assert [f for f, _ in disc.ignored] == ["2024-05-03_run7_raw.txt"]
    with pytest.raises(RunFormatError, match="not a regular expression"):
        naming.discover([d], lap_pattern="after(")


def test_series_from_subfolders(tmp_path):
    _touch(tmp_path / "in" / "v0.5", "Vuelta5.txt", "Vuelta80.txt")
    _touch(tmp_path / "in" / "v1.0", "Vuelta5.txt", "Vuelta80.txt")
    disc = naming.discover([tmp_path / "in"])
    assert sorted((e.series, e.lap) for e in disc.entries) == [
        ("v0.5", 5),
        ("v0.5", 80),
        ("v1.0", 5),
        ("v1.0", 80),
    ]
    assert all(not e.refused for e in disc.entries)


def test_manifest_columns_and_others_carried(tmp_path):
    _touch(tmp_path / "raw", "a.txt", "b.txt", "c.txt", "d.txt")
    m = tmp_path / "scans.csv"
    m.write_text(
        "file,lap,series,velocity [m s-1],plow_mass [kg],height_unit,operator\n"
        "raw/a.txt,5,E1,1.5,0.25,um,ana\nraw/b.txt,80,E1,1.5,0.25,um,ana\n"
        "raw/c.txt,eighty,E2,1,0.25,,bo\nraw/missing.txt,3,E2,1,0.25,,bo\n"
    )
    assert naming.is_manifest(m) and not naming.is_manifest(tmp_path / "raw" / "a.txt")
    for disc in (naming.discover([m]), naming.discover([tmp_path])):
        e = _by_file(disc)
        assert (e["raw/a.txt"].lap, e["raw/a.txt"].series) == (5, "E1")
        assert e["raw/a.txt"].meta["velocity"] == "1.5" and e["raw/a.txt"].meta["operator"] == "ana"
        assert e["raw/a.txt"].meta["height_unit"] == "um"
        assert "line 4: lap 'eighty' is not a whole number" in e["raw/c.txt"].refused
        assert "no such file 'raw/missing.txt'" in e["raw/missing.txt"].refused
    assert dict(naming.discover([tmp_path]).ignored) == {"raw/d.txt": "not listed in the manifest"}
    bad = tmp_path / "bad.csv"
    bad.write_text("file,lap\n")
    assert naming.discover([bad]).entries == []


# ----------------------------------------------------------------------------- fuzz

_CELLS = st.one_of(
    st.sampled_from(["0", "1.5", "-2,5", "nan", "", "1e-3", "x", "[mm]", "1.2.3", "  "]),
    st.text(alphabet="0123456789.,;-e \t", max_size=6),
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    lines=st.lists(st.lists(_CELLS, min_size=1, max_size=4), min_size=0, max_size=8),
    sep=st.sampled_from(["\t", ";", ",", " "]),
)
def test_any_table_gives_a_scan_or_a_run_format_error_naming_the_file(tmp_path_factory, lines, sep):
    f = tmp_path_factory.mktemp("fz") / "Vuelta1.txt"
    f.write_text("\n".join(sep.join(cells) for cells in lines))
    try:
        t = read_table(f)
        to_scan(t, position_unit="mm", height_unit="mm")
    except RunFormatError as exc:
        assert str(f) in str(exc)
    else:
        assert t.position.size == t.height.size and np.isfinite(t.position).all()
