"""A scan table in metres, checked for a sand track's geometry (units, track length, coverage).

Units come from the caller (``--position-unit``, a manifest column) or else the header; an
explicit unit wins over the header (the header may be wrong: ``X(mm)`` over metres), and the
difference is flagged. A position unit named nowhere is deduced from a given track length only
when exactly one unit makes the scan span that track (flagged ``position_unit_from_track_length``);
otherwise the scan is refused with what each unit would mean. A height unit is never deduced.

Plausibility: a track is 0.3-100 m long (:data:`TRACK_RANGE`); the scan must not span more than
the track by more than :data:`TRACK_TOLERANCE` (relative). The failures name the inferred figure
and the unit that would make it plausible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.profiles.units import length_factor, unit_name

__all__ = ["TRACK_RANGE", "TRACK_TOLERANCE", "Scan", "to_scan", "unit_factor"]

#: Plausible length of a sand track. [m]
TRACK_RANGE = (0.3, 100.0)
#: Relative tolerance of a scan's span against the track length. [1]
TRACK_TOLERANCE = 1e-3
_CANDIDATES = (1.0, 1e-2, 1e-3, 1e-6)


@dataclass
class Scan:
    """One scan in SI: positions mod L and heights, with the units and track length used.

    Attributes
    ----------
    x : numpy.ndarray
        Track position in [0, L). [m]
    h : numpy.ndarray
        Height, NaN where missing. [m]
    track_length : float
        L. [m]
    spacing : float
        Median sample spacing. [m]
    position_unit, height_unit : str
        Units read, with where they came from ("mm (header)", "m (given)").
    flags : list of str
    height_factor : float
        Metres per unit of the height column. [m]
    """

    x: np.ndarray
    h: np.ndarray
    track_length: float
    spacing: float
    position_unit: str
    height_unit: str
    flags: list = field(default_factory=list)
    height_factor: float = 1.0


def unit_factor(path, value, what):
    """Metres per unit of a unit given by a caller (a name, or a number of metres).

    Parameters
    ----------
    path : path-like
        The scan it applies to (for the message).
    value : str or float or None
        The unit. [m]
    what : str
        "position" or "height".

    Returns
    -------
    float or None
        Metres per unit, None when `value` is None or empty. [m]

    Raises
    ------
    RunFormatError
        When the unit is unknown.
    """
    if (
        value is None
        or (isinstance(value, float) and math.isnan(value))
        or str(value).strip() == ""
    ):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    f = length_factor(value)
    if f is None:
        raise RunFormatError(
            path,
            f"unknown length unit {value!r} for the {what} column (use m, cm, mm, um/µm or nm)",
            f"{what} unit",
        )
    return f


def _spacing(path, xr):
    d = np.diff(np.sort(xr))
    d = d[d > 0]
    if d.size == 0:
        raise RunFormatError(
            path, "all positions are equal: not a scan along the track", "position"
        )
    return float(np.median(d))


def _meaning(span, step, L=None):
    # What the raw span would be in each candidate unit.
    parts = []
    for f in _CANDIDATES:
        tl = (span + step) * f
        parts.append(f"as {unit_name(f)} a {tl:.4g} m track")
    return "; ".join(parts)


def _fits_track(span, step, f, L):
    return span * f <= L * (1 + TRACK_TOLERANCE) and (span + step) * f >= L * (1 - TRACK_TOLERANCE)


def _plausible(span, step):
    return [f for f in _CANDIDATES if TRACK_RANGE[0] <= (span + step) * f <= TRACK_RANGE[1]]


def _given_or_header(column, given, hu, head):
    # A column's unit given (flagged when it overrides a different header unit), else the
    # header's: (metres per unit, where it came from, flags), or None when neither says.
    if given is not None:
        flags = (
            [f"{column}_unit_overrides_header"]
            if hu is not None and abs(hu / given - 1) > 1e-9
            else []
        )
        return given, f"{unit_name(given)} (given)", flags
    if hu is not None:
        return hu, f"{unit_name(hu)} (header {head!r})", []
    return None


def _position_unit(table, given, L, span, step):
    path = table.path
    head = table.header[0] if table.header else None
    found = _given_or_header("position", given, table.position_header_unit, head)
    if found is not None:
        return found
    if L is not None:
        fits = [f for f in _CANDIDATES if _fits_track(span, step, f, L)]
        if len(fits) == 1:
            return (
                fits[0],
                f"{unit_name(fits[0])} (from the track length)",
                ["position_unit_from_track_length"],
            )
    got = f"header {head!r}" if head else "no header"
    raise RunFormatError(
        path,
        f"the unit of the position column is unknown ({got}); its values span "
        f"{span:.6g} ({_meaning(span, step)}): give --position-unit, the "
        "manifest's position_unit, or a header like 'position [mm]'",
        "position unit",
    )


def _height_unit(table, given):
    head = table.header[1] if table.header and len(table.header) > 1 else None
    found = _given_or_header("height", given, table.height_header_unit, head)
    if found is not None:
        return found
    got = f"header {head!r}" if head else "no header"
    raise RunFormatError(
        table.path,
        f"the unit of the height column is unknown ({got}): give "
        "--height-unit, the manifest's height_unit, or a header like "
        "'height [mm]'",
        "height unit",
    )


def _alternatives(span, step, f, L=None):
    good = [
        g
        for g in _CANDIDATES
        if g != f and (_fits_track(span, step, g, L) if L else g in _plausible(span, step))
    ]
    if not good:
        return "no length unit makes it a plausible track"
    return "; ".join(
        f"in {unit_name(g)} they would make a {(span + step) * g:.4g} m track" for g in good
    )


def _track_length(table, f, source, L, span, step):
    path = table.path
    if L is None:
        L_inf = (span + step) * f
        if not TRACK_RANGE[0] <= L_inf <= TRACK_RANGE[1]:
            raise RunFormatError(
                path,
                f"inferred track length {L_inf:.4g} m (positions span {span:.6g} "
                f"{unit_name(f)}, unit {source}) is outside the plausible "
                f"{TRACK_RANGE[0]:g}-{TRACK_RANGE[1]:g} m of a sand track; "
                f"{_alternatives(span, step, f)}",
                "position unit",
            )
        return L_inf
    if span * f > L * (1 + TRACK_TOLERANCE) or (span + step) * f < 0.5 * L:
        what = "more than" if span * f > L else "less than half of"
        raise RunFormatError(
            path,
            f"positions span {span * f:.6g} m (unit {source}), {what} the "
            f"track length {L:.6g} m (tolerance {TRACK_TOLERANCE:.1%}); "
            f"{_alternatives(span, step, f, L)}",
            "position unit",
        )
    return L


def to_scan(table, position_unit=None, height_unit=None, track_length=None):
    """Positions and heights in metres, units resolved, track length given or inferred, checked.

    Parameters
    ----------
    table : washfit.profiles.reader.RawTable
        The scan as read.
    position_unit, height_unit : str or float, optional
        Units given by the caller (override the header). [m]
    track_length : float, optional
        Nominal track length L; default the scan's span plus one spacing. [m]

    Returns
    -------
    Scan

    Raises
    ------
    RunFormatError
        When a unit is unknown or named nowhere, or the geometry is implausible (the message
        names the inferred figure and the unit that would fit).
    """
    path = table.path
    pu_given = unit_factor(path, position_unit, "position")
    hu_given = unit_factor(path, height_unit, "height")
    L = (
        None
        if track_length is None or not math.isfinite(float(track_length))
        else float(track_length)
    )
    if L is not None and L <= 0:
        raise RunFormatError(
            path, f"track length must be > 0, got {track_length!r}", "track_length"
        )
    xr = table.position
    span = float(xr.max() - xr.min())
    step = _spacing(path, xr)
    pf, psrc, flags = _position_unit(table, pu_given, L, span, step)
    hf, hsrc, hflags = _height_unit(table, hu_given)
    L = _track_length(table, pf, psrc, L, span, step)
    x = np.mod(xr * pf, L)
    if np.any(np.diff(xr) < 0):
        flags.append("rows_not_sorted")
    return Scan(
        x=x,
        h=table.height * hf,
        track_length=L,
        spacing=step * pf,
        position_unit=psrc,
        height_unit=hsrc,
        flags=flags + hflags,
        height_factor=hf,
    )
