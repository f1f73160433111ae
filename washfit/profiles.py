"""Lab profile scans: two-column tables (position, height) per lap, as laser scanners export them.

A scan of the bed after lap n is h_n(x). :func:`read_profile` reads one table (CSV, TSV,
semicolon- or whitespace-separated; ``#`` comments), with the units taken from the header
(``x [mm]``, ``height (um)``, ``h_mm``, ``z/µm``, ``position in cm``) or given by the caller;
:func:`read_profile_scans` turns one file per lap into a dataset that
:func:`washfit.freeplow.analyze_free_run` accepts (dim ``sample``, coords ``x`` [m] and ``lap``,
variable ``bed_behind`` [m], attrs ``scene``, ``track_length``).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from washfit.errors import RunFormatError

__all__ = ["LENGTH_UNITS", "header_unit", "read_profile", "read_profile_scans"]

#: Length units accepted in headers and flags, to metres.
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6,
                "micron": 1e-6, "microns": 1e-6, "nm": 1e-9, "in": 0.0254, "inch": 0.0254}

_UNIT_PATTERNS = [
    re.compile(r"\[\s*([^\]]+?)\s*\]"),          # x [mm]
    re.compile(r"\(\s*([^)]+?)\s*\)"),           # x (mm)
    re.compile(r"/\s*([^\s/]+)\s*$"),            # x / mm
    re.compile(r"\bin\s+([A-Za-zµμ]+)\s*$"),     # position in mm
    re.compile(r"_([A-Za-zµμ]+)$"),              # x_mm
]


def header_unit(name):
    """The length unit named in a column header, or None.

    Parameters
    ----------
    name : str
        Column header, e.g. ``"position [mm]"``.

    Returns
    -------
    float or None
        Metres per unit. [m]
    """
    for pat in _UNIT_PATTERNS:
        mt = pat.search(name.strip())
        if mt:
            factor = _length_factor(mt.group(1).strip())
            if factor is not None:
                return factor
    return None


def _length_factor(u):
    # metres per unit `u` (as written, else lower-case), None when unknown
    if u in LENGTH_UNITS:
        return LENGTH_UNITS[u]
    return LENGTH_UNITS.get(u.lower())


def _unit(path, value, field):
    if value is None:
        return None
    if isinstance(value, (int, float)):
        return float(value)
    factor = _length_factor(str(value).strip())
    if factor is not None:
        return factor
    raise RunFormatError(path, f"unknown length unit {value!r} (use one of {', '.join(LENGTH_UNITS)})", field)


def _split(line):
    for d in ("\t", ";", ","):
        if d in line:
            return [c.strip() for c in line.split(d)]
    return line.split()


def _num(s):
    s = s.strip()
    if s == "" or s.lower() in ("nan", "na", "n/a", "-"):
        return float("nan")
    return float(s)


def read_profile(path, position_unit=None, height_unit=None):
    """Read one profile scan: a two-column table of position and height.

    Parameters
    ----------
    path : str or path-like
        The table (opened read-only).
    position_unit : str or float, optional
        Unit of the first column ("mm", ...; or metres per unit); overrides the header. [m]
    height_unit : str or float, optional
        Unit of the second column; overrides the header. [m]

    Returns
    -------
    x : numpy.ndarray
        Positions. [m]
    h : numpy.ndarray
        Heights (NaN where the scanner had none). [m]
    header : list of str or None
        The column names, when the file has a header.

    Raises
    ------
    RunFormatError
        When the file is missing, has no two numeric columns, a unit is neither in the header
        nor given, or a value is not a number (the line is named).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise RunFormatError(path, "no such profile file") from None
    except UnicodeDecodeError:
        raise RunFormatError(path, "not a text table (undecodable bytes)") from None
    pu = _unit(path, position_unit, "position unit")
    hu = _unit(path, height_unit, "height unit")
    header = None
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = _split(s)
        if len(cells) < 2:
            raise RunFormatError(path, f"line {lineno}: expected two columns (position, height), got {s!r}")
        try:
            rows.append((_num(cells[0]), _num(cells[1])))
        except ValueError:
            if header is None and not rows:
                header = cells[:2]
                continue
            raise RunFormatError(path, f"line {lineno}: not a number in {s!r}") from None
    if not rows:
        raise RunFormatError(path, "no data rows")
    if header is not None:
        pu = pu if pu is not None else header_unit(header[0])
        hu = hu if hu is not None else header_unit(header[1])
    for u, name, col in ((pu, "position", 0), (hu, "height", 1)):
        if u is None:
            got = f"header {header[col]!r}" if header else "no header"
            raise RunFormatError(path, f"the unit of the {name} column is unknown ({got}): put it in the "
                                       f"header, e.g. '{name} [mm]', or give it explicitly", f"{name} unit")
    a = np.array(rows, dtype=float)
    if not np.all(np.isfinite(a[:, 0])):
        raise RunFormatError(path, "a position is missing or not finite", "position")
    return a[:, 0] * pu, a[:, 1] * hu, header


def _lap_numbers(paths):
    nums = []
    for p in paths:
        found = re.findall(r"\d+", Path(p).stem)
        nums.append(int(found[-1]) if found else None)
    if None not in nums and len(set(nums)) == len(nums):
        return nums
    return list(range(1, len(paths) + 1))


def read_profile_scans(paths, position_unit=None, height_unit=None, track_length=None, laps=None,
                       scene="free_flat", **attrs):
    """Read one profile scan per lap into a dataset for :func:`washfit.freeplow.analyze_free_run`.

    Parameters
    ----------
    paths : sequence of path-like, or a folder
        One table per lap (a folder: its ``*.csv``, ``*.txt``, ``*.tsv``, ``*.dat`` in sorted
        order).
    position_unit, height_unit : str or float, optional
        Units of the columns when the headers do not say. [m]
    track_length : float, optional
        Track length L; default the scans' span plus one step when they start at 0. [m]
    laps : sequence of int, optional
        Lap number of each scan (the bed after that lap); default the last number in each file
        name when they are distinct, else 1, 2, ... in order.
    scene : str, optional
        "free_flat" (default) or "free_growth".
    **attrs
        Run properties to attach (velocity, plow_mass, excitation_wavenumber, run_id, ...).

    Returns
    -------
    xarray.Dataset
        dim ``sample``; coords ``x`` [m] (position mod L), ``lap``; variable ``bed_behind`` [m];
        attrs the properties, ``track_length``, ``scene``, ``source_files``, ``reader``.

    Raises
    ------
    RunFormatError
        When a file cannot be read (see :func:`read_profile`), positions exceed the track, or
        the track length can be neither given nor inferred.
    """
    import xarray as xr

    if isinstance(paths, (str, Path)) and Path(paths).is_dir():
        folder = Path(paths)
        paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".csv", ".txt", ".tsv", ".dat"))
        if not paths:
            raise RunFormatError(folder, "no profile tables (*.csv, *.txt, *.tsv, *.dat) in this folder")
    elif isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if laps is None:
        laps = _lap_numbers(paths)
    elif len(laps) != len(paths):
        raise RunFormatError(paths[0], f"{len(laps)} lap numbers for {len(paths)} scans", "laps")
    xs, hs, ls = [], [], []
    L = None if track_length is None else float(track_length)
    for p, n in zip(paths, laps):
        x, h, _ = read_profile(p, position_unit, height_unit)
        if L is None:
            dx = float(np.median(np.diff(np.sort(x)))) if x.size > 1 else float("nan")
            if not (math.isfinite(dx) and dx > 0 and x.min() < 2 * dx):
                raise RunFormatError(p, "cannot infer the track length from the positions: give track_length",
                                     "track_length")
            L = float(x.max() - x.min() + dx)
        if x.max() - x.min() > L * (1 + 1e-6):
            raise RunFormatError(p, f"positions span {x.max() - x.min():.4g} m, more than the track ({L:.4g} m)",
                                 "position")
        xs.append(np.mod(x, L))
        hs.append(h - np.nanmean(h) if np.isfinite(h).any() else h)
        ls.append(np.full(x.size, int(n), dtype=np.int32))
    x = np.concatenate(xs)
    ds = xr.Dataset(
        {"bed_behind": ("sample", np.concatenate(hs), {"units": "m", "long_name": "bed height after the lap",
                                                     "symbol": "h_n"})},
        coords={"x": ("sample", x, {"units": "m", "long_name": "track position"}),
                "lap": ("sample", np.concatenate(ls), {"long_name": "lap after which the bed was scanned"})},
    )
    ds.attrs.update({k: v for k, v in attrs.items() if v is not None})
    ds.attrs.update({"scene": scene, "track_length": L, "reader": "profile_scan",
                     "source_files": json.dumps([str(p) for p in paths]), "qc_flags": "[]"})
    ds.attrs.setdefault("run_id", paths[0].stem)
    return ds
