"""What a lab's own file holds, whatever its layout: its signals and its properties.

:func:`read_source` reads a TDMS file (every group's numeric channels, named ``group/channel``),
a CSV table (every column, named by its header; the header's unit is the unit the file declares)
or a MATLAB .mat file (every numeric vector; numbers and text are properties), without knowing
washfit's names. :mod:`washfit.io.layout` maps them onto the canonical run; ``washfit inspect
--suggest-layout`` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.core.units import header_parts
from washfit.io._files import read_bytes, refuse_lfs_pointer, sniff
from washfit.io.units import parse_unit

__all__ = ["FORMATS", "Signal", "SourceFile", "read_source", "source_kind"]

#: The formats a layout file maps, by file suffix.
FORMATS = {".tdms": "tdms", ".csv": "csv", ".mat": "mat"}


@dataclass
class Signal:
    """One signal of a lab's file.

    Attributes
    ----------
    name : str
        ``group/channel`` (TDMS), the column header (CSV), the variable (MAT). [-]
    values : numpy.ndarray
        Samples as stored (float64). [unit]
    unit : str or None
        The unit the file itself declares (TDMS ``unit_string``, a CSV header's ``[unit]``). [-]
    increment, start : float or None
        TDMS ``wf_increment`` and ``wf_start_offset``. [s]
    properties : dict
        The channel's properties (TDMS). [-]
    """

    name: str
    values: np.ndarray
    unit: str | None = None
    increment: float | None = None
    start: float | None = None
    properties: dict = field(default_factory=dict)


@dataclass
class SourceFile:
    """A lab's file as read: its kind, digest, signals and properties.

    Attributes
    ----------
    path : pathlib.Path
    kind : str
        ``"tdms"``, ``"csv"`` or ``"mat"``. [-]
    sha256 : str
    signals : dict of str to Signal
    properties : dict
        TDMS root properties, MAT numbers and text. [-]
    flags : list of str
        ``"truncated"`` / ``"cropped"`` (TDMS), as the rig's reader sets them. [-]
    cropped_samples : int
    """

    path: Path
    kind: str
    sha256: str
    signals: dict
    properties: dict = field(default_factory=dict)
    flags: list = field(default_factory=list)
    cropped_samples: int = 0


def source_kind(path):
    """The format of a lab's file from its suffix (``"tdms"``, ``"csv"``, ``"mat"``) or None.

    Parameters
    ----------
    path : str or path-like
        The file. [-]

    Returns
    -------
    str or None
    """
    return FORMATS.get(Path(path).suffix.lower())


def read_source(path):
    """Read a lab's TDMS, CSV or .mat file into its signals and properties.

    Parameters
    ----------
    path : str or path-like
        The file (opened read-only). [-]

    Returns
    -------
    SourceFile

    Raises
    ------
    RunFormatError
        When the file cannot be read as its suffix says (or has another suffix).
    """
    path = Path(path)
    kind = source_kind(path)
    data, digest = read_bytes(path, digest=True)
    if kind is None:
        raise RunFormatError(
            path, f"a layout maps .tdms, .csv and .mat files, not {path.suffix or 'no suffix'!r}"
        )
    refuse_lfs_pointer(path, data, kind.upper())
    if not data:
        raise RunFormatError(path, f"is empty (0 bytes), not a {kind.upper()} file")
    reader = {"tdms": _tdms, "csv": _csv, "mat": _mat}[kind]
    return reader(path, data, digest)


def _tdms(path, data, digest):
    from washfit.io.tdms import _parse, _plain, _trailing_bytes

    if sniff(data[:32]) != "tdms":
        raise RunFormatError(path, "is not a TDMS file: it should start with 'TDSm'")
    tdms, status, warned = _parse(path, data)
    signals, flags = {}, []
    for group in tdms.groups():
        for ch in group.channels():
            values = np.asarray(ch[:])
            if not (np.issubdtype(values.dtype, np.number) or values.dtype == bool):
                continue
            props = {str(k): _plain(v) for k, v in ch.properties.items()}
            name = f"{group.name}/{ch.name}"
            signals[name] = Signal(
                name=name,
                values=values.astype(np.float64),
                unit=props.get("unit_string")
                if isinstance(props.get("unit_string"), str)
                else None,
                increment=_number(props.get("wf_increment")),
                start=_number(props.get("wf_start_offset")),
                properties=props,
            )
    if status.incomplete_final_segment or warned or _trailing_bytes(data):
        flags.append("truncated")
    cropped = 0
    if signals:
        common = min(s.values.size for s in signals.values())
        longest = max(s.values.size for s in signals.values())
        if longest > common:
            cropped = longest - common
            flags.append("cropped")
            for s in signals.values():
                s.values = s.values[:common]
    props = {str(k): _plain(v) for k, v in tdms.properties.items()}
    return SourceFile(path, "tdms", digest, signals, props, flags, cropped)


def _number(value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        return None
    return float(value)


def _csv(path, data, digest):
    from washfit.io.csvjson import _parse_csv

    frame = _parse_csv(path, data)
    signals = {}
    for col in frame.columns:
        name = str(col).strip()
        _base, unit = header_parts(name, accept=lambda u: parse_unit(u) is not None)
        signals[name] = Signal(name=name, values=frame[col].to_numpy(np.float64), unit=unit)
    return SourceFile(path, "csv", digest, signals)


def _mat(path, data, digest):
    from washfit.io.mat import mat_variables

    signals, props = {}, {}
    for name, value in mat_variables(path, data).items():
        if isinstance(value, np.ndarray) and value.size > 1:
            signals[name] = Signal(name=name, values=value)
        elif isinstance(value, np.ndarray):
            props[name] = float(value[0]) if value.size else None
        else:
            props[name] = value
    return SourceFile(path, "mat", digest, signals, props)
