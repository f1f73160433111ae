"""Campaign folders: which files are runs, and reading them leaves the folder byte-for-byte
unchanged."""

import hashlib
import os
from pathlib import Path

import pytest

from washfit.core.errors import RunFormatError, WashfitError
from washfit.io import list_runs, read_campaign, read_run, run_files, sha256, write_run


def _snapshot(folder):
    """Every entry under folder (files, folders) with its bytes' sha256, size and mtime."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = os.path.join(root, name)
            st = os.stat(p)
            digest = hashlib.sha256(Path(p).read_bytes()).hexdigest() if os.path.isfile(p) else None
            out[os.path.relpath(p, folder)] = (digest, st.st_size, st.st_mtime_ns, st.st_mode)
    return out


@pytest.fixture
def campaign(rigfiles, tmp_path):
    folder = tmp_path / "campaign"
    folder.mkdir()
    rigfiles.write_tdms_run(folder / "a_imposed.tdms", "imposed_flat")
    rigfiles.write_csv_run(folder / "b_rippled.csv", "rippled_horizontal")
    rigfiles.write_tdms_run(folder / "c_growth.tdms", "free_growth", duration=1.0)
    rigfiles.write_csv_run(folder / "d_nosidecar.csv", "imposed_flat", sidecar=False)
    (folder / "e_broken.tdms").write_bytes(b"TDSm" + bytes(40))
    (folder / "truth.json").write_text("{}")
    (folder / "notes.txt").write_text("lab notes")
    (folder / ".hidden.tdms").write_bytes(b"")
    (folder / "sub").mkdir()
    rigfiles.write_tdms_run(folder / "sub" / "nested.tdms", "imposed_flat")
    write_run(read_run(folder / "a_imposed.tdms"), folder / "f_converted.nc")
    return folder


def test_list_runs(campaign):
    names = [p.name for p in list_runs(campaign)]
    assert names == [
        "a_imposed.tdms",
        "b_rippled.csv",
        "c_growth.tdms",
        "d_nosidecar.csv",
        "e_broken.tdms",
        "f_converted.nc",
    ]
    assert [p.name for p in run_files(campaign / "b_rippled.csv")] == [
        "b_rippled.csv",
        "b_rippled.json",
    ]
    with pytest.raises(RunFormatError, match="not a folder"):
        list_runs(campaign / "a_imposed.tdms")


def test_read_campaign_leaves_the_folder_unchanged(campaign):
    before = _snapshot(campaign)
    results = read_campaign(campaign)
    after = _snapshot(campaign)
    assert after == before  # same entries, same bytes, same mtimes: nothing written, nothing new

    by_name = {p.name: r for p, r in results}
    assert by_name["a_imposed.tdms"].attrs["scene"] == "imposed_flat"
    assert by_name["b_rippled.csv"].attrs["reader"] == "csv"
    assert by_name["c_growth.tdms"].attrs["scene"] == "free_growth"
    assert by_name["f_converted.nc"].attrs["raw_source_file"] == "a_imposed.tdms"
    # The bad runs are reported, not raised.
    assert isinstance(by_name["d_nosidecar.csv"], RunFormatError)
    assert "no JSON sidecar" in str(by_name["d_nosidecar.csv"])
    assert isinstance(by_name["e_broken.tdms"], WashfitError)
    assert "e_broken.tdms" in str(by_name["e_broken.tdms"])
    # Provenance: the hash of the file as it is on disk.
    assert by_name["a_imposed.tdms"].attrs["source_sha256"] == sha256(campaign / "a_imposed.tdms")


def test_raw_files_are_opened_read_only(campaign, monkeypatch):
    # Every open() of a file in the campaign is a read; nothing else opens them (npTDMS and
    # netCDF4 parse bytes washfit read itself).
    import builtins

    real_open = builtins.open
    opened = []

    def spy(file, mode="r", *args, **kwargs):
        if str(campaign) in str(file):
            opened.append((str(file), mode))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", spy)
    results = read_campaign(campaign)
    monkeypatch.undo()
    assert sum(not isinstance(r, Exception) for _, r in results) == 4
    assert opened, "the spy saw no open()"
    assert all(set(mode) <= {"r", "b", "t"} for _, mode in opened), opened
    names = {os.path.basename(f) for f, _ in opened}
    assert {"a_imposed.tdms", "b_rippled.csv", "b_rippled.json", "f_converted.nc"} <= names


def test_a_stale_tdms_index_next_to_the_file_is_ignored(rig_file, tmp_path):
    # npTDMS given a path would read RUN.tdms_index for the metadata; washfit parses the data file
    # itself, so a stale or foreign index can neither mislead nor be (re)written.
    path = rig_file("r.tdms")
    other = rig_file("other.tdms", duration=0.5)
    index = tmp_path / "r.tdms_index"
    index.write_bytes(b"TDSh" + other.read_bytes()[4:200])
    before = _snapshot(tmp_path)
    ds = read_run(path)
    assert ds.sizes["time"] == 2000
    assert _snapshot(tmp_path) == before


def test_excel_style_csv(rig_file):
    # A UTF-8 byte-order mark and CRLF line ends, as spreadsheet exports write them.
    path = rig_file("r.csv")
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes().replace(b"\n", b"\r\n"))
    ds = read_run(path)
    assert ds.sizes["time"] == 2000 and "lift" in ds


def test_analyze_one_hashes_each_input_as_a_fresh_sha256_does(rigfiles, tmp_path, monkeypatch):
    # A worker's inputs come from the sha256 of the bytes its reader parsed (no second read, and
    # a file changed on disk after the read does not change them): a TDMS run's, a CSV run's
    # with its sidecar, and a file the reader refuses. Each must be the files' sha256.
    from washfit.campaign import runner

    folder = tmp_path / "campaign"
    folder.mkdir()
    tdms = rigfiles.write_tdms_run(folder / "a.tdms", "imposed_flat")
    csv = rigfiles.write_csv_run(folder / "b.csv", "imposed_flat")
    bad = folder / "c.tdms"
    bad.write_bytes(b"TDSm" + bytes(40))
    disk = []
    monkeypatch.setattr(
        runner,
        "_hash_inputs",
        lambda p, c: (
            disk.append(p.name)
            or {f.relative_to(c).as_posix(): sha256(f) for f in map(Path, run_files(p))}
        ),
    )
    for path in (tdms, csv, bad):
        got = runner.analyze_one(str(path), str(folder), "fast", hash_inputs=True)["inputs"]
        assert got == {Path(f).name: sha256(f) for f in run_files(path)}
    assert disk == []
    assert runner.analyze_one(str(tdms), str(folder), "fast")["row"]["status"] in ("ok", "warn")
