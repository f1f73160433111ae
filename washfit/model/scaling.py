"""The free plow's dimensionless coefficients, checked once for every model function.

sigma (:mod:`washfit.model.stability`) and the one-passage factor R (:mod:`washfit.model.drift`)
are both written in the coefficients of the plow's equation divided by alpha; this module holds
their range checks and that scaling, so that the two cannot drift apart.
"""

from __future__ import annotations

import numpy as np

from washfit.core.errors import StabilityError
from washfit.core.glossary import G

__all__: list[str] = []


def _check(name, value, lo=0.0, strict=False):
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise StabilityError(f"{name}: must be finite, got {value!r}")
    bad = (a <= lo) if strict else (a < lo)
    if np.any(bad):
        raise StabilityError(f"{name}: must be {'>' if strict else '>='} {lo}, got {value!r}")
    return a


def _scaled(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G, check=True):
    """Dimensionless coefficients of sigma, all divided by alpha.

    Returns eps = 1/alpha [m3], bp = beta/alpha [m], gp = gamma/alpha [m2]. ``check=False``
    skips the range checks of the inputs (not the v + v0 = 0 one): for the root finders'
    inner loops, on constants :func:`critical_velocity` checked once and velocities of its grid.
    """
    if not check:
        m, v, B0, C0, v0, chi, mu, rho = (
            np.asarray(x, dtype=float) for x in (plow_mass, velocity, B0, C0, v0, chi, mu, rho)
        )
    else:
        m = _check("plow_mass", plow_mass)
        v = _check("velocity", velocity)
        B0 = _check("B0", B0)
        C0 = _check("C0", C0)
        v0 = _check("v0", v0, lo=-np.inf)
        chi = _check("chi", chi, strict=True)
        mu = _check("mu", mu, strict=True)
        rho = _check("rho", rho, strict=True)
    w = v + v0
    if np.any((w == 0) & (v > 0)):
        raise StabilityError("velocity + v0 = 0: the damping law c = C0 ... v/(v + v0)^2 diverges")
    P1 = mu * g * rho  # mu g rho [N m-2 / 1]
    eps = m * v * v / P1  # 1/alpha
    bp = B0 * v / P1  # beta/alpha
    with np.errstate(divide="ignore", invalid="ignore"):
        gp = np.where(v > 0, C0 * chi * m * (v / np.where(w == 0, 1.0, w)) ** 2 / mu, 0.0)
    return eps, bp, gp, chi
