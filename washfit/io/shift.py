"""Fractional-sample time shift of a sampled record (telemeter offsets into the plow tip's frame).

A telemeter sees a point of the bed ``d / v`` seconds before (front) or after (rear) the plow tip
does. Taking that delay out needs a shift by a non-integer number of samples, done here by an
integer shift plus a short Kaiser-windowed sinc interpolator. The filter is a plain FIR over
``2 * half_width`` neighbours, so a missing sample (NaN) spoils only the ``2 * half_width`` output
samples around it, never the whole record; samples whose neighbours fall outside the record are NaN.
"""

from __future__ import annotations

import functools

import numpy as np

from washfit.core.docs import fill_doc

__all__ = ["HALF_WIDTH", "KAISER_BETA", "fractional_delay_kernel", "shift_record", "shift_samples"]

#: Half-length of the interpolator: 2 * HALF_WIDTH taps. [samples]
HALF_WIDTH = 8
#: Kaiser window shape parameter of the interpolator. [1]
KAISER_BETA = 10.0
#: Output samples accumulated at a time: the 2 * HALF_WIDTH products stay in the L2 cache. [1]
_SHIFT_CHUNK = 1 << 15


def fractional_delay_kernel(frac, half_width=HALF_WIDTH, beta=KAISER_BETA):
    """Taps of a windowed-sinc interpolator that delays a record by `frac` samples.

    Parameters
    ----------
    frac : float
        Fractional delay, 0 <= frac < 1. [samples]
    half_width : int, default HALF_WIDTH
        Number of taps on each side of the interpolation point. [samples]
    beta : float, default KAISER_BETA
        Kaiser window shape parameter. [1]

    Returns
    -------
    taps : numpy.ndarray
        ``2 * half_width`` taps ``h[m]`` for ``m = -half_width + 1 ... half_width``: the delayed
        value at sample ``j`` is ``sum_m h[m] x[j - m]``. Normalised to unit DC gain. [1]

    Raises
    ------
    ValueError
        When `frac` is outside [0, 1) or `half_width` < 1.
    """
    if not 0.0 <= frac < 1.0:
        raise ValueError(f"fractional delay must be in [0, 1), got {frac}")
    if half_width < 1:
        raise ValueError(f"half_width must be >= 1, got {half_width}")
    return _kernel(float(frac), int(half_width), float(beta)).copy()


@functools.lru_cache(maxsize=256)
def _kernel(frac, half_width, beta):
    # np.i0 is slow (a Python-level series) and a campaign repeats few delays (one per telemeter
    # and velocity): computed once per delay, read-only so that no caller can change it.
    m = np.arange(-half_width + 1, half_width + 1, dtype=float)
    u = m - frac
    window = np.i0(beta * np.sqrt(np.clip(1.0 - (u / half_width) ** 2, 0.0, None))) / np.i0(beta)
    taps = np.sinc(u) * window
    taps = taps / taps.sum()
    taps.flags.writeable = False
    return taps


@fill_doc
def shift_samples(x, delay, half_width=HALF_WIDTH, beta=KAISER_BETA):
    """Delay a uniformly sampled record by `delay` samples: ``y[j] = x(j - delay)``.

    Parameters
    ----------
    x : array_like
        Record, 1-D; NaN marks missing samples. [any]
    delay : float
        Delay; negative values advance the record. [samples]
    %(interpolator)s

    Returns
    -------
    y : numpy.ndarray
        Shifted record, float64, same length as `x`. Samples that would need data from outside the
        record, or from within ``half_width`` samples of a NaN, are NaN. An integer `delay` is an
        exact shift (no interpolation, no extra NaN). [same as x]

    Raises
    ------
    ValueError
        When `x` is not 1-D or `delay` is not finite.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"shift_samples needs a 1-D record, got shape {x.shape}")
    if not np.isfinite(delay):
        raise ValueError(f"delay must be finite, got {delay}")
    n = x.size
    whole = int(np.floor(delay))
    frac = float(delay - whole)
    # Guard against frac rounding up to 1.0 for delays a hair below an integer.
    if frac >= 1.0:
        whole, frac = whole + 1, 0.0
    y = np.full(n, np.nan)
    if frac == 0.0:
        # y[j] = x[j - whole]
        lo, hi = max(0, whole), min(n, n + whole)
        if hi > lo:
            y[lo:hi] = x[lo - whole : hi - whole]
        return y
    if not 0.0 <= frac < 1.0 or half_width < 1:
        fractional_delay_kernel(frac, half_width, beta)  # raises the common message
    taps = _kernel(frac, int(half_width), float(beta))
    # y[j] = sum_m taps[m] x[j - whole - m], m = -half_width+1 .. half_width; valid where
    # 0 <= j - whole - half_width and j - whole + half_width - 1 < n.
    lo = max(0, whole + half_width)
    hi = min(n, n + whole - half_width + 1)
    if hi > lo:
        _fir(x, taps, lo - whole, y[lo:hi], half_width)
    return y


def _fir(x, taps, start, out, half_width):
    """out[j] = sum_m taps[m] x[start + j - m], summed in the order of m, chunk by chunk.

    The same products added in the same order as one pass per tap over the whole record (so the
    same bits), but on cache-sized pieces and without a temporary array per tap.
    """
    prod = np.empty(min(out.size, _SHIFT_CHUNK))
    for a in range(0, out.size, _SHIFT_CHUNK):
        acc = out[a : a + _SHIFT_CHUNK]
        acc[:] = 0.0
        tmp = prod[: acc.size]
        for i, m in enumerate(range(-half_width + 1, half_width + 1)):
            s = start + a - m
            np.multiply(x[s : s + acc.size], taps[i], out=tmp)
            acc += tmp


@fill_doc
def shift_record(x, time_shift, sample_rate, half_width=HALF_WIDTH, beta=KAISER_BETA):
    """Delay a record by `time_shift` seconds: ``y(t) = x(t - time_shift)``.

    Parameters
    ----------
    x : array_like
        Record sampled at `sample_rate`; NaN marks missing samples. [any]
    time_shift : float
        Delay; negative values advance the record. [s]
    sample_rate : float
        Sampling rate. [Hz]
    %(interpolator)s

    Returns
    -------
    numpy.ndarray
        See :func:`shift_samples`. [same as x]

    Raises
    ------
    ValueError
        When `sample_rate` is not positive or the shift is not finite.
    """
    if not sample_rate > 0:
        raise ValueError(f"sample_rate must be positive, got {sample_rate}")
    return shift_samples(x, time_shift * sample_rate, half_width, beta)
