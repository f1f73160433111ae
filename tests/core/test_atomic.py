"""washfit.core.atomic: a failed write leaves the previous file intact and no temporary file
behind."""

import json

import pytest
import xarray as xr

from washfit.core import atomic
from washfit.io import read_run, write_run


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_failed_json_write_keeps_the_previous_file(tmp_path):
    path = tmp_path / "constants.json"
    atomic.write_json(path, {"B0": 560.0})
    with pytest.raises(TypeError):
        atomic.write_json(path, {"B0": object()})
    assert json.loads(path.read_text()) == {"B0": 560.0}
    assert _leftovers(tmp_path) == []


def test_exception_inside_atomic_path_keeps_the_previous_file(tmp_path):
    path = tmp_path / "report.html"
    atomic.write_text(path, "old report")
    with pytest.raises(RuntimeError, match="producer died"), atomic.atomic_path(path) as tmp:
        tmp.write_text("half a new rep")
        raise RuntimeError("producer died")
    assert path.read_text() == "old report"
    assert _leftovers(tmp_path) == []


def test_success_replaces_and_nan_becomes_null(tmp_path):
    path = tmp_path / "x.json"
    atomic.write_json(path, {"a": float("nan")})
    atomic.write_json(path, {"a": 1})
    assert json.loads(path.read_text()) == {"a": 1}
    atomic.write_json(path, {"a": float("nan")})
    assert json.loads(path.read_text()) == {"a": None}


def test_failed_netcdf_write_keeps_the_previous_run(rig_file, tmp_path, monkeypatch):
    raw = rig_file("r.tdms")
    ds = read_run(raw)
    out = tmp_path / "out"
    path = write_run(ds, out / "r.nc")
    before = path.read_bytes()

    def broken(self, target, *args, **kwargs):
        # Write part of a file, then fail, as a full disk would.
        with open(target, "wb") as fh:
            fh.write(b"\x89HDF\r\n\x1a\n partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    changed = ds.copy()
    changed.attrs["operator"] = "someone else"
    with pytest.raises(OSError, match="No space left"):
        write_run(changed, path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert _leftovers(out) == []
    assert "operator" not in read_run(path).attrs


def test_write_into_a_missing_folder_creates_it(tmp_path):
    path = tmp_path / "a" / "b" / "c.txt"
    atomic.write_bytes(path, b"x")
    assert path.read_bytes() == b"x"


def test_written_files_get_the_umask_mode_not_mkstemps_0600(tmp_path):
    # A fresh process, so that the umask washfit reads at import is the one set here.
    import subprocess
    import sys

    target = tmp_path / "shared.json"
    code = (
        "import os; os.umask(0o027); from washfit.core.atomic import write_json; "
        f"write_json({str(target)!r}, {{'a': 1}})"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert oct(target.stat().st_mode & 0o777) == oct(0o640)


def test_only_durable_writes_fsync(tmp_path, monkeypatch):
    import os

    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    atomic.write_json(tmp_path / "a.json", {"a": 1})
    assert len(synced) == 2  # the file and its folder
    atomic.write_json(tmp_path / "b.json", {"b": 1}, durable=False)
    assert len(synced) == 2
    assert json.loads((tmp_path / "b.json").read_text()) == {"b": 1}


def test_a_cache_entry_left_empty_or_cut_is_recomputed_not_trusted(tmp_path):
    from washfit.campaign.cache import RunCache

    cache = RunCache(tmp_path)
    key = "0" * 64  # an entry must have a cache key's and a result's form (cache.schema.json)
    result = {
        "row": {"H_re": 1.5},
        "status": "ok",
        "reason": "",
        "run_id": "r",
        "scene": "imposed_flat",
        "elapsed": {"read": 0.0, "analyze": 0.0},
        "cacheable": True,
    }
    cache.put(key, result)
    assert cache.get(key) == result
    entry = cache.folder / f"{key}.json"
    text = entry.read_text()
    for damaged in ("", text[: len(text) // 2]):  # what a power cut may leave of an unsynced file
        entry.write_text(damaged)
        assert cache.get(key) is None
