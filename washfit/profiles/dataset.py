"""Scans as a free-run dataset for :func:`washfit.free.freeplow.analyze_free_run` (the Python path).

:func:`read_profile` reads one table (any layout :mod:`washfit.profiles.reader` reads) in metres;
:func:`read_profile_scans` turns one file per lap into a dataset that
:func:`washfit.free.freeplow.analyze_free_run` accepts (dim ``sample``, coords ``x`` [m] and
``lap``, variable ``bed_behind`` [m], attrs ``scene``, ``track_length``). Laps come from the caller
or the file names (the rule of :mod:`washfit.profiles.naming`): never renumbered.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.profiles.geometry import TRACK_TOLERANCE, unit_factor
from washfit.profiles.naming import discover
from washfit.profiles.reader import read_table

__all__ = ["read_profile", "read_profile_scans"]


def _unit(table, given, what, col):
    f = unit_factor(table.path, given, what)
    if f is None:
        f = table.position_header_unit if col == 0 else table.height_header_unit
    if f is None:
        got = f"header {table.header[col]!r}" if table.header else "no header"
        raise RunFormatError(
            table.path,
            f"the unit of the {what} column is unknown ({got}): put it in "
            f"the header, e.g. '{what} [mm]', or give it explicitly",
            f"{what} unit",
        )
    return f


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
    table = read_table(path)
    pu = _unit(table, position_unit, "position", 0)
    hu = _unit(table, height_unit, "height", 1)
    return table.position * pu, table.height * hu, (list(table.header) if table.header else None)


def _files_and_laps(paths, laps):
    if isinstance(paths, (str, Path)) and Path(paths).is_dir():
        disc = discover([paths])
        bad = [f"{e.file}: {e.refused}" for e in disc.entries if e.refused]
        if bad:
            raise RunFormatError(paths, "scans refused:\n  " + "\n  ".join(bad), "lap")
        entries = sorted(disc.entries, key=lambda e: e.lap)
        if not entries:
            raise RunFormatError(
                paths, "no profile tables (*.csv, *.txt, *.tsv, *.dat) in this folder"
            )
        return [e.path for e in entries], [e.lap for e in entries] if laps is None else laps
    paths = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if laps is None:
        disc = discover(paths)
        bad = [f"{e.file}: {e.refused or 'no lap in the name'}" for e in disc.entries if e.refused]
        if bad or len(disc.entries) != len(paths):
            raise RunFormatError(
                paths[0],
                "lap numbers cannot be read from the names (give laps=):\n  "
                + "\n  ".join(bad or [str(p) for p in paths]),
                "laps",
            )
        laps = [e.lap for e in disc.entries]
    if len(laps) != len(paths):
        raise RunFormatError(paths[0], f"{len(laps)} lap numbers for {len(paths)} scans", "laps")
    return paths, list(laps)


def read_profile_scans(
    paths,
    position_unit=None,
    height_unit=None,
    track_length=None,
    laps=None,
    scene="free_flat",
    **attrs,
):
    """Read one profile scan per lap into a dataset, as a free run's for ``analyze_free_run``.

    The dataset is what :func:`washfit.free.freeplow.analyze_free_run` takes.

    Parameters
    ----------
    paths : sequence of path-like, or a folder
        One table per lap (a folder: its scans, by the rule of :mod:`washfit.profiles.naming`).
    position_unit, height_unit : str or float, optional
        Units of the columns when the headers do not say. [m]
    track_length : float, optional
        Track length L; default the first scan's span plus one step. [m]
    laps : sequence of int, optional
        Lap number of each scan (the bed after that lap); default from the file names (a name
        without a single lap number is refused, never renumbered).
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
        When a file cannot be read (see :func:`read_profile`), its lap is ambiguous, positions
        exceed the track by more than the relative tolerance, or the track length can be neither
        given nor inferred.
    """
    import xarray as xr

    paths, laps = _files_and_laps(paths, laps)
    xs, hs, ls = [], [], []
    L = None if track_length is None else float(track_length)
    for p, n in zip(paths, laps):
        x, h, _ = read_profile(p, position_unit, height_unit)
        span = float(x.max() - x.min())
        if L is None:
            d = np.diff(np.sort(x))
            d = d[d > 0]
            if d.size == 0:
                raise RunFormatError(
                    p,
                    "cannot infer the track length from the positions: give track_length",
                    "track_length",
                )
            L = span + float(np.median(d))
        if span > L * (1 + TRACK_TOLERANCE):
            raise RunFormatError(
                p,
                f"positions span {span:.6g} m, more than the track ({L:.6g} m, "
                f"tolerance {TRACK_TOLERANCE:.1%})",
                "position",
            )
        xs.append(np.mod(x, L))
        hs.append(h - np.nanmean(h) if np.isfinite(h).any() else h)
        ls.append(np.full(x.size, int(n), dtype=np.int32))
    ds = xr.Dataset(
        {
            "bed_behind": (
                "sample",
                np.concatenate(hs),
                {"units": "m", "long_name": "bed height after the lap", "symbol": "h_n"},
            )
        },
        coords={
            "x": ("sample", np.concatenate(xs), {"units": "m", "long_name": "track position"}),
            "lap": (
                "sample",
                np.concatenate(ls),
                {"long_name": "lap after which the bed was scanned"},
            ),
        },
    )
    ds.attrs.update({k: v for k, v in attrs.items() if v is not None})
    ds.attrs.update(
        {
            "scene": scene,
            "track_length": L,
            "reader": "profile_scan",
            "source_files": json.dumps([str(p) for p in paths]),
            "qc_flags": "[]",
        }
    )
    ds.attrs.setdefault("run_id", paths[0].stem)
    return ds
