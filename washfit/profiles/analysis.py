"""One scan, from its file to a scans.csv row: read, units and geometry, modes, checks.

A scan fails (status ``failed``, the reason names the figure and the fix) when it cannot be read,
its units are unknown or implausible, less than :data:`MIN_COVERAGE` of the track holds heights,
no track mode lies in the band, or its band rms exceeds :data:`MAX_RMS_OVER_WAVELENGTH` of the
dominant wavelength (heights in the wrong unit: a sand ripple is far flatter than that). A scan
with flags is ``warn``; the flags are listed in :data:`FLAGS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.profiles.geometry import to_scan
from washfit.profiles.reader import read_table
from washfit.profiles.spectrum import mode_figures, scan_modes, seam_jump
from washfit.profiles.units import unit_name

__all__ = [
    "DEFAULT_BAND",
    "FLAGS",
    "MAX_RMS_OVER_WAVELENGTH",
    "MIN_COVERAGE",
    "ScanResult",
    "Settings",
    "analyze_scan",
]

#: Default band of ripple wavenumbers (the laws' domain, as in washfit.free.freeplow). [m-1]
DEFAULT_BAND = (10.0, 125.0)
#: Share of the track's bins that must hold a height. [1]
MIN_COVERAGE = 0.9
#: Band rms above this share of the dominant wavelength: heights in the wrong unit. [1]
MAX_RMS_OVER_WAVELENGTH = 0.1

#: Flags of a scan and what they mean.
FLAGS = {
    "near_tie": "the second-strongest band mode has at least 80 % of the peak's power",
    "dominant_at_band_edge": "the dominant mode is the band's first or last",
    "seam_jump": "the height steps where the lap closes (see seam_jump)",
    "gaps_interpolated": "some of the track holds no height; bins filled by periodic interpolation",
    "rows_not_sorted": "rows are not in position order (sorted before the seam check)",
    "position_unit_overrides_header": "the given position unit differs from the header's",
    "height_unit_overrides_header": "the given height unit differs from the header's",
    "position_unit_from_track_length": "no position unit named: the only one that spans the track",
}
_INFO = {"rows_not_sorted"}


@dataclass
class Settings:
    """How scans are read and analysed (the command's options).

    Attributes
    ----------
    band : tuple of float
        (KMIN, KMAX). [m-1]
    position_unit, height_unit : str or None
        Units given on the command line (override the manifest and the header).
    track_length : float or None
        Nominal track length (overrides the manifest's). [m]
    n_bins : int or None
        Bins over a lap. [1]
    min_coverage : float
        See :data:`MIN_COVERAGE`. [1]
    """

    band: tuple = DEFAULT_BAND
    position_unit: str | None = None
    height_unit: str | None = None
    track_length: float | None = None
    n_bins: int | None = None
    min_coverage: float = MIN_COVERAGE


@dataclass
class ScanResult:
    """One scan analysed: its scans.csv row, and its modes for the series and the report.

    Attributes
    ----------
    row : dict
    k : numpy.ndarray or None
        Mode wavenumbers. [m-1]
    A : numpy.ndarray or None
        Complex mode amplitudes. [m]
    profile : numpy.ndarray or None
        Binned profile. [m]
    """

    row: dict
    k: np.ndarray | None = None
    A: np.ndarray | None = None
    profile: np.ndarray | None = None

    @property
    def usable(self):
        return self.row["status"] in ("ok", "warn")


def _float(value):
    try:
        f = float(value)
    except (TypeError, ValueError):
        return float("nan")
    return f


def _pick(cli, meta, key):
    if cli is not None:
        return cli
    v = meta.get(key)
    return None if v is None or str(v).strip() == "" else v


def _base_row(entry):
    meta = dict(entry.meta)
    row = {
        "file": entry.file,
        "series": entry.series,
        "lap": entry.lap,
        "status": "failed",
        "reason": entry.refused,
        "velocity": _float(meta.pop("velocity", None)),
        "plow_mass": _float(meta.pop("plow_mass", None)),
    }
    for key in ("position_unit", "height_unit", "track_length"):
        meta.pop(key, None)
    row["_extra"] = meta
    return row


def _check_heights(path, figs, scan):
    lam = 2 * math.pi / figs["dominant_wavenumber"]
    rms = figs["band_rms"]
    if rms <= MAX_RMS_OVER_WAVELENGTH * lam:
        return
    g = 1e-3 if rms * 1e-3 <= MAX_RMS_OVER_WAVELENGTH * lam else 1e-6
    raise RunFormatError(
        path,
        f"band rms {rms:.4g} m is more than {MAX_RMS_OVER_WAVELENGTH:.0%} of the "
        f"dominant wavelength {lam:.4g} m: heights in the wrong unit? Read as "
        f"{scan.height_unit}; in {unit_name(scan.height_factor * g)} they would give "
        f"{rms * g:.4g} m: fix the header or give --height-unit",
        "height unit",
    )


def _check_height_range(path, scan):
    # The heights' spread against data_schema/plausibility.json's scan_height (a unit that
    # converts but is not the file's: heights in mm read as m span metres).
    from washfit.records.plausibility import check_quantity

    h = scan.h[np.isfinite(scan.h)]
    if h.size < 2:
        return
    unit = (str(scan.height_unit), "m", float(scan.height_factor))
    problem = check_quantity("scan_height", float(h.max() - h.min()), {"height_unit": unit})
    if problem is not None:
        raise RunFormatError(
            path, f"{problem.message}: fix the header or give --height-unit", "height unit"
        )


def _no_band(path, k, band, scan):
    step = k[1] if k.size > 1 else float("nan")
    return RunFormatError(
        path,
        f"no track mode in k = {band[0]:g}-{band[1]:g} m-1: the "
        f"{scan.track_length:.4g} m track (positions in {scan.position_unit}) has "
        f"modes every {step:.4g} m-1 up to {k[-1]:.4g} m-1",
        "band",
    )


def _measure(entry, settings, row):
    meta = entry.meta
    L = _pick(settings.track_length, meta, "track_length")
    table = read_table(entry.path)
    scan = to_scan(
        table,
        _pick(settings.position_unit, meta, "position_unit"),
        _pick(settings.height_unit, meta, "height_unit"),
        None if L is None else _float(L),
    )
    row.update(
        track_length=scan.track_length,
        position_unit=scan.position_unit,
        height_unit=scan.height_unit,
        n_points=int(table.position.size),
    )
    k, A, prof, cov = scan_modes(scan.x, scan.h, scan.track_length, settings.n_bins)
    row["coverage"] = cov
    if cov < settings.min_coverage:
        raise RunFormatError(
            entry.path,
            f"coverage {cov:.1%}: only that share of the track holds heights "
            f"(NaN gaps, dropouts or a partial scan); the limit is "
            f"{settings.min_coverage:.0%}",
            "coverage",
        )
    figs = mode_figures(k, A, settings.band)
    if figs is None:
        raise _no_band(entry.path, k, settings.band, scan)
    _check_heights(entry.path, figs, scan)
    _check_height_range(entry.path, scan)
    jump, jumped = seam_jump(scan.x, scan.h, scan.track_length, figs["band_rms"])
    flags = list(scan.flags)
    for name in ("near_tie", "dominant_at_band_edge"):
        if figs.pop(name):
            flags.append(name)
    if jumped:
        flags.append("seam_jump")
    if cov < 1.0:
        flags.append("gaps_interpolated")
    figs["dominant_wavelength"] = 2 * math.pi / figs["dominant_wavenumber"]
    row.update(figs, seam_jump=jump, near_tie="near_tie" in flags)
    return flags, k, A, prof


def analyze_scan(entry, settings=None):
    """Analyse one scan file into its scans.csv row (never raises for a bad file: it fails).

    Parameters
    ----------
    entry : washfit.profiles.naming.ScanEntry
        The file, its series, lap and manifest values.
    settings : Settings, optional

    Returns
    -------
    ScanResult
        ``row`` holds file, series, lap, status ("ok" / "warn" / "failed"), reason,
        track_length [m], dominant_mode [1], dominant_wavenumber [m-1], dominant_wavelength [m],
        dominant_amplitude [m], band_rms [m], total_rms [m], unevenness_rms [m],
        second_mode [1], near_tie, seam_jump [m], coverage [1], flags, and velocity [m s-1],
        plow_mass [kg], position_unit, height_unit, n_points, noise_floor [m],
        second_power_ratio [1], n_band_modes.

    Raises
    ------
    OSError
        Only when the file cannot be opened for a reason other than its absence.
    """
    settings = settings or Settings()
    row = _base_row(entry)
    if entry.refused:
        return ScanResult(row)
    try:
        flags, k, A, prof = _measure(entry, settings, row)
    except RunFormatError as exc:
        row["reason"] = exc.message + (f" [{exc.field}]" if exc.field else "")
        return ScanResult(row)
    warn = [f for f in flags if f not in _INFO]
    row["status"] = "warn" if warn else "ok"
    row["reason"] = "; ".join(f"{f}: {FLAGS.get(f, f)}" for f in warn)
    row["flags"] = ";".join(flags)
    return ScanResult(row, k, A, prof)
