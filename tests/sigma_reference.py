"""References for sigma(k), the paper's eq. growth as it is printed (shared by the stability and
simulator tests; the functions under test live in washfit.model.stability and washfit.simulate.truth)."""

from __future__ import annotations

from decimal import Decimal, localcontext

import numpy as np

from washfit.core.glossary import G


def sigma_decimal(k, m, v, B0, C0, v0, chi, mu, rho, g=G, digits=80):
    """eq. growth as the paper writes it, in `digits`-digit decimal arithmetic of the floats."""
    with localcontext() as ctx:
        ctx.prec = digits
        k, m, v, B0, C0, v0, chi, mu, rho, g = (
            Decimal(float(x)) for x in (k, m, v, B0, C0, v0, chi, mu, rho, g)
        )
        a = mu * g * rho / (m * v * v)
        b = B0 / (m * v)
        c = C0 * g * rho * chi / ((v + v0) ** 2)
        N = (a - c * k * k) ** 2 + (b * k) ** 2
        D = (a * chi - c * k * k) ** 2 + (b * k - k**3) ** 2
        return float(((N / D).ln()) / 2 + chi.ln())


def sigma_naive(k, m, v, B0, C0, v0, chi, mu, rho, g=G):
    """eq. growth as printed, in float64 (loses digits to cancellation at small k)."""
    a = mu * g * rho / (m * v * v)
    b = B0 / (m * v)
    c = C0 * g * rho * chi / (v + v0) ** 2
    N = (a - c * k * k) ** 2 + (b * k) ** 2
    D = (a * chi - c * k * k) ** 2 + (b * k - k**3) ** 2
    return 0.5 * np.log(N / D) + np.log(chi)
