"""Past the linear window: the saturated amplitude and the coarsening of a free run's pattern.

The paper ends on what its linear model leaves out ("the saturation and coarsening of the pattern
remain to be studied"); washfit describes both empirically (washfit's choices, not the paper's).

Saturation (:func:`saturation_fit`): the analysed mode's amplitude per window, a_n, is fitted in
ln a over every window from the linear window's start by one exponential, a0 e^{sigma n}, and by
a generalised logistic (Richards) curve that starts as that exponential and levels off at A_s,

    a(n) = A_s / (1 + ((A_s / a0)^nu - 1) e^{-nu sigma n})^(1/nu),   nu in [0.5, 8].

The saturation is kept when the logistic beats the exponential by Delta AIC =
n ln(RSS_exp / RSS_log) - 2 * 2 >= :data:`SATURATION_DAIC` (two more parameters) and its A_s
lies within the record's amplitudes' reach (A_s <= 2 max a_n); the lap where it is reached is where
a(n) = :data:`SATURATION_LEVEL` A_s. Errors from the fit's Jacobian, scaled by the residual
variance (the residuals of an evolving bed are correlated from lap to lap: the errors are a
guide, not calibrated).

Coarsening (:func:`coarsening`): the dominant wavelength of each bed (the band's periodogram
peak, lambda = L / j) and its centroid, the band's mean k weighted by |A_j|^4
(:func:`washfit.stats.pattern.wavelength_per_bed`), which moves smoothly where the peak jumps
between track modes. Each telemeter's beds are read apart and averaged per bed
(:func:`combine_readings`). The coarsening rate is the least-squares slope of the centroid
wavelength against the bed index over the beds after the linear window (all beds when fewer than
:data:`MIN_BEDS` lie after it); its standard error is the reading's, from the two telemeters'
disagreement on the beds both read (the residuals' when one signal read them, or when the
centroid jumps as a new pattern takes over).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.stats.pattern import wavelength_per_bed

__all__ = [
    "JUMP",
    "MIN_BEDS",
    "MIN_PAIRS",
    "SATURATION_CRITERION",
    "SATURATION_DAIC",
    "SATURATION_LEVEL",
    "coarsening",
    "combine_readings",
    "saturation_fit",
    "wavelength_per_bed",
]

#: Delta AIC by which the logistic must beat one exponential for a saturation to be kept. [1]
SATURATION_DAIC = 10.0
#: Share of A_s at which the saturation counts as reached. [1]
SATURATION_LEVEL = 0.9
#: Fewest beds of a coarsening fit. [1]
MIN_BEDS = 4
#: Fewest beds read by both telemeters for the coarsening error from their disagreement. [1]
MIN_PAIRS = 3
#: Relative change of the centroid wavelength between two fitted beds counted as a jump. [1]
JUMP = 0.1

SATURATION_CRITERION = (
    "ln |Z_n| from the linear window's start fitted by a0 e^(sigma n) and by the Richards curve "
    "A_s / (1 + ((A_s/a0)^nu - 1) e^(-nu sigma n))^(1/nu); saturation kept when "
    "Delta AIC = n ln(RSS_exp/RSS_log) - 4 >= {daic:g} and A_s <= 2 max |Z_n|; reached where "
    "a = {level:g} A_s"
)


def _richards(p, n):
    lnA, lna0, s, nu = p
    # written in logs: ln(1 + c e^{-nu s n}) = ln(e^{-nu s n} (1 + 1/c')...) would lose the small
    # n; far out in a trial step the exponentials overflow, and a large finite value steers the
    # optimiser back
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        c = np.expm1(nu * (lnA - lna0))
        out = lnA - np.log1p(c * np.exp(-nu * s * n)) / nu
    return np.where(np.isfinite(out), out, 1e3)


def saturation_fit(index, amplitude):
    """Saturation amplitude and the lap where it is reached, when a logistic beats one exponential.

    Parameters
    ----------
    index : array_like
        Window (or bed) index of each amplitude, increasing. [1]
    amplitude : array_like
        |Z_n| of the mode (NaN or <= 0: left out). [m]

    Returns
    -------
    dict
        ``saturation_amplitude``, ``saturation_amplitude_stderr`` [m], ``saturation_lap``,
        ``saturation_lap_stderr`` [1] (NaN when not kept), ``saturation_delta_aic`` [1],
        ``saturated`` (bool: kept by the criterion), ``saturation_criterion`` (str).

    Raises
    ------
    ValueError
        When index and amplitude differ in length.
    """
    from scipy.optimize import least_squares  # here: not on the fast path

    n = np.asarray(index, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if n.size != a.size:
        raise ValueError(f"index ({n.size}) and amplitude ({a.size}) differ in length")
    nan = float("nan")
    out = {
        "saturation_amplitude": nan,
        "saturation_amplitude_stderr": nan,
        "saturation_lap": nan,
        "saturation_lap_stderr": nan,
        "saturation_delta_aic": nan,
        "saturated": False,
        "saturation_criterion": SATURATION_CRITERION.format(
            daic=SATURATION_DAIC, level=SATURATION_LEVEL
        ),
    }
    ok = np.isfinite(a) & (a > 0) & np.isfinite(n)
    n, y = n[ok], np.log(a[ok])
    if n.size < 7:
        return out
    n0 = n[0]
    t = n - n0
    lin = np.polyfit(t, y, 1)
    rss_e = float(np.sum((y - np.polyval(lin, t)) ** 2))
    best = None
    # starts: the plateau at the largest amplitude and above it; growth from the first laps
    s0 = max(float(np.polyfit(t[:4], y[:4], 1)[0]), 1e-3)
    for lnA, nu in ((y.max(), 1.0), (y.max() + 0.3, 2.0), (y.max() + 0.1, 4.0)):
        if True:
            p0 = [lnA, y[0], s0, nu]
            try:
                r = least_squares(
                    lambda p: _richards(p, t) - y,
                    p0,
                    bounds=([-np.inf, -np.inf, 1e-6, 0.5], [np.inf, np.inf, 5.0, 8.0]),
                )
            except (ValueError, FloatingPointError):
                continue
            if best is None or r.cost < best.cost:
                best = r
    if best is None:
        return out
    rss_s = float(2 * best.cost)
    daic = n.size * math.log(max(rss_e, 1e-300) / max(rss_s, 1e-300)) - 4.0
    lnA = best.x[0]
    out["saturation_delta_aic"] = daic
    A = math.exp(lnA)
    if not (daic >= SATURATION_DAIC and A <= 2 * math.exp(y.max())):
        return out
    dof = n.size - 4
    J = best.jac
    try:
        cov = np.linalg.inv(J.T @ J) * rss_s / dof
    except np.linalg.LinAlgError:
        cov = np.full((4, 4), np.nan)

    def lap(p):
        lA, la0, ss, nn = p
        # ln c with c = e^{nu (ln A - ln a0)} - 1, without overflow for a large ratio
        x = nn * (lA - la0)
        lnc = x + math.log1p(-math.exp(-x)) if x > 0 else float("nan")
        return n0 + (lnc - math.log(SATURATION_LEVEL**-nn - 1.0)) / (nn * ss)

    g = np.array(
        [
            (lap(best.x + h) - lap(best.x - h)) / (2 * h[i])
            for i, h in enumerate(np.diag(1e-6 * np.maximum(np.abs(best.x), 1e-3)))
        ]
    )
    out.update(
        saturation_amplitude=A,
        saturation_amplitude_stderr=A * math.sqrt(max(cov[0, 0], 0.0)),
        saturation_lap=lap(best.x),
        saturation_lap_stderr=math.sqrt(max(float(g @ cov @ g), 0.0)),
        saturated=True,
    )
    return out


def combine_readings(readings):
    """One centroid wavelength per bed from the beds each telemeter read, and their disagreement.

    Both telemeters read every bed between two passages (the front one before the plow meets it,
    the rear one after it left it, :data:`washfit.free.freeplow.SOURCES`): the mean of the two
    readings is the bed's wavelength, their difference measures the reading's error alone. A
    reading whose lap has a gap (a dropout, filled by interpolation: its spectrum is distorted)
    is left out where the other telemeter read the bed with fewer gaps.

    Parameters
    ----------
    readings : sequence of tuple
        Per telemeter, the bed index of each reading [1], the wavelength read [m] and,
        optionally, the share of the lap's bins that held data (1: no gap) [1].

    Returns
    -------
    bed : numpy.ndarray
        Every bed read, increasing. [1]
    wavelength : numpy.ndarray
        Mean of the readings kept for each bed (NaN where none). [m]
    n_read : numpy.ndarray of int
        Readings averaged per bed. [1]
    difference : numpy.ndarray
        First reading minus second where both were kept (NaN elsewhere). [m]

    Raises
    ------
    ValueError
        When a telemeter's beds, wavelengths and coverages differ in length.
    """
    series = []
    for item in readings:
        b, lam = np.asarray(item[0], dtype=float), np.asarray(item[1], dtype=float)
        cov = np.ones(b.size) if len(item) < 3 else np.asarray(item[2], dtype=float)
        if not (b.shape == lam.shape == cov.shape):
            raise ValueError(
                f"beds ({b.size}), wavelengths ({lam.size}) and coverages ({cov.size}) differ "
                "in length"
            )
        series.append(
            {x: (y, c) for x, y, c in zip(b.tolist(), lam.tolist(), cov.tolist(), strict=True)}
        )
    bed = np.array(sorted(set().union(*series)), dtype=float) if series else np.zeros(0)
    nan = (np.nan, -1.0)
    vals = np.array([[s.get(x, nan)[0] for s in series] for x in bed.tolist()], dtype=float)
    cov = np.array([[s.get(x, nan)[1] for s in series] for x in bed.tolist()], dtype=float)
    vals, cov = vals.reshape(bed.size, len(series)), cov.reshape(bed.size, len(series))
    cov = np.where(np.isfinite(vals), cov, -1.0)
    keep = np.isfinite(vals) & (cov >= cov.max(axis=1, initial=-1.0, keepdims=True) - 1e-9)
    n_read = keep.sum(axis=1)
    with np.errstate(invalid="ignore"):
        mean = np.where(n_read > 0, np.sum(np.where(keep, vals, 0.0), axis=1) / n_read, np.nan)
    both = keep[:, 0] & keep[:, 1] if len(series) >= 2 else np.zeros(bed.size, bool)
    diff = np.where(both, vals[:, 0] - vals[:, -1], np.nan) if len(series) >= 2 else mean * np.nan
    return bed, mean, n_read, diff


def coarsening(bed, wavelength, after=None, n_read=None, difference=None):
    """Change of the pattern's wavelength per lap: least-squares slope and its error.

    The rate is the least-squares slope of the beds' wavelength over the fitted beds, an
    average rate when the pattern's wavelength does not change linearly. Its error is the
    reading's: with two telemeters it is propagated from their disagreement on the same beds
    (the variance of a mean of two readings is E[d^2] / 4, taken bed by bed as d^2 / 4, as in a
    heteroscedasticity-consistent error; of one reading the pooled E[d^2] / 2) and from the
    series' second differences (what the readings share), whichever is larger, plus a quarter of
    the square by which the two readings' own slopes differ beyond their noise (each telemeter
    reads the bed at its own spot); it stands for the slope of the true beds over the same beds
    whatever the trajectory's curvature. With fewer
    than :data:`MIN_PAIRS` beds read twice, or when the centroid jumps (by more than
    :data:`JUMP` between two fitted beds: a new pattern takes over, and the peak the estimator
    follows may switch at another bed in each reading), it is the residuals' (``coarsening_error``
    tells which), which counts the trajectory's curvature and jumps as error.

    Parameters
    ----------
    bed : array_like
        Bed index of each wavelength. [1]
    wavelength : array_like
        Wavelength per bed (:func:`combine_readings`' mean of the centroids of
        :func:`wavelength_per_bed`). [m]
    after : float, optional
        The linear window's last bed: the slope is fitted over the later beds when at least
        :data:`MIN_BEDS` lie there. [1]
    n_read : array_like of int, optional
        Readings averaged into each wavelength (default 1). [1]
    difference : array_like, optional
        Difference of the two telemeters' readings of each bed (NaN where one read it). [m]

    Returns
    -------
    dict
        ``coarsening_rate`` [m per lap], ``coarsening_rate_stderr`` [m per lap],
        ``coarsening_first``, ``coarsening_last`` (the beds fitted) [1], ``coarsening_error``
        ("telemeters", "second differences" or "residuals"), ``coarsening_jumps`` (jumps
        among the fitted beds) [1];
        NaN (and "", 0) with fewer than :data:`MIN_BEDS` finite values.

    Raises
    ------
    ValueError
        When the inputs differ in length.
    """
    b = np.asarray(bed, dtype=float)
    lam = np.asarray(wavelength, dtype=float)
    nr = np.ones(b.size) if n_read is None else np.asarray(n_read, dtype=float)
    d = np.full(b.size, np.nan) if difference is None else np.asarray(difference, dtype=float)
    if not (b.size == lam.size == nr.size == d.size):
        raise ValueError("bed, wavelength, n_read and difference differ in length")
    ok = np.isfinite(b) & np.isfinite(lam)
    b, lam, nr, d = b[ok], lam[ok], nr[ok], d[ok]
    if after is not None and np.isfinite(after) and np.sum(b > after) >= MIN_BEDS:
        sel = b > after
        b, lam, nr, d = b[sel], lam[sel], nr[sel], d[sel]
    nan = float("nan")
    if b.size < MIN_BEDS:
        out = dict.fromkeys(
            ("coarsening_rate", "coarsening_rate_stderr", "coarsening_first", "coarsening_last"),
            nan,
        )
        return out | {"coarsening_error": "", "coarsening_jumps": 0}
    bc = b - b.mean()
    w = bc / float(np.sum(bc**2))  # the slope is sum(w * lam)
    slope = float(np.sum(w * lam))
    pairs = d[np.isfinite(d)]
    # a new pattern taking over (the centroid leaping by more than JUMP between two beds): the
    # slope then mixes two patterns, and the readings' agreement says nothing of that
    jumps = int(np.sum(np.abs(np.diff(lam)) > JUMP * lam[:-1]))
    if b.size >= MIN_BEDS + 2 and not jumps:
        # each bed's error: from the second differences of the series (white errors, a smooth
        # trajectory: E[(d2 lam)^2] = 6 var), which sees what both readings share, or from the
        # two telemeters' disagreement on the same beds, whichever gives the larger slope error
        var = np.full(b.size, float(np.mean(np.diff(lam, 2) ** 2)) / 6.0)
        source = "second differences"
        sys2 = 0.0
        if pairs.size >= MIN_PAIRS:
            # a bed read twice: its own d^2 / 4 (the readings' noise differs from bed to bed, most
            # at the first beds, where the pattern is weak and the slope's leverage is high); a bed
            # read once: the pooled E[d^2] / 2
            tele = np.where(np.isfinite(d), d**2 / 4.0, float(np.mean(pairs**2)) / 2.0)
            if np.sum(w**2 * tele) > np.sum(w**2 * var):  # the larger of the two, as a whole
                source, var = "telemeters", tele
            sys2 = _reading_slope_spread(b, d)
        se = math.sqrt(float(np.sum(w**2 * var)) + sys2)
    else:
        r = lam - lam.mean() - slope * bc
        se = math.sqrt(float(np.sum(r**2)) / (b.size - 2) * float(np.sum(w**2)))
        source = "residuals"
    return {
        "coarsening_rate": slope,
        "coarsening_rate_stderr": se,
        "coarsening_first": float(b[0]),
        "coarsening_last": float(b[-1]),
        "coarsening_error": source,
        "coarsening_jumps": jumps,
    }


def _reading_slope_spread(b, d):
    """Variance the readings' own slopes add to their mean's: (s_1 - s_2)^2 / 4 beyond noise. [m2]

    Each telemeter reads the bed at its own spot and cut of the lap; where their slopes differ by
    more than three times the noise of the difference d_b explains, the mean of the two is off by
    up to half that difference, an error common to every bed that no per-bed variance holds.
    """
    ok = np.isfinite(d)
    if ok.sum() < MIN_PAIRS + 1:
        return 0.0
    bd, dd = b[ok], d[ok]
    bc = bd - bd.mean()
    sxx = float(np.sum(bc**2))
    if sxx <= 0:
        return 0.0
    slope = float(np.sum(bc * (dd - dd.mean())) / sxx)
    resid = dd - dd.mean() - slope * bc
    noise = float(np.sum(resid**2)) / (dd.size - 2) / sxx
    # only a difference beyond noise (3 of its errors) counts: below, the per-bed variances hold
    # it, and adding the excess of every draw would widen the error of pure noise
    return (slope**2 - noise) / 4.0 if slope**2 > 9.0 * noise else 0.0
