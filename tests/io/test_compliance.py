"""One compliance test every reader passes: schema, SI units, monotonic time, provenance, and the
analytic truth of the signals (the rig files of tests/conftest.py) recovered in the plow tip's
frame."""

import json

import numpy as np
import pytest

from washfit.io import read_run, sha256, write_run
from washfit.records import schema

SI = {
    "lift": "N",
    "force_a": "N",
    "force_b": "N",
    "plow_height": "m",
    "angle": "rad",
    "bed_ahead": "m",
    "bed_behind": "m",
}


def _make(rig_file, tmp_path, reader, scene):
    if reader == "tdms":
        return rig_file(f"{scene}.tdms", scene), None
    if reader == "csv":
        return rig_file(f"{scene}.csv", scene), None
    if reader == "mat":
        return rig_file(f"{scene}.mat", scene), None
    raw = rig_file(f"{scene}.tdms", scene)
    return write_run(read_run(raw), tmp_path / "nc" / f"{scene}.nc"), raw


@pytest.mark.parametrize("reader", ["tdms", "csv", "netcdf", "mat"])
def test_reader_compliance(rig_file, rigfiles, tmp_path, reader, rig_scene):
    scene = rig_scene
    path, raw = _make(rig_file, tmp_path, reader, scene)
    ds = read_run(path)

    # Schema.
    assert schema.dataset_problems(ds) == []
    for var in schema.scene_variables(scene):
        assert var in ds.data_vars

    # SI units, float64, on dim time.
    for var, unit in SI.items():
        if var in ds:
            assert ds[var].attrs["units"] == unit
            assert ds[var].dtype == np.float64 and ds[var].dims == ("time",)
    assert ds["time"].attrs["units"] == "s" and ds["x"].attrs["units"] == "m"
    assert ds["lap"].dtype == np.int32

    # Monotonic, uniform time at the file's rate.
    t = ds["time"].values
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-9)
    assert ds.attrs["sample_rate"] == 1000.0
    # Every reader puts the same run on the same time grid.
    np.testing.assert_allclose(t, np.arange(t.size) * 1e-3, rtol=0, atol=1e-12)

    # Provenance.
    assert ds.attrs["reader"] == reader
    assert ds.attrs["source_file"] == path.name
    assert ds.attrs["source_sha256"] == sha256(path)
    assert ds.attrs["washfit_version"]
    if raw is not None:
        assert ds.attrs["raw_source_sha256"] == sha256(raw) and ds.attrs["raw_reader"] == "tdms"
    cal = json.loads(ds.attrs["calibrations"])
    assert cal["telemeter_rear"]["error_level"] == 10.0
    assert cal["telemeter_rear"]["slope"] == 0.01

    # Run properties carried as attrs.
    props = rigfiles.default_properties(scene)
    for key, value in props.items():
        assert ds.attrs[key] == value

    # The signals: analytic truth in the plow tip's frame.
    truth = rigfiles.make_run(scene)["truth"]
    np.testing.assert_allclose(ds["x"].values, truth["x"], atol=1e-9)
    np.testing.assert_array_equal(ds["lap"].values, truth["lap"])
    tol = 1e-9 if reader == "csv" else 1e-12  # CSV holds 12 significant digits
    for var in ("lift", "plow_height", "angle"):
        if var in ds:
            scale = max(1.0, np.abs(truth[var]).max())
            np.testing.assert_allclose(ds[var].values, truth[var], atol=tol * scale * 10)
    if "lift" in ds:
        np.testing.assert_allclose(ds["lift"], ds["force_a"] + ds["force_b"], rtol=1e-12)
    for var in ("bed_ahead", "bed_behind"):
        got = ds[var].values
        ok = np.isfinite(got)
        assert ok.sum() > 0.8 * got.size
        diff = got[ok] - truth[var][ok]
        # The mean of the raw record is removed: equal up to a constant.
        amp = max(np.abs(truth[var]).max(), 1e-3)
        assert np.abs(diff - diff.mean()).max() < 1e-6 * amp
