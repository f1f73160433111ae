"""Bad input gets a clear error naming the file and the field; odd but valid input is carried
along."""

import json

import numpy as np
import pytest

from washfit.core.errors import RunFormatError, RunSchemaError, SchemaError
from washfit.io import read_run


def _problems(exc_info):
    return exc_info.value.problems


# --- not a run file -----------------------------------------------------------------------------


def test_random_bytes_are_not_tdms(tmp_path):
    path = tmp_path / "noise.tdms"
    path.write_bytes(np.random.default_rng(1).bytes(4096))
    with pytest.raises(RunFormatError, match="is not a TDMS file") as info:
        read_run(path)
    assert str(path) in str(info.value)


def test_git_lfs_pointer_is_named(tmp_path):
    path = tmp_path / "run.tdms"
    path.write_text(
        "version https://git-lfs.github.com/spec/v1\noid sha256:" + "0" * 64 + "\nsize 123456\n"
    )
    with pytest.raises(RunFormatError, match="Git LFS pointer.*git lfs pull"):
        read_run(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.tdms"
    path.write_bytes(b"")
    with pytest.raises(RunFormatError, match="empty"):
        read_run(path)


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(RunFormatError, match="no such file"):
        read_run(tmp_path / "nope.tdms")
    odd = tmp_path / "notes.txt"
    odd.write_text("hello")
    with pytest.raises(RunFormatError, match="not a run file"):
        read_run(odd)


def test_netcdf_suffix_with_other_content(tmp_path):
    path = tmp_path / "x.nc"
    path.write_text("not netcdf")
    with pytest.raises(RunFormatError, match="is not a netCDF file"):
        read_run(path)


def test_tdms_without_daq_group(tmp_path):
    from nptdms import ChannelObject, RootObject, TdmsWriter

    path = tmp_path / "other.tdms"
    with TdmsWriter(str(path)) as w:
        w.write_segment(
            [
                RootObject(properties={"scene": "imposed_flat"}),
                ChannelObject("acq", "force_a", np.zeros(10)),
            ]
        )
    with pytest.raises(RunFormatError, match="group 'daq'.*'acq'") as info:
        read_run(path)
    assert info.value.field == "daq"


# --- CSV specifics ------------------------------------------------------------------------------


def test_csv_without_sidecar(rig_file):
    path = rig_file("lonely.csv", sidecar=False)
    with pytest.raises(RunFormatError, match="no JSON sidecar.*lonely.json") as info:
        read_run(path)
    assert info.value.field == "sidecar"


def test_csv_non_monotonic_time(rig_file):
    path = rig_file("r.csv")
    lines = path.read_text().splitlines()
    lines[101], lines[102] = lines[102], lines[101]  # data rows 101 and 102 swapped
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        RunFormatError,
        match="strictly increasing time, found t = 0.1 s at data row 102 after t = 0.101 s",
    ) as info:
        read_run(path)
    assert info.value.field == "time"


def test_csv_gap_in_time(rig_file):
    path = rig_file("r.csv")
    lines = path.read_text().splitlines()
    del lines[500:700]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunFormatError, match="uniform sampling"):
        read_run(path)


def test_csv_text_in_a_number_column(rig_file):
    path = rig_file("r.csv")
    lines = path.read_text().splitlines()
    cells = lines[10].split(",")
    cells[2] = "oops"
    lines[10] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunFormatError, match="'oops' at data row 10") as info:
        read_run(path)
    assert info.value.field == "force_b"


def test_csv_sidecar_not_json(rig_file):
    path = rig_file("r.csv")
    path.with_suffix(".json").write_text("{not json")
    with pytest.raises(RunFormatError, match=r"r\.json.*not valid JSON"):
        read_run(path)


# --- properties: every problem at once ---------------------------------------------------------


@pytest.mark.parametrize("suffix", [".tdms", ".csv"])
def test_every_property_problem_is_listed(rig_file, suffix):
    path = rig_file(
        "bad" + suffix,
        velocity=-0.3,
        sample_rate=0.0,
        plow_angle="steep",
        drop_properties=("plowed_mass",),
    )
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    problems = _problems(info)
    text = "\n".join(problems)
    assert "property 'velocity': expected > 0 [m s-1], found -0.3" in text
    assert "property 'sample_rate': expected > 0 [Hz], found 0" in text
    assert "property 'plow_angle': expected a number, found 'steep'" in text
    assert (
        "property 'plowed_mass': expected present (needed by scene 'imposed_flat'), found missing"
        in text
    )
    assert len(problems) == 4
    assert isinstance(info.value, SchemaError) and isinstance(info.value, RunFormatError)
    assert str(path) in str(info.value)


def test_unknown_scene(rig_file):
    path = rig_file("r.tdms", scene="imposed_wavy")
    with pytest.raises(
        RunSchemaError,
        match="property 'scene': expected one of 'imposed_flat'.*found 'imposed_wavy'",
    ):
        read_run(path)


def test_missing_channel_and_bad_header_together(rig_file):
    path = rig_file(
        "r.tdms",
        drop_channels=("stage_command",),
        channel_overrides={
            "telemeter_rear": {"error_level": None},
            "force_a": {"physical_unit": "Meters"},
        },
    )
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    text = "\n".join(_problems(info))
    assert (
        "channel 'stage_command': expected present (needed by scene 'imposed_flat'), found missing"
        in text
    )
    assert "channel 'telemeter_rear' property 'error_level': expected present" in text
    assert (
        "channel 'force_a' property 'physical_unit': expected a unit convertible to 'N', "
        "found 'Meters'" in text
    )


def test_zero_calibration_slope(rig_file):
    path = rig_file("r.csv", channel_overrides={"force_b": {"calibration_slope": 0}})
    with pytest.raises(
        RunSchemaError, match="channel 'force_b' property 'calibration_slope': expected a non-zero"
    ):
        read_run(path)


# --- signals ------------------------------------------------------------------------------------


def test_all_nan_and_constant_needed_signals(rig_file, rigfiles):
    run = rigfiles.make_run("imposed_flat")
    run["volts"]["telemeter_rear"][:] = 10.0 + 0.001  # every sample at the error level
    run["volts"]["stage_command"][:] = 0.25  # a stuck stage
    path = rig_file("dead.tdms", run=run)
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    text = "\n".join(_problems(info))
    assert (
        "channel 'telemeter_rear': expected a signal, found no valid sample in 2000 (every "
        "sample at the error level 10.0 V" in text
    )
    assert "channel 'stage_command': expected a varying signal, found a constant 0.00025" in text


def test_nan_samples_in_csv_make_an_all_nan_error(rig_file, rigfiles):
    run = rigfiles.make_run("rippled_horizontal")
    run["volts"]["telemeter_front"][:] = np.nan
    path = rig_file("r.csv", run=run)
    with pytest.raises(
        RunSchemaError, match="channel 'telemeter_front': expected a signal, found no valid sample"
    ):
        read_run(path)


def test_record_shorter_than_the_telemeter_shift(rig_file):
    path = rig_file("short.tdms", duration=0.1, telemeter_rear_offset=0.05)
    with pytest.raises(
        RunSchemaError,
        match="variable 'bed_behind': expected valid samples after the telemeter shift",
    ):
        read_run(path)


def test_error_level_samples_are_masked_before_the_shift(rig_file, rigfiles):
    # Rear dropouts of 100 ms; the shift of -d/v moves them by d/v; the interpolator widens each
    # gap by at most 2 * HALF_WIDTH - 1 samples.
    from washfit.io.shift import HALF_WIDTH

    path = rig_file(
        "drop.tdms",
        dropouts=[("telemeter_rear", 0.5, 0.6)],
        telemeter_rear_offset=0.0401,
    )
    ds = read_run(path)
    assert "masked_telemeter_rear" in json.loads(ds.attrs["qc_flags"])
    assert ds.attrs["qc_masked_samples"] == 100
    bed = ds["bed_behind"].values
    shift = 0.0401 / 0.3  # s
    t = ds["time"].values
    in_gap = (t >= 0.5 - shift) & (t < 0.6 - shift)
    assert np.isnan(bed[in_gap]).all()
    interior = (t > 0.05) & (t < 1.8)
    n_nan = int(np.isnan(bed[interior]).sum())
    assert 100 <= n_nan <= 100 + 2 * HALF_WIDTH
    # Away from the gap, the imprint is intact: chi y.
    truth = rigfiles.make_run("imposed_flat")["truth"]
    ok = np.isfinite(bed)
    diff = bed[ok] - truth["bed_behind"][ok]
    assert np.abs(diff - diff.mean()).max() < 1e-9


# --- carried along ------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".tdms", ".csv"])
def test_extra_properties_and_channels_are_carried(rigfiles, tmp_path, suffix):
    path = rigfiles.write_run(
        tmp_path / f"x{suffix}",
        "imposed_flat",
        operator="ada",
        humidity=0.41,
        extra_channels={
            "temperature": {"physical_unit": "Deg C", "calibration_slope": 10.0, "volts": 2.2},
            "lift": {"physical_unit": "mV"},
        },
    )
    ds = read_run(path)
    assert ds.attrs["operator"] == "ada" and ds.attrs["humidity"] == 0.41
    assert ds["temperature"].attrs["units"] == "degC"
    np.testing.assert_allclose(ds["temperature"].values, 22.0)
    # An extra channel named like a canonical variable is kept under another name, in SI.
    assert ds["lift_channel"].attrs["units"] == "V"
    np.testing.assert_allclose(
        ds["lift_channel"].values, 1e-3 * np.sin(2 * np.pi * 3.0 * ds["time"].values), atol=1e-12
    )
    assert "temperature" in json.loads(ds.attrs["calibrations"])


def test_labview_units_to_si(rig_file, rigfiles):
    # Stage command in millimetres and angle in degrees come out in metres and radians.
    run = rigfiles.make_run("imposed_flat")
    run["channels"]["stage_command"].update(physical_unit="Millimeters", calibration_slope=1.0)
    path = rig_file("mm.tdms", run=run)
    ds = read_run(path)
    np.testing.assert_allclose(
        ds["plow_height"].values, 1e-3 * run["volts"]["stage_command"], rtol=1e-12
    )
    run = rigfiles.make_run("free_flat")
    run["channels"]["angle"].update(physical_unit="Degrees", calibration_slope=1.0)
    ds = read_run(rig_file("deg.tdms", run=run))
    np.testing.assert_allclose(ds["angle"].values, np.deg2rad(run["volts"]["angle"]), rtol=1e-12)
    assert ds["angle"].attrs["units"] == "rad"


def test_channel_start_offsets_are_taken_out(rig_file, rigfiles):
    # The rear telemeter sampled 0.37 ms late (multiplexed DAQ): the reader moves it onto the grid.
    path = rig_file("late.tdms", start_offsets={"telemeter_rear": 3.7e-4})
    ds = read_run(path)
    truth = rigfiles.make_run("imposed_flat")["truth"]
    ok = np.isfinite(ds["bed_behind"].values)
    diff = ds["bed_behind"].values[ok] - truth["bed_behind"][ok]
    assert np.abs(diff - diff.mean()).max() < 1e-9


def test_sample_rate_property_disagreeing_with_wf_increment(rig_file, rigfiles):
    run = rigfiles.make_run("imposed_flat")
    run["properties"]["sample_rate"] = 999.0
    ds = read_run(rig_file("r.tdms", run=run))
    assert ds.attrs["sample_rate"] == pytest.approx(1000.0)
    assert ds.attrs["sample_rate_property"] == 999.0
    assert "sample_rate_mismatch" in json.loads(ds.attrs["qc_flags"])


def test_different_wf_increments_are_refused(rig_file):
    path = rig_file("r.tdms", channel_overrides={"force_b": {"wf_increment": 2e-3}})
    with pytest.raises(
        RunSchemaError, match="channel 'force_b' property 'wf_increment': expected 0.001"
    ):
        read_run(path)


def test_sidecar_path_reads_the_csv(rig_file):
    path = rig_file("r.csv")
    ds = read_run(path.with_suffix(".json"))
    assert ds.attrs["source_file"] == "r.csv" and ds.attrs["sidecar_file"] == "r.json"


def test_tdms_timestamps_and_text_channels(rig_file, rigfiles):
    run = rigfiles.make_run("imposed_flat")
    run["properties"]["started"] = np.datetime64("2026-03-04T05:06:07.123456", "us")
    path = rig_file("r.tdms", run=run)
    ds = read_run(path)
    assert ds.attrs["started"] == "2026-03-04T05:06:07.123456+00:00"


def test_foreign_netcdf_lists_what_is_missing(tmp_path):
    import xarray as xr

    path = tmp_path / "foreign.nc"
    xr.Dataset({"temp": ("t", np.arange(5.0))}).to_netcdf(path)
    with pytest.raises(SchemaError) as info:
        read_run(path)
    text = "\n".join(info.value.problems)
    assert "coordinate 'time'" in text or "dimension 'time'" in text
    assert "attr 'scene': expected present, found missing" in text
    assert "attr 'velocity': expected present, found missing" in text


def test_run_schema_error_survives_pickling(rig_file):
    # Process pools and dask send exceptions between processes.
    import pickle

    path = rig_file("r.tdms", velocity=-1.0)
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    back = pickle.loads(pickle.dumps(info.value))
    assert back.problems == info.value.problems and str(back) == str(info.value)


def test_a_property_named_like_a_washfit_attr_is_kept(rig_file):
    ds = read_run(rig_file("r.tdms", reader="J. Doe", created="2026-01-01"))
    assert ds.attrs["reader"] == "tdms" and ds.attrs["property_reader"] == "J. Doe"
    assert ds.attrs["property_created"] == "2026-01-01"
    assert "renamed_property_reader" in json.loads(ds.attrs["qc_flags"])


def test_csv_time_and_property_problems_together(rig_file):
    path = rig_file("r.csv", velocity="fast")
    lines = path.read_text().splitlines()
    lines[101], lines[102] = lines[102], lines[101]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    assert info.value.problems == [
        (
            "column 'time': expected strictly increasing time, found t = 0.1 s at data row 102 "
            "after t = 0.101 s"
        ),
        "property 'velocity': expected a number, found 'fast' (string)",
    ]
    assert info.value.field == "time"


def test_property_header_and_signal_problems_together(rig_file, rigfiles):
    run = rigfiles.make_run("imposed_flat", velocity=-0.3, drop_channels=("force_b",))
    run["volts"]["stage_command"][:] = 0.25
    with pytest.raises(RunSchemaError) as info:
        read_run(rig_file("r.tdms", run=run))
    problems = info.value.problems
    assert len(problems) == 3, problems
    assert problems[0] == "property 'velocity': expected > 0 [m s-1], found -0.3"
    assert (
        problems[1]
        == "channel 'force_b': expected present (needed by scene 'imposed_flat'), found missing"
    )
    assert problems[2].startswith(
        "channel 'stage_command': expected a varying signal, found a constant 0.00025"
    )


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (
            dict(track_length=float("nan")),
            "property 'track_length': expected a finite number [m], found nan",
        ),
        (
            dict(telemeter_rear_offset=1.0),
            (
                "variable 'bed_behind': expected valid samples after the telemeter shift of "
                "3.333 s "
                "(telemeter_rear_offset = 1.0 m / velocity = 0.3 m s-1)"
            ),
        ),
        (
            dict(velocity=5e-324),
            "variable 'bed_behind': expected valid samples after the telemeter shift of inf s",
        ),
        (
            dict(
                channel_overrides={
                    "force_a": {"calibration_slope": 1.7e308, "calibration_offset": 1.7e308}
                }
            ),
            "channel 'force_a': expected finite values from calibration_slope 1.7e+308",
        ),
    ],
)
def test_found_by_fuzzing(rig_file, overrides, expected):
    path = rig_file("r.csv", duration=0.5, **overrides)
    with pytest.raises(RunSchemaError) as info:
        read_run(path)
    assert any(p.startswith(expected) for p in info.value.problems), info.value.problems
