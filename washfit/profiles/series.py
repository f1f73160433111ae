"""The scans of one experiment (a series), from first to last lap: growth, wavelength, fixed modes.

Lap numbers are used as given: σ is per lap, the slope of ln(amplitude) against the lap number
(:func:`washfit.free.freeplow.fit_growth` with nothing skipped: a scan is the bed after that lap,
not a shaped bed the plow was released on). Two estimates:

- ``sigma_band_rms``: the plain growth of scans.csv's ``band_rms`` (what a lab computes from
  scans.csv, ln(rms_last / rms_first) / laps with two scans), the noise floor left in;
- ``sigma_band`` from each scan's band rms (every scan in its own spectrum, over the band),
  less the noise floor's expected share n s² of the band's power (n modes, s the scan's floor,
  see :mod:`washfit.profiles.spectrum`; without it σ is biased towards 0 by the floor); its
  per-scan error from the floor: var(Σ|A_j|²/2) = s² Σ max(|A_j|² − 2s², 0) + n s⁴.
- ``sigma_mode`` from the complex amplitude of the last scan's dominant mode in every scan;
  its per-scan error from the mean power of the 4 modes on each side (the local noise floor).

With two scans the errors come from those floors alone; with three or more they are scaled up by
the reduced χ² when the scans scatter more than the floors say.

Fixed modes (track unevenness, not ripples): modes j ≥ 1 up to the band's top whose amplitude
is at least :data:`FIXED_MIN_SNR` local noise floors in every scan, and whose complex amplitude
changes between consecutive scans by no more than the noise allows (:data:`FIXED_Z` standard
errors of the difference, from the local floors) or :data:`FIXED_TOLERANCE` of its magnitude,
whichever is larger. The local floor of mode j: s² = median |A_i|² / (2 ln 2) over the
:data:`NEIGHBOURS` modes on each side (the median: robust to the fixed modes among them).

Saturation (``growth_likely_saturated``): the band rms grew (σ_band more than 2 standard errors
above 0) and the scans are more than :data:`SATURATION_LAPS` laps apart. The paper fits
exponential growth over the first ten rotations only and growth saturates later (Fig. 8), so σ
over a longer span is a lower bound of the linear growth rate.
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.errors import WashfitError
from washfit.free.freeplow import fit_growth
from washfit.profiles.geometry import TRACK_TOLERANCE
from washfit.profiles.spectrum import band_indices

__all__ = [
    "FIXED_MIN_SNR",
    "FIXED_TOLERANCE",
    "FIXED_Z",
    "SATURATION_LAPS",
    "SERIES_FLAGS",
    "analyze_series",
    "fixed_modes",
]

#: A fixed mode stands this many noise floors above the floor in every scan. [1]
FIXED_MIN_SNR = 5.0
#: ... and its complex amplitude changes by at most this many standard errors ... [1]
FIXED_Z = 3.0
#: ... or this share of its magnitude. [1]
FIXED_TOLERANCE = 0.1
#: Scans further apart than this many laps, with growth: σ is likely a lower bound. [1]
SATURATION_LAPS = 10
#: Neighbouring modes on each side for the local noise floor of sigma_mode. [1]
NEIGHBOURS = 4

#: Flags of a series and what they mean.
SERIES_FLAGS = {
    "growth_likely_saturated": (
        f"the band rms grew over more than {SATURATION_LAPS} laps: growth has likely saturated, "
        "sigma is a lower bound of the linear growth rate"
    ),
    "dominant_mode_fixed": "the last scan's dominant mode is a fixed mode (track unevenness)",
    "dominant_mode_changed": "the first and last scans have different dominant modes",
    "first_scan_at_noise_floor": "the dominant mode is within 3 noise floors in the first scan: "
    "sigma_mode is then a lower bound",
    "track_length_differs": "the scans' track lengths differ by more than the tolerance",
    "velocity_differs": "the scans give different velocities",
    "plow_mass_differs": "the scans give different plow masses",
    "near_tie": "a scan's dominant mode is a near tie with its second mode",
    "scans_failed": "some of the series' scans failed (see scans.csv)",
}


#: A dominant mode counts as resolved in a scan when its amplitude exceeds this many local noise
#: floors (:func:`_noise_at`) and it is no near tie with the second mode. [1]
RESOLVED_FLOORS = 3.0

WAVELENGTH_CHANGE_CRITERION = (
    "the dominant mode of the first and of the last scan differ by more than one track mode "
    "(|j_first - j_last| >= 2, one mode being the spacing of the wavelengths L/j) and each stands "
    f"above {RESOLVED_FLOORS:g} local noise floors without a near tie with its second mode"
)


def wavelength_change(first, last, A_first, A_last):
    """Change of the dominant wavelength over a series, in metres and in track modes.

    Parameters
    ----------
    first, last : dict
        scans.csv rows of the first and last scan (dominant_mode, dominant_wavelength,
        near_tie). [-]
    A_first, A_last : numpy.ndarray of complex
        Their mode amplitudes. [m]

    Returns
    -------
    dict
        ``wavelength_change`` (lambda_last - lambda_first) [m], ``wavelength_change_modes``
        (j_first - j_last: > 0 when the wavelength grows) [1], ``wavelength_change_spacing`` (the
        spacing L/j - L/(j + 1) of the wavelengths at the first scan's mode) [m],
        ``wavelength_change_significant`` ("True" / "False", :data:`WAVELENGTH_CHANGE_CRITERION`).
    """
    j0, j1 = int(first["dominant_mode"]), int(last["dominant_mode"])
    lam0, lam1 = float(first["dominant_wavelength"]), float(last["dominant_wavelength"])

    def resolved(row, A, j):
        return (
            not bool(row.get("near_tie"))
            and j < A.size
            and abs(A[j]) > RESOLVED_FLOORS * _noise_at(A, j)
        )

    sig = abs(j0 - j1) >= 2 and resolved(first, A_first, j0) and resolved(last, A_last, j1)
    return {
        "wavelength_change": lam1 - lam0,
        "wavelength_change_modes": j0 - j1,
        "wavelength_change_spacing": lam0 / (j0 + 1) if j0 > 0 else float("nan"),
        "wavelength_change_significant": str(bool(sig)),
    }


class SeriesError(WashfitError, ValueError):
    """A series cannot be analysed (fewer than two usable scans)."""


def _noise_at(A, j, width=NEIGHBOURS):
    nb = [i for i in range(j - width, j + width + 1) if i != j and 1 <= i < A.size]
    return math.sqrt(np.mean(np.abs(A[nb]) ** 2) / 2.0) if nb else float("nan")


def band_signal(A, idx, s):
    """Band rms less the noise floor's share, and its standard error.

    Parameters
    ----------
    A : numpy.ndarray of complex
        Mode amplitudes. [m]
    idx : numpy.ndarray of int
        The band's modes.
    s : float
        Noise floor per component. [m]

    Returns
    -------
    rms : float
        (Σ |A_j|²/2 − n s²)^½, NaN when the floor holds it all. [m]
    stderr : float
        From var(Σ|A_j|²/2) = s² Σ max(|A_j|² − 2s², 0) + n s⁴. [m]

    Raises
    ------
    IndexError
        When `idx` holds a mode beyond `A`.
    """
    a2 = np.abs(A[idx]) ** 2
    P = a2.sum() / 2.0 - idx.size * s * s
    var = s * s * np.maximum(a2 - 2 * s * s, 0.0).sum() + idx.size * s**4
    if not P > 0:
        return float("nan"), float("nan")
    return math.sqrt(P), math.sqrt(var) / (2 * math.sqrt(P))


def local_floors(A, width=NEIGHBOURS):
    """Per-component noise floor of every mode from its neighbours' median power.

    Parameters
    ----------
    A : numpy.ndarray of complex
        Mode amplitudes A_j. [m]
    width : int, optional
        Neighbours on each side. [1]

    Returns
    -------
    numpy.ndarray
        s_j (NaN for j = 0). [m]

    Raises
    ------
    ValueError
        When `width` is negative.
    """
    p = np.abs(A) ** 2
    n = p.size
    out = np.full(n, np.nan)
    if n < 3:
        return out
    j = np.arange(1, n)
    off = np.concatenate([np.arange(-width, 0), np.arange(1, width + 1)])
    # Neighbours beyond either end are reflected back into 1 .. n-1 (a few modes at the ends).
    idx = j[:, None] + off[None, :]
    idx = np.where(idx < 1, 2 - idx, idx)
    idx = np.where(idx > n - 1, 2 * (n - 1) - idx, idx)
    idx = np.clip(idx, 1, n - 1)
    out[1:] = np.sqrt(np.median(p[idx], axis=1) / (2 * math.log(2)))
    return out


def fixed_modes(amplitudes, j_max):
    """Modes whose amplitude and phase stay put from scan to scan (track unevenness).

    Parameters
    ----------
    amplitudes : sequence of numpy.ndarray of complex
        A_j per scan, in lap order. [m]
    j_max : int
        Highest mode considered. [1]

    Returns
    -------
    list of int
        The fixed modes j.

    Raises
    ------
    ValueError
        When `amplitudes` is empty.
    """
    n = min(min(a.size for a in amplitudes), j_max + 1)
    A = np.array([a[:n] for a in amplitudes])
    s = np.array([local_floors(a[:n]) for a in amplitudes])
    A, s = A[:, 1:], s[:, 1:]
    strong = np.all(np.abs(A) >= FIXED_MIN_SNR * s, axis=0)
    d = np.abs(np.diff(A, axis=0))
    allowed = np.maximum(
        FIXED_Z * np.hypot(s[1:], s[:-1]),
        FIXED_TOLERANCE * np.maximum(np.abs(A[1:]), np.abs(A[:-1])),
    )
    still = np.all(d <= allowed, axis=0)
    return [int(j) + 1 for j in np.flatnonzero(strong & still)]


def _same(values, rel=1e-6):
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return float("nan"), False
    return float(v[0]), bool(np.any(np.abs(v - v[0]) > rel * max(abs(v[0]), 1e-300)))


def _growth(laps, amp, err):
    try:
        fit = fit_growth(laps, amp, err, skip=0, transient_z=np.inf, min_laps=2)
    except WashfitError:
        return float("nan"), float("nan")
    return fit["sigma"], fit["sigma_stderr"]


def _rates(scans, band):
    laps = np.array([r.row["lap"] for r in scans], dtype=float)
    rms, rms_err = np.array(
        [band_signal(r.A, band_indices(r.k, band), r.row["noise_floor"]) for r in scans]
    ).T
    j = int(scans[-1].row["dominant_mode"])
    amp = np.array([abs(r.A[j]) if j < r.A.size else np.nan for r in scans])
    amp_err = np.array([_noise_at(r.A, j) if j < r.A.size else np.nan for r in scans])
    sb, sbe = _growth(laps, rms, rms_err)
    # scans.csv's own band_rms (the floor kept in), as a lab computes ln(rms_b / rms_a) / laps
    plain = np.array([r.row["band_rms"] for r in scans], dtype=float)
    sp, spe = _growth(laps, plain, rms_err)
    sm, sme = _growth(laps, amp, amp_err)
    return j, (sb, sbe), (sp, spe), (sm, sme), amp[0] < 3 * amp_err[0]


def analyze_series(series, results, band, n_failed=0):
    """One series.csv row from the usable scans of one series.

    Parameters
    ----------
    series : str
        The series' name.
    results : list of washfit.profiles.analysis.ScanResult
        Its usable scans (at least two).
    band : tuple of float
        (KMIN, KMAX). [m-1]
    n_failed : int, optional
        Its scans that failed. [1]

    Returns
    -------
    dict
        series, velocity [m s-1], plow_mass [kg], first_lap, last_lap, n_scans, sigma_band [1],
        sigma_band_stderr [1] (floor-corrected), sigma_band_rms [1], sigma_band_rms_stderr [1]
        (of scans.csv's band_rms as written), sigma_mode [1], sigma_mode_stderr [1],
        wavelength_first [m], wavelength_last [m], wavelength_change [m],
        wavelength_change_modes [1], wavelength_change_spacing [m], wavelength_change_significant
        (:func:`wavelength_change`), fixed_modes (";"-joined j), flags, and
        dominant_mode [1], dominant_wavenumber [m-1], n_failed, track_length [m].

    Raises
    ------
    SeriesError
        When fewer than two scans are given, or two share a lap.
    """
    scans = sorted(results, key=lambda r: r.row["lap"])
    if len(scans) < 2:
        raise SeriesError(
            f"series {series!r}: {len(scans)} usable scan(s); a growth rate needs two"
        )
    flags = []
    Ls = [r.row["track_length"] for r in scans]
    if max(Ls) > min(Ls) * (1 + TRACK_TOLERANCE):
        flags.append("track_length_differs")
    v, v_diff = _same([r.row["velocity"] for r in scans])
    m, m_diff = _same([r.row["plow_mass"] for r in scans])
    flags += ["velocity_differs"] * v_diff + ["plow_mass_differs"] * m_diff
    j, (sb, sbe), (sp, spe), (sm, sme), at_floor = _rates(scans, band)
    top = int(band_indices(scans[-1].k, band)[-1])
    fixed = fixed_modes([r.A for r in scans], top)
    first, last = scans[0].row, scans[-1].row
    if j in fixed:
        flags.append("dominant_mode_fixed")
    if first["dominant_mode"] != last["dominant_mode"]:
        flags.append("dominant_mode_changed")
    if at_floor:
        flags.append("first_scan_at_noise_floor")
    if any(r.row.get("near_tie") for r in scans):
        flags.append("near_tie")
    if n_failed:
        flags.append("scans_failed")
    span = last["lap"] - first["lap"]
    if span > SATURATION_LAPS and math.isfinite(sb) and sb > 2 * sbe:
        flags.append("growth_likely_saturated")
    return {
        "series": series,
        "velocity": v,
        "plow_mass": m,
        "first_lap": int(first["lap"]),
        "last_lap": int(last["lap"]),
        "n_scans": len(scans),
        "sigma_band": sb,
        "sigma_band_stderr": sbe,
        "sigma_band_rms": sp,
        "sigma_band_rms_stderr": spe,
        "sigma_mode": sm,
        "sigma_mode_stderr": sme,
        "wavelength_first": first["dominant_wavelength"],
        "wavelength_last": last["dominant_wavelength"],
        **wavelength_change(first, last, scans[0].A, scans[-1].A),
        "fixed_modes": ";".join(str(f) for f in fixed),
        "flags": ";".join(flags),
        "dominant_mode": j,
        "dominant_wavenumber": float(scans[-1].k[j]),
        "n_failed": int(n_failed),
        "track_length": float(np.median(Ls)),
    }
