"""Reader of the rig's text export: ``RUN.csv`` (``time`` then one column per channel, volts) and
its JSON sidecar ``RUN.json`` (run properties + ``"channels": {name: {channel properties}}``).

The time column is authoritative: it must increase strictly and be uniform (the canonical time is
rebuilt as t0 + i dt from it).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.errors import RunFormatError, RunSchemaError
from washfit.io._files import read_bytes, refuse_lfs_pointer
from washfit.io.canonical import build_dataset
from washfit.io.header import ChannelHeader, RawRun
from washfit.records import schema

__all__ = ["read_csv", "read_csv_raw", "sidecar_path"]


def sidecar_path(path):
    """The JSON sidecar of a CSV run: the same name with ``.json``.

    Parameters
    ----------
    path : str or path-like
        The ``.csv`` file.

    Returns
    -------
    pathlib.Path
    """
    return Path(path).with_suffix(".json")


def _parse_csv(path, data):
    import pandas as pd

    try:
        frame = pd.read_csv(io.BytesIO(data), dtype=np.float64, skipinitialspace=True)
    except ValueError as exc:
        # A non-numeric cell: name the column where possible.
        try:
            raw = pd.read_csv(io.BytesIO(data), dtype=str, skipinitialspace=True)
        except Exception:  # noqa: BLE001  pandas' parser errors have many types; named in the message
            raise RunFormatError(path, f"is not a readable CSV table: {exc}") from None
        for col in raw.columns:
            converted = pd.to_numeric(raw[col], errors="coerce")
            bad = converted.isna() & raw[col].notna() & (raw[col].str.strip().str.lower() != "nan")
            if bad.any():
                row = int(np.argmax(bad.to_numpy()))
                raise RunFormatError(
                    path,
                    f"expected numbers, found {raw[col].iloc[row]!r} at data row {row + 1}",
                    field=str(col),
                ) from None
        raise RunFormatError(path, f"is not a readable CSV table: {exc}") from None
    except Exception as exc:  # noqa: BLE001  pandas' parser errors (ragged rows, bad quoting, empty file)
        raise RunFormatError(
            path, f"is not a readable CSV table: {type(exc).__name__}: {exc}"
        ) from None
    return frame


def _time_problem(t):
    """What is wrong with a CSV time column (None when it is strictly increasing and uniform)."""
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        return f"expected finite times, found {float(t[i])!r} at data row {i + 1}"
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        return (
            f"expected strictly increasing time, found t = {float(t[i + 1])!r} s at data row "
            f"{i + 2} after t = {float(t[i])!r} s"
        )
    step = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(t - (t[0] + step * np.arange(t.size)))
    if dev.max() > 0.25 * step:
        i = int(np.argmax(dev))
        return (
            f"expected uniform sampling (step {step:.6g} s), found t = {float(t[i])!r} s at data "
            f"row {i + 1}, {dev[i]:.3g} s off the grid (a gap or a jump)"
        )
    return None


def read_csv_raw(path):
    """Read a CSV + JSON run into a :class:`~washfit.io.header.RawRun` (no calibration yet).

    Parameters
    ----------
    path : str or path-like
        The ``.csv`` file; its sidecar is ``<same name>.json``. [-]

    Returns
    -------
    RawRun
        The CSV's columns (volts) with the sidecar's properties, before calibration.

    Raises
    ------
    RunFormatError
        When the sidecar is missing or not JSON, the CSV has no ``time`` column, a non-numeric
        cell, fewer than 2 rows, or a time column that is not strictly increasing and uniform.
    """
    path = Path(path)
    side = sidecar_path(path)
    meta, side_digest = _read_sidecar(path, side)
    data, digest = read_bytes(path, digest=True)
    refuse_lfs_pointer(path, data, "CSV")
    frame = _parse_csv(path, data)
    columns = [str(c).strip() for c in frame.columns]
    frame.columns = columns
    if "time" not in columns:
        raise RunFormatError(
            path, f"expected a first column 'time' [s], found columns {columns[:8]}", field="time"
        )
    t = frame["time"].to_numpy(dtype=np.float64)
    if t.size < 2:
        raise RunFormatError(
            path, f"expected at least 2 rows of samples, found {t.size}", field="time"
        )
    time_problem = _time_problem(t)
    headers, volts, problems, flags = _channels(frame, meta, side, t)
    properties = {k: v for k, v in meta.items() if k != "channels"}
    if time_problem is not None:
        # No dataset without a time base; report the properties' problems with it, all at once.
        others = problems + schema.property_problems(properties)
        if not others:
            raise RunFormatError(path, time_problem, field="time")
        exc = RunSchemaError(path, [f"column 'time': {time_problem}"] + others)
        exc.field = "time"
        raise exc
    return RawRun(
        path=path,
        reader="csv",
        properties=properties,
        headers=headers,
        volts=volts,
        time=t,
        sha256=digest,
        problems=problems,
        qc_flags=flags,
        extra_attrs={
            "sidecar_file": side.name,
            "sidecar_sha256": side_digest,
        },
    )


def _read_sidecar(path, side):
    """The sidecar's run properties (a JSON object) and the sha256 of its bytes."""
    if not side.is_file():
        raise RunFormatError(
            path,
            f"has no JSON sidecar: expected {side.name} next to it with the run "
            "properties and the channels' calibration",
            field="sidecar",
        )
    side_bytes, side_digest = read_bytes(side, digest=True)
    try:
        meta = json.loads(side_bytes.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise RunFormatError(side, f"is not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise RunFormatError(
            side, f"expected a JSON object of run properties, found {type(meta).__name__}"
        )
    return meta, side_digest


def _channels(frame, meta, side, t):
    """Headers and volts of the CSV's columns from the sidecar's 'channels'.

    Returns (headers, volts, problems, flags).
    """
    channels_meta = meta.get("channels", {})
    problems, headers, volts, flags = [], {}, {}, []
    if not isinstance(channels_meta, dict):
        problems.append(
            f"sidecar property 'channels': expected an object {{name: {{channel properties}}}}, "
            f"found {type(channels_meta).__name__}"
        )
        channels_meta = {}
    columns = list(frame.columns)
    for name in columns:
        if name == "time":
            continue
        props = channels_meta.get(name)
        if props is None:
            if schema.channel_spec(name) is not None:
                problems.append(
                    f"channel '{name}': expected its properties under 'channels' in {side.name}, "
                    "found none"
                )
                continue
            flags.append(f"uncalibrated_{name}")
            props = {"calibration_slope": 1.0, "calibration_offset": 0.0, "physical_unit": "V"}
        if not isinstance(props, dict):
            problems.append(
                f"channel '{name}' properties: expected an object, found {type(props).__name__}"
            )
            continue
        header, probs = ChannelHeader.from_properties(name, props, need_timing=False)
        problems.extend(probs)
        if header is None:
            continue
        inc = header.increment
        step = (t[-1] - t[0]) / (t.size - 1)
        if inc is not None and abs(inc - step) > 1e-3 * step:
            flags.append(f"wf_increment_mismatch_{name}")
        headers[name] = header
        volts[name] = frame[name].to_numpy(dtype=np.float64)
    for name in channels_meta:
        if name not in columns and schema.channel_spec(name) is not None:
            flags.append(f"no_column_{name}")
    return headers, volts, problems, flags


@fill_doc
def read_csv(path):
    """Read a CSV + JSON run into the canonical run dataset.

    Parameters
    ----------
    path : str or path-like
        The ``.csv`` file (its sidecar ``.json`` beside it). [-]

    %(run_dataset_returns)s

    Raises
    ------
    RunFormatError
        See :func:`read_csv_raw`.
    RunSchemaError
        Listing every problem of its properties, channel headers and signals.
    """
    return build_dataset(read_csv_raw(path))
