"""Write a simulated run in the rig's formats (data_schema/ACQUISITION.md): TDMS, or CSV + JSON.

Deterministic: no wall-clock time goes into a file (no TDMS timestamps, no "created" field),
properties are written in a fixed order, and every write is atomic (``washfit.core.atomic``).
"""

from __future__ import annotations

import io

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from washfit.core.atomic import atomic_path, write_json, write_text

__all__ = ["write_csv", "write_tdms"]


def _channel_props(props, sample_rate):
    return {"wf_increment": 1.0 / sample_rate, "wf_start_offset": 0.0, "unit_string": "V", **props}


def write_tdms(path, run_properties, volts, channel_props, sample_rate):
    """Write one run as a TDMS file: root properties = run properties, group ``daq``.

    Parameters
    ----------
    path : str or path-like
        Destination ``RUN.tdms``.
    run_properties : dict
        Run properties (str, int or float values).
    volts : dict
        {channel: ndarray} in volts, written as float32. [V]
    channel_props : dict
        {channel: {calibration_slope, calibration_offset, physical_unit[, error_level]}}.
    sample_rate : float
        DAQ rate. [Hz]

    Raises
    ------
    OSError
        When the file cannot be written (the destination is then untouched).
    TypeError
        When a property has a type TDMS cannot hold.
    """
    objects = [RootObject(dict(run_properties)), GroupObject("daq")]
    for name, data in volts.items():
        objects.append(
            ChannelObject(
                "daq",
                name,
                np.asarray(data, dtype=np.float32),
                properties=_channel_props(channel_props[name], sample_rate),
            )
        )
    with atomic_path(path) as tmp, TdmsWriter(str(tmp)) as writer:
        writer.write_segment(objects)


def write_csv(path, run_properties, volts, channel_props, sample_rate):
    """Write one run as ``RUN.csv`` (``time`` then the channels, volts) + ``RUN.json`` sidecar.

    Parameters
    ----------
    path : str or path-like
        Destination ``RUN.csv``; the sidecar is the same name with ``.json``.
    run_properties : dict
        Run properties.
    volts : dict
        {channel: ndarray}. [V]
    channel_props : dict
        Channel properties.
    sample_rate : float
        DAQ rate. [Hz]

    Raises
    ------
    OSError
        When a file cannot be written.
    """
    from pathlib import Path

    path = Path(path)
    names = list(volts)
    n = len(next(iter(volts.values()))) if names else 0
    t = np.arange(n) / sample_rate
    # "+ 0.0" turns -0.0 into 0.0 so the text has no "-0.000000"
    cols = np.column_stack([t] + [np.asarray(volts[c], dtype=np.float64) for c in names]) + 0.0
    buf = io.StringIO()
    buf.write(",".join(["time"] + names) + "\n")
    # %.17g: the 16-bit codes (and any float64) round-trip exactly, so a CSV export holds the
    # same numbers as the TDMS file of the same run.
    fmt = ["%.9g"] + ["%.17g"] * len(names)
    np.savetxt(buf, cols, fmt=fmt, delimiter=",")
    write_text(path, buf.getvalue())
    side = dict(run_properties)
    side["channels"] = {c: _channel_props(channel_props[c], sample_rate) for c in names}
    write_json(path.with_suffix(".json"), side)
