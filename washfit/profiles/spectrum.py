"""The track's own modes of one closed-lap scan, and the figures of scans.csv (pure numpy).

One scan is one closed lap, so its natural basis is the track's modes k_j = 2πj/L: a scan on a
uniform grid of the whole lap is Fourier-analysed as it is; any other is binned over [0, L)
(:func:`washfit.free.freeplow.lap_profiles`: order-free, gaps filled by periodic interpolation and
reported as coverage) and Fourier-analysed over the whole lap
(:func:`washfit.free.freeplow.mode_amplitudes`). No window and no detrend, which would break the
periodicity. With h(x) = Re Σ A_j e^{i k_j x}, the mean square height of mode j is |A_j|²/2.

Definitions (all heights in m):

- band: the modes with KMIN ≤ k_j ≤ KMAX; ``band_rms`` = (Σ_band |A_j|²/2)^½;
  ``unevenness_rms`` the same over 1 ≤ j with k_j < KMIN; ``total_rms`` over every j ≥ 1.
- dominant mode: the strongest mode of the band; ``second_mode`` the next strongest; a
  ``near_tie`` when its power is at least :data:`NEAR_TIE` of the peak's.
- noise floor: per-component standard deviation s of a mode amplitude, from the median mode power
  of the band (a pattern fills few modes, so the median sees the floor: bed roughness and sensor
  noise): s² = median |A_j|² / (2 ln 2), the median of an exponential |A|² of mean 2s².
- seam jump: height where the lap closes (x → 0 from above) minus height where it ends (x → L
  from below), each from a straight line through :data:`SEAM_SAMPLES` samples; flagged
  ``seam_jump`` when it exceeds :data:`SEAM_Z` times the spread of the same step measured at
  :data:`SEAM_CUTS` places inside the lap, and :data:`SEAM_BAND_SHARE` of the band rms (a jump J
  leaks J/(πj) into every mode).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.free.freeplow import lap_profiles, mode_amplitudes

__all__ = [
    "NEAR_TIE",
    "SEAM_BAND_SHARE",
    "SEAM_CUTS",
    "SEAM_SAMPLES",
    "SEAM_Z",
    "UNIFORM_TOLERANCE",
    "band_indices",
    "mode_figures",
    "scan_modes",
    "seam_jump",
]

#: Largest offset of a sample from the uniform grid for a direct DFT, in spacings. [1]
UNIFORM_TOLERANCE = 0.05
#: Second mode's power over the peak's at or above which the peak is a near tie. [1]
NEAR_TIE = 0.8
#: Samples on each side of the seam for its straight lines. [1]
SEAM_SAMPLES = 32
#: Interior places where the same step is measured, for its spread. [1]
SEAM_CUTS = 64
#: Seam jump flagged above this many interior spreads ... [1]
SEAM_Z = 5.0
#: ... and above this share of the band rms. [1]
SEAM_BAND_SHARE = 0.2


def _uniform_order(x, h, track_length):
    """Sample order when the scan is a complete uniform grid of the lap, else None."""
    n = x.size
    if n < 16 or not np.isfinite(h).all():
        return None
    o = np.argsort(x, kind="stable")
    dx = float(track_length) / n
    off = x[o] - (x[o[0]] + dx * np.arange(n))
    return o if x[o[0]] < dx and np.max(np.abs(off)) <= UNIFORM_TOLERANCE * dx else None


def scan_modes(x, h, track_length, n_bins=None):
    """Complex amplitudes of the track modes of one closed-lap scan.

    A scan that samples the whole lap on a uniform grid (N points L/N apart, within
    :data:`UNIFORM_TOLERANCE` of a spacing, no gap) is Fourier-analysed directly: its DFT is
    exactly the track's modes. Any other (gaps, uneven or partial sampling) is binned first.

    Parameters
    ----------
    x : array_like
        Track positions in [0, L), any order. [m]
    h : array_like
        Heights (NaN = missing). [m]
    track_length : float
        L. [m]
    n_bins : int, optional
        Bins over the lap when binning (default as :func:`washfit.free.freeplow.lap_profiles`). [1]

    Returns
    -------
    k : numpy.ndarray
        k_j = 2πj/L. [m-1]
    A : numpy.ndarray of complex
        A_j. [m]
    profile : numpy.ndarray
        The profile the modes come from (the sorted samples, or the bins), evenly spaced from
        x = 0. [m]
    coverage : float
        Share of the track holding a finite height. [1]

    Raises
    ------
    washfit.free.freeplow.FreePlowError
        When `x` and `h` differ in length or the track length is not positive.
    """
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    if not np.isfinite(h).any():
        return np.zeros(1), np.zeros(1, complex), np.zeros(0), 0.0
    o = None if n_bins is not None else _uniform_order(x, h, track_length)
    if o is not None:
        n = x.size
        A = np.fft.rfft(h[o]) * (2.0 / n)
        A[0] *= 0.5
        if n % 2 == 0:
            A[-1] *= 0.5
        k = 2 * np.pi * np.arange(A.size) / float(track_length)
        return k, A * np.exp(-1j * k * x[o[0]]), h[o], 1.0
    _, prof, cov = lap_profiles(
        x, h, np.zeros(x.size, np.int64), track_length, n_bins=n_bins, min_coverage=0.0
    )
    k, A = mode_amplitudes(prof, track_length)
    return k, A[0], prof[0], float(cov[0])


def band_indices(k, band):
    """Indices j ≥ 1 of the modes with band[0] ≤ k_j ≤ band[1].

    Parameters
    ----------
    k : numpy.ndarray
        Mode wavenumbers. [m-1]
    band : tuple of float
        (KMIN, KMAX). [m-1]

    Returns
    -------
    numpy.ndarray of int

    Raises
    ------
    ValueError
        When `band` is not two numbers.
    """
    lo, hi = band
    return np.flatnonzero((k >= lo * (1 - 1e-9)) & (k <= hi * (1 + 1e-9)) & (k > 0))


def _rms(A, idx):
    return float(math.sqrt(np.sum(np.abs(A[idx]) ** 2) / 2.0)) if len(idx) else float("nan")


def mode_figures(k, A, band):
    """The per-scan mode figures of scans.csv.

    Parameters
    ----------
    k : numpy.ndarray
        Mode wavenumbers. [m-1]
    A : numpy.ndarray of complex
        Mode amplitudes. [m]
    band : tuple of float
        (KMIN, KMAX). [m-1]

    Returns
    -------
    dict or None
        ``dominant_mode`` j [1], ``dominant_wavenumber`` [m-1], ``dominant_amplitude`` |A_j| [m],
        ``band_rms``, ``total_rms``, ``unevenness_rms`` [m], ``second_mode`` [1],
        ``second_power_ratio`` [1], ``near_tie`` (bool), ``noise_floor`` s [m],
        ``dominant_at_band_edge`` (bool), ``n_band_modes`` [1]; None when no mode lies in the band.

    Raises
    ------
    IndexError
        When `k` and `A` differ in length.
    """
    idx = band_indices(k, band)
    if idx.size == 0:
        return None
    p = np.abs(A[idx]) ** 2
    order = np.argsort(p)[::-1]
    jd = int(idx[order[0]])
    j2 = int(idx[order[1]]) if idx.size > 1 else -1
    ratio = float(p[order[1]] / p[order[0]]) if idx.size > 1 and p[order[0]] > 0 else float("nan")
    below = np.flatnonzero((k > 0) & (k < band[0] * (1 - 1e-9)))
    return {
        "dominant_mode": jd,
        "dominant_wavenumber": float(k[jd]),
        "dominant_amplitude": float(abs(A[jd])),
        "band_rms": _rms(A, idx),
        "total_rms": _rms(A, np.arange(1, k.size)),
        "unevenness_rms": _rms(A, below) if below.size else 0.0,
        "second_mode": j2,
        "second_power_ratio": ratio,
        "near_tie": bool(ratio >= NEAR_TIE),
        "noise_floor": float(math.sqrt(np.median(p) / (2 * math.log(2)))),
        "dominant_at_band_edge": bool(jd in (idx[0], idx[-1])),
        "n_band_modes": int(idx.size),
    }


def _jumps(x, h, cuts, m):
    """Step between straight lines through the m samples before and after each cut index."""
    w = np.arange(m)
    left = cuts[:, None] - m + w[None, :]
    right = cuts[:, None] + w[None, :]
    xc = x[cuts][:, None]

    def end(idx):
        xs, hs = x[idx] - xc, h[idx]
        xm, hm = xs.mean(axis=1, keepdims=True), hs.mean(axis=1, keepdims=True)
        sxx = np.sum((xs - xm) ** 2, axis=1, keepdims=True)
        slope = np.sum((xs - xm) * (hs - hm), axis=1, keepdims=True) / np.where(sxx > 0, sxx, 1.0)
        return (hm - slope * xm)[:, 0]

    return end(right) - end(left)


def seam_jump(x, h, track_length, band_rms=float("nan")):
    """Height step where the lap closes on itself, and whether it is flagged.

    The same step measured at :data:`SEAM_CUTS` places inside the lap, where the bed is
    continuous, gives the spread the seam's step is judged against (robust: from the median
    absolute step), so bed roughness and sensor noise do not raise the flag.

    Parameters
    ----------
    x : array_like
        Positions in [0, L). [m]
    h : array_like
        Heights (NaN = missing). [m]
    track_length : float
        L. [m]
    band_rms : float, optional
        The scan's band rms, for the flag's second criterion. [m]

    Returns
    -------
    jump : float
        h(0⁺) − h(L⁻), NaN when fewer than 64 samples. [m]
    flagged : bool
        |jump| > SEAM_Z interior spreads and > SEAM_BAND_SHARE × band_rms.

    Raises
    ------
    ValueError
        When `x` and `h` differ in length.
    """
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    ok = np.isfinite(h)
    x, h = x[ok], h[ok]
    if x.size < 64:
        return float("nan"), False
    o = np.argsort(x, kind="stable")
    m = max(4, min(SEAM_SAMPLES, x.size // 16))
    # The lap unrolled once more, so that the seam is an ordinary cut at index n.
    n = x.size
    xx = np.concatenate([x[o], x[o] + float(track_length)])
    hh = np.concatenate([h[o], h[o]])
    cuts = np.linspace(m, n - m, SEAM_CUTS).astype(np.int64)
    jump = float(_jumps(xx, hh, np.array([n]), m)[0])
    spread = 1.4826 * float(np.median(np.abs(_jumps(xx, hh, cuts, m))))
    flagged = bool(abs(jump) > SEAM_Z * spread and not (abs(jump) <= SEAM_BAND_SHARE * band_rms))
    return jump, flagged
