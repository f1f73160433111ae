"""Growth of a free run's track modes, lap by lap: sigma over the linear regime only.

Pure numpy, no dataset: the inputs are a record's samples (track position, lap, height) or complex
mode amplitudes per lap.

Amplitudes (:func:`window_amplitudes`). A track mode of the free plow is an eigenmode of the
lap-to-lap delay system, h(xi) ~ e^{s xi / v} along the unwrapped path xi = n L + x: within one
lap it grows by e^sigma and its phase advances by the mode's drift (up to 0.45 rad per lap at
k = 40 m-1, v = 1.2 m/s). Over one lap it is therefore not periodic, and a one-lap DFT leaks it
(through the seam) into its neighbours and its own mirror -j, which beat with it: measured on the
noiseless simulator, the one-lap ln-ratio of the shaped mode wobbles by up to 2e-3 per lap and is
biased by -3.5e-4 (m = 0.25 kg, v = 1.2 m/s, j = 32). Here each amplitude is taken over two
consecutive laps (n, n+1) joined along xi, with a periodic Hann window of two laps: the window's
zeros fall on the track modes, and its side lobes fall as 1/dk^3, so the leakage drops to the
discretisation error of the simulator (about 3e-5 per lap, same case). For a pure eigenmode the
ratio of consecutive windows is exactly lambda = e^{sigma + i drift}.

Growth (:func:`ar1_fit`). Each mode's amplitudes follow a complex AR(1) process,
Z_n = lambda Z_{n-1} + e_n, where e_n is what the force noise puts into the mode during a lap (and
the telemeters' noise). lambda is the least-squares ratio sum Z_n Z_{n-1}* / sum |Z_{n-1}|^2,
sigma = ln |lambda| and the error comes from the residuals e_n (no noise floor from neighbouring
modes, none imposed from outside) as a Newey-West error with their pooled lag-1 correlation
(consecutive windows share a lap): a bed that relaxes from a small initial roughness up to the
floor its force noise sustains has |Z_n| rising over the first laps and |lambda| < 1, and is told
apart from an exponential instability (|lambda| > 1) by this fit, where the slope of ln |Z|
would call it growth.

Linear regime (:func:`linear_window`). Real growth saturates. The window is found from the data
by a test of departure from one exponential: over a window, Z_n = (lambda + mu t_n) Z_{n-1}
(t_n the centred lap index) is fitted and z = Re(mu / lambda) / stderr is the trend of the
growth rate in standard errors; the window is the longest run of consecutive amplitudes, starting
within the first :data:`MAX_START` ones, with |z| <= :data:`WINDOW_Z`. The start, end, z and the
criterion are recorded per run. When the window ends before the record (the run saturates),
sigma is the trend fit's value at the window's first ratio rather than its mean: the ratio
weighs each lap by |Z|^2, so the window's mean growth is that of its last, largest laps, where
what is left of the departure sits.

Why the test is this strict (|z| <= 1.25, not 2-3): with equal weights, a linear slowing biases
the window's sigma by about 1.7 z_trend of sigma's own standard error, and saturation, which
sets in as a power of the amplitude in the laps that weigh most, by more: a window that passes a
looser test can hold a sigma several standard errors low. The price: the test also shortens the
window of some linear runs (a larger error).

Verdict (:func:`verdict`): "grew" when sigma - Z sigma_stderr > 0, "decayed" when
sigma + Z sigma_stderr < 0, else "undetermined", with Z = :data:`VERDICT_Z` = 2; it can never
contradict sigma +- its stderr.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "GAP_TOLERANCE",
    "MAX_MISSING",
    "MAX_START",
    "MIN_PAIRS",
    "NUISANCE_HARMONICS",
    "SANDWICH_LAGS",
    "VERDICT_Z",
    "WINDOW_CRITERION",
    "WINDOW_Z",
    "ar1_fit",
    "fastest_measured_mode",
    "growth_of_mode",
    "linear_window",
    "record_growth",
    "start_sigma",
    "trend_test",
    "unwrap_position",
    "verdict",
    "window_amplitudes",
]

#: Largest |z| of the growth-rate trend inside the linear window (see the module docstring for
#: why it is this strict). [1]
WINDOW_Z = 1.25
#: The window starts within the first MAX_START amplitudes (after the release). [1]
MAX_START = 3
#: Fewest ratios (consecutive amplitude pairs) a window holds. [1]
MIN_PAIRS = 4
#: Standard errors of sigma that make a verdict "grew" or "decayed". [1]
VERDICT_Z = 2.0

WINDOW_CRITERION = (
    "two-lap Hann-windowed mode amplitudes Z_n; per window Z_n = (lambda + mu t_n) Z_(n-1) is "
    "fitted and z = Re(mu/lambda)/stderr; the linear window is the longest run of consecutive "
    "amplitudes starting within the first {max_start} with |z| <= {z:g} (at least {min_pairs} "
    "ratios); sigma = ln|lambda| of a complex AR(1) least-squares fit over it, its error a "
    "Newey-West error with one lag (when the window ends before the record, growth saturates: "
    "sigma of the trend fit at the window's first ratio)"
)


def unwrap_position(x, lap, track_length):
    """Continuous path coordinate xi = n L + x from a record's lap counter and track position.

    The reader puts every sample in the lap its x puts it in (also at a pulse,
    :func:`washfit.io.canonical.lap_and_position`), so xi = lap L + x increases through the lap
    boundaries.

    Parameters
    ----------
    x : array_like
        Track position of each sample, in [0, L), in time order. [m]
    lap : array_like of int
        The record's lap number of each sample. [1]
    track_length : float
        Track length L. [m]

    Returns
    -------
    xi : numpy.ndarray
        Path coordinate, lap * L + x. [m]
    lap : numpy.ndarray of int
        The lap numbers (int64). [1]

    Raises
    ------
    ValueError
        When x and lap differ in length.
    """
    x = np.asarray(x, dtype=float)
    lap = np.asarray(lap).astype(np.int64)
    if x.size != lap.size:
        raise ValueError(f"x ({x.size}) and lap ({lap.size}) differ in length")
    return lap * float(track_length) + x, lap


def window_amplitudes(
    xi,
    h,
    track_length,
    modes,
    log_lam=None,
    first_lap=None,
    min_coverage=0.9,
    window_laps=2,
    return_missing=False,
):
    """Complex amplitudes of track modes over each pair of consecutive laps (two-lap Hann window).

    Window n holds the samples with xi in [n L, (n + 2) L), weighted by sin^2(pi (xi - n L) / 2L);
    the missing samples (NaN) have no weight. With at most 8 modes the amplitudes are a weighted
    least-squares fit of a constant and a cosine and a sine per mode (a telemeter dropout then
    costs no leakage); with more, a weighted DFT of the samples about their weighted mean.

    Parameters
    ----------
    xi : array_like
        Path coordinate of each sample (:func:`unwrap_position`). [m]
    h : array_like
        Signal (NaN = missing). [m]
    track_length : float
        Track length L. [m]
    modes : array_like of int
        Track modes j (k = 2 pi j / L). [1]
    log_lam : array_like of complex, optional
        ln lambda = sigma + i drift per lap of each mode: the window then fits the eigenmode's
        own shape Re(a e^{(ln lambda / L + i k) u}) instead of a steady cos(k u), so that the
        ratio of consecutive windows is lambda exactly, whatever the sampling, and the leakage
        of the neighbours (other sigma and drift) falls further. [1]
    first_lap : int, optional
        First window's lap (default the first lap of xi). [1]
    min_coverage : float, optional
        Share of a window's expected samples that must hold data. [1]
    window_laps : {2, 1}, optional
        2: the two-lap Hann window; 1: one lap, unweighted (only with `log_lam`, when the basis
        has the mode's own shape and the lap's seam no longer leaks it). [1]
    return_missing : bool, optional
        Also return each window's missing share of its weight (telemeter dropouts). [1]

    Returns
    -------
    lap : numpy.ndarray of int
        First lap n of each window kept. [1]
    Z : numpy.ndarray of complex, shape (n_windows, n_modes)
        Amplitudes, scaled so that a steady ripple a cos(k x + phi) gives a e^{i phi}. [m]
    missing : numpy.ndarray
        With `return_missing`: share of each window's weight on missing samples. [1]

    Raises
    ------
    ValueError
        When xi and h differ in length or the track length is not positive.
    """
    xi = np.asarray(xi, dtype=float)
    h = np.asarray(h, dtype=float)
    if xi.size != h.size:
        raise ValueError(f"xi ({xi.size}) and h ({h.size}) differ in length")
    L = float(track_length)
    if not L > 0:
        raise ValueError(f"track_length must be > 0, got {track_length!r}")
    k = 2 * np.pi * np.atleast_1d(np.asarray(modes, dtype=float)) / L
    s = 1j * k
    if log_lam is not None:
        s = s + np.broadcast_to(np.asarray(log_lam, dtype=complex), k.shape) / L
    n_of = np.floor(xi / L).astype(np.int64)
    lo = int(n_of.min()) if first_lap is None else int(first_lap)
    per_lap = np.bincount(n_of - n_of.min()).max() if xi.size else 0
    laps, out, missing = [], [], []
    W = int(window_laps)
    for n in range(lo, int(n_of.max()) - W + 2 if xi.size else lo):
        sel = (n_of >= n) & (n_of < n + W)
        have = sel & np.isfinite(h)
        if (
            have.sum() < min_coverage * W * per_lap
            or (n_of[have] == n).sum() < min_coverage * per_lap
        ):
            continue
        u_all = xi[sel] - n * L
        u = xi[have] - n * L
        w = np.sin(np.pi * u / (2 * L)) ** 2 if W == 2 else np.ones(u.size)
        w_all = np.sin(np.pi * u_all / (2 * L)) ** 2 if W == 2 else np.ones(u_all.size)
        out.append(_fit_window(u, h[have], w, s, L))
        missing.append(1.0 - np.sum(w) / np.sum(w_all))
        laps.append(n)
    Z = np.asarray(out, dtype=complex).reshape(len(out), k.size)
    if return_missing:
        return np.asarray(laps, dtype=np.int64), Z, np.asarray(missing)
    return np.asarray(laps, dtype=np.int64), Z


#: Slow content fitted with the modes in every window (the mean level, its drift with the sand
#: lost, the track's unevenness at the first lap harmonics): with a telemeter dropout in a
#: window it would otherwise leak into the modes. [1]
NUISANCE_HARMONICS = 3


def _nuisance(u, L):
    cols = [np.ones(u.size), u / L - 1.0]
    for m in range(1, NUISANCE_HARMONICS + 1):
        cols += [np.cos(2 * np.pi * m * u / L), np.sin(2 * np.pi * m * u / L)]
    return np.column_stack(cols)


def _fit_window(u, h, w, s, L):
    # Amplitudes a of Re(a e^{s u}) in one window (see window_amplitudes);
    # s = i k (+ ln lambda / L).
    N = _nuisance(u, L)
    if s.size <= 8:
        E = np.exp(np.outer(u, s))
        X = np.column_stack([N, E.real, E.imag])
        Xw = X * w[:, None]
        c = np.linalg.solve(Xw.T @ X, Xw.T @ h)[N.shape[1] :]
        return c[: s.size] - 1j * c[s.size :]
    Nw = N * w[:, None]
    hm = h - N @ np.linalg.solve(Nw.T @ N, Nw.T @ h)
    return (2.0 / np.sum(w)) * _exp_sums(s, u, w * hm)


def _exp_sums(s, u, c):
    """sum_i c_i e^{-s_j u_i} for every s_j.

    A record's samples lie on an even grid of u (gaps allowed): there the sums are a polynomial in
    z_j = e^{-s_j du}, evaluated with the powers of z_j (one complex product per mode and grid
    point instead of one exponential: a whole band of modes costs a fifth as much; the powers'
    rounding grows as the grid's length times 1e-16). Otherwise, the exponentials.
    """
    if u.size > 2:
        du = float(np.median(np.diff(u)))
        if du > 0:
            i = np.rint((u - u[0]) / du)
            if np.max(np.abs(u - u[0] - i * du)) <= 1e-6 * du and i[-1] < 4 * u.size:
                grid = np.bincount(i.astype(np.int64), weights=c)
                powers = np.empty((s.size, grid.size), dtype=complex)
                powers[:, 0] = 1.0
                powers[:, 1:] = np.exp(-s * du)[:, None]
                return np.exp(-s * u[0]) * (np.cumprod(powers, axis=1) @ grid)
    return np.exp(-np.outer(s, u)) @ c


def _consecutive(index, Z):
    """Split a series into runs of consecutive windows (index step 1); the longest run."""
    idx = np.asarray(index, float)
    if idx.size == 0:
        return idx, np.asarray(Z)
    breaks = np.flatnonzero(np.abs(np.diff(idx) - 1.0) > 1e-9) + 1
    runs = np.split(np.arange(idx.size), breaks)
    best = max(runs, key=len)
    return idx[best], np.asarray(Z)[best]


#: Lags of the residuals' autocovariance in the error of sigma (Newey-West, Bartlett weights):
#: consecutive two-lap windows share a lap, so their residuals are correlated; those two or more
#: windows apart share none. [1]
SANDWICH_LAGS = 1


def _ols(X, y, lags=SANDWICH_LAGS):
    """Complex least squares y = X beta + u with an autocorrelation-consistent covariance of beta.

    cov = A M A, A = (X^H X)^-1, M = sum over |l| <= lags of w_l g_l sum_n conj(X_n) X_(n-l)^T
    with the residuals' autocovariances g_l pooled over the window and Bartlett weights
    w_l = 1 - |l| / (lags + 1) (Newey-West with pooled autocovariances: a growing mode puts most
    of the weight on its last laps, where per-term scores would rest on a few residuals). It
    takes the residuals' variance and their correlation between neighbouring windows from the
    data, whatever their mix of force and telemeter noise, where a parametric model of that mix
    (force noise injected evenly along the track, telemeter noise white along it) would assume
    a correlation the residuals need not have.
    Returns (beta, cov, s2) or None when X^H X is singular.
    """
    n, p = X.shape
    XtX = X.conj().T @ X
    try:
        A = np.linalg.inv(XtX)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(A)):
        return None
    beta = A @ (X.conj().T @ y)
    u = y - X @ beta
    dof = max(n - p, 1)
    s2 = float(np.sum(np.abs(u) ** 2)) / dof
    M = XtX * s2
    for lag in range(1, min(int(lags), n - 1) + 1):
        g = np.sum(u[lag:] * np.conj(u[:-lag])) / dof
        G = X[lag:].conj().T @ X[:-lag]
        M = M + (1.0 - lag / (lags + 1.0)) * (g * G + np.conj(g) * G.conj().T)
    return beta, A @ M @ A, s2


def _log_growth(lam, var_lam):
    # a circular complex error of variance v moves ln|lambda| by Re(d / lambda):
    # variance v / 2|lambda|^2
    return math.log(abs(lam)), math.sqrt(max(float(np.real(var_lam)), 0.0) / 2.0) / abs(lam)


def ar1_fit(Z, noise_var=None, lags=SANDWICH_LAGS):
    """Complex AR(1) fit of one mode's consecutive amplitudes: lambda, sigma and their errors.

    Model: Z_n = lambda Z_{n-1} + u_n, u_n what the force noise put into the mode during the lap
    plus the telemeter noise of the two windows. lambda is the least-squares ratio
    sum Z_n Z_{n-1}* / sum |Z_{n-1}|^2 and its error the Newey-West error of :func:`_ols` (the
    residuals' own variance and lag-1 correlation). (The telemeter noise in the regressor
    Z_{n-1} is neglected: a bias of order E|w|^2 / |Z|^2.)

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    noise_var : float, optional
        Telemeter-noise variance of an amplitude (from two telemeters), only to report its share
        of the residual variance. [m2]
    lags : int, optional
        Lags of the Newey-West error. [1]

    Returns
    -------
    dict
        ``sigma`` = ln|lambda| [1], ``sigma_stderr`` [1], ``drift`` = arg lambda [rad],
        ``drift_stderr`` [rad], ``lam`` (complex) [1], ``noise_share`` (telemeter share of the
        residual variance, NaN without `noise_var`) [1], ``noise`` (rms of the residual per
        component) [m], ``n_pairs`` [1]. NaN where fewer than two ratios.

    Raises
    ------
    ValueError
        When Z is not one-dimensional.
    """
    Z = np.asarray(Z, dtype=complex)
    if Z.ndim != 1:
        raise ValueError("Z must be one-dimensional")
    nan = float("nan")
    out = {
        "sigma": nan,
        "sigma_stderr": nan,
        "drift": nan,
        "drift_stderr": nan,
        "lam": complex(nan, nan),
        "noise_share": nan,
        "noise": nan,
        "n_pairs": max(Z.size - 1, 0),
    }
    z0, z1 = Z[:-1], Z[1:]
    if z0.size < 2 or not np.all(np.isfinite(Z)) or not np.sum(np.abs(z0) ** 2) > 0:
        return out
    fit = _ols(z0[:, None], z1, lags)
    if fit is None or abs(fit[0][0]) == 0:
        return out
    beta, cov, s2 = fit
    lam = complex(beta[0])
    sigma, se = _log_growth(lam, cov[0, 0])
    share = nan
    if noise_var is not None and np.isfinite(noise_var) and s2 > 0:
        share = min(float(noise_var) / s2, 1.0)
    out.update(
        sigma=sigma,
        sigma_stderr=se,
        drift=math.atan2(lam.imag, lam.real),
        drift_stderr=se,
        lam=lam,
        noise_share=share,
        noise=math.sqrt(s2 / 2.0),
    )
    return out


def _trend_fit(Z, centre, lags=SANDWICH_LAGS):
    """Z_n = (lambda + mu t_n) Z_{n-1} by :func:`_ols`; t_n the ratio's index, centred or from 0."""
    Z = np.asarray(Z, dtype=complex)
    n = Z.size - 1
    if n < 4 or not np.all(np.isfinite(Z)):
        return None
    z0, z1 = Z[:-1], Z[1:]
    t = np.arange(n) - ((n - 1) / 2.0 if centre else 0.0)
    fit = _ols(np.column_stack([z0, t * z0]), z1, lags)
    if fit is None or abs(fit[0][0]) == 0:
        return None
    return fit


def trend_test(Z, lags=SANDWICH_LAGS):
    """Departure from one exponential: the trend of the per-lap growth over a window.

    Fits Z_n = (lambda + mu t_n) Z_{n-1}, t_n the lap index centred on the window, by least
    squares with the Newey-West error of :func:`ar1_fit`; d sigma / dn = Re(mu / lambda).

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    lags : int, optional
        Lags of the Newey-West error. [1]

    Returns
    -------
    z : float
        Re(mu / lambda) in standard errors (NaN with fewer than 4 ratios). [1]
    slope : float
        Re(mu / lambda), the change of sigma per lap. [1]
    """
    fit = _trend_fit(Z, True, lags)
    if fit is None:
        return float("nan"), float("nan")
    (lam, mu), cov, _ = fit
    # g = Re(mu / lambda); gradient (-mu / lambda^2, 1 / lambda); Var Re(a^H d) = a^H C a / 2
    a = np.array([-mu / lam**2, 1.0 / lam])
    var = 0.5 * float(np.real(a @ cov @ a.conj()))
    slope = float(np.real(mu / lam))
    return (slope / math.sqrt(var) if var > 0 else float("nan")), slope


def linear_window(Z, max_start=MAX_START, z_max=WINDOW_Z, min_pairs=MIN_PAIRS):
    """The longest window of consecutive amplitudes that one exponential describes.

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    max_start : int, optional
        The window starts at one of the first `max_start` amplitudes. [1]
    z_max : float, optional
        Largest accepted |z| of :func:`trend_test`. [1]
    min_pairs : int, optional
        Fewest ratios of a window. [1]

    Returns
    -------
    start, stop : int
        The window is Z[start:stop] (stop exclusive); (0, n) when no window passes (then
        ``passed`` is False and the whole series is used). [1]
    z : float
        The trend statistic over the chosen window. [1]
    passed : bool
        Whether the window passed the test.
    """
    Z = np.asarray(Z, dtype=complex)
    n = Z.size
    best = None
    for a in range(min(max_start, max(n - min_pairs, 1))):
        for b in range(n, a + min_pairs, -1):  # longest first
            z, _ = trend_test(Z[a:b])
            if not math.isfinite(z) or abs(z) <= z_max:
                if best is None or (b - a) > (best[1] - best[0]):
                    best = (a, b, z)
                break
    if best is None:
        z, _ = trend_test(Z)
        return 0, n, z, False
    return best[0], best[1], best[2], True


def verdict(sigma, sigma_stderr, z=VERDICT_Z):
    """'grew', 'decayed' or 'undetermined' from sigma +- z standard errors.

    Parameters
    ----------
    sigma : float
        Growth per lap. [1]
    sigma_stderr : float
        Its standard error. [1]
    z : float, optional
        Standard errors needed. [1]

    Returns
    -------
    str
        "" when sigma is not finite.
    """
    if not math.isfinite(sigma):
        return ""
    if not math.isfinite(sigma_stderr):
        return "undetermined"
    if sigma - z * sigma_stderr > 0:
        return "grew"
    if sigma + z * sigma_stderr < 0:
        return "decayed"
    return "undetermined"


def growth_of_mode(
    index, Z, max_start=MAX_START, z_max=WINDOW_Z, min_pairs=MIN_PAIRS, noise_var=None
):
    """sigma of one mode over its linear window, with the window and the verdict.

    Parameters
    ----------
    index : array_like of float
        Index of the amplitudes (window's first lap, or bed index); consecutive ones differ by
        1. [1]
    Z : array_like of complex
        Amplitudes of the mode. [m]
    max_start, z_max, min_pairs
        As :func:`linear_window`.
    noise_var : float, optional
        Telemeter-noise variance of an amplitude (reported as a share only). [m2]

    Returns
    -------
    dict
        :func:`ar1_fit`'s keys, plus ``window`` ([first, last] window centre used) [1],
        ``window_z`` [1], ``window_passed`` (bool), ``saturates`` (bool), ``growth`` (the
        verdict), ``criterion``. sigma is NaN when fewer than ``min_pairs`` + 1 consecutive
        amplitudes exist.
    """
    idx, Z = _consecutive(index, Z)
    crit = WINDOW_CRITERION.format(max_start=max_start, z=z_max, min_pairs=min_pairs)
    if Z.size < min_pairs + 1:
        out = ar1_fit(Z[:0])
        out.update(
            window=[],
            window_z=float("nan"),
            window_passed=False,
            saturates=False,
            growth="",
            criterion=crit,
        )
        return out
    a, b, z, ok = linear_window(Z, max_start, z_max, min_pairs)
    out = ar1_fit(Z[a:b], noise_var=noise_var)
    saturates = ok and b < Z.size
    if saturates:
        # The growth departs from one exponential after the window; what is left of that departure
        # inside it (below the test's threshold) would bias sigma low, and most in the largest
        # amplitudes, which weigh most in the ratio. sigma is the trend fit's value at the
        # window's first ratio, the smallest amplitude (the most linear lap).
        st = start_sigma(Z[a:b])
        if math.isfinite(st[0]) and math.isfinite(st[1]):
            out.update(sigma=st[0], sigma_stderr=st[1])
    out.update(
        window=[float(idx[a]), float(idx[b - 1])],
        window_z=float(z),
        window_passed=bool(ok),
        saturates=bool(saturates),
        growth=verdict(out["sigma"], out["sigma_stderr"]),
        criterion=crit,
    )
    return out


def start_sigma(Z, lags=SANDWICH_LAGS):
    """sigma at the first ratio of a window from the trend fit Z_n = (lambda + mu t_n) Z_{n-1}.

    Parameters
    ----------
    Z : array_like of complex
        Consecutive amplitudes of one mode. [m]
    lags : int, optional
        Lags of the Newey-West error. [1]

    Returns
    -------
    sigma, sigma_stderr : float
        ln|lambda| at t = 0 (the first ratio) and its standard error (NaN with < 4 ratios). [1]
    """
    fit = _trend_fit(Z, False, lags)
    if fit is None:
        return float("nan"), float("nan")
    return _log_growth(complex(fit[0][0]), fit[1][0, 0])


#: A window whose telemeter missed more than this share of its weight (a dropout) is replaced by
#: the other telemeter's view of the same beds when that one is complete: the slow and
#: unfitted content of the bed leaks into the modes through a gap. [1]
GAP_TOLERANCE = 0.002
#: A window missing more than this share of its weight is left out when no other view of its
#: beds is complete (it would be an outlier of the series), unless that would leave out more than
#: a fifth of the windows. [1]
MAX_MISSING = 0.01


def _combine(parts, n_modes):
    """One amplitude series from the telemeters' series (dicts bed index -> (Z row, missing)).

    The front telemeter sees each bed one lap after the rear one: where both saw a bed
    completely, their difference is telemeter noise alone (the force noise is in the bed, the
    same in both). Returns the bed indices, the combined Z, the noise variance of a combined
    amplitude (E|w|^2, from the differences; None with one telemeter), reported as its share of
    the residual variance.
    """
    kept = {p: {i: v for i, v in d.items() if v[1] <= MAX_MISSING} for p, d in parts.items()}
    # (a record whose telemeters drop out all the time keeps its windows: dropping most of them
    # would leave no series to fit)
    if sum(map(len, kept.values())) >= 0.8 * sum(map(len, parts.values())):
        parts = kept
    names = [p for p in parts if parts[p]]
    if not names:
        return np.zeros(0), np.zeros((0, n_modes), complex), None
    if len(names) == 1:
        d = parts[names[0]]
        idx = np.array(sorted(d))
        return idx, np.array([d[i][0] for i in idx]).reshape(idx.size, n_modes), None
    r, f = parts[names[0]], parts[names[1]]
    clean = [i for i in sorted(set(r) & set(f)) if max(r[i][1], f[i][1]) <= GAP_TOLERANCE]
    if len(clean) < 3:
        d = r if len(r) >= len(f) else f
        idx = np.array(sorted(d))
        return idx, np.array([d[i][0] for i in idx]).reshape(idx.size, n_modes), None
    Zr = np.array([r[i][0] for i in clean])
    Zf = np.array([f[i][0] for i in clean])
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.nanmedian(np.abs(Zr) / np.abs(Zf), axis=0)  # the sensors' gain ratio, per mode
    g = np.where(np.isfinite(g) & (g > 0), g, 1.0)
    idx = np.array(sorted(set(r) | set(f)))
    rows = []
    for i in idx:
        a, b = r.get(i), f.get(i)
        if a is not None and b is not None and max(a[1], b[1]) <= GAP_TOLERANCE:
            rows.append((a[0] + g * b[0]) / 2)
        elif a is not None and (b is None or a[1] <= b[1]):
            rows.append(a[0])
        else:
            rows.append(g * b[0])
    Z = np.array(rows).reshape(idx.size, n_modes)
    D = Zr - g * Zf
    noise_var = np.mean(np.abs(D) ** 2, axis=0) / 4.0  # of the average of two independent sensors
    return idx, Z, noise_var


def _mode_fits(idx, Z, nv, shared_window, window):
    """growth_of_mode per mode; with `shared_window`, that mode's window for every mode."""

    def noise(i):
        return {} if nv is None else {"noise_var": float(nv[i])}

    fits = [None] * Z.shape[1]
    if shared_window is not None:
        ref = growth_of_mode(idx, Z[:, shared_window], **window, **noise(shared_window))
        fits[shared_window] = ref
    for i in range(Z.shape[1]):
        if fits[i] is not None:
            continue
        if shared_window is None or not ref["window"]:
            fits[i] = growth_of_mode(idx, Z[:, i], **window, **noise(i))
            continue
        keep = (idx >= ref["window"][0] - 1e-9) & (idx <= ref["window"][1] + 1e-9)
        f = ar1_fit(Z[keep, i], **noise(i))
        f.update(
            window=ref["window"],
            window_z=float("nan"),
            window_passed=ref["window_passed"],
            saturates=False,
            growth=verdict(f["sigma"], f["sigma_stderr"]),
            criterion=ref["criterion"],
        )
        fits[i] = f
    for i, f in enumerate(fits):
        if nv is not None:
            f.update(noise_var=float(nv[i]))
    return fits


def fastest_measured_mode(modes, sigma, sigma_stderr, half_width=2):
    """The fastest-growing mode of a band of measured growth rates, and its own sigma.

    The mode is located on sigma averaged with its `half_width` neighbours on each side
    (weights 1 / stderr^2), which divides the noise of the choice by ~sqrt(2 half_width + 1);
    its sigma and stderr are then the mode's own (the average would be biased low by the
    curvature of sigma(k) at its top: -1.5e-3 per lap at m = 0.25 kg, v = 1.2 m/s over five
    modes). The choice still favours a mode whose noise was up: by a few tenths of its stderr
    when every mode decays alike (a stationary bed below v_c), nothing when the bed grows.

    Parameters
    ----------
    modes : array_like of int
        Consecutive track modes. [1]
    sigma, sigma_stderr : array_like
        Their growth per lap and its stderr. [1]
    half_width : int, optional
        Neighbours averaged on each side to locate the mode. [1]

    Returns
    -------
    mode : int
        The fastest mode (-1 when no sigma is finite). [1]
    sigma, sigma_stderr : float
        Its growth per lap and stderr. [1]

    Raises
    ------
    ValueError
        When the inputs differ in length.
    """
    modes = np.asarray(modes)
    s = np.asarray(sigma, float)
    e = np.asarray(sigma_stderr, float)
    if not (modes.size == s.size == e.size):
        raise ValueError("modes, sigma and sigma_stderr differ in length")
    w = np.where(np.isfinite(s) & np.isfinite(e) & (e > 0), 1.0 / np.where(e > 0, e, 1.0) ** 2, 0.0)
    sw = np.where(w > 0, s, 0.0) * w
    # (a kernel longer than the band would make convolve's 'same' output the kernel's length)
    ker = np.ones(2 * min(int(half_width), (s.size - 1) // 2) + 1)
    W = np.convolve(w, ker, mode="same")
    S = np.convolve(sw, ker, mode="same")
    ok = (W > 0) & (w > 0)
    if not ok.any():
        return -1, float("nan"), float("nan")
    avg = np.where(ok, S / np.where(ok, W, 1.0), -np.inf)
    i = int(np.argmax(avg))
    return int(modes[i]), float(s[i]), float(e[i])


def record_growth(
    x,
    lap,
    signals,
    track_length,
    modes,
    extra_modes=3,
    min_bed=1,
    passes=2,
    shared_window=None,
    **window,
):
    """Growth of track modes from a free run's samples: amplitudes, AR(1) fits, linear windows.

    Parameters
    ----------
    x : array_like
        Track position of each sample, in [0, L). [m]
    lap : array_like of int
        The record's lap number of each sample. [1]
    signals : dict
        name -> (h, offset): the samples of a bed signal [m] and the offset of its bed index
        against the lap (front telemeter -1: in lap n it sees h_{n-1}; rear 0). At most two.
    track_length : float
        Track length L. [m]
    modes : array_like of int
        Track modes to analyse. [1]
    extra_modes : int, optional
        With one or two modes, the neighbours j +- 1..extra_modes are fitted with them (so that
        a dropout leaks none of them into the mode). [1]
    min_bed : int, optional
        Windows whose first bed index is below this are left out (h_0, the bed the plow was
        released on, is not the plow's output). [1]
    passes : int, optional
        1: steady-mode basis only; 2 (default): refit in each mode's own basis with the first
        pass's lambda. [1]
    shared_window : int, optional
        Index (in `modes`) of the mode whose linear window every mode is fitted over (a flat
        bed's band: the search is made once, on its dominant mode). [1]
    **window
        ``max_start``, ``z_max``, ``min_pairs`` of :func:`linear_window`.

    Returns
    -------
    dict
        ``bed`` (window index: bed index of the window's first bed + 1/2) [1], ``Z`` (n, n_modes)
        [m], ``modes``, ``fits`` (one :func:`growth_of_mode` dict per mode, plus ``noise_var``
        [m2] when two telemeters gave the telemeter noise).

    Raises
    ------
    ValueError
        When the inputs disagree in length or the track length is not positive.
    """
    modes = np.atleast_1d(np.asarray(modes)).astype(np.int64)
    L = float(track_length)
    xi, _ = unwrap_position(x, lap, L)
    fit_modes = modes
    if modes.size <= 2 and extra_modes:
        near = {int(j + d) for j in modes for d in range(-extra_modes, extra_modes + 1)}
        fit_modes = np.array(sorted(m for m in near if m >= 1))
    pick = np.searchsorted(fit_modes, modes)
    log_lam = None
    res = None
    for _ in range(max(1, int(passes))):
        parts = {}
        for name, (h, off) in signals.items():
            laps, Z, miss = window_amplitudes(
                xi, h, L, fit_modes, log_lam=log_lam, return_missing=True
            )
            bed = laps + int(off)
            keep = bed >= min_bed
            parts[name] = {
                float(b) + 0.5: (z[pick], m) for b, z, m in zip(bed[keep], Z[keep], miss[keep])
            }
        idx, Z, nv = _combine(parts, modes.size)
        fits = _mode_fits(idx, Z, nv, shared_window, window)
        res = {"bed": idx, "Z": Z, "modes": modes, "fits": fits}
        lam = np.array([f["lam"] for f in fits], complex)
        good = np.isfinite(lam) & (lam != 0)
        if not good.any():
            break
        ll = np.where(good, np.log(np.where(good, lam, 1.0)), 0.0)
        # the neighbours fitted with a mode share its lambda (they only absorb leakage)
        log_lam = (
            ll[np.clip(np.searchsorted(modes, fit_modes), 0, modes.size - 1)]
            if fit_modes.size != modes.size
            else ll
        )
    return res
