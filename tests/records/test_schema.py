"""The data schema: loaded from data_schema/, every problem listed, valid again after netCDF."""

import json

import numpy as np
import pytest
import xarray as xr

from washfit.cli import main
from washfit.core import glossary
from washfit.core.errors import SchemaError
from washfit.io import read_run, write_run
from washfit.records import schema


@pytest.fixture
def ds(rig_file):
    return read_run(rig_file("r.tdms", "imposed_flat", operator="ada", settings_version=3))


def test_schema_files_are_the_source(rigfiles):
    import washfit

    assert (
        schema.SCHEMA_DIR == __import__("pathlib").Path(washfit.__file__).parents[1] / "data_schema"
    )
    props = schema.load_schema("run_properties")
    assert set(props["properties"]["scene"]["enum"]) == set(rigfiles.SCENES)
    assert (schema.SCHEMA_DIR / "README.md").read_text().count("jsonschema") >= 2


def test_units_agree_with_the_glossary():
    for name in ("lift", "plow_height", "bed_ahead", "bed_behind"):
        assert schema.variable_spec(name)["units"] == glossary.symbol(name).unit
    props = schema.load_schema("run_properties")["properties"]
    for name in ("velocity", "plowed_mass", "plow_mass"):
        assert props[name]["x-unit"] == glossary.symbol(name).unit


def test_netcdf_round_trip_is_identical_and_valid(rig_file, tmp_path, rig_scene):
    scene = rig_scene
    raw = rig_file(f"{scene}.csv", scene, operator="ada", fixture={"nested": [1, 2]})
    ds = read_run(raw)
    assert json.loads(ds.attrs["fixture"]) == {"nested": [1, 2]}  # structures as JSON strings
    path = write_run(ds, tmp_path / "out" / f"{scene}.nc")
    back = xr.open_dataset(path, decode_times=False).load()
    assert schema.dataset_problems(back) == []
    xr.testing.assert_identical(back.drop_attrs(), ds.drop_attrs())
    for key, value in ds.attrs.items():
        assert back.attrs[key] == value, key
    again = read_run(path)
    assert schema.dataset_problems(again) == []
    assert again.attrs["reader"] == "netcdf" and again.attrs["raw_reader"] == "csv"
    # A second round trip changes nothing but the provenance of the file read.
    path2 = write_run(again, tmp_path / "out2" / f"{scene}.nc")
    third = read_run(path2)
    xr.testing.assert_identical(third.drop_attrs(), ds.drop_attrs())
    assert third.attrs["raw_source_file"] == f"{scene}.csv"


def test_every_dataset_problem_is_listed(ds):
    bad = ds.copy()
    bad["lift"].attrs["units"] = "kN"
    bad = bad.drop_vars("bed_behind")
    bad["x"] = bad["x"] + 10.0
    bad.attrs["velocity"] = -1.0
    bad.attrs["qc_flags"] = "not json"
    bad.attrs["created"] = "yesterday"
    del bad.attrs["source_sha256"]
    t = bad["time"].values.copy()
    t[5] = t[4]
    bad = bad.assign_coords(time=("time", t, bad["time"].attrs))
    problems = schema.dataset_problems(bad)
    text = "\n".join(problems)
    assert "variable 'lift' attr 'units': expected 'N', found 'kN'" in text
    assert (
        "variable 'bed_behind': expected present (needed by scene 'imposed_flat'), found missing"
        in text
    )
    assert "coordinate 'x': expected 0 <= x < track_length = 5.0 [m]" in text
    assert "attr 'velocity': expected > 0 [m s-1], found -1.0" in text
    assert "attr 'qc_flags': expected a JSON list string, found unparsable text" in text
    assert "attr 'created': expected an ISO 8601 time, found 'yesterday'" in text
    assert "attr 'source_sha256': expected present, found missing" in text
    assert "coordinate 'time': expected strictly increasing" in text
    assert len(problems) == 8, problems
    with pytest.raises(SchemaError) as info:
        schema.check_dataset(bad, source="mine")
    assert info.value.problems == problems


def test_attrs_must_be_netcdf_types(ds):
    bad = ds.copy()
    bad.attrs["laps_seen"] = [1, 2, 3]
    bad.attrs["ok"] = True
    problems = schema.dataset_problems(bad)
    assert any("attr 'laps_seen': expected a string or number" in p for p in problems)
    assert any("attr 'ok': expected a string or number, found True" in p for p in problems)


def test_dtype_and_dims_are_checked(ds):
    bad = ds.copy()
    bad["lift"] = bad["lift"].astype(np.float32)
    bad["lap"] = bad["lap"].astype(np.int64)
    text = "\n".join(schema.dataset_problems(bad))
    assert "variable 'lift' dtype: expected 'float64', found 'float32'" in text
    assert "coordinate 'lap' dtype: expected 'int32', found 'int64'" in text


def test_write_run_refuses_an_invalid_dataset(ds, tmp_path):
    bad = ds.copy()
    bad["plow_height"].attrs["units"] = "mm"
    with pytest.raises(SchemaError, match="variable 'plow_height' attr 'units'"):
        write_run(bad, tmp_path / "bad.nc")
    assert not (tmp_path / "bad.nc").exists()
    assert list(tmp_path.glob(".bad.nc*")) == []


def test_validate_cli_lists_every_problem(rig_file, tmp_path, capsys):
    good = rig_file("good.tdms")
    bad = rig_file("bad.csv", velocity=0.0, track_length=-5.0, drop_properties=("campaign",))
    assert main(["validate", str(good)]) == 0
    assert main(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert "good.tdms: ok" in out
    assert "bad.csv: INVALID, 3 problem(s)" in out
    assert "property 'velocity': expected > 0 [m s-1], found 0" in out
    assert "property 'track_length': expected > 0 [m], found -5.0" in out
    assert "property 'campaign': expected present, found missing" in out
    assert main(["validate", str(tmp_path)]) == 1


def test_inspect_and_convert_cli(rig_file, tmp_path, capsys):
    raw = rig_file("r.tdms", dropouts=[("telemeter_rear", 0.5, 0.55)])
    assert main(["inspect", str(raw)]) == 0
    out = capsys.readouterr().out
    assert "scene imposed_flat" in out and "2000 at 1000 Hz = 2 s" in out
    assert (
        "masked_telemeter_rear" in out
        and "missing samples: 50 at the telemeters' error level" in out
    )
    assert "velocity" in out and "bed_behind" in out
    assert main(["convert", str(raw), "--out", str(tmp_path / "nc")]) == 0
    ds = read_run(tmp_path / "nc" / "r.nc")
    assert ds.attrs["raw_source_file"] == "r.tdms"
    assert main(["convert", str(tmp_path / "missing.tdms"), "--out", str(tmp_path / "nc")]) == 1


def test_the_scenes_own_validator_finds_what_the_whole_schema_finds(rig_file, rigfiles, rig_scene):
    scene = rig_scene
    # Properties and datasets are checked against their scene's if/then only (issue 18): every
    # other scene's `if` fails, so the errors must be those of the whole schema.
    props = rigfiles.default_properties(scene)
    broken = [
        props,
        {**props, "velocity": -1.0},
        {k: v for k, v in props.items() if k != "plow_mass"},
        {**props, "excitation_wavenumber": "x", "track_length": 0},
    ]
    for p in broken:

        def errors(validator, p=p):
            return [
                (list(e.absolute_path), e.validator, e.message, "then" in e.schema_path)
                for e in schema._sorted_errors(validator.iter_errors(p))
            ]

        assert errors(schema._live_validator("run_properties", scene)) == errors(
            schema._live_validator("run_properties")
        )
    run = read_run(rig_file("r.tdms", scene))
    doc = schema.describe(run.drop_vars(list(run.data_vars)[:1]))
    whole = list(schema._live_validator("run_dataset").iter_errors(doc))
    own = list(schema._live_validator("run_dataset", scene).iter_errors(doc))
    assert [(e.message, "then" in e.schema_path) for e in schema._sorted_errors(own)] == [
        (e.message, "then" in e.schema_path) for e in schema._sorted_errors(whole)
    ]
    assert whole  # the dropped variable is reported


def test_channel_header_problems_memo_tells_equal_values_of_other_types_apart():
    # The memo of checked headers is keyed on type and repr: 1, 1.0 and True (equal and of one
    # hash in Python) and 0.0 / -0.0 each get their own problems, as a fresh check gives them.
    base = {
        "calibration_offset": 0.0,
        "physical_unit": "Newtons",
        "wf_increment": 1e-3,
        "wf_start_offset": 0.0,
    }
    slopes = [1.0, 1, True, 0.0, -0.0, 0, False]
    fresh = []
    for slope in slopes:
        schema._HEADER_PROBLEMS.clear()
        fresh.append(
            schema.channel_header_problems("force_a", {**base, "calibration_slope": slope})
        )
    assert fresh[0] == fresh[1] == [] and fresh[2] and fresh[3] and fresh[2] != fresh[3]
    schema._HEADER_PROBLEMS.clear()
    for _ in range(2):  # the second pass from the memo
        got = [
            schema.channel_header_problems("force_a", {**base, "calibration_slope": s})
            for s in slopes
        ]
        assert got == fresh
    assert len(schema._HEADER_PROBLEMS) == len(slopes)
