"""The measured critical velocity v_c(m): where the growth of the fastest mode turns positive on
a ladder of velocities (the circles of the report's Fig. 10, top: washfit's test of the
prediction, beyond the paper's). Pure numpy.

Input: for one plow mass, the measured growth per lap sigma +- stderr of the fastest mode at each
run of the ladder (free_growth runs: the shaped mode; free_flat runs: the fastest measured mode).

The rule (:func:`ladder_critical_velocity`):

1. Replicates are pooled: the runs of one velocity and one mode give their inverse-variance
   weighted mean with its standard error (keeping the run with the largest sigma would be a
   winner's curse: its sigma is biased up and its error too small). Of several modes measured
   at one velocity, the fastest (largest pooled sigma) is the rung.
2. sigma(v) is fitted to the rungs jointly, by weighted least squares near the change of sign:
   a straight line through the four rungs nearest its zero locates the crossing; the rungs
   nearest that crossing (five, or four) are then fitted by a quadratic, which follows the
   curvature of sigma(v) near v_c (with two or three rungs: the line through them). v_c is the
   fit's zero where it increases (the physics: sigma grows with v through v_c), nearest the
   crossing, within the fitted rungs' velocities.
3. The 1-sigma interval is the inverse-regression (Fieller) set {v : fit(v)^2 <= s(v)^2}
   around v_c, within the fitted rungs, with s(v)^2 = the fit's variance from the rungs' errors
   + its interpolation error estimated by the next order (d = the fit of one degree more on the
   same rungs minus this one) as d^2 less d's own noise variance, floored at 0; both scaled by
   the reduced chi^2 when the rungs scatter more than their errors say (chi^2 p-value below
   :data:`LACK_OF_FIT_P`) about the next order's fit (this fit's own misfit is in d already;
   about this fit when the next order leaves no degree of freedom). Its edges by bisection.
   A side that
   reaches the end of the fitted rungs is left unbounded (NaN, status ``bounded``): the ladder
   bounds v_c there, it does not measure it.
4. A ladder whose fit has no increasing zero within its rungs gives a bound, not a value: every
   rung decays -> v_c above the top rung (``above_ladder``, v_c_low = the highest velocity whose
   sigma + stderr < 0); every rung grows -> ``below_ladder`` (v_c_high the lowest with
   sigma - stderr > 0); otherwise ``unresolved``. No extrapolation.
"""

from __future__ import annotations

import math

import numpy as np

from washfit.stats import distributions

__all__ = ["LACK_OF_FIT_P", "LADDER_RULE", "ladder_critical_velocity", "pool_replicates"]

LADDER_RULE = (
    "replicates pooled (weighted mean); sigma(v) fitted by weighted least squares: a line through "
    "the 4 rungs nearest its zero finds the crossing, a quadratic through the 5 (or 4) rungs "
    "nearest it gives v_c (a line with 2-3 rungs); 1-sigma interval: the Fieller set "
    "fit(v)^2 <= var fit(v) + max(d^2 - var d, 0) around v_c within the fitted rungs (d: the next "
    "order's fit minus this one), scaled by the reduced chi^2 about the next order's fit when "
    "p(chi^2) < 0.01, a side "
    "reaching their end left unbounded; no increasing zero "
    "within the rungs gives a bound (no extrapolation)"
)

#: Rungs of the line that finds the crossing, and of the quadratic that measures it.
LINE_RUNGS, QUADRATIC_RUNGS = 4, 5
#: Below this chi^2 p-value of the fit, the rungs scatter more than their errors say: the
#: interval is widened by the reduced chi^2. [1]
LACK_OF_FIT_P = 0.01


def pool_replicates(velocity, sigma, sigma_stderr, mode=None, decimals=6):
    """One (sigma, stderr) per velocity: replicates pooled, the fastest mode kept.

    Runs of one velocity and one mode are replicates: their inverse-variance weighted mean and
    its standard error. Of several modes measured at one velocity (free_growth runs shaped at
    different wavenumbers), the one with the largest pooled sigma is the rung: v_c is where the
    fastest mode turns to growth.

    Parameters
    ----------
    velocity, sigma, sigma_stderr : array_like
        Per run: velocity [m s-1], growth per lap [1] and its stderr [1].
    mode : array_like, optional
        Per run, which mode its sigma is (e.g. the shaped wavenumber, or one key for "the
        fastest measured mode"); default: every run of a velocity measures the same mode. [-]
    decimals : int, optional
        Velocities equal to this many decimals are one rung. [1]

    Returns
    -------
    v, s, e : numpy.ndarray
        Sorted velocities [m s-1], pooled sigma [1] and its stderr [1] (runs with non-finite
        values or a stderr <= 0 dropped).
    n : numpy.ndarray of int
        Runs pooled into each rung. [1]
    """
    v = np.round(np.asarray(velocity, float), decimals)
    s = np.asarray(sigma, float)
    e = np.asarray(sigma_stderr, float)
    key = np.zeros(v.size, dtype=object) if mode is None else np.asarray(mode, dtype=object)
    ok = np.isfinite(v) & np.isfinite(s) & np.isfinite(e) & (e > 0)
    v, s, e, key = v[ok], s[ok], e[ok], key[ok]
    rungs = []
    for vv in np.unique(v):
        best = None
        for k in dict.fromkeys(key[v == vv]):
            m = (v == vv) & (key == k)
            w = 1.0 / e[m] ** 2
            cand = (float(np.sum(w * s[m]) / w.sum()), float(w.sum() ** -0.5), int(m.sum()))
            best = cand if best is None or cand[0] > best[0] else best
        rungs.append((vv, *best))
    if not rungs:
        z = np.zeros(0)
        return z, z, z, np.zeros(0, int)
    a = np.array(rungs, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2], a[:, 3].astype(int)


def _wls(v, s, e, degree):
    """Weighted polynomial fit about the weighted mean velocity: (centre, coefficients, cov)."""
    centre, H = _smoother(v, e, degree)
    return centre, H @ s, (H * e**2) @ H.T


def _smoother(v, e, degree):
    """The weighted fit as a linear map of the rungs' sigma: (centre, H), coefficients = H s."""
    w = 1.0 / e**2
    centre = float(np.sum(w * v) / np.sum(w))
    A = np.vander(v - centre, degree + 1, increasing=True)
    return centre, np.linalg.solve(A.T @ (A * w[:, None]), A.T * w)


class _Curve:
    """sigma(v) fitted to some rungs, with its error and the next order's estimate of its own.

    ``spread2(x)`` = var fit(x) + max(d(x)^2 - var d(x), 0), d the fit of one degree more on the
    same rungs minus this one: the curve's error from the rungs' noise plus its interpolation
    error (next order), less the rungs' noise in d, floored at 0.
    """

    def __init__(self, v, s, e, degree):
        self.v, self.s, self.e, self.degree = v, s, e, degree
        self.centre, self.H = _smoother(v, e, degree)
        self.p = self.H @ s
        self.cov = (self.H * e**2) @ self.H.T
        self.next = _smoother(v, e, degree + 1) if v.size > degree + 1 else None
        self.dof = v.size - degree - 1
        a = np.vander(v - self.centre, degree + 1, increasing=True)
        self.chi2 = float(np.sum(((s - a @ self.p) / e) ** 2)) if self.dof > 0 else float("nan")
        # Lack of fit: rungs that scatter significantly more than their errors say (chi^2 p <
        # LACK_OF_FIT_P) scale the spread by the reduced chi^2. The scatter tested is about the
        # next order's fit where that leaves a degree of freedom: the misfit of this order's
        # shape is already in the spread (the next-order term), and counting it twice (scaling
        # by this fit's chi^2 as well) over-covers precise rungs on a curved sigma(v).
        self.lof_chi2, self.lof_dof = self.chi2, self.dof
        if self.next is not None and self.dof > 1:
            c, Hn = self.next
            an = np.vander(v - c, degree + 2, increasing=True)
            self.lof_chi2 = float(np.sum(((s - an @ (Hn @ s)) / e) ** 2))
            self.lof_dof = self.dof - 1
        self.p_value = (
            distributions.chi2_sf(self.lof_chi2, self.lof_dof) if self.lof_dof > 0 else float("nan")
        )
        self.scale = self.lof_chi2 / self.lof_dof if self.p_value < LACK_OF_FIT_P else 1.0

    def __call__(self, x):
        return np.vander(np.atleast_1d(x) - self.centre, self.degree + 1, increasing=True) @ self.p

    def spread2(self, x):
        x = np.atleast_1d(np.asarray(x, float))
        a = np.vander(x - self.centre, self.degree + 1, increasing=True)
        var = np.einsum("ij,jk,ik->i", a, self.cov, a)
        if self.next is None:
            return self.scale * var
        c, Hn = self.next
        g = np.vander(x - c, self.degree + 2, increasing=True) @ Hn - a @ self.H
        d = g @ self.s
        return self.scale * (var + np.maximum(d**2 - (g**2) @ self.e**2, 0.0))


def _nearest(v, x, k):
    return np.sort(np.argsort(np.abs(v - x), kind="stable")[: min(k, v.size)])


def _crossing(v, s, e):
    """Where a line through the rungs nearest its own zero crosses 0 (iterated), or None."""
    x = float(np.median(v))
    for _ in range(8):
        centre, p, _ = _wls(*(a[_nearest(v, x, LINE_RUNGS)] for a in (v, s, e)), 1)
        if p[1] <= 0:
            return None
        new = centre - p[0] / p[1]
        if abs(new - x) < 1e-12:
            break
        x = new
    return x


def _fit(v, s, e):
    """The fit that measures v_c: rungs used, the fitted curve, the method."""
    x = _crossing(v, s, e) if v.size > 2 else None
    if x is None or v.size < 4:
        idx = np.arange(v.size) if x is None else _nearest(v, x, LINE_RUNGS)
        return idx, _Curve(v[idx], s[idx], e[idx], 1), "wls_line"
    idx = _nearest(v, x, QUADRATIC_RUNGS)
    return idx, _Curve(v[idx], s[idx], e[idx], 2), "wls_quadratic"


def _increasing_zero(centre, p, lo, hi, near):
    """The zero of the polynomial within [lo, hi] where it increases, nearest `near`; or NaN."""
    roots = np.roots(p[::-1]) if np.any(p[1:] != 0) else np.array([])
    dp = np.polynomial.polynomial.polyder(p)
    good = [
        float(r.real) + centre
        for r in np.atleast_1d(roots)
        if abs(r.imag) < 1e-12
        and lo <= r.real + centre <= hi
        and np.polynomial.polynomial.polyval(r.real, dp) > 0
    ]
    return min(good, key=lambda r: abs(r - near)) if good else float("nan")


def _fieller(curve, lo, hi, vc, n=400, steps=60):
    """The connected part around vc of {v in [lo, hi] : fit(v)^2 <= spread2(v)}.

    The first grid point outside is found on `n` points from vc to each end, and the edge by
    bisection between it and the point before (an interval much narrower than the grid step,
    as precise rungs give, would otherwise be interpolated too narrow: linear interpolation of
    fit^2 - spread2, quadratic in v about vc, puts the edge at spread2 / (slope^2 step) instead of
    sqrt(spread2) / slope).

    Returns (low, high), NaN on a side that reaches lo or hi (not bounded by the ladder).
    """

    def y(x):
        return curve(x) ** 2 - curve.spread2(x)  # <= 0 inside; < 0 at the zero vc itself

    def edge(end):
        x = np.linspace(vc, end, n)
        out = np.flatnonzero(y(x) > 0)
        if out.size == 0:
            return float("nan")  # reaches the end of the fitted rungs
        a, b = float(x[out[0] - 1]), float(x[out[0]])  # y(a) <= 0 < y(b)
        for _ in range(steps):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if y(mid)[0] <= 0 else (a, mid)
        return 0.5 * (a + b)

    return edge(lo), edge(hi)


def _bound(v, s, e, n_runs):
    """The record of a ladder that never crosses zero growth."""
    rec = {
        "v_c": float("nan"),
        "v_c_low": float("nan"),
        "v_c_high": float("nan"),
        "method": "bound",
        "n_runs": n_runs,
    }
    if np.all(s < 0):
        sure = np.flatnonzero(s + e < 0)
        rec.update(
            status="above_ladder",
            reason=f"every rung decays (sigma < 0 up to v = {v[-1]:g} m/s): v_c lies above it",
        )
        if sure.size:
            rec["v_c_low"] = float(v[sure[-1]])
    elif np.all(s >= 0):
        sure = np.flatnonzero(s - e > 0)
        rec.update(
            status="below_ladder",
            reason=f"every rung grows (sigma >= 0 from v = {v[0]:g} m/s): v_c lies below it",
        )
        if sure.size:
            rec["v_c_high"] = float(v[sure[0]])
    else:
        rec.update(
            status="unresolved",
            reason="the rungs change sign but sigma(v) fitted to them has no increasing zero "
            "within them: the ladder does not locate v_c",
        )
    return rec


def ladder_critical_velocity(velocity, sigma, sigma_stderr, mode=None):
    """Measured v_c from a ladder of velocities (see the module docstring for the rule).

    Parameters
    ----------
    velocity : array_like
        Velocity of each run. [m s-1]
    sigma : array_like
        Measured growth per lap of the fastest mode of each run. [1]
    sigma_stderr : array_like
        Its standard error. [1]
    mode : array_like, optional
        Which mode each run measured (see :func:`pool_replicates`). [-]

    Returns
    -------
    dict
        ``v_c``, ``v_c_low``, ``v_c_high`` [m s-1] (NaN where not bounded), ``method``
        ("wls_quadratic", "wls_line", "bound", ""), ``status`` ("measured", "bounded": one side
        of the interval not bounded by the ladder, "above_ladder", "below_ladder", "unresolved",
        "too_few_velocities"), ``n_runs`` [1], per rung ``velocities`` [m s-1], pooled ``sigma``
        [1] and ``sigma_stderr`` [1], ``n_per_velocity`` [1]; ``rungs_fitted`` [m s-1] when
        fitted, ``rule``, ``reason``.

    Raises
    ------
    ValueError
        When the inputs differ in length.
    """
    vel, sig, err = (np.atleast_1d(np.asarray(a, float)) for a in (velocity, sigma, sigma_stderr))
    if not (vel.size == sig.size == err.size) or (mode is not None and len(mode) != vel.size):
        raise ValueError(
            f"velocity, sigma, sigma_stderr, mode differ in length ({vel.size}, {sig.size}, "
            f"{err.size}{'' if mode is None else f', {len(mode)}'})"
        )
    v, s, e, n = pool_replicates(vel, sig, err, mode)
    n_runs = int(np.sum(np.isfinite(vel) & np.isfinite(sig) & np.isfinite(err) & (err > 0)))
    base = {
        "velocities": v.tolist(),
        "sigma": s.tolist(),
        "sigma_stderr": e.tolist(),
        "n_per_velocity": n.tolist(),
        "rule": LADDER_RULE,
    }
    if v.size < 2:
        return {
            **base,
            "v_c": float("nan"),
            "v_c_low": float("nan"),
            "v_c_high": float("nan"),
            "method": "",
            "status": "too_few_velocities",
            "n_runs": n_runs,
            "reason": f"{v.size} velocity with a measured growth rate; a ladder needs two",
        }
    idx, curve, method = _fit(v, s, e)
    lo, hi = float(v[idx].min()), float(v[idx].max())
    near = _crossing(v, s, e) if v.size > 2 else None
    vc = _increasing_zero(
        curve.centre, curve.p, lo, hi, near if near is not None else 0.5 * (lo + hi)
    )
    if not math.isfinite(vc):
        return {**base, **_bound(v, s, e, n_runs)}
    low, high = _fieller(curve, lo, hi, vc)
    open_sides = [name for name, b in (("low", low), ("high", high)) if not math.isfinite(b)]
    reason = f"sigma(v) fitted on the rungs {lo:g}-{hi:g} m/s changes sign at {vc:.4g} m/s"
    if open_sides:
        reason += (
            f"; its 1-sigma interval reaches the end of the fitted rungs on the "
            f"{' and '.join(open_sides)} side: a bound there"
        )
    return {
        **base,
        "v_c": vc,
        "v_c_low": low,
        "v_c_high": high,
        "method": method,
        "status": "bounded" if open_sides else "measured",
        "n_runs": n_runs,
        "rungs_fitted": v[idx].tolist(),
        "fit_chi2": curve.chi2,
        "fit_dof": int(curve.dof),
        "error_scale": float(math.sqrt(curve.scale)),
        "reason": reason,
    }
