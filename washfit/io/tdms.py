"""Reader of the rig's LabVIEW TDMS files (npTDMS).

The file is read once into memory from a read-only handle and parsed from there, so npTDMS never
opens the path itself: no ``.tdms_index`` is looked up or written, nothing appears next to the file.
A truncated file (ragged channels, an incomplete last segment) is cropped to the length every
channel has and flagged ``cropped``/``truncated``; a file cut inside its metadata is refused.
"""

from __future__ import annotations

import io
import logging
import threading
from pathlib import Path

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.errors import RunFormatError
from washfit.io._files import describe_unknown, read_bytes, refuse_lfs_pointer, sniff
from washfit.io.canonical import build_dataset
from washfit.io.header import ChannelHeader, RawRun

__all__ = ["GROUP", "read_tdms", "read_tdms_raw"]

#: The group every channel of the rig is in.
GROUP = "daq"

_NPTDMS_LOCK = threading.Lock()


class _Collect(logging.Filter):
    """Swallow npTDMS's warnings (it prints them itself) and keep them: they become QC flags."""

    def __init__(self):
        super().__init__()
        self.messages = []

    def filter(self, record):
        if record.levelno >= logging.WARNING:
            self.messages.append(record.getMessage())
        return False


def _trailing_bytes(data):
    """Bytes after the last complete TDMS segment lead-in chain (a cut inside a lead-in)."""
    pos = 0
    while pos + 28 <= len(data):
        if data[pos : pos + 4] != b"TDSm":
            return 0  # npTDMS reports a broken chain itself
        toc = int.from_bytes(data[pos + 4 : pos + 8], "little", signed=True)
        order = "big" if toc & (1 << 6) else "little"
        next_offset = int.from_bytes(data[pos + 12 : pos + 20], order)
        if next_offset == 0xFFFFFFFFFFFFFFFF:
            return 0
        pos += 28 + next_offset
    return max(0, len(data) - pos)


def _plain(value):
    if isinstance(value, np.datetime64):
        # TDMS timestamps are UTC; .item() would give integer nanoseconds.
        return np.datetime_as_string(value, unit="us") + "+00:00"
    if isinstance(value, np.generic):
        return value.item()
    return value


@fill_doc
def read_tdms_raw(path):
    """Read a TDMS run into a :class:`~washfit.io.header.RawRun` (no calibration yet).

    Parameters
    ----------
    %(tdms_path)s

    Returns
    -------
    RawRun
        The file's channels (volts) with their properties, before calibration.

    Raises
    ------
    RunFormatError
        When the file is not a TDMS file (random bytes, a Git LFS pointer, empty), cannot be
        parsed (cut inside its metadata), has no ``daq`` group or no samples.
    """
    path = Path(path)
    data, digest = read_bytes(path, digest=True)
    refuse_lfs_pointer(path, data, "TDMS")
    kind = sniff(data[:32])
    if kind == "empty":
        raise RunFormatError(path, "is empty (0 bytes), not a TDMS file")
    if kind != "tdms":
        raise RunFormatError(
            path, f"is not a TDMS file: it should start with 'TDSm', found {describe_unknown(data)}"
        )
    tdms, status, warned = _parse(path, data)
    properties = {str(k): _plain(v) for k, v in tdms.properties.items()}
    groups = {g.name: g for g in tdms.groups()}
    if GROUP not in groups:
        found = ", ".join(repr(g) for g in groups) or "none"
        msg = f"expected a group '{GROUP}' holding the channels, found groups: {found}"
        if not properties and not groups:
            msg += f" (no complete TDMS metadata in {len(data)} bytes: truncated?)"
        raise RunFormatError(path, msg, field=GROUP)
    headers, volts, problems, flags = _channels(path, groups[GROUP])
    if status.incomplete_final_segment or warned or _trailing_bytes(data):
        flags.append("truncated")
    volts, cropped = _crop(path, data, status, volts, flags)
    return RawRun(
        path=path,
        reader="tdms",
        properties=properties,
        headers=headers,
        volts=volts,
        sha256=digest,
        problems=problems,
        qc_flags=flags,
        cropped_samples=int(cropped),
    )


def _parse(path, data):
    """npTDMS's file, its status and whether npTDMS warned (of a truncated file)."""
    from nptdms import TdmsFile
    from nptdms.log import log_manager

    handler = _Collect()
    # npTDMS's loggers are shared: one parse at a time, so that each run gets its own warnings.
    with _NPTDMS_LOCK:
        loggers = list(log_manager.loggers.values())
        for lg in loggers:
            lg.addFilter(handler)
        try:
            tdms = TdmsFile.read(io.BytesIO(data))
            status = tdms.file_status
        except Exception as exc:  # noqa: BLE001  npTDMS raises many types on corrupt input
            raise RunFormatError(
                path,
                f"cannot be parsed as TDMS (corrupt or truncated inside its metadata, "
                f"{len(data)} bytes): {type(exc).__name__}: {exc}",
            ) from None
        finally:
            for lg in loggers:
                lg.removeFilter(handler)
    return tdms, status, bool(handler.messages)


def _channels(path, group):
    """Headers and volts of the group's numeric channels; (headers, volts, problems, flags)."""
    headers, volts, problems, flags = {}, {}, [], []
    for ch in group.channels():
        name = ch.name
        props = {str(k): _plain(v) for k, v in ch.properties.items()}
        try:
            values = ch[:]
        except Exception as exc:  # noqa: BLE001  likewise, for a channel's data
            raise RunFormatError(
                path, f"data cannot be read ({type(exc).__name__}: {exc})", field=f"{GROUP}/{name}"
            ) from None
        values = np.asarray(values)
        if not (np.issubdtype(values.dtype, np.number) or values.dtype == bool):
            flags.append(f"skipped_channel_{name}")
            continue
        header, probs = ChannelHeader.from_properties(name, props, need_timing=True)
        problems.extend(probs)
        if header is None or header.rate is None or header.start is None:
            continue
        headers[name] = header
        volts[name] = values.astype(np.float64, copy=False)
    return headers, volts, problems, flags


def _crop(path, data, status, volts, flags):
    """Channels cut to their common length when the file was truncated; (volts, cropped)."""
    lengths = {k: v.size for k, v in volts.items()}
    cropped = 0
    if lengths:
        common = min(lengths.values())
        expected = dict(lengths)
        if status.channel_statuses:
            for name, n in lengths.items():
                st = status.channel_statuses.get(f"/'{GROUP}'/'{name}'")
                if st is not None:
                    expected[name] = n + max(0, st.expected_length - st.read_length)
        longest = max(expected.values())
        if longest > common:
            cropped = longest - common
            flags.append("cropped")
            volts = {k: v[:common] for k, v in volts.items()}
        if common == 0:
            empty = [k for k, v in lengths.items() if v == 0]
            most = max(lengths.values())
            held = [k for k, v in lengths.items() if v == most]
            others = (
                f"while {', '.join(held)} {'holds' if len(held) == 1 else 'hold'} {most}"
                if most
                else "(every channel is empty)"
            )
            raise RunFormatError(
                path,
                f"truncated: channel(s) {', '.join(empty)} have 0 samples {others} (its "
                f"metadata announce up to {max(expected.values())} a channel; the file ends at "
                f"byte {len(data)}); nothing common to crop to",
                field=GROUP,
            )
    return volts, cropped


@fill_doc
def read_tdms(path):
    """Read a TDMS run into the canonical run dataset.

    Parameters
    ----------
    %(tdms_path)s

    %(run_dataset_returns)s

    Raises
    ------
    RunFormatError
        When the file is not a readable TDMS run (see :func:`read_tdms_raw`).
    RunSchemaError
        Listing every problem of its properties, channel headers and signals.
    """
    return build_dataset(read_tdms_raw(path))
