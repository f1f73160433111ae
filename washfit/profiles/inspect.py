"""``washfit inspect`` and ``washfit validate`` on a lab profile scan: what the file holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.profiles.reader import SPREADSHEET_SUFFIXES, TABLE_SUFFIXES, read_table
from washfit.profiles.units import unit_name

__all__ = ["is_scan_file", "scan_lines"]


def is_scan_file(path):
    """Whether `path` is to be read as a lab profile scan rather than a rig run.

    Parameters
    ----------
    path : path-like
        The file. [-]

    Returns
    -------
    bool
        True for text tables other than CSV (``.txt``, ``.tsv``, ``.dat``, ...) and spreadsheets;
        a CSV is a scan when it has no JSON sidecar (a rig CSV run has one) and two or three
        columns.

    Raises
    ------
    None
        An unreadable CSV is not a scan (False): the run reader then says why.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in SPREADSHEET_SUFFIXES or (suffix in TABLE_SUFFIXES and suffix != ".csv"):
        return True
    if suffix != ".csv" or path.with_suffix(".json").exists():
        return False
    try:
        return read_table(path).n_columns <= 3
    except RunFormatError:
        return False


def scan_lines(path, position_unit=None, height_unit=None, track_length=None):
    """Human-readable lines describing a scan file, and its modes when its units are known.

    Parameters
    ----------
    path : path-like
    position_unit, height_unit : str, optional
        Units when the header names none. [m]
    track_length : float, optional
        Nominal L. [m]

    Returns
    -------
    list of str

    Raises
    ------
    RunFormatError
        When the file cannot be read as a scan (the file and the line or field are named).
    """
    from washfit.profiles.analysis import Settings, analyze_scan
    from washfit.profiles.naming import discover

    path = Path(path)
    t = read_table(path)
    head = " | ".join(t.header) if t.header else "none"
    units = [
        unit_name(u) if u else "not named" for u in (t.position_header_unit, t.height_header_unit)
    ]
    lines = [
        f"lab profile scan {path.name}  (analyse scans with: washfit profiles INPUT... --out OUT)",
        (
            f"  table    {t.position.size} rows from line {t.first_data_line}, {t.n_columns} "
            f"columns, {t.delimiter}-separated, decimal '{t.decimal}'"
        ),
        f"  header   {head}; units: position {units[0]}, height {units[1]}",
        (
            f"  values   position [{t.position.min():.6g}, {t.position.max():.6g}], height "
            f"{int(np.isnan(t.height).sum())} missing"
        ),
    ]
    disc = discover([path])
    entry = disc.entries[0] if disc.entries else None
    if entry is None:
        return lines + [
            f"  lap      none: {disc.ignored[0][1] if disc.ignored else 'not a scan name'}"
        ]
    lines.append(f"  lap      {entry.lap if entry.lap is not None else 'none: ' + entry.refused}")
    res = analyze_scan(
        entry,
        Settings(position_unit=position_unit, height_unit=height_unit, track_length=track_length),
    )
    r = res.row
    if r["status"] == "failed" and not entry.refused:
        return lines + [f"  analysis failed: {r['reason']}"]
    if entry.refused:
        return lines
    return lines + [
        (
            f"  track    L = {r['track_length']:.6g} m (positions in {r['position_unit']}), "
            f"coverage {r['coverage']:.1%}"
        ),
        (
            f"  modes    dominant j = {r['dominant_mode']} (λ = {r['dominant_wavelength']:.4g} m, "
            f"|A| = {r['dominant_amplitude']:.4g} m), band rms {r['band_rms']:.4g} m, second j = "
            f"{r['second_mode']}"
        ),
        f"  status   {r['status']}" + (f": {r['reason']}" if r["reason"] else ""),
    ]
