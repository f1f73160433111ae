"""The measured critical velocity v_c(m): where the growth of the fastest mode turns positive on
a ladder of velocities (the paper's Fig. 10, circles). Pure numpy.

Input: for one plow mass, the measured growth per lap sigma +- stderr of the fastest mode at each
velocity of the ladder (free_growth runs: the shaped mode; free_flat runs: the fastest measured
mode). Several runs at one velocity: the one with the largest sigma counts (the fastest mode is
the best of those measured; the others grow slower or not at all).

The rule (:func:`ladder_critical_velocity`):

1. The bracket is the lowest pair of consecutive velocities with sigma_i < 0 <= sigma_{i+1}.
2. sigma(v) is interpolated through the bracket: a quadratic through it and the next velocity
   on the side of the smaller |sigma| (the other side when there is none) when the ladder has
   three or more velocities, else the straight line. v_c is its zero inside the bracket.
3. The 1-sigma interval [v_c_low, v_c_high] holds the v where |sigma(v)| <= s(v), with
   s(v)^2 = the measured errors propagated through the interpolation + the interpolation's own
   squared error, estimated by the next order (d = cubic through both neighbours of the bracket
   minus the quadratic; quadratic minus line with one neighbour) as d^2 less d's own noise
   variance (the rungs' errors propagated into d), floored at 0: an inverse-regression interval
   (Fieller's construction). A side whose bound lies past the neighbour rung is left NaN
   (unbounded).
4. A ladder that never crosses gives a bound, not a value: every sigma < 0 -> v_c above the top
   rung (status "above_ladder", v_c_low = the top velocity when its sigma + stderr < 0, else the
   highest velocity whose sigma + stderr < 0); every sigma >= 0 -> "below_ladder", v_c_high the
   lowest velocity (or the lowest with sigma - stderr > 0). No extrapolation.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LADDER_RULE", "best_per_velocity", "ladder_critical_velocity"]

LADDER_RULE = (
    "bracket: lowest consecutive velocities with sigma < 0 <= sigma; sigma(v) interpolated by the "
    "quadratic through the bracket and its nearest neighbour (a line with two velocities); v_c its "
    "zero; 1-sigma interval where |sigma(v)| <= s(v), s^2 = propagated errors + max(d^2 - var d, "
    "0), d = next order - interpolant; a ladder that never crosses gives a bound (no extrapolation)"
)


def best_per_velocity(velocity, sigma, sigma_stderr, decimals=6):
    """One (sigma, stderr) per velocity: the run with the largest sigma at each velocity.

    Parameters
    ----------
    velocity, sigma, sigma_stderr : array_like
        Per run: velocity [m s-1], growth per lap [1] and its stderr [1].
    decimals : int, optional
        Velocities equal to this many decimals are one rung. [1]

    Returns
    -------
    v, s, e : numpy.ndarray
        Sorted velocities [m s-1], sigma [1], stderr [1] (runs with non-finite values dropped).
    n : numpy.ndarray of int
        Runs per rung. [1]
    """
    v = np.round(np.asarray(velocity, float), decimals)
    s = np.asarray(sigma, float)
    e = np.asarray(sigma_stderr, float)
    ok = np.isfinite(v) & np.isfinite(s) & np.isfinite(e) & (e > 0)
    v, s, e = v[ok], s[ok], e[ok]
    vs = np.unique(v)
    out = [
        (vv, *max(zip(s[v == vv], e[v == vv]), key=lambda t: t[0]), int(np.sum(v == vv)))
        for vv in vs
    ]
    if not out:
        z = np.zeros(0)
        return z, z, z, np.zeros(0, int)
    a = np.array(out, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2], a[:, 3].astype(int)


def _lagrange(v, idx, x):
    """Weights of the Lagrange polynomial through the points v[idx], at x (array)."""
    x = np.asarray(x, float)
    W = np.ones((len(idx), x.size))
    for a, ia in enumerate(idx):
        for ib in idx:
            if ib != ia:
                W[a] *= (x - v[ib]) / (v[ia] - v[ib])
    return W


def _interp(v, s, e, i):
    """Interpolant through the bracket (i, i+1), its uncertainty s(v), and the method's name.

    The interpolant: a quadratic through the bracket and the neighbour closer to zero growth
    (the straight line with two velocities). Its own error is estimated by the next order: the
    cubic through both neighbours minus the quadratic (with only one neighbour: the quadratic
    minus the line).
    """
    bracket = [i, i + 1]
    nbrs = [c for c in (i - 1, i + 2) if 0 <= c < v.size]
    if not nbrs:
        pts, ref, method = bracket, None, "linear"
    else:
        third = min(nbrs, key=lambda c: abs(s[c]))
        pts, method = sorted([*bracket, third]), "quadratic"
        ref = sorted(bracket + nbrs) if len(nbrs) == 2 else bracket

    def curve(x):
        return s[pts] @ _lagrange(v, pts, x)

    def spread(x):
        W = _lagrange(v, pts, x)
        stat2 = (e[pts] ** 2) @ W**2
        if ref is None:
            return np.sqrt(stat2)
        # next order minus the interpolant: d = sum_i s_i D_i(x) over the points of both; its
        # own noise sum_i e_i^2 D_i^2 is taken off d^2 (what is left estimates the
        # interpolation's squared bias; adding d^2 whole counted the rungs' noise twice)
        union = sorted(set(pts) | set(ref))
        D = np.zeros((len(union), np.size(x)))
        Wr = _lagrange(v, ref, x)
        for a, c in enumerate(union):
            if c in pts:
                D[a] += W[pts.index(c)]
            if c in ref:
                D[a] -= Wr[ref.index(c)]
        d = s[union] @ D
        noise2 = (e[union] ** 2) @ D**2
        return np.sqrt(stat2 + np.maximum(d**2 - noise2, 0.0))

    def line(x):
        return s[bracket] @ _lagrange(v, bracket, x)

    return line, curve, spread, method


def _root(f, lo, hi, n=33):
    """Lowest zero of f on [lo, hi]: a grid finds the first sign change, brentq the zero; NaN
    when f does not change sign on the grid."""
    from scipy.optimize import brentq

    x = np.linspace(lo, hi, n)
    y = f(x)
    if y[0] == 0:
        return float(lo)
    ch = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
    if ch.size == 0:
        return float("nan")
    return float(brentq(lambda t: float(f(np.array([t]))[0]), x[ch[0]], x[ch[0] + 1], xtol=1e-12))


def _bound(v, s, e, n):
    """The record of a ladder that never crosses zero growth."""
    rec = {
        "v_c": float("nan"),
        "v_c_low": float("nan"),
        "v_c_high": float("nan"),
        "method": "bound",
        "n_runs": int(n.sum()),
    }
    if np.all(s < 0):
        sure = np.flatnonzero(s + e < 0)
        rec.update(
            status="above_ladder",
            reason=f"every rung decays (sigma < 0 up to v = {v[-1]:g} m/s): v_c lies above it",
        )
        if sure.size:
            rec["v_c_low"] = float(v[sure[-1]])
    else:
        sure = np.flatnonzero(s - e > 0)
        rec.update(
            status="below_ladder",
            reason=f"every rung grows (sigma >= 0 from v = {v[0]:g} m/s): v_c lies below it",
        )
        if sure.size:
            rec["v_c_high"] = float(v[sure[0]])
    return rec


def ladder_critical_velocity(velocity, sigma, sigma_stderr):
    """Measured v_c from a ladder of velocities (see the module docstring for the rule).

    Parameters
    ----------
    velocity : array_like
        Velocity of each run. [m s-1]
    sigma : array_like
        Measured growth per lap of the fastest mode of each run. [1]
    sigma_stderr : array_like
        Its standard error. [1]

    Returns
    -------
    dict
        ``v_c``, ``v_c_low``, ``v_c_high`` [m s-1] (NaN where not bounded), ``method``
        ("quadratic", "linear", "bound", ""), ``status`` ("measured", "above_ladder",
        "below_ladder", "too_few_velocities"), ``n_runs`` [1], ``velocities`` [m s-1], ``sigma``
        [1], ``sigma_stderr`` [1] (per rung), ``rule``, ``reason``.

    Raises
    ------
    ValueError
        When the inputs differ in length.
    """
    vel, sig, err = (np.atleast_1d(np.asarray(a, float)) for a in (velocity, sigma, sigma_stderr))
    if not (vel.size == sig.size == err.size):
        raise ValueError(
            f"velocity, sigma, sigma_stderr differ in length ({vel.size}, {sig.size}, {err.size})"
        )
    v, s, e, n = best_per_velocity(vel, sig, err)
    base = {
        "velocities": v.tolist(),
        "sigma": s.tolist(),
        "sigma_stderr": e.tolist(),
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
            "n_runs": int(n.sum()),
            "reason": f"{v.size} velocity with a measured growth rate; a ladder needs two",
        }
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    if up.size == 0:
        return {**base, **_bound(v, s, e, n)}
    i = int(up[0])
    line, curve, spread, method = _interp(v, s, e, i)
    vc = _root(curve, v[i], v[i + 1])
    if not math.isfinite(vc):  # a quadratic can leave the bracket without a zero: the line cannot
        vc, method = _root(line, v[i], v[i + 1]), "linear"
        curve = line
    lo_edge, hi_edge = v[max(i - 1, 0)], v[min(i + 2, v.size - 1)]
    lo = _root(lambda x: curve(x) + spread(x), lo_edge, vc)
    hi = _root(lambda x: curve(x) - spread(x), vc, hi_edge)
    return {
        **base,
        "v_c": vc,
        "v_c_low": lo,
        "v_c_high": hi,
        "method": method,
        "status": "measured",
        "n_runs": int(n.sum()),
        "reason": f"sigma changes sign between v = {v[i]:g} and {v[i + 1]:g} m/s",
    }
