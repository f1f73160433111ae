"""A TDMS fixture cut at many byte offsets: a flagged, cropped dataset or a clear error at each."""

import json
import struct

import numpy as np
import pytest

from washfit.core.errors import RunFormatError, WashfitError
from washfit.io import read_run
from washfit.records import schema


def _segment_ends(data):
    """Byte offsets where the TDMS segments of a complete file end (lead-in: 28 bytes)."""
    ends, pos = [], 0
    while pos + 28 <= len(data):
        assert data[pos : pos + 4] == b"TDSm"
        next_offset = struct.unpack("<Q", data[pos + 12 : pos + 20])[0]
        pos += 28 + next_offset
        ends.append(pos)
    return ends


def _offsets(size, meta_end):
    return sorted(set(range(64)) | set(range(64, meta_end, 17)) | set(range(meta_end, size, 67)))


@pytest.mark.parametrize("layout", ["contiguous", "8 segments", "interleaved"])
def test_truncation_sweep(rig_file, rigfiles, tmp_path, layout):
    kwargs = dict(
        duration=0.3, first_pulse=0.05, telemeter_rear_offset=0.01, telemeter_front_offset=0.01
    )
    if layout == "interleaved":
        full_path = rigfiles.write_tdms_interleaved(
            tmp_path / "full.tdms", "imposed_flat", **kwargs
        )
    else:
        full_path = rig_file(
            "full.tdms",
            "imposed_flat",
            segments=8 if layout == "8 segments" else 1,
            **kwargs,
        )
    data = full_path.read_bytes()
    full = read_run(full_path)
    ends = _segment_ends(data)
    meta_end = 2000
    cut_path = tmp_path / "cut.tdms"
    outcomes = {"error": 0, "cropped": 0, "boundary": 0}
    for cut in _offsets(len(data), meta_end):
        cut_path.write_bytes(data[:cut])
        try:
            ds = read_run(cut_path)
        except WashfitError as exc:
            # A clear error: it names the file and says what is wrong.
            assert str(cut_path) in str(exc)
            assert isinstance(exc, RunFormatError)
            outcomes["error"] += 1
            continue
        assert schema.dataset_problems(ds) == []
        flags = json.loads(ds.attrs["qc_flags"])
        n = ds.sizes["time"]
        assert n <= full.sizes["time"]
        # What is there is what the complete file holds.
        np.testing.assert_array_equal(ds["lift"].values, full["lift"].values[:n])
        np.testing.assert_array_equal(ds["plow_height"].values, full["plow_height"].values[:n])
        if "cropped" in flags:
            assert ds.attrs["qc_cropped_samples"] > 0
            outcomes["cropped"] += 1
        elif "truncated" not in flags:
            # Unflagged only when the file ends where a segment ends: a complete, shorter file.
            assert cut in ends, f"cut at byte {cut} read without a truncation flag"
            outcomes["boundary"] += 1
    assert outcomes["error"] > 0 and outcomes["cropped"] > 0


def test_interleaved_truncation_counts_the_lost_samples(rigfiles, tmp_path):
    path = rigfiles.write_tdms_interleaved(tmp_path / "full.tdms", "imposed_flat")
    data = path.read_bytes()
    n_channels = 6
    cut = tmp_path / "cut.tdms"
    # Cut `lost` whole rows of samples, then give back `extra` bytes: a partial row is dropped.
    for lost, extra in ((1, 3), (2, 0), (100, 17)):
        cut.write_bytes(data[: len(data) - 8 * n_channels * lost + extra])
        ds = read_run(cut)
        assert ds.sizes["time"] == 2000 - lost
        assert ds.attrs["qc_cropped_samples"] == lost
        assert {"truncated", "cropped"} <= set(json.loads(ds.attrs["qc_flags"]))


def test_ragged_channels_are_cropped_and_counted(rig_file):
    path = rig_file(
        "ragged.tdms",
        "imposed_flat",
        duration=1.0,
        lengths={"force_b": 900, "lap_index": 950},
    )
    ds = read_run(path)
    assert ds.sizes["time"] == 900
    assert "cropped" in json.loads(ds.attrs["qc_flags"])
    assert ds.attrs["qc_cropped_samples"] == 100
    full = read_run(rig_file("full.tdms", "imposed_flat", duration=1.0))
    np.testing.assert_array_equal(ds["lift"].values, full["lift"].values[:900])
