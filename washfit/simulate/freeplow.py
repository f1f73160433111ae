"""The free plow integrated in time over many laps of the periodic track.

The model is linear, as the paper's is (eq_dyn2 with eq_Mdot and eq_chi, small heights, the arm
taken as horizontal): with Q = mu g rho v and <M> = m / mu,

    m y''' + c y'' + b y' + chi Q y = Q h_{n-1} + b h_{n-1}' + c h_{n-1}'' + f',

where h_{n-1} is the bed the previous lap left, h_{n-1}(x) = chi y_{n-1}(x), and f any extra
vertical force on the plow (granular fluctuations, track unevenness, sand loss). The track makes
it a delay system: the input of lap n is the output of lap n - 1, one lap period T = L / v earlier.

Discretisation: the lap is cut into an integer number N of steps, dt = T / N (so sample i of
every lap is at the same track position x_start + i v dt and the delay is exactly N samples; the
DAQ grid is interpolated from it afterwards). The ODE is turned into an exact discrete filter with
``scipy.signal.cont2discrete``: ``"foh"`` (default) is exact for inputs linear between steps, its
per-lap gain error on a mode is about (omega dt)^2 / 12; ``"zoh"`` is exact for inputs constant
between steps. Each lap is one ``scipy.signal.lfilter`` call whose state is carried to the next
lap: a Python loop over laps, none over samples.

The simulator integrates at 2 kHz by default, where the foh gain error is ~3e-5 per lap at
omega = 36 rad/s, and interpolates (cubic spline) to the DAQ rate (:func:`lap_gain_error`
gives the error of any step).

Saturation (:func:`imprint`): real ripples stop growing. With ``saturation_amplitude`` A_s > 0
the bed a passage leaves is h_n = chi y_n / (1 + |chi y_n / A_s|^4)^(1/4) instead of chi y_n:
the imprint of a crest cannot stand further than A_s from the mean level (sand avalanches off
it). The plow itself stays linear. A mode of amplitude a loses gain by the clip's describing
function, N(a) = 1 - (5/32) (chi a / A_s)^4 for small a (1.6e-5 per lap at chi a = A_s / 10, so
the early laps are linear to the precision of a growth fit), and stops growing where
N(a) e^sigma = 1, at chi a ~ A_s (32 sigma / 5)^(1/4) (0.77 A_s at sigma = 0.056). A_s = 0 (the
default) is the linear model, to the bit.

Step check (:func:`lap_gain_error`): the discretisation error of a mode's per-lap gain is
ln|H_d(e^{i omega dt})| - ln|F(i omega)| exactly (H_d the discrete filter, F the ODE's response);
for foh it is close to -(omega dt)^2 / 12 while omega dt is small, and foh never adds growth
(the error is <= 0 up to the grid's Nyquist). The config refuses a free run whose error exceeds
:data:`STEP_TOLERANCE` per lap on the modes it is analysed at (see ``washfit.simulate.config``).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.docs import fill_doc
from washfit.simulate.truth import PAPER_CONSTANTS, free_plow_polynomials

__all__ = [
    "STEP_TOLERANCE",
    "bed_from_laps",
    "coarsen",
    "coarsening_onset",
    "discrete_growth",
    "discretise",
    "imprint",
    "integrate_free_plow",
    "lap_amplitudes",
    "lap_gain_error",
    "samples_per_lap",
    "saturated_amplitude",
]

#: Largest accepted discretisation error of a mode's growth per lap (1e-3: 2.5 % of amplitude
#: over 25 laps, a tenth of the smallest |sigma| the example campaign resolves). [1]
STEP_TOLERANCE = 1e-3


def samples_per_lap(track_length, velocity, rate):
    """Integer number of integration steps per lap, at least ``rate`` steps per second. [1]

    Parameters
    ----------
    track_length : float
        Track length L. [m]
    velocity : float
        Plow velocity v. [m s-1]
    rate : float
        Wanted step rate. [Hz]

    Returns
    -------
    int
    """
    return int(np.ceil(track_length / velocity * rate - 1e-9))


@fill_doc
def discretise(plow_mass, velocity, dt, const=PAPER_CONSTANTS, method="foh"):
    """Discrete filters (h -> y and f -> y) of the free plow at step dt.

    Parameters
    ----------
    %(plow_mass_velocity)s
    dt : float
        Step. [s]
    %(const)s
    method : str
        ``cont2discrete`` method: "foh", "zoh", "bilinear", ...

    Returns
    -------
    (b_h, a_h), (b_f, a_f) : tuple of ndarray pairs
        lfilter coefficients.
    """
    from scipy import signal  # here, not at import: the report imports this package

    num_h, num_f, den = free_plow_polynomials(plow_mass, velocity, const)
    out = []
    for num in (num_h, num_f):
        bd, ad, _ = signal.cont2discrete((num, den), dt, method=method)
        bd = np.atleast_1d(np.squeeze(bd))
        out.append((bd / ad[0], ad / ad[0]))
    return tuple(out)


@fill_doc
def lap_gain_error(plow_mass, velocity, wavenumber, dt, const=PAPER_CONSTANTS, method="foh"):
    """Discretisation error of the per-lap growth of the modes k: ln|H_d| - ln|F|. [1]

    H_d is the discrete filter of :func:`discretise` at e^{i v k dt}, F the free plow's
    continuous response at i v k; their log-ratio is what the integrated sigma per lap is off by.

    Parameters
    ----------
    %(plow_mass_velocity)s
    wavenumber : float or array_like
        Wavenumbers k. [m-1]
    dt : float
        Integration step. [s]
    %(const)s
    method : str
        ``cont2discrete`` method.

    Returns
    -------
    ndarray
        Error per lap at each k (about -(v k dt)^2 / 12 for foh). [1]
    """
    from scipy import signal  # here, not at import: the report imports this package

    w = velocity * np.atleast_1d(np.asarray(wavenumber, dtype=float))
    (bh, ah), _ = discretise(plow_mass, velocity, dt, const, method)
    _, hd = signal.freqz(bh, ah, worN=w * dt)
    num, _, den = free_plow_polynomials(plow_mass, velocity, const)
    exact = np.abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    return np.log(np.abs(hd)) - np.log(exact)


def imprint(y, chi, saturation=0.0):
    """The bed a passage leaves behind the plow: chi y, or chi y / (1 + |chi y / A_s|^4)^(1/4). [m]

    Parameters
    ----------
    y : array_like
        Tip height relative to its flat-bed equilibrium. [m]
    chi : float
        Imprint ratio. [1]
    saturation : float, optional
        Saturation amplitude A_s; 0 keeps the linear imprint chi y. [m]

    Returns
    -------
    ndarray
        Bed height. [m]

    Raises
    ------
    ValueError
        When `saturation` is negative or not finite.
    """
    y = np.asarray(y, dtype=float)
    a_s = float(saturation)
    if not (np.isfinite(a_s) and a_s >= 0):
        raise ValueError(f"saturation must be a finite number >= 0, got {saturation!r}")
    if a_s == 0:
        return chi * y
    h = chi * y
    return h / np.sqrt(np.sqrt(1.0 + (h / a_s) ** 4))


@fill_doc
def discrete_growth(
    plow_mass, velocity, wavenumber, track_length, dt, const=PAPER_CONSTANTS, method="foh"
):
    """Exact per-lap growth of a track mode in the simulator's discrete delay system. [1]

    The integrated system is y = chi H_d[y] delayed by N = T / dt steps (H_d the discrete filter of
    :func:`discretise`); a mode z^i, z = e^{s dt}, solves chi H_d(z) z^{-N} = 1. Newton's method
    from the continuous root (``truth.sigma_delay``). This is the truth a growth measurement of a
    simulated linear run is compared with: it differs from ``sigma_delay`` by the step's error,
    ~ -(v k dt)^2 / 12 per lap.

    Parameters
    ----------
    %(plow_mass_velocity)s
    wavenumber : float
        Track mode k = 2 pi j / L. [m-1]
    track_length : float
        Track length L. [m]
    dt : float
        Integration step (T / dt an integer). [s]
    %(const)s
    method : str
        ``cont2discrete`` method.

    Returns
    -------
    sigma : float
        Re(s) T. [1]
    drift : float
        Im(s) T - 2 pi j. [rad]
    """
    from washfit.simulate.truth import sigma_delay

    T = track_length / velocity
    j2pi = velocity * wavenumber * T
    (bh, ah), _ = discretise(plow_mass, velocity, dt, const, method)
    sd, drift = sigma_delay(wavenumber, plow_mass, velocity, track_length, const)
    s = (sd + 1j * (drift + j2pi)) / T

    def g(s):
        zi = np.exp(-s * dt)
        return (
            np.log(const.chi * np.polyval(bh[::-1], zi) / np.polyval(ah[::-1], zi))
            - s * T
            + 1j * j2pi
        )

    for _ in range(30):
        h = 1e-7 * max(1.0, abs(s))
        step = g(s) / ((g(s + h) - g(s - h)) / (2 * h))
        s = s - step
        if abs(step) < 1e-14 * max(1.0, abs(s)):
            break
    return float(s.real * T), float(s.imag * T - j2pi)


@fill_doc
def integrate_free_plow(
    h0,
    plow_mass,
    velocity,
    track_length,
    n_laps,
    force=None,
    const=PAPER_CONSTANTS,
    method="foh",
    saturation=0.0,
    drift=True,
    coarsening=0.0,
):
    """Integrate the free plow over `n_laps` laps of the periodic track.

    Parameters
    ----------
    h0 : ndarray, shape (N,)
        The bed before the first passage at the N step positions of a lap. [m]
    %(plow_mass_velocity)s
    track_length : float
        Track length L. [m]
    n_laps : int
        Number of laps. [1]
    force : ndarray, shape (n_laps * N,), optional
        Extra vertical force on the plow. [N]
    %(const)s
    method : str
        Discretisation (see module docstring).
    saturation : float, optional
        Saturation amplitude A_s of the imprint (:func:`imprint`); 0 = linear. [m]
    drift : bool, optional
        False: after every lap each track mode j of the bed is turned back by the phase
        arg H_d(e^{i omega_j dt}) one passage gives it (:func:`bed_from_laps`), so the pattern no
        longer moves along the track while its growth is the model's (a test switch; the
        remaining drift is the delay system's second-order part, ~1e-3 rad a lap). True, the
        default, is the model.
    coarsening : float, optional
        Share kappa of each mode's power handed to the next longer mode per lap (:func:`coarsen`)
        from the lap the imprint first reaches half the saturation amplitude
        (:func:`coarsening_onset`); 0, the default, is none. [1]

    Returns
    -------
    y : ndarray, shape (n_laps * N,)
        Tip height, relative to its equilibrium on a flat bed. [m]
    beds : ndarray, shape (n_laps + 1, N)
        The bed met at lap n (row n; row 0 is h0, row n_laps the bed left after the last lap). [m]

    Raises
    ------
    ValueError
        When the inputs have inconsistent lengths.
    """
    from scipy import signal  # here, not at import: the report imports this package

    h0 = np.asarray(h0, dtype=float)
    n = h0.size
    dt = track_length / velocity / n
    (bh, ah), (bf, af) = discretise(plow_mass, velocity, dt, const, method)
    total = n * int(n_laps)
    if force is not None and np.any(force):
        force = np.asarray(force, dtype=float)
        if force.size != total:
            raise ValueError(f"force has {force.size} samples, expected n_laps * N = {total}")
        # the force path is open loop: filter the whole record at once
        y_f = signal.lfilter(bf, af, force)
    else:
        y_f = np.zeros(total)
    y = np.empty(total)
    beds = np.empty((int(n_laps) + 1, n))
    beds[0] = h0
    zi = np.zeros(max(ah.size, bh.size) - 1)
    u = h0
    turn = None if drift else _unturn(bh, ah, n)
    coarse = False
    for lap in range(int(n_laps)):
        sl = slice(lap * n, (lap + 1) * n)
        y_h, zi = signal.lfilter(bh, ah, u, zi=zi)
        y[sl] = y_h + y_f[sl]
        u = imprint(y[sl], const.chi, saturation)
        coarse = coarse or (coarsening > 0 and _half_saturated(u, saturation))
        if turn is not None:
            u = np.fft.irfft(np.fft.rfft(u) * turn, n)
        if coarse:
            u = coarsen(u, coarsening)
        beds[lap + 1] = u
    return y, beds


def _half_saturated(u, saturation):
    return saturation > 0 and float(np.max(np.abs(u))) >= 0.5 * saturation


def coarsen(u, kappa):
    """One passage's coarsening of a bed: a share of each track mode's power moves one mode down.

    |U_j|^2 -> (1 - kappa) |U_j|^2 + kappa |U_{j+1}|^2 over the track modes j >= 1 (the mean
    level and the phases arg U_j are kept), so the power-weighted mean mode falls by kappa a
    passage before the plow's own gain reshapes the spectrum: a phenomenological coarsening
    (ripples merge into longer ones), washfit's, not the paper's, for testing the coarsening
    rate's measurement against beds whose wavelength is known.

    Parameters
    ----------
    u : ndarray, shape (N,)
        The bed over one lap on the step grid. [m]
    kappa : float
        Share of the power handed down, in [0, 0.5). [1]

    Returns
    -------
    ndarray, shape (N,)
        The coarsened bed. [m]

    Raises
    ------
    ValueError
        When `kappa` lies outside [0, 0.5).
    """
    if not 0 <= kappa < 0.5:
        raise ValueError(f"kappa must lie in [0, 0.5), got {kappa!r}")
    U = np.fft.rfft(np.asarray(u, dtype=float))
    P = np.abs(U) ** 2
    Pn = P.copy()
    Pn[1:-1] = (1 - kappa) * P[1:-1] + kappa * P[2:]
    return np.fft.irfft(np.sqrt(Pn) * np.exp(1j * np.angle(U)), u.size)


def coarsening_onset(y, n, chi, saturation):
    """First lap (0-based) whose imprint reaches half the saturation amplitude, or None. [1]

    Parameters
    ----------
    y : ndarray
        :func:`integrate_free_plow`'s tip height. [m]
    n : int
        Steps per lap. [1]
    chi : float
        Imprint ratio. [1]
    saturation : float
        Saturation amplitude A_s. [m]

    Returns
    -------
    int or None
    """
    for lap in range(y.size // n):
        if _half_saturated(imprint(y[lap * n : (lap + 1) * n], chi, saturation), saturation):
            return lap
    return None


def _unturn(bh, ah, n):
    """e^{-i arg H_d} at every track mode of an n-step lap: one passage's phase taken back."""
    from scipy import signal

    _, hd = signal.freqz(bh, ah, worN=2 * np.pi * np.arange(n // 2 + 1) / n)
    return np.exp(-1j * np.angle(hd))


def bed_from_laps(beds, p, start, track_length):
    """The bed at unwrapped positions `p` read from the lap grid's beds.

    With the drift taken out (or the bed coarsened) after each lap the bed is no longer the
    imprint chi y of the tip's path: the telemeters read it from the beds (row 1 + the lap in
    which the tip passed `p`).

    Parameters
    ----------
    beds : ndarray, shape (n_laps + 1, N)
        :func:`integrate_free_plow`'s beds. [m]
    p : ndarray
        Unwrapped positions, >= start. [m]
    start : float
        Position of the first step. [m]
    track_length : float
        Track length L. [m]

    Returns
    -------
    ndarray
        Bed height (periodic linear interpolation on the lap grid). [m]
    """
    n = beds.shape[1]
    u = (np.asarray(p, float) - start) / track_length
    lap = np.minimum(np.floor(u).astype(np.int64), beds.shape[0] - 2)
    f = (u - lap) * n
    i0 = np.floor(f).astype(np.int64)
    w = f - i0
    i0 %= n
    return (1.0 - w) * beds[lap + 1, i0] + w * beds[lap + 1, (i0 + 1) % n]


def lap_amplitudes(beds, mode):
    """Complex amplitude of the track mode j in each lap's bed (a one-bin DFT over x). [m]

    Parameters
    ----------
    beds : ndarray, shape (n_laps + 1, N)
        Beds on the lap grid. [m]
    mode : int
        Track mode j (k = 2 pi j / L). [1]

    Returns
    -------
    ndarray of complex
    """
    n = beds.shape[1]
    phase = np.exp(-2j * np.pi * mode * np.arange(n) / n)
    return 2.0 / n * beds @ phase


def saturated_amplitude(sigma, saturation):
    """The bed amplitude at which a mode growing by e^sigma a lap stops under the imprint's clip.

    One passage multiplies the bed's mode by e^sigma and :func:`imprint` clips the result; the
    fundamental of the clipped cosine is D(x) (its describing function, evaluated on 4096 phases),
    and the plateau b solves D(e^sigma b) = b (the harmonics the clip makes are left out).

    Parameters
    ----------
    sigma : float
        Linear growth per lap, > 0. [1]
    saturation : float
        Saturation amplitude A_s of the imprint, > 0. [m]

    Returns
    -------
    float
        The plateau's bed amplitude (NaN when sigma <= 0 or A_s = 0). [m]
    """
    from scipy.optimize import brentq

    if not (sigma > 0 and saturation > 0):
        return float("nan")
    th = 2 * np.pi * np.arange(4096) / 4096
    c = np.cos(th)

    def fundamental(x):
        return 2.0 * np.mean(imprint(x * c, 1.0, saturation) * c)

    g = math.exp(sigma)
    return float(brentq(lambda b: fundamental(g * b) - b, 1e-9 * saturation, 10 * saturation))
