"""The one-passage factor R(k) of the free plow and the drift of a bed mode it implies.

washfit's reading of the paper's model (docs/physics.md, "The one-passage factor R"): a bed mode
h_{n-1} = Re(A e^{ikx}) under the free plow (eq_dyn2 with eq_Mdot and eq_chi, a plow moving
along +x at v, time factor e^{i omega t}, omega = v k) leaves h_n = Re(R A e^{ikx}) with

    R(k) = chi [(alpha - gamma k^2) + i beta k] / [(alpha chi - gamma k^2) + i (beta k - k^3)],

alpha, beta, gamma as in the paper's eq. growth. Its modulus gives the paper's growth rate,
sigma = ln|R|; its argument moves the crests: Re(R A e^{ikx}) = |R A| cos(k x + arg A + arg R),
so the pattern shifts by -arg R / k per passage, positive along the plow's travel.

Pure numpy, vectorised over k, m, v and the constants (as :mod:`washfit.model.stability`).
"""

from __future__ import annotations

import numpy as np

from washfit.core.errors import StabilityError
from washfit.core.glossary import G
from washfit.model.scaling import _scaled

__all__ = ["drift_per_lap", "drift_phase", "one_passage_factor"]


def one_passage_factor(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """Complex factor R = h_n / h_{n-1} of a bed mode e^{ikx} per passage of the free plow.

    Numerator and denominator are divided by alpha (as in :func:`~washfit.model.stability.
    growth_rate`), so v -> 0 does not overflow; ln|R| is the paper's sigma (eq. growth).

    Parameters
    ----------
    k : array_like
        Wavenumber, > 0. [m-1]
    plow_mass : array_like
        Mass of the free plow m = mu <M>. [kg]
    velocity : array_like
        Plow velocity v >= 0. [m s-1]
    B0 : array_like
        Restoring law slope, b = B0 v. [kg m-1 s-1]
    C0 : array_like
        Damping law constant. [m2 kg-1]
    v0 : array_like
        Velocity offset of the damping law. [m s-1]
    chi : array_like
        Imprint ratio, > 0. [1]
    mu : array_like
        Effective friction coefficient, > 0. [1]
    rho : array_like
        2-D sand density, > 0. [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    numpy.ndarray of complex
        R. [1]

    Raises
    ------
    StabilityError
        When an argument is non-finite or out of range (as ``growth_rate``).
    """
    k = np.asarray(k, dtype=float)
    if not np.all(np.isfinite(k)):
        raise StabilityError(f"k: must be finite, got {k!r}")
    eps, bp, gp, chi = _scaled(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g)
    # divided by alpha: alpha -> 1, gamma -> gp, beta -> bp, k^3 -> eps k^3
    num = (1.0 - gp * k * k) + 1j * bp * k
    den = (chi - gp * k * k) + 1j * (bp * k - eps * k**3)
    out = chi * num / den
    return out[()] if np.ndim(out) == 0 else out


def drift_phase(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """arg R: the phase a bed mode gains per passage. [rad]

    Parameters
    ----------
    k, plow_mass, velocity, B0, C0, v0, chi, mu, rho : array_like
        As :func:`one_passage_factor`. [m-1], [kg], [m s-1], [kg m-1 s-1], [m2 kg-1], [m s-1],
        [1], [1], [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    numpy.ndarray
        arg R in (-pi, pi]. [rad]

    Raises
    ------
    StabilityError
        As :func:`one_passage_factor`.
    """
    return np.angle(one_passage_factor(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g))


def drift_per_lap(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """-arg R / k: the shift of a bed mode's crests per passage, positive along the travel. [m]

    Parameters
    ----------
    k, plow_mass, velocity, B0, C0, v0, chi, mu, rho : array_like
        As :func:`one_passage_factor`. [m-1], [kg], [m s-1], [kg m-1 s-1], [m2 kg-1], [m s-1],
        [1], [1], [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    numpy.ndarray
        Drift per lap. [m]

    Raises
    ------
    StabilityError
        As :func:`one_passage_factor`, and when k is not positive.
    """
    k = np.asarray(k, dtype=float)
    if np.any(k <= 0):
        raise StabilityError(f"k: must be > 0 for a drift, got {k!r}")
    return -drift_phase(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g) / k
