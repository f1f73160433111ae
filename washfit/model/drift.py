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

from washfit.core.docs import fill_doc
from washfit.core.errors import StabilityError
from washfit.core.glossary import G
from washfit.model.scaling import _scaled

__all__ = ["drift_per_lap", "drift_phase", "one_passage_factor"]


@fill_doc
def one_passage_factor(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """Complex factor R = h_n / h_{n-1} of a bed mode e^{ikx} per passage of the free plow.

    Numerator and denominator are divided by alpha (as in :func:`~washfit.model.stability.
    growth_rate`), so v -> 0 does not overflow; ln|R| is the paper's sigma (eq. growth).

    Parameters
    ----------
    k : array_like
        Wavenumber, > 0. [m-1]
    %(free_plow)s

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


@fill_doc
def drift_phase(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """arg R: the phase a bed mode gains per passage. [rad]

    Parameters
    ----------
    k : array_like
        Wavenumber, > 0. [m-1]
    %(free_plow)s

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


@fill_doc
def drift_per_lap(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """-arg R / k: the shift of a bed mode's crests per passage, positive along the travel. [m]

    Parameters
    ----------
    k : array_like
        Wavenumber, > 0. [m-1]
    %(free_plow)s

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
