"""The files ``washfit profiles`` writes, through the results layer, :mod:`washfit.records.results`.

scans.csv and series.csv (:func:`washfit.records.results.scans_table`,
:func:`~washfit.records.results.series_table`), profiles.json
(:class:`washfit.records.results.ProfilesSummary`), profiles_spectra.json
(:class:`washfit.records.results.ProfileSpectra`). Every file is written atomically. Units are SI,
as listed in :data:`washfit.records.results.SCAN_UNITS` and
:data:`~washfit.records.results.SERIES_UNITS` (also in profiles.json under ``units``).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.docs import fill_doc
from washfit.records import spectra as spectra_nc
from washfit.records.results import (
    SCAN_COLUMNS,
    SCAN_UNITS,
    SERIES_COLUMNS,
    SERIES_UNITS,
    ProfileSpectra,
    ProfilesSummary,
    scans_table,
    series_table,
    write_profile_table,
)

__all__ = [
    "OUTPUT_FILES",
    "SCANS_CSV",
    "SCAN_COLUMNS",
    "SCAN_UNITS",
    "SERIES_COLUMNS",
    "SERIES_CSV",
    "SERIES_UNITS",
    "SPECTRA_JSON",
    "SPECTRA_NC",
    "SUMMARY_JSON",
    "scans_frame",
    "series_frame",
    "spectra_dataset",
    "spectra_record",
    "write_outputs",
]

SCANS_CSV, SERIES_CSV = "scans.csv", "series.csv"
SUMMARY_JSON, SPECTRA_JSON = ProfilesSummary.FILE, ProfileSpectra.FILE
#: Every usable scan's mode spectrum as a Dataset (:mod:`washfit.records.spectra`).
SPECTRA_NC = "spectra.nc"
#: What washfit profiles writes besides the report.
OUTPUT_FILES = (SCANS_CSV, SERIES_CSV, SUMMARY_JSON, SPECTRA_JSON, SPECTRA_NC)
#: Most points of a profile kept for the report. [1]
MAX_PROFILE_POINTS = 512


def scans_frame(results):
    """scans.csv as a DataFrame: the fixed columns, then the manifest's other columns.

    Parameters
    ----------
    results : list of washfit.profiles.analysis.ScanResult
        One per scan. [-]

    Returns
    -------
    pandas.DataFrame
        One row per scan.

    Raises
    ------
    ValueError
        When a whole-number column holds a fraction (a bug, not a user error).
    """
    rows = []
    for r in results:
        row = {c: r.row.get(c) for c in SCAN_COLUMNS}
        row.update({k: v for k, v in r.row.get("_extra", {}).items() if k not in SCAN_UNITS})
        rows.append(row)
    return scans_table(rows)


def series_frame(rows, results=()):
    """series.csv as a DataFrame, with the manifest columns that are constant within a series.

    Parameters
    ----------
    rows : list of dict
        From :func:`washfit.profiles.series.analyze_series`.
    results : list of ScanResult, optional
        The scans, for their manifest columns.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    KeyError
        When a row lacks ``series``.
    """
    extra = {}
    for r in results:
        for key, val in r.row.get("_extra", {}).items():
            extra.setdefault(r.row["series"], {}).setdefault(key, set()).add(str(val))
    out = []
    for row in rows:
        row = dict(row)
        for key, vals in extra.get(row["series"], {}).items():
            if len(vals) == 1 and key not in SERIES_UNITS:
                row[key] = next(iter(vals))
        out.append(row)
    return series_table(out)


def _thin(profile):
    n = profile.size
    step = max(1, math.ceil(n / MAX_PROFILE_POINTS))
    m = n // step
    return profile[: m * step].reshape(m, step).mean(axis=1), step


def _scan_record(r, k_max):
    prof, step = _thin(r.profile)
    L = r.row["track_length"]
    keep = (r.k > 0) & (r.k <= k_max)
    return {
        "file": r.row["file"],
        "lap": r.row["lap"],
        "track_length": L,
        "x": ((np.arange(prof.size) + 0.5) * step * L / r.profile.size).tolist(),
        "height": prof.tolist(),
        "k": r.k[keep].tolist(),
        "amplitude": np.abs(r.A[keep]).tolist(),
        "dominant_mode": r.row["dominant_mode"],
        "noise_floor": r.row["noise_floor"],
    }


def spectra_record(series_rows, results, band):
    """The first and last profile and mode spectrum of each series, for the report.

    Parameters
    ----------
    series_rows : list of dict
    results : list of ScanResult
    band : tuple of float
        (KMIN, KMAX). [m-1]

    Returns
    -------
    washfit.records.results.ProfileSpectra
        ``band`` [m-1] and ``series``: name -> {fixed_modes, first, last} with x [m], height [m],
        k [m-1], amplitude [m] up to 1.5 KMAX.

    Raises
    ------
    KeyError
        When a series row has no usable scan among `results`.
    """
    by = {}
    for r in results:
        if r.usable:
            by.setdefault(r.row["series"], []).append(r)
    out = {}
    for row in series_rows:
        scans = sorted(by[row["series"]], key=lambda r: r.row["lap"])
        fixed = [int(j) for j in row["fixed_modes"].split(";") if j]
        out[row["series"]] = {
            "fixed_modes": fixed,
            "first": _scan_record(scans[0], 1.5 * band[1]),
            "last": _scan_record(scans[-1], 1.5 * band[1]),
        }
    return ProfileSpectra(band=[float(b) for b in band], series=out)


def spectra_dataset(results):
    """Every usable scan's mode spectrum as the spectra Dataset (spectra.nc).

    Parameters
    ----------
    results : list of washfit.profiles.analysis.ScanResult
        The scans. [-]

    Returns
    -------
    xarray.Dataset
        See :func:`washfit.records.spectra.spectra_dataset`.

    Raises
    ------
    ValueError
        When a scan's wavenumbers and amplitudes differ in length.
    """
    scans = [
        (
            r.row["file"],
            r.row["series"],
            r.row["lap"],
            r.row["track_length"],
            r.k,
            r.A,
            r.row["noise_floor"],
        )
        for r in results
        if r.usable and r.k is not None
    ]
    return spectra_nc.spectra_dataset(scans)


@fill_doc
def write_outputs(out_dir, scans, series, summary, spectra, spectra_ds=None):
    """Write the four files into `out_dir` (created when missing).

    Parameters
    ----------
    out_dir : pathlib.Path
        The output folder. [-]
    %(profiles_outputs)s
    spectra_ds : xarray.Dataset, optional
        Every scan's spectrum (:func:`spectra_dataset`), written as spectra.nc. [-]

    Returns
    -------
    list of pathlib.Path
        The files written (:data:`OUTPUT_FILES` in `out_dir`).

    Raises
    ------
    OSError
        When a file cannot be written (the previous one is then intact).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f for f in OUTPUT_FILES]
    write_profile_table(paths[0], scans)
    write_profile_table(paths[1], series)
    summary.write(paths[2])
    spectra.write(paths[3])
    if spectra_ds is None:
        return paths[:4]
    spectra_nc.write_spectra_nc(paths[4], spectra_ds)
    return paths
