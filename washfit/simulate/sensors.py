"""Sensor and rig effects of a real record, each with its own parameter and each off-able.

Pure functions of numpy arrays and a ``numpy.random.Generator``; none loops over samples in
Python (coloured noise is an AR(1) filter run by ``scipy.signal.lfilter``).

Effects: coloured granular force fluctuations, white electronic noise (volts), a lap-periodic force
disturbance (track unevenness, phase-locked to the lap pulse), slow sand loss (drift), 16-bit
quantisation of +-10 V, telemeter dropouts at the error level, bed roughness.
"""

from __future__ import annotations

import numpy as np

from washfit.core.docs import fill_doc

__all__ = [
    "ar1_coefficient",
    "ar1_psd",
    "coloured_noise",
    "dropout_mask",
    "lap_disturbance_profile",
    "lap_pulse",
    "periodic_interp",
    "quantise",
    "rough_profile",
]


def ar1_coefficient(corner_frequency, sample_rate):
    """AR(1) coefficient a = exp(-2 pi f_c / f_s) of a first-order low-pass. [1]

    Parameters
    ----------
    corner_frequency : float
        Corner frequency of the coloured noise. [Hz]
    sample_rate : float
        Sample rate. [Hz]

    Returns
    -------
    float
    """
    return float(np.exp(-2 * np.pi * corner_frequency / sample_rate))


@fill_doc
def ar1_psd(frequency, innovation_std, corner_frequency, sample_rate):
    """One-sided PSD of the AR(1) process x[n] = a x[n-1] + e[n]. [unit2 Hz-1]

    Parameters
    ----------
    frequency : float or array_like
        Frequency. [Hz]
    innovation_std : float
        Standard deviation of e. [unit]
    %(lowpass)s

    Returns
    -------
    float or ndarray
    """
    a = ar1_coefficient(corner_frequency, sample_rate)
    z = np.exp(-2j * np.pi * np.asarray(frequency, float) / sample_rate)
    return 2 * innovation_std**2 / sample_rate / np.abs(1 - a * z) ** 2


@fill_doc
def coloured_noise(rng, n, psd_at, frequency, corner_frequency, sample_rate):
    """Stationary AR(1) (low-pass coloured) noise scaled to a one-sided PSD at one frequency.

    Parameters
    ----------
    %(rng_n)s
    psd_at : float
        Wanted one-sided PSD at `frequency`. [unit2 Hz-1]
    frequency : float
        Frequency where the PSD is fixed (the excitation). [Hz]
    %(lowpass)s

    Returns
    -------
    ndarray
        n samples. [unit]
    """
    if psd_at <= 0 or n == 0:
        return np.zeros(n)
    a = ar1_coefficient(corner_frequency, sample_rate)
    unit_psd = ar1_psd(frequency, 1.0, corner_frequency, sample_rate)
    std = np.sqrt(psd_at / unit_psd)
    e = rng.standard_normal(n) * std
    # start in the stationary state so the record has no warm-up transient
    x0 = rng.standard_normal() * std / np.sqrt(1 - a * a)
    # scipy.signal imported here: importing this module (the report's design section does, for
    # the AR(1) spectrum) then does not import scipy.signal.
    from scipy.signal import lfilter

    out, _ = lfilter([1.0], [1.0, -a], e, zi=[a * x0])
    return out


def lap_disturbance_profile(rng, rms, n_harmonics, track_length):
    """Amplitudes and phases of the track's unevenness: harmonics j = 1..J of the lap.

    Amplitudes fall as 1/j and are scaled so that the total rms is `rms`.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source (the track's, so every run of a campaign shares it).
    rms : float
        Total rms force. [N]
    n_harmonics : int
        Number of lap harmonics J. [1]
    track_length : float
        Track length. [m]

    Returns
    -------
    wavenumbers : ndarray
        2 pi j / L. [m-1]
    amplitudes : ndarray
        Cosine amplitudes. [N]
    phases : ndarray
        Phases at x = 0. [rad]
    """
    j = np.arange(1, int(n_harmonics) + 1)
    amp = 1.0 / j
    phases = rng.uniform(0, 2 * np.pi, j.size)
    if j.size:
        amp = amp * rms / np.sqrt(np.sum(amp**2) / 2)
    return 2 * np.pi * j / track_length, amp, phases


def rough_profile(rng, rms, correlation_length, track_length, n_grid=2**15):
    """A periodic random bed profile with a Gaussian correlation, sampled on a fine grid.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    rms : float
        Rms height. [m]
    correlation_length : float
        Gaussian correlation length. [m]
    track_length : float
        Track length (the period). [m]
    n_grid : int
        Grid points over the track (5 m / 2**15 = 0.15 mm). [1]

    Returns
    -------
    ndarray
        Heights at x = i L / n_grid. [m]
    """
    if rms <= 0:
        return np.zeros(n_grid)
    kj = 2 * np.pi * np.fft.rfftfreq(n_grid, d=track_length / n_grid)
    amp = np.exp(-0.25 * (kj * correlation_length) ** 2)
    amp[0] = 0.0
    coef = amp * (rng.standard_normal(kj.size) + 1j * rng.standard_normal(kj.size))
    prof = np.fft.irfft(coef, n=n_grid)
    return prof * (rms / np.std(prof))


def periodic_interp(x, grid_values, track_length):
    """Linear interpolation of a periodic profile sampled on ``i L / n`` at positions x. [m]

    Parameters
    ----------
    x : array_like
        Positions (any real, wrapped modulo L). [m]
    grid_values : ndarray
        Profile on the grid. [m]
    track_length : float
        Period. [m]

    Returns
    -------
    ndarray
    """
    n = grid_values.size
    u = np.mod(np.asarray(x, float), track_length) * (n / track_length)
    i0 = np.floor(u).astype(np.int64)
    f = u - i0
    i0 %= n
    return grid_values[i0] * (1 - f) + grid_values[(i0 + 1) % n] * f


def quantise(volts, bits=16, full_scale=10.0):
    """Clip to +-full_scale and round to the ADC's code step (2 full_scale / 2**bits). [V]

    Parameters
    ----------
    volts : ndarray
        Analog voltage. [V]
    bits : int or None
        ADC resolution; None or 0 leaves the signal unquantised (clipped only). [1]
    full_scale : float
        Range +-full_scale. [V]

    Returns
    -------
    ndarray
    """
    if not bits:
        return np.clip(volts, -full_scale, full_scale)
    lsb = 2 * full_scale / 2**bits
    codes = np.clip(np.round(volts / lsb), -(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return codes * lsb


@fill_doc
def dropout_mask(rng, n, sample_rate, rate, mean_duration):
    """Boolean mask of telemeter dropouts: Poisson bursts of exponential length.

    Parameters
    ----------
    %(rng_n)s
    sample_rate : float
        Sample rate. [Hz]
    rate : float
        Mean number of dropouts per second. [s-1]
    mean_duration : float
        Mean dropout length. [s]

    Returns
    -------
    ndarray of bool
    """
    mask = np.zeros(n, dtype=bool)
    if rate <= 0 or n == 0:
        return mask
    count = rng.poisson(rate * n / sample_rate)
    starts = rng.integers(0, n, count)
    lengths = np.maximum(1, np.round(rng.exponential(mean_duration * sample_rate, count))).astype(
        int
    )
    # mark [start, start + length) through a difference array: no loop over samples
    diff = np.zeros(n + 1, dtype=np.int64)
    np.add.at(diff, starts, 1)
    np.add.at(diff, np.minimum(starts + lengths, n), -1)
    return np.cumsum(diff[:-1]) > 0


def lap_pulse(time, pulse_times, sample_rate, high=5.0, width=0.02):
    """The lap_index voltage: a 5 V pulse at each passage of x = 0.

    The rising edge is a linear ramp over two sample periods centred on the passage time, so
    that linear interpolation of the 2.5 V crossing between samples gives the passage exactly
    (a photogate's finite rise time, sampled).

    Parameters
    ----------
    time : ndarray
        Sample times. [s]
    pulse_times : ndarray
        Passage times of x = 0. [s]
    sample_rate : float
        Sample rate. [Hz]
    high : float
        Pulse height. [V]
    width : float
        Pulse length (at least 4 samples are used). [s]

    Returns
    -------
    ndarray
        Volts. [V]
    """
    dt = 1.0 / sample_rate
    width = max(width, 4 * dt)
    out = np.zeros_like(time)
    for tp in np.asarray(pulse_times, float):  # a handful of laps, not samples
        lo = np.searchsorted(time, tp - dt)
        hi = np.searchsorted(time, tp + width + dt)
        seg = time[lo:hi]
        rise = np.clip((seg - tp) / (2 * dt) + 0.5, 0.0, 1.0)
        fall = np.clip((tp + width - seg) / (2 * dt) + 0.5, 0.0, 1.0)
        out[lo:hi] = np.maximum(out[lo:hi], high * np.minimum(rise, fall))
    return out
