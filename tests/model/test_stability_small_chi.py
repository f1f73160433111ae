"""v_c as chi -> 0 against an exact rational reference (fractions), where the O(chi^2) maximum of
E(q) used to sink below the rounding of its O(1) terms."""

from __future__ import annotations

from fractions import Fraction as Fr

import numpy as np
import pytest

from washfit.core.glossary import G
from washfit.model import stability as S

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)
Q1, Q2 = Fr(10) ** 2, Fr(125) ** 2  # the default domain's k range, squared


def exact_max_E(m, v, B0, C0, v0, chi, mu, rho):
    """max over q in [Q1, Q2] of E(q) = a0 + a1 q + a2 q^2 in exact arithmetic of the floats."""
    m, v, B0, C0, v0, chi, mu, rho, g = map(Fr, (m, v, B0, C0, v0, chi, mu, rho, G))
    P1 = mu * g * rho
    eps, bp = m * v * v / P1, B0 * v / P1
    gp = C0 * chi * m * (v / (v + v0)) ** 2 / mu
    a0 = (1 - chi) * (2 * chi * gp - (1 + chi) * bp * bp)
    a1 = 2 * bp * eps - (1 - chi) * (1 + chi) * gp * gp
    a2 = -eps * eps
    q = min(max(-a1 / (2 * a2), Q1), Q2)
    return a0 + q * (a1 + a2 * q), q


def exact_vc(m, c, lo, hi, n=60):
    f = lambda v: exact_max_E(m, v, **c)[0]
    assert f(lo) <= 0 < f(hi)
    lo, hi = Fr(lo), Fr(hi)
    for _ in range(n):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if f(mid) > 0 else (mid, hi)
    return float(hi), float(exact_max_E(m, hi, **c)[1]) ** 0.5


@pytest.mark.parametrize("chi", [0.9, 1e-2, 1e-4, 1e-6, 1e-8, 1e-12, 1e-100])
@pytest.mark.parametrize("m", [0.25, 1.0])
def test_critical_velocity_matches_exact_reference_as_chi_goes_to_0(m, chi):
    c = dict(PAPER, chi=chi)
    r = S.critical_velocity(m, **c, extrapolate=True)
    vc = float(r["v_c"])
    # bracket the exact crossing from the library's answer (1 %), then bisect exactly
    ref, k_ref = exact_vc(m, c, vc * 0.99, vc * 1.01)
    assert vc == pytest.approx(ref, rel=1e-12)
    assert float(r["k_star"]) == pytest.approx(k_ref, rel=1e-10)
    lo, hi = S.Domain().velocity
    assert str(r["status"]) == ("inside" if lo < ref <= hi else "extrapolated")
    # and no earlier crossing: the exact maximum is negative on a grid below v_c
    for v in np.geomspace(lo, vc * (1 - 1e-6), 40):
        assert exact_max_E(m, float(v), **c)[0] < 0


@pytest.mark.parametrize("chi,rtol", [(1e-3, 1e-8), (1e-6, 1e-8), (1e-8, 1e-6), (1e-12, None)])
def test_sigma_at_the_narrow_peak_of_a_small_chi(sigma_decimal, chi, rtol):
    # at 1 -+ 1e-6 of v_c the unstable window is ~1e-9 (chi = 1e-6) to a few ulps (1e-12) wide
    c = dict(PAPER, chi=chi)
    m = 0.25
    vc = float(S.critical_velocity(m, **c, extrapolate=True)["v_c"])
    for f, sign in ((1 - 1e-6, -1), (1 + 1e-6, 1)):
        v = vc * f
        q = float(
            S._F(
                np.float64(v),
                np.float64(m),
                [np.float64(c[n]) for n in S.CONSTANT_NAMES],
                100.0,
                125.0**2,
                G,
            )[1]
        )
        ks = q**0.5 + np.arange(-12, 13) * np.spacing(q**0.5)
        got = S.growth_rate(ks, m, v, **c)
        ref = np.array([sigma_decimal(k, m, v, **c, digits=120) for k in ks])
        assert np.sign(ref.max()) == sign
        if rtol is not None:
            np.testing.assert_array_equal(np.sign(got), np.sign(ref))
            np.testing.assert_allclose(got, ref, rtol=rtol)
        else:
            # a window of ~8 ulps of k: the rounding of the scaled constants (a backward error
            # of 1 ulp in m, v, B0) may move it by one ulp, no more
            pos_got, pos_ref = np.flatnonzero(got > 0), np.flatnonzero(ref > 0)
            assert pos_got.size == pos_ref.size
            if pos_ref.size:
                assert abs(int(pos_got[0]) - int(pos_ref[0])) <= 1
