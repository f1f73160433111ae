"""The files ``washfit profiles`` writes: scans.csv, series.csv, profiles.json, profiles_spectra.json.

Every file is written atomically (:mod:`washfit.atomic`). Units are SI, as listed in
:data:`SCAN_UNITS` and :data:`SERIES_UNITS` (also in profiles.json under ``units``).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.atomic import write_json, write_text

__all__ = ["SCANS_CSV", "SCAN_COLUMNS", "SCAN_UNITS", "SERIES_COLUMNS", "SERIES_CSV", "SERIES_UNITS",
           "SPECTRA_JSON", "SUMMARY_JSON", "scans_frame", "series_frame", "spectra_record",
           "write_outputs"]

SCANS_CSV, SERIES_CSV = "scans.csv", "series.csv"
SUMMARY_JSON, SPECTRA_JSON = "profiles.json", "profiles_spectra.json"

#: scans.csv: column -> unit ("1" dimensionless, "" for text).
SCAN_UNITS = {
    "file": "", "series": "", "lap": "1", "status": "", "reason": "", "track_length": "m",
    "dominant_mode": "1", "dominant_wavenumber": "m-1", "dominant_wavelength": "m",
    "dominant_amplitude": "m", "band_rms": "m", "total_rms": "m", "unevenness_rms": "m",
    "second_mode": "1", "near_tie": "", "seam_jump": "m", "coverage": "1", "flags": "",
    "velocity": "m s-1", "plow_mass": "kg", "noise_floor": "m", "second_power_ratio": "1",
    "n_band_modes": "1", "n_points": "1", "position_unit": "", "height_unit": "",
}
SCAN_COLUMNS = list(SCAN_UNITS)
#: series.csv: column -> unit.
SERIES_UNITS = {
    "series": "", "velocity": "m s-1", "plow_mass": "kg", "first_lap": "1", "last_lap": "1",
    "n_scans": "1", "sigma_band": "1", "sigma_band_stderr": "1", "sigma_mode": "1",
    "sigma_mode_stderr": "1", "wavelength_first": "m", "wavelength_last": "m", "fixed_modes": "",
    "flags": "", "dominant_mode": "1", "dominant_wavenumber": "m-1", "n_failed": "1",
    "track_length": "m",
}
SERIES_COLUMNS = list(SERIES_UNITS)
#: Most points of a profile kept for the report. [1]
MAX_PROFILE_POINTS = 512


def scans_frame(results):
    """scans.csv as a DataFrame: the fixed columns, then the manifest's other columns.

    Parameters
    ----------
    results : list of washfit.profiles.analysis.ScanResult

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    KeyError
        When a row lacks ``status``.
    """
    import pandas as pd

    rows, extra_cols = [], []
    for r in results:
        row = {c: r.row.get(c) for c in SCAN_COLUMNS}
        for key, val in r.row.get("_extra", {}).items():
            if key not in SCAN_UNITS:
                row[key] = val
                if key not in extra_cols:
                    extra_cols.append(key)
        rows.append(row)
    frame = pd.DataFrame(rows, columns=SCAN_COLUMNS + extra_cols)
    frame["lap"] = frame["lap"].astype("Int64")
    for c in ("dominant_mode", "second_mode", "n_band_modes", "n_points"):
        frame[c] = pd.to_numeric(frame[c]).astype("Int64")
    frame["flags"] = frame["flags"].fillna("")
    return frame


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
    import pandas as pd

    extra = {}
    for r in results:
        for key, val in r.row.get("_extra", {}).items():
            extra.setdefault(r.row["series"], {}).setdefault(key, set()).add(str(val))
    out, cols = [], list(SERIES_COLUMNS)
    for row in rows:
        row = dict(row)
        for key, vals in extra.get(row["series"], {}).items():
            if len(vals) == 1 and key not in SERIES_UNITS:
                row[key] = next(iter(vals))
                if key not in cols:
                    cols.append(key)
        out.append(row)
    return pd.DataFrame(out, columns=cols)


def _thin(profile):
    n = profile.size
    step = max(1, math.ceil(n / MAX_PROFILE_POINTS))
    m = n // step
    return profile[: m * step].reshape(m, step).mean(axis=1), step


def _scan_record(r, k_max):
    prof, step = _thin(r.profile)
    L = r.row["track_length"]
    keep = (r.k > 0) & (r.k <= k_max)
    return {"file": r.row["file"], "lap": r.row["lap"], "track_length": L,
            "x": ((np.arange(prof.size) + 0.5) * step * L / r.profile.size).tolist(),
            "height": prof.tolist(), "k": r.k[keep].tolist(), "amplitude": np.abs(r.A[keep]).tolist(),
            "dominant_mode": r.row["dominant_mode"], "noise_floor": r.row["noise_floor"]}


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
    dict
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
        out[row["series"]] = {"fixed_modes": fixed, "first": _scan_record(scans[0], 1.5 * band[1]),
                              "last": _scan_record(scans[-1], 1.5 * band[1])}
    return {"band": list(band), "series": out}


def _csv(frame):
    return frame.to_csv(index=False, float_format="%.8g")


def write_outputs(out_dir, scans, series, summary, spectra):
    """Write the four files into `out_dir` (created when missing).

    Parameters
    ----------
    out_dir : pathlib.Path
    scans, series : pandas.DataFrame
    summary, spectra : dict

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    OSError
        When a file cannot be written (the previous one is then intact).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / SCANS_CSV, out_dir / SERIES_CSV, out_dir / SUMMARY_JSON, out_dir / SPECTRA_JSON]
    write_text(paths[0], _csv(scans))
    write_text(paths[1], _csv(series))
    write_json(paths[2], summary)
    # Compact: arrays of numbers for the figures, not for reading by eye.
    write_json(paths[3], spectra, indent=None, separators=(",", ":"))
    return paths
