"""Brent's bracketing root finder, the algorithm of ``scipy.optimize.brentq``, in plain Python.

``scipy.optimize`` costs ~0.3 s of start-up on its own (scipy.sparse, scipy.linalg); the
random-effects pools need only this one root finder. It follows SciPy's ``brentq.c`` (Charles
Harris; Brent 1973, ch. 4) step for step, so that the same function and bracket give the same
float (tests/test_brent.py checks it against ``scipy.optimize.brentq``).
"""

from __future__ import annotations

import math

__all__ = ["brentq"]

#: SciPy's smallest relative tolerance, 4 × machine epsilon. [1]
RTOL_MIN = 4 * 2.220446049250313e-16


def brentq(f, a, b, xtol=2e-12, rtol=RTOL_MIN, maxiter=100):
    """A root of f in the bracket [a, b] (f(a) and f(b) of opposite signs).

    Parameters
    ----------
    f : callable
        f(x) -> float; must not return NaN. [-]
    a, b : float
        Bracket. [x]
    xtol : float
        Absolute tolerance, > 0. [x]
    rtol : float
        Relative tolerance, >= 4 × machine epsilon. [1]
    maxiter : int
        Iterations at most. [1]

    Returns
    -------
    float
        The root, within xtol + rtol |x| (SciPy's convergence test). [x]

    Raises
    ------
    ValueError
        When f(a) and f(b) have the same sign, when f returns NaN, or for a tolerance out of
        range.
    RuntimeError
        When it has not converged after `maxiter` iterations.
    """
    if not xtol > 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < RTOL_MIN:
        raise ValueError(f"rtol too small ({rtol:g} < {RTOL_MIN:g})")
    xpre, xcur = float(a), float(b)
    fpre, fcur = _value(f, xpre), _value(f, xcur)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    xblk = fblk = spre = scur = 0.0
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate (inverse quadratic)
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # good short step
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _value(f, xcur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {xcur}")


def _value(f, x):
    y = float(f(x))
    if math.isnan(y):
        raise ValueError(f"the function value at x={x} is NaN")
    return y
