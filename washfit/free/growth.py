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

Growth (:func:`ar1_fit`). Each mode's amplitudes are Z_n = A_n + m_n, where the bed's own
amplitude follows a complex AR(1) process A_n = lambda A_{n-1} + e_n: e_n is what the force noise
put into the mode over window n (process noise: it stays in the bed and is carried to every later
lap) and m_n the telemeters' noise of window n (measurement noise: it is not). lambda is the
least-squares ratio sum Z_n Z_{n-1}* / sum |Z_{n-1}|^2 and sigma = ln |lambda|. Its error follows
from that construction, not from the residuals' autocorrelation alone:

- Consecutive windows share a lap, so both noises are MA(1) series whose correlation is the Hann
  windows' overlap (:func:`window_overlap`), and the residuals u_n = e_n + m_n - lambda m_{n-1}
  have the covariance V_e Te + V_m Tm (:func:`residual_covariance`): telemeter noise makes them
  MA(2) (u_n and u_{n+2} share window n + 1).
- V_e and V_m are estimated from the residuals by restricted maximum likelihood
  (:func:`variance_components`), with the telemeter-noise variance the two telemeters' views of
  the same beds give (their difference) where there are two.
- The regressor Z_{n-1} is no fixed design: it holds the process noise of window n - 1, which the
  next residual shares, and the telemeter noise that u_n also holds. Telemeter noise nearly
  cancels from the ratio (its contributions telescope), force noise does not; no error computed
  from the residuals with the regressors held fixed is right for both. sigma's error comes from
  :data:`BOOTSTRAP_DRAWS` series simulated from the fitted model (same first amplitude, lambda,
  V_e and V_m, the same windows) and fitted again, V_e and V_m included (a bootstrap-t): the
  68.3 % quantile of |sigma* - sigma| over each draw's own fixed-regressor error, times the
  data's. With two noise sources and a dozen laps V_e and V_m are uncertain: process noise read
  as telemeter noise (which nearly cancels from the ratio) shrinks a plug-in error, and the plain
  sd of sigma* held the fitted variances as exact (mixed noise under-covered: 1-sigma coverage
  0.62 on the benchmark). This also holds a bed that
  relaxes from a small initial roughness up to the floor its force noise sustains: |Z_n| rises
  over the first laps, the fit gives |lambda| < 1, and where the slope of ln |Z| would call it
  growth the verdict is "decayed" or "undetermined".

Linear regime (:func:`linear_window`). Real growth saturates, and saturation slows it. The window
is found from the data by a test of that slowing: over a window, Z_n = (lambda + mu t_n) Z_{n-1}
(t_n the centred lap index) is fitted and z = Re(mu / lambda) / stderr is the trend of the
growth rate in standard errors (the same error model as sigma's, its sandwich with the
regressors fixed). For each start within the first :data:`MAX_START` amplitudes the window runs
to the last amplitude that keeps z >= -:data:`WINDOW_Z` (only a slowing cuts the end); the
longest of those windows with |z| <= :data:`WINDOW_Z` is taken (a release transient, of either
sign, is left out by a later start). The start, end, z and the criterion are recorded per run.
When the window ends before the record (the run saturates), sigma is the trend fit's value at the
window's first ratio rather than its mean (its error from the same bootstrap of the trend
model): the ratio weighs each lap by |Z|^2, so the window's mean growth is that of its last,
largest laps, where what is left of the departure sits.

Why the test is this strict (z >= -1.25, not -2 or -3): with equal weights, a linear slowing
biases the window's sigma by about 1.7 z_trend of sigma's own standard error, and saturation,
which sets in as a power of the amplitude in the laps that weigh most, by more: a window that
passes a looser test can hold a sigma several standard errors low. The price: the test also
shortens the window of some linear runs, on noise that looks like a slowing, and the sigma of
such a window lies off the truth by more than its error says (the window was chosen on that
noise). Why only a slowing cuts the end: a trend that speeds the growth up is no saturation, and
cutting linear runs on it as well doubled those choices.

Verdict (:func:`verdict`): "grew" when sigma - Z sigma_stderr > 0, "decayed" when
sigma + Z sigma_stderr < 0, else "undetermined", with Z = :data:`VERDICT_Z` = 2; it can never
contradict sigma +- its stderr.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "BOOTSTRAP_DRAWS",
    "BOOTSTRAP_SEED",
    "GAP_TOLERANCE",
    "MAX_MISSING",
    "MAX_START",
    "MIN_PAIRS",
    "NUISANCE_HARMONICS",
    "VERDICT_Z",
    "WINDOW_CRITERION",
    "WINDOW_Z",
    "ar1_fit",
    "fastest_measured_mode",
    "growth_of_mode",
    "linear_window",
    "record_growth",
    "refine_mode",
    "residual_covariance",
    "start_sigma",
    "trend_test",
    "unwrap_position",
    "variance_components",
    "verdict",
    "window_amplitudes",
    "window_overlap",
]

#: Largest slowing -z of the growth-rate trend inside the linear window (see the module
#: docstring for why it is this strict and one-sided). [1]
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
    "amplitudes starting within the first {max_start} that keeps z >= -{z:g} (only a slowing "
    "cuts the end), the longest of those with |z| <= {z:g} (at least {min_pairs} ratios); "
    "sigma = ln|lambda| of a complex AR(1) least-squares fit over it, its error a bootstrap-t over "
    "series simulated from the fitted bed (process noise) and telemeter noise, both MA(1) "
    "through the overlapping windows, refitted with their variances re-estimated (when the "
    "window ends before the record, growth saturates: sigma of the trend fit at the window's "
    "first ratio)"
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


def _consecutive(index, Z, noise_var=None):
    """Split a series into runs of consecutive windows (index step 1); the longest run (and the
    noise variances of its amplitudes when `noise_var` is one per amplitude)."""
    idx = np.asarray(index, float)
    per = noise_var is not None and np.ndim(noise_var) > 0
    if idx.size == 0:
        return idx, np.asarray(Z), noise_var
    breaks = np.flatnonzero(np.abs(np.diff(idx) - 1.0) > 1e-9) + 1
    runs = np.split(np.arange(idx.size), breaks)
    best = max(runs, key=len)
    return idx[best], np.asarray(Z)[best], np.asarray(noise_var)[best] if per else noise_var


def _noise_slice(noise_var, a, b):
    # the telemeter-noise variance of the amplitudes a:b (a scalar applies to all)
    if noise_var is None or np.ndim(noise_var) == 0:
        return noise_var
    return np.asarray(noise_var, dtype=float)[a:b]


def _noise_level(noise_var, n):
    """(level, relative variance per amplitude) of a telemeter-noise variance, one value or one
    per amplitude; (None, None) when there is none."""
    if noise_var is None:
        return None, None
    v = np.broadcast_to(np.asarray(noise_var, dtype=float), (n,))
    if not np.all(np.isfinite(v)) or not np.all(v >= 0) or not np.any(v > 0):
        return None, None
    level = float(np.mean(v))
    return level, (None if np.ndim(noise_var) == 0 else v / level)


#: Draws of the parametric bootstrap that gives sigma's error (:func:`ar1_fit`). [1]
BOOTSTRAP_DRAWS = 400
#: Seed of its draws (the error is a deterministic function of the amplitudes). [1]
BOOTSTRAP_SEED = 20111


def window_overlap(lam, window_laps=2):
    """Correlation of the noise of two consecutive windows, for noise white along the track.

    Window n and n + 1 share lap n + 1. A window's amplitude weighs a sample at u (from the
    window's start) by w(u) e^{conj(s) u}, w the Hann weight sin^2(pi u / 2L) and e^{s u} the
    mode's own basis (:func:`window_amplitudes`), so two consecutive windows' noise (telemeter
    noise, or the force noise imprinted on the bed during the lap they share) has correlation
    rho = E[w_(n+1) w_n*] / E|w_n|^2 = lambda sum w(u) w(u + L) e^{2 sigma u / L} /
    sum w(u)^2 e^{2 sigma u / L} (1/6 lambda for sigma = 0); windows two apart share nothing.

    Parameters
    ----------
    lam : complex
        lambda of the window's basis (a steady basis: 1). [1]
    window_laps : {2, 1}, optional
        2: the two-lap Hann window; 1: one-lap windows (no shared lap: 0). [1]

    Returns
    -------
    complex
        rho. [1]
    """
    if int(window_laps) != 2:
        return 0j
    lam = complex(lam)
    if not (np.isfinite(lam) and lam != 0):
        lam = 1.0 + 0j
    u = (np.arange(2 * _OVERLAP_GRID) + 0.5) / _OVERLAP_GRID  # in laps
    w = np.sin(np.pi * u / 2.0) ** 2
    g = np.exp(2.0 * math.log(abs(lam)) * u)
    h = _OVERLAP_GRID
    return lam * float(np.sum(w[:h] * w[h:] * g[:h]) / np.sum(w**2 * g))


_OVERLAP_GRID = 256


def residual_covariance(lam_n, rho, measurement_scale=None):
    """Covariances of the residuals u_n = Z_n - lambda_n Z_{n-1} per unit noise variance.

    Z_n = A_n + m_n: the bed's amplitude A_n = lambda_n A_{n-1} + e_n, e_n what the force noise
    puts into the mode over window n (process noise), m_n the telemeter noise of window n
    (measurement noise). Both are windows of noise white along the track, so each is an MA(1)
    series of correlation rho (:func:`window_overlap`), and u_n = e_n + m_n - lambda_n m_{n-1}.

    Parameters
    ----------
    lam_n : array_like of complex, shape (n,)
        lambda of each residual. [1]
    rho : complex
        Correlation of consecutive windows' noise. [1]
    measurement_scale : array_like, shape (n + 1,), optional
        Relative variance of each window's measurement noise (default 1). [1]

    Returns
    -------
    Te, Tm : numpy.ndarray, shape (n, n)
        E[u u^H] per unit variance of e_n (Te) and of m_n (Tm): Cov(u) = V_e Te + V_m Tm. [1]
    """
    lam_n = np.asarray(lam_n, dtype=complex)
    n = lam_n.size
    Te = _ma1_covariance(n, rho)
    Cm = _ma1_covariance(n + 1, rho)
    if measurement_scale is not None:
        s = np.sqrt(np.asarray(measurement_scale, dtype=float))
        Cm = Cm * np.outer(s, s)
    D = np.zeros((n, n + 1), dtype=complex)
    D[np.arange(n), np.arange(n) + 1] = 1.0
    D[np.arange(n), np.arange(n)] = -lam_n
    return Te, D @ Cm @ D.conj().T


def _ma1_covariance(n, rho):
    # E[x_i x_j*]: 1 on the diagonal, rho at i = j + 1, conj(rho) at i = j - 1
    C = np.eye(n, dtype=complex)
    if n > 1:
        C += rho * np.eye(n, k=-1) + np.conj(rho) * np.eye(n, k=1)
    return C


def variance_components(u, X, Te, Tm, noise_var=None, noise_dof=None):
    """Process- and measurement-noise variances from least-squares residuals (REML).

    The residuals u = P (V_e Te + V_m Tm)^(1/2) eps of a fit y = X beta + u (P the projection
    off X's columns): the restricted likelihood of their n - p components off X is maximised
    over V_e, V_m >= 0. With `noise_var`, an independent estimate of V_m (the difference of the
    two telemeters' views of the same beds) on `noise_dof` complex draws adds its likelihood
    (with no `noise_dof`, V_m is held at `noise_var`). Where the residuals alone cannot tell the
    two noises apart, the likelihood can: process noise carries over to later windows through
    the bed, telemeter noise enters u_n and u_(n+1) with opposite signs.

    Parameters
    ----------
    u : array_like of complex, shape (n,)
        Residuals. [m]
    X : array_like of complex, shape (n, p)
        Regressors of the fit. [m]
    Te, Tm : array_like, shape (n, n)
        :func:`residual_covariance`. [1]
    noise_var : float, optional
        Independent estimate of V_m. [m2]
    noise_dof : float, optional
        Complex draws it rests on (None: exact). [1]

    Returns
    -------
    V_e, V_m : float
        Variances (NaN with no residual degree of freedom). [m2]
    """
    u = np.asarray(u, dtype=complex)
    X = np.asarray(X, dtype=complex).reshape(u.size, -1)
    nv = None if noise_var is None else np.array([float(noise_var)])
    ve, vm = _components(u[None], X[None], np.asarray(Te), np.asarray(Tm), nv, noise_dof)
    return float(ve[0]), float(vm[0])


def _components(u, X, Te, Tm, noise_var=None, noise_dof=None):
    """:func:`variance_components` of a batch: u (B, n), X (B, n, p), Te and Tm (n, n) or
    (B, n, n), noise_var None or (B,); returns V_e, V_m of shape (B,)."""
    nb, n, p = X.shape
    k = n - p
    nan = np.full(nb, np.nan)
    if k < 1:
        return nan, nan.copy()
    q, _ = np.linalg.qr(X, mode="complete")
    Q = q[..., p:]
    Qh = np.conj(np.swapaxes(Q, -1, -2))
    r = (Qh @ u[..., None])[..., 0]
    A = Qh @ Te @ Q
    B = Qh @ Tm @ Q
    try:
        c = np.linalg.cholesky((A + np.conj(np.swapaxes(A, -1, -2))) / 2)
    except np.linalg.LinAlgError:
        return nan, nan.copy()
    ci = np.linalg.inv(c)
    cih = np.conj(np.swapaxes(ci, -1, -2))
    mu, V = np.linalg.eigh(ci @ B @ cih)
    mu = np.maximum(mu, 1e-12 * np.maximum(mu.max(axis=-1, keepdims=True), 1e-300))
    Vh = np.conj(np.swapaxes(V, -1, -2))
    w2 = np.abs((Vh @ (ci @ r[..., None]))[..., 0]) ** 2
    quad0 = np.sum(w2, axis=-1)
    use = noise_var is not None
    if use:
        nv = np.asarray(noise_var, dtype=float)
        use = bool(np.all(np.isfinite(nv)) and np.all(nv > 0))
    exact = use and (noise_dof is None or not math.isfinite(noise_dof))
    m = 0.0 if not use or exact else float(noise_dof)
    # candidates (a, b): Cov = s (a Te + b Tm), i.e. V_e = a s, V_m = b s: the two pure noises,
    # and b / a on a log grid, refined about its best point
    lo = -30.0
    ok = quad0 > 0
    if use and ok.any():
        lo = min(lo, float(np.min(np.log(nv[ok] / (quad0[ok] / k)))) - 8.0)
    t = np.arange(lo, 8.0 + 1e-9, _GRID_STEP)
    nb_t = t.size
    a = np.concatenate([[1.0], np.ones(nb_t), [0.0]])[None, :]
    b = np.concatenate([[0.0], np.exp(t), [1.0]])[None, :]
    ll, s = _restricted_ll(a, b, mu, w2, k, nv if use else None, exact, m)
    i = np.argmax(ll, axis=1)
    inner = (i >= 1) & (i <= nb_t)
    if inner.any():
        tb = t[np.clip(i - 1, 0, nb_t - 1)]
        tf = tb[:, None] + np.linspace(-_GRID_STEP, _GRID_STEP, 21)[None, :]
        bf = np.exp(tf)
        llf, sf = _restricted_ll(np.ones_like(bf), bf, mu, w2, k, nv if use else None, exact, m)
        jf = np.argmax(llf, axis=1)
        rows = np.arange(nb)
        better = inner & (llf[rows, jf] > ll[rows, i])
        ll = np.concatenate([ll, llf[rows, jf][:, None]], axis=1)
        s = np.concatenate([s, sf[rows, jf][:, None]], axis=1)
        a = np.concatenate([np.broadcast_to(a, (nb, a.shape[1])), np.ones((nb, 1))], axis=1)
        b = np.concatenate([np.broadcast_to(b, (nb, b.shape[1])), bf[rows, jf][:, None]], axis=1)
        i = np.where(better, ll.shape[1] - 1, i)
    a = np.broadcast_to(a, ll.shape)
    b = np.broadcast_to(b, ll.shape)
    rows = np.arange(nb)
    si, ai, bi = s[rows, i], a[rows, i], b[rows, i]
    good = np.isfinite(ll[rows, i])
    ve = np.where(good, ai * si, np.nan)
    vm = np.where(good, np.where(bi > 0, bi * si, 0.0), np.nan)
    zero = ~(quad0 > 0)
    return np.where(zero, 0.0, ve), np.where(zero, 0.0, vm)


#: Step of the grid in ln(V_m / V_e) of :func:`variance_components` (refined twentyfold). [1]
_GRID_STEP = 0.5


def _restricted_ll(a, b, mu, w2, k, nv, exact, m):
    """Restricted log-likelihood (profiled over the scale s) of Cov = s (a Te + b Tm) for each
    batch row (mu, w2: (B, k)) and candidate (a, b: (1 or B, G)); returns (ll, s), (B, G)."""
    d = a[..., None] + b[..., None] * mu[:, None, :]
    logdet = np.sum(np.log(d), axis=-1)
    quad = np.sum(w2[:, None, :] / d, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if nv is None:
            s = quad / k
            ll = -k * np.log(s) - logdet
        elif exact:
            s = nv[:, None] / b
            ll = -k * np.log(s) - logdet - quad / s
        else:
            sb = (quad * b + m * nv[:, None]) / (k + m)  # s b = V_m
            s = sb / b
            ll = -k * np.log(s) - logdet - quad / s - m * np.log(sb) - m * nv[:, None] / sb
    ll = np.where(np.isfinite(ll) & (s > 0), ll, -np.inf)
    return ll, s


def _ols(X, y, noise_var=None, noise_dof=None, overlap=None):
    """Complex least squares y = X beta + u, the covariance of beta from the noise's structure.

    Every column of X is a multiple of the previous amplitudes Z_(n-1), so the fitted values
    give lambda_n; the residuals' covariance V_e Te + V_m Tm is the one the overlapping windows
    and the two noises imply (:func:`residual_covariance`), its variances from the residuals by
    :func:`variance_components`, and cov(beta) = A X^H (V_e Te + V_m Tm) X A, A = (X^H X)^-1.
    Returns a dict (beta, cov, s2 = sum |u|^2 / (n - p), lam_n, rho, process_var,
    measurement_var) or None when X^H X is singular.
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
    fitted = X @ beta
    u = y - fitted
    z0 = X[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_n = np.where(z0 != 0, fitted / np.where(z0 != 0, z0, 1.0), beta[0])
    rho = window_overlap(np.mean(lam_n)) if overlap is None else complex(overlap)
    level, scale = _noise_level(noise_var, n + 1)
    Te, Tm = residual_covariance(lam_n, rho, scale)
    ve, vm = variance_components(u, X, Te, Tm, level, noise_dof)
    s2 = float(np.sum(np.abs(u) ** 2)) / max(n - p, 1)
    if math.isfinite(ve) and math.isfinite(vm):
        cov = A @ (X.conj().T @ (ve * Te + vm * Tm) @ X) @ A
    else:
        cov = np.full((p, p), np.nan, dtype=complex)
    return {
        "beta": beta,
        "cov": cov,
        "s2": s2,
        "lam_n": lam_n,
        "rho": rho,
        "process_var": ve,
        "measurement_var": vm,
    }


def _ma1_draws(rng, shape, rho, var):
    # circular complex MA(1) series along the last axis: x_t = c (e_t + theta e_(t-1)) with
    # theta / (1 + |theta|^2) = rho and variance var
    r = abs(rho)
    theta = 0j
    if r > 1e-12:
        theta = (1.0 - math.sqrt(max(1.0 - 4.0 * r * r, 0.0))) / (2.0 * r) * rho / r
    e = rng.standard_normal(shape[:-1] + (shape[-1] + 1, 2)) @ np.array([1.0, 1j])
    e *= math.sqrt(max(var, 0.0) / (2.0 * (1.0 + abs(theta) ** 2)))
    return e[..., 1:] + theta * e[..., :-1]


def _bootstrap_sigma(Z, mult, fit, scale, draws=BOOTSTRAP_DRAWS, noise_level=None, noise_dof=None):
    """sigma's 1-sigma half-width (bootstrap-t) from series simulated from the fitted model
    (:func:`_bootstrap_sd`)."""
    return _bootstrap_sd(Z, mult, fit, scale, draws, noise_level, noise_dof)[0]


def _bootstrap_sd(
    Z, mult, fit, scale, draws=BOOTSTRAP_DRAWS, noise_level=None, noise_dof=None, studentize=True
):
    """sigma's 1-sigma half-width (bootstrap-t) and the sd of the phase arg beta_0, from series
    simulated from the fitted model.

    The fit is Z_(i+1) = lambda_i Z_i + u_i with regressors Z_i mult[i, j] (mult = [1]: the
    AR(1) fit; [1, t_i]: the trend fit). Each draw runs the fitted lambda_i from the same Z_0
    with the fitted process noise in the bed and measurement noise on top (both MA(1) of
    correlation rho; `scale` the relative measurement-noise variance of each amplitude), and is
    fitted again by least squares, its two noises' variances estimated again
    (:func:`variance_components`, with a telemeter-noise estimate drawn on `noise_dof` complex
    draws when `noise_level` is given) and its sigma's error computed from them with the
    regressors held fixed. The half-width is the 68.3 % quantile of |sigma* - sigma| over that
    error, times the data's own: with two noise sources and a dozen laps the variances are
    uncertain (process noise taken for telemeter noise, which nearly cancels from the ratio,
    shrinks the error), and the plain sd of sigma* would hold the fitted variances as exact.
    The phase's error (the drift's) is studentized alike (the fixed-regressor error of arg
    beta_0 is sigma's). ``studentize=False``: the plain sds over the same draws (the plug-in
    bootstrap, several
    times cheaper: for a band's modes, of which only the chosen one is reported).
    Returns (NaN, NaN) when fewer than three draws give a value.

    Why studentized: the plain sd of sigma* is a function of the fitted V_e and V_m alone, and on
    mixed noise (14 laps) the runs whose process noise REML read low had RMS z 1.5; with the
    true variances RMS z was 0.97. The fixed-regressor error's ratio to the sd is near 1 for
    either noise, so its draws carry the variances' uncertainty into the quantile.
    """
    lam_n, ve, vm, rho = fit["lam_n"], fit["process_var"], fit["measurement_var"], fit["rho"]
    n, p = mult.shape
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    e = _ma1_draws(rng, (draws, n), rho, ve)
    m = _ma1_draws(rng, (draws, n + 1), rho, vm)
    if scale is not None:
        m = m * np.sqrt(scale)
    A = np.empty((draws, n + 1), dtype=complex)
    A[:, 0] = Z[0]
    for i in range(n):
        A[:, i + 1] = lam_n[i] * A[:, i] + e[:, i]
    Zb = A + m
    X = Zb[:, :-1, None] * mult[None, :, :]
    Xh = np.conj(np.swapaxes(X, -1, -2))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        XtX = Xh @ X
        det_ok = np.abs(np.linalg.det(XtX)) > 0
        XtX[~det_ok] = np.eye(p)
        Ainv = np.linalg.inv(XtX)
        beta = (Ainv @ (Xh @ Zb[:, 1:, None]))[..., 0]
        s = np.log(np.abs(beta[:, 0]))
        # the phase about the fitted one (no wrap at +-pi: the spread is far below pi)
        ph = np.angle(beta[:, 0] / fit["beta"][0])
    keep = det_ok & np.isfinite(s)
    if not studentize:
        if keep.sum() <= 2:
            return float("nan"), float("nan")
        return float(np.std(s[keep], ddof=1)), float(np.std(ph[keep], ddof=1))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        se = _draws_stderr(X, Zb[:, 1:], beta, Ainv, rho, scale, vm, noise_level, noise_dof, rng)
        t = np.abs(s - math.log(abs(complex(fit["beta"][0])))) / se
    _, se0 = _log_growth(complex(fit["beta"][0]), fit["cov"][0, 0])
    keep &= ~np.isnan(t)
    if keep.sum() <= 2 or not (math.isfinite(se0) and se0 > 0):
        return float("nan"), float("nan")
    # the phase alike: a circular error moves ln|beta| and arg beta by the same fixed-regressor
    # error, so each draw's studentizes both
    t_ph = np.abs(ph[keep]) / se[keep]
    return float(np.quantile(t[keep], _ONE_SIGMA) * se0), float(np.quantile(t_ph, _ONE_SIGMA) * se0)


#: Share of a normal variable within one standard deviation of its mean. [1]
_ONE_SIGMA = math.erf(1.0 / math.sqrt(2.0))


def _draws_stderr(X, y, beta, Ainv, rho, scale, vm, noise_level, noise_dof, rng):
    """sigma's error (regressors held fixed) of each bootstrap draw, its variances re-estimated.

    X (B, n, p), y (B, n), beta (B, p), Ainv (B, p, p) the draws' fits; the telemeter-noise
    estimate of a draw is the true V_m times a mean of `noise_dof` unit exponentials (exact with
    no `noise_dof`)."""
    nb, n, _ = X.shape
    fitted = (X @ beta[..., None])[..., 0]
    u = y - fitted
    z0 = X[..., 0]
    lam_n = np.where(z0 != 0, fitted / np.where(z0 != 0, z0, 1.0), beta[:, :1])
    Te = _ma1_covariance(n, rho)
    Cm = _ma1_covariance(n + 1, rho)
    if scale is not None:
        r = np.sqrt(np.asarray(scale, dtype=float))
        Cm = Cm * np.outer(r, r)
    D = np.zeros((nb, n, n + 1), dtype=complex)
    D[:, np.arange(n), np.arange(n) + 1] = 1.0
    D[:, np.arange(n), np.arange(n)] = -lam_n
    Tm = D @ Cm @ np.conj(np.swapaxes(D, -1, -2))
    nv = None
    if noise_level is not None:
        exact = noise_dof is None or not math.isfinite(noise_dof)
        nv = np.full(nb, vm) if exact else vm * rng.gamma(noise_dof, 1.0 / noise_dof, nb)
        if not (vm > 0):
            nv = None
    ve_b, vm_b = _components(u, X, Te, Tm, nv, noise_dof)
    V = ve_b[:, None, None] * Te[None] + vm_b[:, None, None] * Tm
    Xh = np.conj(np.swapaxes(X, -1, -2))
    cov00 = np.real((Ainv @ (Xh @ V @ X) @ Ainv)[:, 0, 0])
    return np.sqrt(np.maximum(cov00, 0.0) / 2.0) / np.abs(beta[:, 0])


def _log_growth(lam, var_lam):
    # a circular complex error of variance v moves ln|lambda| by Re(d / lambda):
    # variance v / 2|lambda|^2
    return math.log(abs(lam)), math.sqrt(max(float(np.real(var_lam)), 0.0) / 2.0) / abs(lam)


def ar1_fit(Z, noise_var=None, noise_dof=None, overlap=None, bootstrap=True):
    """Complex AR(1) fit of one mode's consecutive amplitudes: lambda, sigma and their errors.

    Model: Z_n = A_n + m_n with A_n = lambda A_{n-1} + e_n; e_n what the force noise put into
    the mode over window n (process noise, it stays in the bed), m_n the telemeter noise of
    window n (measurement noise); consecutive windows share a lap, so each noise is an MA(1)
    series (:func:`window_overlap`). lambda is the least-squares ratio
    sum Z_n Z_{n-1}* / sum |Z_{n-1}|^2. The residuals u_n = e_n + m_n - lambda m_{n-1} give the
    two noises' variances (:func:`variance_components`, with the telemeter-noise variance
    `noise_var` where two telemeters saw the same beds); sigma's error is then a bootstrap-t
    over :data:`BOOTSTRAP_DRAWS` series simulated from the fitted model (same start Z_0, same
    windows, refitted, the variances re-estimated: :func:`_bootstrap_sigma`): the regressor
    Z_{n-1} holds the process noise of window n - 1, which
    the next residual shares, and the telemeter noise of the residual before, so no error
    computed from the residuals with the regressors held fixed is right for both noises (the
    bootstrap also holds a bed that relaxes to its floor, where Z_{n-1} is all noise).
    ``lambda_stderr`` is the sandwich error with the regressors fixed.

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    noise_var : float or array_like, optional
        Telemeter-noise variance of an amplitude (from two telemeters), or of each amplitude
        (shape (n,)). [m2]
    noise_dof : float, optional
        Complex draws `noise_var` rests on (None: taken as exact). [1]
    overlap : complex, optional
        Correlation of consecutive windows' noise (default :func:`window_overlap` of the
        fitted lambda; 0 for independent amplitudes). [1]
    bootstrap : bool or str, optional
        True (default): the bootstrap-t; ``"plain"``: the plug-in bootstrap's sd (variances
        held at their fitted values, several times cheaper); False: sigma's error from the
        sandwich alone (regressors fixed). [1]

    Returns
    -------
    dict
        ``sigma`` = ln|lambda| [1], ``sigma_stderr`` [1], ``drift`` = arg lambda [rad],
        ``drift_stderr`` [rad], ``lam`` (complex) [1], ``lambda_stderr`` [1],
        ``process_var`` and ``measurement_var`` (V_e, V_m of one amplitude) [m2],
        ``noise_share`` (telemeter share of the residual variance, NaN without `noise_var`)
        [1], ``noise`` (rms of the residual per component) [m], ``n_pairs`` [1]. NaN where
        fewer than two ratios.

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
        "lambda_stderr": nan,
        "process_var": nan,
        "measurement_var": nan,
        "noise_share": nan,
        "noise": nan,
        "n_pairs": max(Z.size - 1, 0),
    }
    z0, z1 = Z[:-1], Z[1:]
    if z0.size < 2 or not np.all(np.isfinite(Z)) or not np.sum(np.abs(z0) ** 2) > 0:
        return out
    fit = _ols(z0[:, None], z1, noise_var, noise_dof, overlap)
    if fit is None or abs(fit["beta"][0]) == 0:
        return out
    lam = complex(fit["beta"][0])
    s2 = fit["s2"]
    sigma, se = _log_growth(lam, fit["cov"][0, 0])
    se_phase = se  # a circular error moves ln|lambda| and arg lambda alike (sandwich)
    ve, vm = fit["process_var"], fit["measurement_var"]
    level, scale = _noise_level(noise_var, Z.size)
    if bootstrap and math.isfinite(ve) and math.isfinite(vm):
        sd, sd_phase = _bootstrap_sd(
            Z,
            np.ones((z1.size, 1)),
            fit,
            scale,
            noise_level=level,
            noise_dof=noise_dof,
            studentize=bootstrap != "plain",
        )
        if math.isfinite(sd):
            se = sd
        if math.isfinite(sd_phase):
            se_phase = sd_phase
    share = nan
    if level is not None and s2 > 0:
        share = min(level / s2, 1.0)
    out.update(
        sigma=sigma,
        sigma_stderr=se,
        drift=math.atan2(lam.imag, lam.real),
        drift_stderr=se_phase,
        lam=lam,
        lambda_stderr=math.sqrt(max(float(np.real(fit["cov"][0, 0])), 0.0)),
        process_var=ve,
        measurement_var=vm,
        noise_share=share,
        noise=math.sqrt(s2 / 2.0),
    )
    return out


def _trend_fit(Z, centre, noise_var=None, noise_dof=None):
    """Z_n = (lambda + mu t_n) Z_{n-1} by :func:`_ols`; t_n the ratio's index, centred or from 0."""
    Z = np.asarray(Z, dtype=complex)
    n = Z.size - 1
    if n < 4 or not np.all(np.isfinite(Z)):
        return None
    z0, z1 = Z[:-1], Z[1:]
    t = np.arange(n) - ((n - 1) / 2.0 if centre else 0.0)
    fit = _ols(np.column_stack([z0, t * z0]), z1, noise_var, noise_dof)
    if fit is None or abs(fit["beta"][0]) == 0 or not np.all(np.isfinite(fit["cov"])):
        return None
    return fit


def trend_test(Z, noise_var=None, noise_dof=None):
    """Departure from one exponential: the trend of the per-lap growth over a window.

    Fits Z_n = (lambda + mu t_n) Z_{n-1}, t_n the lap index centred on the window, by least
    squares with the covariance the two noises imply (:func:`_ols`); d sigma / dn =
    Re(mu / lambda).

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    noise_var, noise_dof : float, optional
        As :func:`ar1_fit`.

    Returns
    -------
    z : float
        Re(mu / lambda) in standard errors (NaN with fewer than 4 ratios). [1]
    slope : float
        Re(mu / lambda), the change of sigma per lap. [1]
    """
    fit = _trend_fit(Z, True, noise_var, noise_dof)
    if fit is None:
        return float("nan"), float("nan")
    lam, mu = fit["beta"]
    # g = Re(mu / lambda); gradient (-mu / lambda^2, 1 / lambda); Var Re(a^H d) = a^H C a / 2
    a = np.array([-mu / lam**2, 1.0 / lam])
    var = 0.5 * float(np.real(a @ fit["cov"] @ a.conj()))
    slope = float(np.real(mu / lam))
    return (slope / math.sqrt(var) if var > 0 else float("nan")), slope


def linear_window(
    Z, max_start=MAX_START, z_max=WINDOW_Z, min_pairs=MIN_PAIRS, noise_var=None, noise_dof=None
):
    """The longest window of consecutive amplitudes over which growth does not slow.

    For each start (one of the first `max_start` amplitudes: a release transient is left out
    that way) the window ends where the trend of its growth rate (:func:`trend_test`) is not
    below -`z_max` standard errors: saturation slows growth, so only a slowing cuts the end.
    Of those windows, the longest whose trend is within +-`z_max` is taken (ties: the earlier
    start); when every start's window speeds up by more, the longest of them.

    Parameters
    ----------
    Z : array_like of complex, shape (n,)
        Consecutive amplitudes of one mode. [m]
    max_start : int, optional
        The window starts at one of the first `max_start` amplitudes. [1]
    z_max : float, optional
        Largest accepted slowing -z of :func:`trend_test`. [1]
    min_pairs : int, optional
        Fewest ratios of a window. [1]
    noise_var, noise_dof : float, optional
        As :func:`ar1_fit` (one value, or one per amplitude).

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
    ends = []  # per start: the longest window whose growth does not slow
    for a in range(min(max_start, max(n - min_pairs, 1))):
        for b in range(n, a + min_pairs, -1):  # longest first
            z, _ = trend_test(Z[a:b], _noise_slice(noise_var, a, b), noise_dof)
            if not math.isfinite(z) or z >= -z_max:
                ends.append((a, b, z))
                break
    if not ends:
        z, _ = trend_test(Z, noise_var, noise_dof)
        return 0, n, z, False
    # a start transient (either sign) is left out by a later start; a speeding-up that no later
    # start removes is kept (it is no saturation)
    steady = [w for w in ends if not math.isfinite(w[2]) or w[2] <= z_max] or ends
    a, b, z = max(steady, key=lambda w: (w[1] - w[0], -w[0]))
    return a, b, z, True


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
    index,
    Z,
    max_start=MAX_START,
    z_max=WINDOW_Z,
    min_pairs=MIN_PAIRS,
    noise_var=None,
    noise_dof=None,
    bootstrap=True,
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
    noise_var, noise_dof : float, optional
        Telemeter-noise variance of an amplitude and the complex draws it rests on
        (:func:`ar1_fit`). [m2], [1]
    bootstrap : bool or str, optional
        As :func:`ar1_fit`. [-]

    Returns
    -------
    dict
        :func:`ar1_fit`'s keys, plus ``window`` ([first, last] window centre used) [1],
        ``window_z`` [1], ``window_passed`` (bool), ``saturates`` (bool), ``growth`` (the
        verdict), ``criterion``. sigma is NaN when fewer than ``min_pairs`` + 1 consecutive
        amplitudes exist.
    """
    idx, Z, noise_var = _consecutive(index, Z, noise_var)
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
    a, b, z, ok = linear_window(Z, max_start, z_max, min_pairs, noise_var, noise_dof)
    nv = _noise_slice(noise_var, a, b)
    out = ar1_fit(Z[a:b], noise_var=nv, noise_dof=noise_dof, bootstrap=bootstrap)
    saturates = ok and b < Z.size
    if saturates:
        # The growth departs from one exponential after the window; what is left of that departure
        # inside it (below the test's threshold) would bias sigma low, and most in the largest
        # amplitudes, which weigh most in the ratio. sigma is the trend fit's value at the
        # window's first ratio, the smallest amplitude (the most linear lap).
        st = start_sigma(Z[a:b], nv, noise_dof)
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


def start_sigma(Z, noise_var=None, noise_dof=None):
    """sigma at the first ratio of a window from the trend fit Z_n = (lambda + mu t_n) Z_{n-1}.

    Parameters
    ----------
    Z : array_like of complex
        Consecutive amplitudes of one mode. [m]
    noise_var, noise_dof : float, optional
        As :func:`ar1_fit`.

    Returns
    -------
    sigma, sigma_stderr : float
        ln|lambda| at t = 0 (the first ratio) and its standard error (NaN with < 4 ratios). [1]
    """
    fit = _trend_fit(Z, False, noise_var, noise_dof)
    if fit is None:
        return float("nan"), float("nan")
    sigma, se = _log_growth(complex(fit["beta"][0]), fit["cov"][0, 0])
    Z = np.asarray(Z, dtype=complex)
    n = Z.size - 1
    level, scale = _noise_level(noise_var, Z.size)
    mult = np.column_stack([np.ones(n), np.arange(n, dtype=float)])
    sd = _bootstrap_sigma(Z, mult, fit, scale, noise_level=level, noise_dof=noise_dof)
    if math.isfinite(sd):
        se = sd
    return sigma, se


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
    same in both). Returns the bed indices, the combined Z, the telemeter-noise variance of each
    combined amplitude per mode (E|w|^2 from the differences for an average of the two views,
    twice that where one view stands alone; None with one telemeter) and the number of
    differences it rests on.
    """
    kept = {p: {i: v for i, v in d.items() if v[1] <= MAX_MISSING} for p, d in parts.items()}
    # (a record whose telemeters drop out all the time keeps its windows: dropping most of them
    # would leave no series to fit)
    if sum(map(len, kept.values())) >= 0.8 * sum(map(len, parts.values())):
        parts = kept
    names = [p for p in parts if parts[p]]
    if not names:
        return np.zeros(0), np.zeros((0, n_modes), complex), None, 0
    if len(names) == 1:
        d = parts[names[0]]
        idx = np.array(sorted(d))
        return idx, np.array([d[i][0] for i in idx]).reshape(idx.size, n_modes), None, 0
    r, f = parts[names[0]], parts[names[1]]
    clean = [i for i in sorted(set(r) & set(f)) if max(r[i][1], f[i][1]) <= GAP_TOLERANCE]
    if len(clean) < 3:
        d = r if len(r) >= len(f) else f
        idx = np.array(sorted(d))
        return idx, np.array([d[i][0] for i in idx]).reshape(idx.size, n_modes), None, 0
    Zr = np.array([r[i][0] for i in clean])
    Zf = np.array([f[i][0] for i in clean])
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.nanmedian(np.abs(Zr) / np.abs(Zf), axis=0)  # the sensors' gain ratio, per mode
    g = np.where(np.isfinite(g) & (g > 0), g, 1.0)
    idx = np.array(sorted(set(r) | set(f)))
    rows, alone = [], []
    for i in idx:
        a, b = r.get(i), f.get(i)
        if a is not None and b is not None and max(a[1], b[1]) <= GAP_TOLERANCE:
            rows.append((a[0] + g * b[0]) / 2)
            alone.append(False)
        elif a is not None and (b is None or a[1] <= b[1]):
            rows.append(a[0])
            alone.append(True)
        else:
            rows.append(g * b[0])
            alone.append(True)
    Z = np.array(rows).reshape(idx.size, n_modes)
    D = Zr - g * Zf
    noise_var = np.mean(np.abs(D) ** 2, axis=0) / 4.0  # of the average of two independent sensors
    scale = np.where(alone, 2.0, 1.0)  # one view alone: twice the average's variance
    return idx, Z, scale[:, None] * noise_var[None, :], len(clean)


def _mode_fits(idx, Z, nv, shared_window, window, dof=None, bootstrap=True):
    """growth_of_mode per mode; with `shared_window`, that mode's window for every mode.

    `nv`: the telemeter-noise variance of each amplitude (n, n_modes) or None; `dof`: the
    differences it rests on; `bootstrap` as :func:`ar1_fit`'s."""

    def noise(i, keep=None):
        if nv is None:
            return {}
        v = nv[:, i] if keep is None else nv[keep, i]
        return {"noise_var": v, "noise_dof": dof}

    fits = [None] * Z.shape[1]
    if shared_window is not None:
        ref = growth_of_mode(
            idx, Z[:, shared_window], **window, **noise(shared_window), bootstrap=bootstrap
        )
        fits[shared_window] = ref
    for i in range(Z.shape[1]):
        if fits[i] is not None:
            continue
        if shared_window is None or not ref["window"]:
            fits[i] = growth_of_mode(idx, Z[:, i], **window, **noise(i), bootstrap=bootstrap)
            continue
        keep = (idx >= ref["window"][0] - 1e-9) & (idx <= ref["window"][1] + 1e-9)
        f = ar1_fit(Z[keep, i], **noise(i, keep), bootstrap=bootstrap)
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
            f.update(noise_var=float(np.min(nv[:, i])))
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
        [m2] when two telemeters gave the telemeter noise). With `shared_window` the modes'
        errors are the plug-in bootstrap's: :func:`refine_mode` gives the one reported its
        bootstrap-t.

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
    n_passes = max(1, int(passes))
    for p in range(n_passes):
        # An earlier pass only gives the basis (lambda): no error. A band's modes get the plug-in
        # bootstrap; the reported one is given the bootstrap-t after (refine_mode).
        boot = False if p < n_passes - 1 else ("plain" if shared_window is not None else True)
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
        idx, Z, nv, dof = _combine(parts, modes.size)
        fits = _mode_fits(idx, Z, nv, shared_window, window, dof, boot)
        res = {"bed": idx, "Z": Z, "modes": modes, "fits": fits, "_noise": (nv, dof)}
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


def refine_mode(res, i):
    """Give mode `i` of a band's :func:`record_growth` result sigma's bootstrap-t error.

    A flat bed's band is fitted with the plug-in bootstrap (several times cheaper, and enough to
    choose the fastest mode); the mode that is reported gets the bootstrap-t that the
    single-mode fits have, over the same window, and its verdict again. A fit that took its
    sigma from the start of a saturating window keeps it (its error is a bootstrap-t already).

    Parameters
    ----------
    res : dict
        A :func:`record_growth` result; its ``fits[i]`` is updated in place. [-]
    i : int
        Index of the mode in ``res["modes"]``. [1]

    Returns
    -------
    dict
        The updated fit. [-]

    Raises
    ------
    IndexError
        When `i` is not a mode of `res`.
    """
    f = res["fits"][i]
    nv, dof = res.get("_noise", (None, None))
    if not f.get("window") or f.get("saturates"):
        return f
    idx, Z = res["bed"], res["Z"][:, i]
    keep = (idx >= f["window"][0] - 1e-9) & (idx <= f["window"][1] + 1e-9)
    noise = {} if nv is None else {"noise_var": nv[keep, i], "noise_dof": dof}
    g = ar1_fit(Z[keep], **noise)
    if math.isfinite(g["sigma_stderr"]):
        f.update(sigma_stderr=g["sigma_stderr"], growth=verdict(f["sigma"], g["sigma_stderr"]))
    return f
