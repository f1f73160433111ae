"""Linear stability of the free plow: growth rate sigma(k), fastest mode k*, critical velocity v_c.

The growth rate per passage of a bed mode e^{ikx} is the paper's eq. growth,

    sigma(k) = 1/2 ln[((alpha - gamma k^2)^2 + (beta k)^2) / ((alpha chi - gamma k^2)^2
               + (beta k - k^3)^2)] + ln chi,

with alpha = mu g rho / (m v^2), beta = B0 / (m v), gamma = C0 g rho chi / (v + v0)^2. Evaluated
as written, the two logarithms cancel at small k and rounding decides the sign of sigma. Here the
difference chi^2 N - D is expanded by hand,

    chi^2 N - D = k^2 E(k^2),
    E(q) = (1 - chi) [2 alpha gamma chi - (1 + chi)(gamma^2 q + beta^2)] + 2 beta q - q^2,

so sigma = 1/2 log1p(k^2 E / D): exactly 0 at k = 0, no cancellation left, and the sign of sigma is
the sign of a concave quadratic in q = k^2. That makes the critical velocity (the lowest v at which
max_k sigma > 0 inside a domain of k) a root of a closed-form function of v, and the onset
wavenumber at v_c the vertex of that quadratic, q* = (2 beta - (1 - chi^2) gamma^2) / 2.
Near v_c that maximum is O(chi^2) while a0, a1 q and q^2 are O(1) (gamma is O(chi)): v_c and k*
use E(q)/chi^2 in completed-square form instead (:func:`_instability_max`), so chi -> 0 keeps
full accuracy.

Everything is divided by alpha (the quantities t1 = gamma k^2 / alpha, t2 = beta k / alpha,
t3 = k^3 / alpha are dimensionless) and rescaled by max(1, t1, t2, t3), so neither v -> 0 (alpha
-> inf) nor k -> inf (k^6) overflows.

The validity domain defaults to the paper's v ~ 0.2-2 m/s and k ~ 10-125 m-1 (the range of its
imprint measurements; :class:`Domain`); where a campaign's own laws were fitted is judged apart
(:mod:`washfit.laws.region`). Outside the domain the model predicts a long-wave instability at
small k and v that no experiment has seen; :func:`critical_velocity` finds v_c inside the domain
and reports such branches instead of letting them decide v_c.

Functions are pure and vectorised (numpy broadcasting over k, m, v and the constants);
:func:`stability_report` builds the ``stability.json`` content on top of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washfit.core.checks import finite_or_none, positive_float
from washfit.core.docs import fill_doc
from washfit.core.errors import StabilityError
from washfit.core.glossary import G
from washfit.model.drift import drift_per_lap
from washfit.model.scaling import _check, _scaled
from washfit.records.results import Constants, ResultsError

__all__ = [
    "CONSTANT_NAMES",
    "Domain",
    "critical_velocity",
    "fastest_mode",
    "growth_rate",
    "instability_polynomial",
    "jerk_wavelength",
    "long_wave_velocity",
    "outside_domain",
    "parse_constants",
    "power_law",
    "propagate",
    "stability_report",
    "track_modes",
]

#: The constants sigma depends on, in this order wherever a vector of them is used.
CONSTANT_NAMES = ("B0", "C0", "v0", "chi", "mu", "rho")

_UNITS = {
    "B0": "kg m-1 s-1",
    "C0": "m2 kg-1",
    "v0": "m s-1",
    "chi": "1",
    "mu": "1",
    "rho": "kg m-2",
    "P": "N m-2",
}

#: The paper's exponent of v_c(m) (Fig. 9), for comparison only.
PAPER_EXPONENT = 0.35


@dataclass(frozen=True)
class Domain:
    """Validity domain of the lift-force laws.

    Attributes
    ----------
    velocity : tuple of float
        (lowest, highest) plow velocity of the domain (default: the paper's measured range). [m s-1]
    wavenumber : tuple of float
        (lowest, highest) wavenumber of the domain (default: the paper's measured range). [m-1]
    """

    velocity: tuple = (0.2, 2.0)
    wavenumber: tuple = (10.0, 125.0)

    def __post_init__(self):
        for name in ("velocity", "wavenumber"):
            lo, hi = (float(x) for x in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise StabilityError(f"domain {name}: need 0 < low < high, got [{lo}, {hi}]")
            object.__setattr__(self, name, (lo, hi))

    @classmethod
    def from_any(cls, domain):
        """Build a domain from None (default), a Domain, or a dict like stability.json's.

        Raises
        ------
        StabilityError
            When the bounds are not 0 < low < high.
        """
        if domain is None:
            return cls()
        if isinstance(domain, cls):
            return domain
        if isinstance(domain, dict):
            d = cls()
            return cls(
                velocity=tuple(domain.get("velocity", d.velocity)),
                wavenumber=tuple(domain.get("wavenumber", d.wavenumber)),
            )
        raise StabilityError(
            f"domain: expected None, a Domain or a dict, got {type(domain).__name__}"
        )

    def as_dict(self):
        return {"velocity": list(self.velocity), "wavenumber": list(self.wavenumber)}


# --------------------------------------------------------------------------------------------
# sigma(k)


def _two_prod(a, b):
    """p = fl(a b) and its rounding error e (p + e = a b exactly; Dekker's splitting)."""
    p = a * b
    sa, sb = 134217729.0 * a, 134217729.0 * b  # 2^27 + 1
    ah, bh = sa - (sa - a), sb - (sb - b)
    al, bl = a - ah, b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, np.where(np.isfinite(e), e, 0.0)


def _b_minus_e_k2(b, e, k):
    """b - e k^2 to about one rounding of the result, however close e k^2 is to b."""
    with np.errstate(over="ignore", invalid="ignore"):
        qh, ql = _two_prod(k, k)
        p, pe = _two_prod(e, qh)
        return ((b - p) - pe) - e * ql


def _t_terms(k, eps, bp, gp):
    """u_i = t_i / s for t1 = gp k^2, t2 = bp k, t3 = eps k^3, s = max(1, t1, t2, t3), and 1/s.

    Computed directly, and through logarithms where k^3 (or a huge coefficient) would overflow.
    """
    k = np.abs(k)
    with np.errstate(over="ignore", invalid="ignore"):
        t1 = gp * k * k
        t2 = bp * k
        t3 = eps * k * k * k
        s = np.maximum(np.maximum(1.0, t1), np.maximum(t2, t3))
        inv_s = 1.0 / s
        u1, u2, u3 = (np.array(t * inv_s, dtype=float) for t in (t1, t2, t3))
    inv_s = np.array(inv_s, dtype=float)
    big = ~np.isfinite(s) | (s > 1e150)
    if np.any(big):
        kb, eb, bb, gb = (np.broadcast_to(a, s.shape)[big] for a in (k, eps, bp, gp))
        with np.errstate(divide="ignore"):
            lk = np.log(kb)
            l1 = np.log(gb) + 2 * lk
            l2 = np.log(bb) + lk
            l3 = np.log(eb) + 3 * lk
        ls = np.maximum(np.maximum(0.0, l1), np.maximum(l2, l3))
        u1[big], u2[big], u3[big] = np.exp(l1 - ls), np.exp(l2 - ls), np.exp(l3 - ls)
        inv_s[big] = np.exp(-ls)
    return u1, u2, u3, inv_s


@fill_doc
def growth_rate(k, plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """Growth rate per passage sigma(k) of a bed mode e^{ikx} under a free plow (eq. growth).

    Written without cancellation (see the module's docstring): sigma(0) = 0 exactly, full
    relative accuracy as k -> 0, finite as k -> inf (where sigma ~ ln(chi gamma / k)), correct
    for chi -> 1 and v -> 0 (sigma -> 0). All arguments broadcast against each other.

    Parameters
    ----------
    k : array_like
        Wavenumber (sigma is even in k). [m-1]
    %(free_plow)s

    Returns
    -------
    numpy.ndarray
        sigma, the log of the amplitude ratio per passage. [1]

    Raises
    ------
    StabilityError
        When an argument is non-finite, negative where it must not be, or v + v0 = 0 at v > 0.
    """
    k = np.asarray(k, dtype=float)
    if not np.all(np.isfinite(k)):
        raise StabilityError(f"k: must be finite, got {k!r}")
    eps, bp, gp, chi = _scaled(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g)
    k, eps, bp, gp, chi = np.broadcast_arrays(k, eps, bp, gp, chi)
    u1, u2, u3, inv_s = _t_terms(k, eps, bp, gp)
    # (chi^2 N - D) / (alpha s)^2
    #   = chi^2 u2^2 - (u2 - u3)^2 + (1 - chi)(2 chi u1/s - (1 + chi) u1^2),
    # the first difference factored so that neither chi -> 1 (it is O(1 - chi)) nor chi -> 0
    # (O(chi^2), u1 being O(chi) too) is left to the rounding of O(1) terms.
    one_m_chi = 1.0 - chi
    # u2 - u3 = k (bp - eps k^2)/s is O(chi) at the peak of a small chi: its products exact.
    with np.errstate(over="ignore", invalid="ignore"):
        d = k * _b_minus_e_k2(bp, eps, k) * inv_s
    d = np.where(np.isfinite(d), d, u2 - u3)
    small = chi < 0.5  # chi u2 -/+ d there; near chi = 1 the forms keep 1 - chi explicit
    f1 = np.where(small, chi * u2 - d, u3 - one_m_chi * u2)
    f2 = np.where(small, chi * u2 + d, (1.0 + chi) * u2 - u3)
    num = f1 * f2 + one_m_chi * u1 * (2.0 * chi * inv_s - (1.0 + chi) * u1)
    den = (chi * inv_s - u1) ** 2 + d**2
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
        near = r > -0.5
        out = np.empty_like(r)
        out[near] = 0.5 * np.log1p(r[near])
        far = ~near
        if np.any(far):
            # Far from 1 the ratio itself is accurate; log of moduli avoids 1 + r cancelling.
            zn = np.hypot(inv_s[far] - u1[far], u2[far])
            zd = np.hypot(chi[far] * inv_s[far] - u1[far], d[far])
            out[far] = np.log(chi[far]) + np.log(zn) - np.log(zd)
    out[k == 0] = 0.0
    return out[()] if out.ndim == 0 else out


def instability_polynomial(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G):
    """Coefficients of E(q)/alpha^2 = a0 + a1 q - eps^2 q^2, of the sign of sigma(k = sqrt q).

    Parameters
    ----------
    plow_mass, velocity, B0, C0, v0, chi, mu, rho : array_like
        As in :func:`growth_rate`. [kg], [m s-1], [kg m-1 s-1], [m2 kg-1], [m s-1], [1],
        [1], [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    a0 : numpy.ndarray
        Value at q = 0; > 0 means a long-wave instability (sigma > 0 as k -> 0). [m2]
    a1 : numpy.ndarray
        Linear coefficient. [m4]
    a2 : numpy.ndarray
        Quadratic coefficient, -eps^2 <= 0. [m6]

    Raises
    ------
    StabilityError
        As :func:`growth_rate`.
    """
    eps, bp, gp, chi = _scaled(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g)
    a0 = (1.0 - chi) * (2.0 * chi * gp - (1.0 + chi) * bp * bp)
    a1 = 2.0 * bp * eps - (1.0 - chi) * (1.0 + chi) * gp * gp
    a2 = -eps * eps
    return np.broadcast_arrays(a0, a1, a2)


def _scaled_quadratic(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g=G, check=True):
    """(eps, bp, gt, chi) with gt = gp / chi: what :func:`_instability_max` needs."""
    eps, bp, gp, chi = _scaled(plow_mass, velocity, B0, C0, v0, chi, mu, rho, g, check)
    return np.broadcast_arrays(eps, bp, gp / chi, chi)


def _instability_at(eps, bp, gt, chi, q):
    """E(q) / (alpha chi)^2, with E of :func:`instability_polynomial`, at q = k^2.

    E = chi^2 bp^2 - (bp - eps q)^2 + (1 - chi) chi^2 gt (2 - (1 + chi) gt q), gp = chi gt. Both
    parts carry chi^2 explicitly (the difference of squares is factored), so dividing it out
    leaves nothing that cancels as chi -> 0 or chi -> 1; a0 + a1 q + a2 q^2 instead sums O(1)
    terms to an O(chi^2) result.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        d = (eps * q - (1.0 - chi) * bp) * ((1.0 + chi) * bp - eps * q) / (chi * chi)
        return d + (1.0 - chi) * gt * (2.0 - (1.0 + chi) * gt * q)


def _instability_max(eps, bp, gt, chi, q1, q2):
    """max of E(q) / (alpha chi)^2 over q in [q1, q2], where it is reached, and the free vertex.

    With q0 = bp/eps and delta = q - q0 the scaled quadratic is A - B delta - (eps delta/chi)^2,
    A = bp^2 + (1 - chi)(2 gt - (1 + chi) gt^2 q0), B = (1 - chi^2) gt^2: its vertex value
    A + (B chi / (2 eps))^2 is evaluated in that completed-square form (no cancellation but the
    physical one in A, whose sign change is v_c); a clipped maximum by :func:`_instability_at`.
    """
    eps, bp, gt, chi, q1, q2 = np.broadcast_arrays(eps, bp, gt, chi, q1, q2)
    a1 = 2.0 * bp * eps - (1.0 - chi) * (1.0 + chi) * (chi * gt) ** 2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        qv = np.where(eps > 0, a1 / (2.0 * eps * eps), np.where(a1 > 0, np.inf, -np.inf))
        q = np.clip(qv, q1, q2)
        at_vertex = (q == qv) & np.isfinite(qv)
        q0 = bp / eps
        A = bp * bp + (1.0 - chi) * gt * (2.0 - (1.0 + chi) * gt * q0)
        top = A + ((1.0 - chi) * (1.0 + chi) * gt * gt * chi / (2.0 * eps)) ** 2
        val = np.where(at_vertex, top, _instability_at(eps, bp, gt, chi, q))
    val = np.where(np.isfinite(q), val, np.where(a1 > 0, np.inf, -np.inf))
    return val, q, qv


def _max_on_interval(a0, a1, a2, q1, q2):
    """max of a0 + a1 q + a2 q^2 over q in [q1, q2] (a2 <= 0) and where it is reached."""
    with np.errstate(divide="ignore", invalid="ignore"):
        qv = np.where(
            a2 < 0, -a1 / (2.0 * np.where(a2 < 0, a2, -1.0)), np.where(a1 > 0, np.inf, -np.inf)
        )
    q = np.clip(qv, q1, q2)
    with np.errstate(invalid="ignore", over="ignore"):
        val = a0 + q * (a1 + a2 * q)
    val = np.where(np.isfinite(q), val, np.where(a1 > 0, np.inf, -np.inf))
    return val, q, qv


# --------------------------------------------------------------------------------------------
# fastest mode


def track_modes(track_length, k_range):
    """The wavenumbers k = 2 pi j / L of a circular track inside a range.

    Parameters
    ----------
    track_length : float
        Track length L. [m]
    k_range : tuple of float
        (lowest, highest) wavenumber. [m-1]

    Returns
    -------
    j : numpy.ndarray of int
        Mode numbers. [1]
    k : numpy.ndarray
        Their wavenumbers. [m-1]

    Raises
    ------
    StabilityError
        When the track length is not positive or no mode lies in the range.
    """
    L = positive_float(track_length, "track_length", StabilityError)
    lo, hi = k_range
    j = np.arange(
        max(1, math.ceil(lo * L / (2 * np.pi) - 1e-9)), math.floor(hi * L / (2 * np.pi) + 1e-9) + 1
    )
    if j.size == 0:
        raise StabilityError(f"no track mode 2 pi j / {L} m lies in k = [{lo}, {hi}] m-1")
    return j, 2 * np.pi * j / L


def fastest_mode(
    plow_mass,
    velocity,
    B0,
    C0,
    v0,
    chi,
    mu,
    rho,
    k_range=(10.0, 125.0),
    track_length=None,
    n_grid=256,
    g=G,
):
    """Fastest-growing wavenumber k*(m, v) in a range, continuous and on the track.

    The continuous maximum: sigma on a log-spaced grid brackets the best point, then a bounded
    optimiser (golden-section search on the bracket, vectorised over all cases) refines it to
    ~1e-12 relative. The track's best mode is the best of k = 2 pi j / L in the range.

    Parameters
    ----------
    plow_mass, velocity : array_like
        Plow mass and velocity, broadcast together. [kg], [m s-1]
    B0, C0, v0, chi, mu, rho : array_like
        Constants, as in :func:`growth_rate` (arrays broadcast with m and v, e.g. Monte-Carlo
        samples). [kg m-1 s-1], [m2 kg-1], [m s-1], [1], [1], [kg m-2]
    k_range : tuple of float, optional
        Range of wavenumbers searched (the domain's by default). [m-1]
    track_length : float, optional
        Track length L; when given, the best track mode is returned too. [m]
    n_grid : int, optional
        Points of the bracketing grid. [1]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        ``k_star`` [m-1], ``sigma_star`` [1], ``on_edge`` (bool: the maximum is at an end of
        k_range, so the true maximum may lie outside it); with `track_length` also ``j_track``,
        ``k_star_track`` [m-1], ``sigma_track`` [1]. Arrays of the broadcast shape of the inputs.

    Raises
    ------
    StabilityError
        On invalid inputs or an empty range.
    """
    lo, hi = (float(x) for x in k_range)
    if not (0 < lo < hi and math.isfinite(hi)):
        raise StabilityError(f"k_range: need 0 < low < high, got {k_range!r}")
    args = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (plow_mass, velocity, B0, C0, v0, chi, mu, rho))
    )
    shape = args[0].shape
    flat = [a.ravel() for a in args]
    col = [a[:, None] for a in flat]

    def sig(k):
        return growth_rate(k, *col, g=g) if np.ndim(k) == 2 else growth_rate(k, *flat, g=g)

    kg = np.geomspace(lo, hi, int(n_grid))
    s = sig(kg[None, :])
    n = flat[0].size
    i = np.argmax(s, axis=1)
    k_star = kg[i].copy()
    s_star = s[np.arange(n), i].copy()
    km = _golden_max(sig, kg[np.maximum(i - 1, 0)], kg[np.minimum(i + 1, kg.size - 1)])
    sm = sig(km)
    better = sm > s_star
    k_star = np.where(better, km, k_star)
    s_star = np.where(better, sm, s_star)
    on_edge = (k_star <= lo * (1 + 1e-6)) | (k_star >= hi * (1 - 1e-6))
    out = {
        "k_star": k_star.reshape(shape),
        "sigma_star": s_star.reshape(shape),
        "on_edge": on_edge.reshape(shape),
    }
    if track_length is not None:
        j, kj = track_modes(track_length, (lo, hi))
        sj = sig(kj[None, :])
        ij = np.argmax(sj, axis=1)
        out["j_track"] = j[ij].reshape(shape)
        out["k_star_track"] = kj[ij].reshape(shape)
        out["sigma_track"] = sj[np.arange(n), ij].reshape(shape)
    return out


def _golden_max(sig, a, b):
    """Maximiser of `sig` on each bracket [a, b] by golden-section search, all cases at once.

    60 steps shrink the bracket 3e12-fold; it stops earlier once every bracket is below 1e-12
    relative. Returns the brackets' midpoints. [m-1]
    """
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = sig(c), sig(d)
    for _ in range(60):
        left = fc > fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = np.where(left, b - r * (b - a), d)
        d_new = np.where(left, c, a + r * (b - a))
        f_new = sig(np.where(left, c_new, d_new))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
        if np.all(b - a <= 1e-12 * b):
            break
    return 0.5 * (a + b)


# --------------------------------------------------------------------------------------------
# critical velocity


def long_wave_velocity(plow_mass, B0, C0, v0, chi, mu, rho, g=G):
    """Velocity below which the model is unstable as k -> 0 (the long-wave branch).

    sigma > 0 for k -> 0 when a0 > 0, i.e. for chi < 1 when
    (v + v0)^2 < 2 chi^2 mu C0 g^2 rho^2 m / ((1 + chi) B0^2).

    Parameters
    ----------
    plow_mass : array_like
        Plow mass. [kg]
    B0, C0, v0, chi, mu, rho : float
        Constants. [kg m-1 s-1], [m2 kg-1], [m s-1], [1], [1], [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    numpy.ndarray
        The threshold velocity (0 when there is no long-wave branch at any v >= 0; inf when
        B0 = 0 and chi < 1). [m s-1]

    Raises
    ------
    StabilityError
        On invalid constants.
    """
    m = _check("plow_mass", plow_mass)
    chi = _check("chi", chi, strict=True)
    B0 = _check("B0", B0)
    if np.any(chi >= 1):
        return np.zeros(np.broadcast(m, chi).shape)
    with np.errstate(divide="ignore"):
        w2 = 2 * chi**2 * mu * C0 * g**2 * rho**2 * m / ((1 + chi) * B0**2)
    return np.maximum(np.sqrt(w2) - v0, 0.0)


def _F(v, m, c, q1, q2, g):
    """max over q in [q1, q2] of E(q)/(alpha chi)^2 (sign of max sigma), where, and the vertex."""
    return _instability_max(*_scaled_quadratic(m, v, *c, g, check=False), q1, q2)


def _Ftrack(v, m, c, kj, g):
    """max over the track modes kj of E(kj^2)/(alpha chi)^2 and the best mode's index."""
    eps, bp, gt, chi = (x[..., None] for x in _scaled_quadratic(m, v, *c, g, check=False))
    vals = _instability_at(eps, bp, gt, chi, kj**2)
    i = np.argmax(vals, axis=-1)
    return np.take_along_axis(vals, i[..., None], -1)[..., 0], i


def _lowest_root(fun, lo, hi, shape, n_grid=96, tol=1e-13):
    """Lowest v in [lo, hi] with fun(v) > 0, vectorised: log grid, then bisection on the bracket.

    fun(v) takes an array broadcastable to `shape` + (n,) or `shape`. Returns (v_c, status) with
    status 0 = crossing found inside, 1 = already positive at lo (edge), 2 = never positive.
    """
    vg = np.geomspace(lo, hi, n_grid)
    f = fun(vg.reshape((1,) * len(shape) + (-1,)))
    pos = f > 0
    anyp = pos.any(axis=-1)
    first = np.argmax(pos, axis=-1)
    status = np.where(~anyp, 2, np.where(first == 0, 1, 0))
    a = vg[np.maximum(first - 1, 0)]
    b = vg[first]
    # Bisection keeps the invariant f(a) <= 0 < f(b); 60 halvings take a 3 % bracket to 1 ulp.
    for _ in range(64):
        mid = 0.5 * (a + b)
        fm = fun(mid)
        a = np.where(fm > 0, a, mid)
        b = np.where(fm > 0, mid, b)
        if np.all((b - a) <= tol * b):
            break
    vc = np.where(status == 0, b, np.where(status == 1, lo, np.nan))
    return vc, status


def critical_velocity(
    plow_mass,
    B0,
    C0,
    v0,
    chi,
    mu,
    rho,
    domain=None,
    track_length=None,
    extrapolate=False,
    extrapolation_limit=10.0,
    g=G,
):
    """Critical velocity v_c(m): the lowest v of the domain at which max_k sigma > 0.

    sigma > 0 exactly where E(k^2) > 0 (see the module's docstring), a concave quadratic in k^2,
    so max over the domain's k is closed-form. A log grid of v brackets the first crossing and a
    vectorised bisection locates it (to ~1e-13 relative, far inside the 1e-6 asked). Constants may
    be arrays (e.g. Monte-Carlo samples), broadcast against the masses.

    Parameters
    ----------
    plow_mass : array_like
        Plow mass m. [kg]
    B0, C0, v0, chi, mu, rho : array_like
        Constants, as in :func:`growth_rate`. [kg m-1 s-1], [m2 kg-1], [m s-1], [1], [1], [kg m-2]
    domain : Domain or dict, optional
        Velocity and wavenumber ranges where the laws hold (default 0.2-2 m/s, 10-125 m-1).
    track_length : float, optional
        Track length L: v_c of the track's modes k = 2 pi j / L is returned too. [m]
    extrapolate : bool, optional
        When the domain holds no instability, look beyond its highest velocity (up to
        `extrapolation_limit` times it) and return that v_c flagged ``extrapolated``.
    extrapolation_limit : float, optional
        How far past the domain's top velocity to look, as a factor. [1]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict of numpy.ndarray
        ``v_c`` [m s-1] (NaN where none), ``status`` ("inside": a crossing inside the domain;
        "edge": already unstable at the domain's lowest velocity, so v_c <= that edge;
        "extrapolated": found above the domain; "stable": none found), ``extrapolated`` (bool),
        ``on_edge`` (bool), ``k_star`` (the onset wavenumber at v_c, where sigma first touches 0)
        [m-1], ``k_star_on_edge`` (bool: the onset mode is pinned at an end of the k range, the
        free maximum lies outside it), ``k_star_free`` (vertex of the quadratic, may lie
        outside the range) [m-1], ``v_long_wave`` (below it sigma > 0 as k -> 0) [m s-1];
        with `track_length` also ``v_c_track`` [m s-1] and ``k_star_track`` [m-1].

    Raises
    ------
    StabilityError
        On invalid constants or domain.
    """
    dom = Domain.from_any(domain)
    c = [np.asarray(x, dtype=float) for x in (B0, C0, v0, chi, mu, rho)]
    m = np.asarray(plow_mass, dtype=float)
    _check("plow_mass", m, strict=True)
    shape = np.broadcast(m, *c).shape
    m = np.broadcast_to(m, shape)
    c = [np.broadcast_to(x, shape) for x in c]
    # Validate once (also raises for v + v0 = 0 anywhere on the grid, which cannot occur for
    # v0 >= 0).
    _scaled(m, dom.velocity[0], *c)
    q1, q2 = dom.wavenumber[0] ** 2, dom.wavenumber[1] ** 2

    def fun(v):
        mm = m[..., None] if v.ndim > len(shape) else m
        cc = [x[..., None] if v.ndim > len(shape) else x for x in c]
        return _F(v, mm, cc, q1, q2, g)[0]

    vlo, vhi = dom.velocity
    vc, st = _lowest_root(fun, vlo, vhi, shape)
    status = np.where(st == 0, "inside", np.where(st == 1, "edge", "stable")).astype(object)
    extrap = np.zeros(shape, bool)
    if extrapolate and np.any(st == 2):
        vc2, st2 = _lowest_root(fun, vhi, vhi * extrapolation_limit, shape)
        use = (st == 2) & (st2 != 2)
        vc = np.where(use, vc2, vc)
        status = np.where(use, "extrapolated", status).astype(object)
        extrap = use
    out = {
        "v_c": vc,
        "status": status,
        "extrapolated": extrap,
        "on_edge": st == 1,
        **_onset_mode(vc, vlo, m, c, q1, q2, g),
        "v_long_wave": np.broadcast_to(long_wave_velocity(m, *c, g), shape),
    }
    if track_length is not None:
        hi = vhi * extrapolation_limit if extrapolate else vhi
        out.update(_track_critical_velocity(m, c, shape, track_length, dom, hi, g))
    return out


def _onset_mode(vc, vlo, m, c, q1, q2, g):
    """The onset wavenumber at v_c (k_star), whether it is pinned at the k range's edge, and
    the quadratic's free vertex (k_star_free), NaN where no v_c was found."""
    found = np.isfinite(vc)
    vsafe = np.where(found, vc, vlo)
    _, qs, qv = _F(vsafe, m, c, q1, q2, g)
    with np.errstate(invalid="ignore"):
        k_free = np.where(found & (qv > 0), np.sqrt(np.where(qv > 0, qv, 0.0)), np.nan)
    k_star = np.where(found, np.sqrt(qs), np.nan)
    k_edge = found & ((qs <= q1 * (1 + 1e-12)) | (qs >= q2 * (1 - 1e-12)))
    return {"k_star": k_star, "k_star_on_edge": k_edge, "k_star_free": k_free}


def _track_critical_velocity(m, c, shape, track_length, dom, hi, g):
    """v_c of the track's modes k = 2 pi j / L (searched up to `hi`) and its onset mode."""
    _, kj = track_modes(track_length, dom.wavenumber)
    vlo, vhi = dom.velocity

    def ftrack(v):
        mm = m[..., None] if v.ndim > len(shape) else m
        cc = [x[..., None] if v.ndim > len(shape) else x for x in c]
        return _Ftrack(v, mm, cc, kj, g)[0]

    vt, _ = _lowest_root(ftrack, vlo, hi, shape, n_grid=160)
    vts = np.where(np.isfinite(vt), vt, vlo)
    _, it = _Ftrack(vts, m, c, kj, g)
    return {
        "v_c_track": vt,
        "k_star_track": np.where(np.isfinite(vt), kj[it], np.nan),
        "v_c_track_extrapolated": np.isfinite(vt) & (vt > vhi),
    }


def outside_domain(plow_mass, B0, C0, v0, chi, mu, rho, domain=None, v_min=1e-3, n_grid=400, g=G):
    """Instabilities the model predicts outside the validity domain, for one plow mass.

    Three branches are looked for on a log grid of v from `v_min` to the domain's top velocity:
    ``long_wave`` (sigma > 0 for some k below the domain's k range), ``short_wave`` (above it) and
    ``low_velocity`` (sigma > 0 inside the k range at velocities below the domain's). None of them
    decides v_c; each is reported with the velocities where it is present.

    Parameters
    ----------
    plow_mass : float
        Plow mass. [kg]
    B0, C0, v0, chi, mu, rho : float
        Constants. [kg m-1 s-1], [m2 kg-1], [m s-1], [1], [1], [kg m-2]
    domain : Domain or dict, optional
        Validity domain.
    v_min : float, optional
        Lowest velocity looked at. [m s-1]
    n_grid : int, optional
        Velocities of the grid. [1]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    list of dict
        One per branch present: ``branch``, ``velocity_ranges`` (the [lo, hi] stretches of the grid
        where it is present) and ``velocity_range`` (the lowest of them) [m s-1],
        ``wavenumber_range`` (the k interval searched) [m-1], ``in_velocity_domain`` (bool: present
        at velocities of the domain), ``note``.

    Raises
    ------
    StabilityError
        On invalid constants or domain.
    """
    dom = Domain.from_any(domain)
    (vlo, vhi), (klo, khi) = dom.velocity, dom.wavenumber
    v = np.geomspace(min(v_min, vlo / 10), vhi, int(n_grid))
    sq = _scaled_quadratic(plow_mass, v, B0, C0, v0, chi, mu, rho, g)
    q1, q2 = klo**2, khi**2
    found = []
    # q in (0, q1): the sup includes the k -> 0 limit E(0) (sigma ~ k^2 E(0) > 0 there).
    below = np.maximum(_instability_max(*sq, 0.0, q1)[0], _instability_at(*sq, 0.0))
    above = _instability_max(*sq, q2, np.inf)[0]
    inside = _instability_max(*sq, q1, q2)[0]
    for name, val, mask, krange, what in (
        ("long_wave", below, np.ones_like(v, bool), [0.0, klo], f"k < {klo:g} m-1"),
        ("short_wave", above, np.ones_like(v, bool), [khi, None], f"k > {khi:g} m-1"),
        (
            "low_velocity",
            inside,
            v < vlo,
            [klo, khi],
            f"v < {vlo:g} m/s inside k = {klo:g}-{khi:g} m-1",
        ),
    ):
        hit = (val > 0) & mask
        if hit.any():
            # Contiguous stretches of the grid (a branch may vanish and reappear with v).
            edges = np.flatnonzero(np.diff(np.concatenate([[0], hit.astype(int), [0]])))
            ranges = [[float(v[a]), float(v[b - 1])] for a, b in zip(edges[::2], edges[1::2])]
            txt = ", ".join(f"{a:.3g}-{b:.3g}" for a, b in ranges)
            found.append(
                {
                    "branch": name,
                    "velocity_range": ranges[0],
                    "velocity_ranges": ranges,
                    "wavenumber_range": krange,
                    "in_velocity_domain": bool(np.any(hit & (v >= vlo))),
                    "note": (
                        f"the model gives sigma > 0 for {what} at v = {txt} m/s, "
                        "outside the validity domain (the paper's measured range); not used for v_c"
                    ),
                }
            )
    return found


# --------------------------------------------------------------------------------------------
# jerk equation, power law


def jerk_wavelength(plow_mass, velocity, chi, mu, rho, g=G):
    """Wavelength of the jerk equation (no b, c): lambda = 4 pi / (sqrt(3) K).

    Parameters
    ----------
    plow_mass : array_like
        Plow mass m. [kg]
    velocity : array_like
        Plow velocity v. [m s-1]
    chi, mu, rho : array_like
        Imprint ratio, friction coefficient, 2-D density. [1], [1], [kg m-2]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    numpy.ndarray
        lambda, with K = (mu g rho chi / (m v^2))^(1/3). [m]

    Raises
    ------
    StabilityError
        When an argument is not positive.
    """
    m = _check("plow_mass", plow_mass, strict=True)
    v = _check("velocity", velocity, strict=True)
    K = np.cbrt(
        _check("mu", mu, strict=True)
        * g
        * _check("rho", rho, strict=True)
        * _check("chi", chi, strict=True)
        / (m * v * v)
    )
    return 4 * np.pi / (np.sqrt(3.0) * K)


def _fit_power(m, vc):
    x, y = np.log(m), np.log(vc)
    A = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    dof = max(x.size - 2, 1)
    cov = np.linalg.inv(A.T @ A) * (resid @ resid) / dof
    return coef[1], math.sqrt(cov[1, 1]), math.exp(coef[0])


def power_law(
    plow_masses,
    B0,
    C0,
    v0,
    chi,
    mu,
    rho,
    domain=None,
    include_extrapolated=False,
    samples=None,
    g=G,
):
    """Fit v_c(m) = A m^p over a set of masses.

    Parameters
    ----------
    plow_masses : array_like
        Masses, at least 3 with a v_c. [kg]
    B0, C0, v0, chi, mu, rho : float
        Constants. [kg m-1 s-1], [m2 kg-1], [m s-1], [1], [1], [kg m-2]
    domain : Domain or dict, optional
        Validity domain.
    include_extrapolated : bool, optional
        Fit also masses whose v_c lies beyond the domain's velocities (flagged in the result).
    samples : dict of numpy.ndarray, optional
        Monte-Carlo samples of the constants (keys CONSTANT_NAMES, 1-D arrays); the spread of the
        exponent over them is its propagated uncertainty.
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        ``exponent`` [1], ``exponent_stderr`` [1] (propagated from the constants when `samples`
        are given, combined in quadrature with the fit's), ``exponent_fit_stderr`` [1] (from the
        scatter about a straight line in log-log: curvature, not noise), ``prefactor``
        [m s-1 kg^-p], ``local_exponent`` ([min, max] of d ln v_c / d ln m) [1],
        ``mass_range`` [kg], ``n_masses``, ``masses_excluded`` (with reasons),
        ``includes_extrapolated``; exponent None when fewer than 3 masses have a v_c.

    Raises
    ------
    StabilityError
        On invalid constants.
    """
    m = np.sort(np.atleast_1d(np.asarray(plow_masses, dtype=float)))
    r = critical_velocity(m, B0, C0, v0, chi, mu, rho, domain=domain, extrapolate=True, g=g)
    ok = r["status"] == "inside"
    if include_extrapolated:
        ok = ok | (r["status"] == "extrapolated")
    why = {
        "edge": "unstable already at the domain's lowest velocity (v_c not determined)",
        "extrapolated": "v_c lies above the domain's velocities (extrapolation)",
        "stable": "no instability found",
        "inside": "",
    }
    excluded = [
        {"plow_mass": float(mm), "reason": why[str(s)], "status": str(s)}
        for mm, s, o in zip(m, r["status"], ok)
        if not o
    ]
    out = {
        "mass_range": [float(m[ok].min()), float(m[ok].max())] if ok.any() else None,
        "n_masses": int(ok.sum()),
        "masses_excluded": excluded,
        "includes_extrapolated": bool(
            include_extrapolated and np.any(r["status"] == "extrapolated")
        ),
        "paper_exponent": PAPER_EXPONENT,
        "exponent": None,
        "exponent_stderr": None,
        "exponent_fit_stderr": None,
        "prefactor": None,
        "local_exponent": None,
    }
    if ok.sum() < 3:
        out["reason"] = (
            f"only {int(ok.sum())} mass(es) with a v_c in the domain; a power law needs 3"
        )
        return out
    p, pse, A = _fit_power(m[ok], r["v_c"][ok])
    lm, lv = np.log(m[ok]), np.log(r["v_c"][ok])
    loc = np.diff(lv) / np.diff(lm)
    out.update(
        exponent=float(p),
        exponent_fit_stderr=float(pse),
        prefactor=float(A),
        local_exponent=[float(loc.min()), float(loc.max())],
    )
    total = pse**2
    if samples is not None:
        S = {k: np.asarray(samples[k], float)[:, None] for k in CONSTANT_NAMES}
        rs = critical_velocity(
            m[ok][None, :],
            S["B0"],
            S["C0"],
            S["v0"],
            S["chi"],
            S["mu"],
            S["rho"],
            domain=domain,
            extrapolate=include_extrapolated,
            g=g,
        )
        good = np.all(np.isfinite(rs["v_c"]) & (rs["status"] != "edge"), axis=1)
        if good.sum() >= 3:
            ps = [
                np.polyfit(np.log(m[ok]), np.log(rs["v_c"][i]), 1)[0] for i in np.flatnonzero(good)
            ]
            out["exponent_propagated_stderr"] = float(np.std(ps, ddof=1))
            out["n_samples_used"] = int(good.sum())
            total += out["exponent_propagated_stderr"] ** 2
    out["exponent_stderr"] = float(math.sqrt(total))
    return out


# --------------------------------------------------------------------------------------------
# constants, uncertainty


def parse_constants(constants, g=G):
    """Read a constants.json dict into values, standard errors and a covariance.

    Reads through :class:`washfit.records.results.Constants` (plain numbers count as values without
    error). rho missing but P, mu and chi known gives rho = P / (mu g chi). The correlation
    matrix is the record's ``correlation``. When the correlations involve P (the global fit of H
    determines B0, C0, v0 and P, not rho), the uncertainty is propagated in the parameters
    (B0, C0, v0, P, chi, mu).

    Parameters
    ----------
    constants : dict or washfit.records.results.Constants
        The constants.json content. [-]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        ``values`` (CONSTANT_NAMES -> float, or None), ``stderr`` (same), ``missing``
        (name -> reason), ``notes`` (list of str), ``basis`` (names of the parameters the
        covariance is in), ``basis_values``, ``covariance`` (numpy array or None),
        ``correlated`` (bool: a correlation matrix was found).

    Raises
    ------
    StabilityError
        When `constants` is not a dict.
    """
    if isinstance(constants, dict):
        try:
            constants = Constants.from_json(constants, source="constants")
        except ResultsError as exc:
            raise StabilityError(str(exc)) from None
    elif not isinstance(constants, Constants):
        raise StabilityError(
            f"constants: expected the constants.json dict, got {type(constants).__name__}"
        )
    vals, errs, missing, notes = {}, {}, {}, []
    for name in CONSTANT_NAMES + ("P",):
        vals[name], errs[name] = constants.value(name), constants.stderr(name)
        if vals[name] is None and name != "P":
            entry = constants.estimates.get(name)
            missing[name] = (entry.reason if entry is not None else None) or (
                "absent from the constants" if entry is None else "null"
            )
    if vals["rho"] is None and None not in (vals["P"], vals["mu"], vals["chi"]):
        vals["rho"] = vals["P"] / (vals["mu"] * g * vals["chi"])
        parts = [
            (errs[n] / vals[n]) ** 2 for n in ("P", "mu", "chi") if errs[n] is not None and vals[n]
        ]
        errs["rho"] = abs(vals["rho"]) * math.sqrt(sum(parts)) if parts else None
        notes.append("rho = P / (mu g chi) from the constants P, mu and chi")
        missing.pop("rho", None)
    names, R = constants.basis_correlation()
    use_P = names is not None and "P" in names and vals["P"] is not None
    basis = ("B0", "C0", "v0", "P", "chi", "mu") if use_P else CONSTANT_NAMES
    bvals = [vals[n] for n in basis]
    cov = None
    if not missing and None not in bvals:
        sd = np.array([errs[n] if errs[n] is not None else 0.0 for n in basis])
        Rb = np.eye(len(basis))
        if names is not None:
            for i, a in enumerate(basis):
                for j, b in enumerate(basis):
                    if i != j and a in names and b in names:
                        Rb[i, j] = R[names.index(a), names.index(b)]
        else:
            notes.append(
                "no correlation matrix in the constants: uncertainties propagated as independent"
            )
        cov = Rb * np.outer(sd, sd)
        for n in basis:
            if errs[n] is None:
                notes.append(f"{n} has no stderr: treated as exact")
    return {
        "values": {n: vals[n] for n in CONSTANT_NAMES},
        "stderr": {n: errs[n] for n in CONSTANT_NAMES},
        "missing": missing,
        "notes": notes,
        "basis": basis,
        "basis_values": bvals,
        "covariance": cov,
        "correlated": names is not None,
    }


def _to_constants(basis, x, g=G):
    """Basis parameter vectors (last axis) -> dict of the six constants."""
    d = {n: x[..., i] for i, n in enumerate(basis)}
    if "P" in d:
        d["rho"] = d.pop("P") / (d["mu"] * g * d["chi"])
    return {n: d[n] for n in CONSTANT_NAMES}


def _valid_samples(c):
    ok = np.ones(np.shape(c["B0"]), bool)
    for n in ("chi", "mu", "rho"):
        ok &= c[n] > 0
    for n in ("B0", "C0"):
        ok &= c[n] >= 0
    return ok


def propagate(fun, basis, values, covariance, n_samples=400, seed=0, rel_step=1e-5, g=G):
    """Propagate the constants' covariance through a vectorised function of the constants.

    Parameters
    ----------
    fun : callable
        ``fun(**constants) -> numpy.ndarray``, vectorised: each constant may be an array of shape
        (n,) and the result then has a leading axis n.
    basis : sequence of str
        Names of the parameters `values` and `covariance` refer to (see :func:`parse_constants`).
    values : sequence of float
        Best values of the basis parameters. [their units]
    covariance : array_like
        Their covariance. [their units squared]
    n_samples : int, optional
        Monte-Carlo samples (multivariate normal; unphysical draws, e.g. rho < 0, are dropped). [1]
    seed : int, optional
        Seed of the sampler.
    rel_step : float, optional
        Relative step of the central differences. [1]
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        ``linear`` (1-sigma from the gradient and the covariance), ``sampled`` (standard deviation
        over the samples where fun is finite), ``fraction_finite`` (share of the samples with a
        finite result), ``samples`` (the constants drawn, dict of arrays).

    Raises
    ------
    StabilityError
        When the covariance is not a square matrix of the basis' size.
    """
    x0 = np.asarray(values, dtype=float)
    C = np.asarray(covariance, dtype=float)
    if C.shape != (x0.size, x0.size):
        raise StabilityError(f"covariance: expected {x0.size}x{x0.size}, got {C.shape}")
    h = rel_step * np.where(x0 != 0, np.abs(x0), 1.0)
    X = np.repeat(x0[None, :], 2 * x0.size + 1, axis=0)
    for i in range(x0.size):
        X[1 + 2 * i, i] += h[i]
        X[2 + 2 * i, i] -= h[i]
    f = np.asarray(fun(**_to_constants(basis, X, g)), dtype=float)
    f0 = f[0]
    grad = np.stack([(f[1 + 2 * i] - f[2 + 2 * i]) / (2 * h[i]) for i in range(x0.size)], axis=-1)
    with np.errstate(invalid="ignore"):
        lin = np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", grad, C, grad), 0.0))
    lin = np.where(np.isfinite(f0), lin, np.nan)
    rng = np.random.default_rng(seed)
    # Tiny negative eigenvalues from rounded correlations: clip them, keep the draw well defined.
    w, V = np.linalg.eigh(0.5 * (C + C.T))
    Xs = x0 + (rng.standard_normal((n_samples, x0.size)) * np.sqrt(np.maximum(w, 0.0))) @ V.T
    cs = _to_constants(basis, Xs, g)
    good = _valid_samples(cs)
    cs = {k: v[good] for k, v in cs.items()}
    fs = np.asarray(fun(**cs), dtype=float) if good.any() else np.full((0,) + np.shape(f0), np.nan)
    fin = np.isfinite(fs)
    nfin = fin.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(
            nfin > 0, np.nansum(np.where(fin, fs, 0.0), axis=0) / np.maximum(nfin, 1), np.nan
        )
        var = np.nansum(np.where(fin, (fs - mean) ** 2, 0.0), axis=0) / np.maximum(nfin - 1, 1)
    sampled = np.where(nfin > 1, np.sqrt(var), np.nan)
    return {
        "linear": lin,
        "sampled": sampled,
        "fraction_finite": nfin / max(n_samples, 1),
        "samples": cs,
    }


# --------------------------------------------------------------------------------------------
# the report


_f = finite_or_none


def stability_report(
    constants,
    plow_masses,
    velocities=None,
    domain=None,
    track_length=5.0,
    n_samples=400,
    seed=0,
    g=G,
):
    """The stability predictions of a campaign: the content of ``stability.json``.

    Parameters
    ----------
    constants : dict
        The constants.json content (each constant ``{"value", "stderr", "unit"}`` or null).
    plow_masses : sequence of float
        Plow masses m to predict v_c and k* for. [kg]
    velocities : sequence of float, optional
        Velocities at which to report the fastest mode k*(m, v) for every mass. [m s-1]
    domain : Domain or dict, optional
        Validity domain ({"velocity": [lo, hi], "wavenumber": [lo, hi]}); default 0.2-2 m/s and
        10-125 m-1, as the paper's laws. Pass the campaign's own ranges when known.
    track_length : float, optional
        Track length L for the track's modes k = 2 pi j / L (the rig's 5 m by default). [m]
    n_samples : int, optional
        Monte-Carlo samples for the sampled uncertainties. [1]
    seed : int, optional
        Seed of the sampler (the report is deterministic).
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        ``{"domain": {"velocity", "wavenumber"}, "critical_velocity": [{"plow_mass", "v_c",
        "v_c_stderr", "k_star", "k_star_track", "extrapolated", ...}], "power_law": {"exponent",
        "exponent_stderr", "mass_range", ...}, "fastest_modes": [...], "outside_domain": [...],
        "status", "reason", "constants_used", "notes"}``. When a constant is null, ``status`` is
        "undetermined", ``reason`` names it and every v_c is null.

    Raises
    ------
    StabilityError
        When `constants` is not a dict, a mass is not positive or the domain is invalid.
    """
    dom = Domain.from_any(domain)
    masses = [float(m) for m in np.atleast_1d(np.asarray(plow_masses, dtype=float))]
    for m in masses:
        positive_float(m, "plow_mass", StabilityError)
    vels = (
        []
        if velocities is None
        else [float(v) for v in np.atleast_1d(np.asarray(velocities, float))]
    )
    pc = parse_constants(constants, g)
    rep = {
        "domain": dom.as_dict(),
        "track_length": float(track_length),
        "critical_velocity": [],
        "power_law": {"exponent": None, "exponent_stderr": None, "mass_range": None},
        "fastest_modes": [],
        "outside_domain": [],
        "notes": list(pc["notes"]),
        "constants_used": {
            n: {"value": pc["values"][n], "stderr": pc["stderr"][n], "unit": _UNITS[n]}
            for n in CONSTANT_NAMES
        },
        "status": "ok",
        "reason": "",
    }
    if pc["missing"]:
        return _undetermined_report(rep, pc["missing"], masses, vels)
    c = pc["values"]
    cargs = [c[n] for n in CONSTANT_NAMES]
    M = np.asarray(masses)
    r = critical_velocity(M, *cargs, domain=dom, track_length=track_length, extrapolate=True, g=g)
    unc = None
    if pc["covariance"] is None or not np.any(pc["covariance"] != 0):
        rep["notes"].append(
            "the constants carry no standard errors: v_c_stderr, k_star_stderr and "
            "drift_star_stderr are null"
        )
    else:
        unc = _v_c_uncertainty(M, pc, dom, n_samples, seed, g)
    for i, m in enumerate(masses):
        rep["critical_velocity"].append(_critical_entry(i, m, r, unc, c, dom, g))
    # Instability outside the declared domain: reported, never allowed to decide v_c.
    for i, m in enumerate(masses):
        for e in outside_domain(m, *cargs, domain=dom, g=g):
            e = {"plow_mass": m, **e}
            if e["branch"] == "long_wave":
                e["velocity_below"] = _f(r["v_long_wave"][i])
            rep["outside_domain"].append(e)
    if len(masses) >= 3:
        pl_samples = unc["samples"] if unc is not None else None
        pl = power_law(M, *cargs, domain=dom, include_extrapolated=False, samples=pl_samples, g=g)
        ple = power_law(M, *cargs, domain=dom, include_extrapolated=True, g=g)
        pl["exponent_with_extrapolated"] = ple["exponent"]
        pl["mass_range_with_extrapolated"] = ple["mass_range"]
        rep["power_law"] = pl
    else:
        rep["power_law"]["reason"] = "a power law needs at least 3 plow masses"
    if vels:
        rep["fastest_modes"] = _fastest_mode_entries(
            M, vels, pc, dom, track_length, unc is not None, n_samples, seed, g
        )
    return rep


def _undetermined_report(rep, missing, masses, vels):
    """stability.json when a constant is null: every v_c and k* null, with the reason."""
    why = "; ".join(f"{n}: {r}" for n, r in missing.items())
    rep["status"] = "undetermined"
    rep["reason"] = f"stability needs B0, C0, v0, chi, mu and rho; missing: {why}"
    for m in masses:
        rep["critical_velocity"].append(
            {
                "plow_mass": m,
                "v_c": None,
                "v_c_stderr": None,
                "k_star": None,
                "k_star_track": None,
                "extrapolated": False,
                "status": "undetermined",
                "reason": rep["reason"],
            }
        )
    rep["power_law"]["reason"] = rep["reason"]
    for m in masses:
        for v in vels:
            rep["fastest_modes"].append(
                {"plow_mass": m, "velocity": v, "k_star": None, "reason": rep["reason"]}
            )
    return rep


def _v_c_uncertainty(M, pc, dom, n_samples, seed, g):
    """Linear and sampled spread of v_c and k* at onset per mass (:func:`propagate`)."""

    def fun(**cc):
        sh = np.shape(cc["B0"])
        cc = {k: np.asarray(v)[..., None] for k, v in cc.items()}
        rr = critical_velocity(
            M.reshape((1,) * len(sh) + (-1,)), **cc, domain=dom, extrapolate=True, g=g
        )
        # Samples pinned at the domain's edge carry no information on v_c's spread.
        v = np.where(rr["status"] == "edge", np.nan, rr["v_c"])
        return np.stack([v, rr["k_star"]], axis=-2)

    return propagate(
        fun, pc["basis"], pc["basis_values"], pc["covariance"], n_samples=n_samples, seed=seed, g=g
    )


def _critical_entry(i, m, r, unc, c, dom, g):
    """The critical_velocity entry of mass `m` (index `i` of :func:`critical_velocity`'s arrays)."""
    st = str(r["status"][i])
    e = {
        "plow_mass": m,
        "v_c": _f(r["v_c"][i]),
        "v_c_stderr": None,
        "k_star": _f(r["k_star"][i]),
        "k_star_stderr": None,
        "k_star_track": _f(r["k_star_track"][i]),
        "v_c_track": _f(r["v_c_track"][i]),
        "extrapolated": bool(r["extrapolated"][i]),
        "status": st,
        "on_edge": bool(r["on_edge"][i]),
        "k_star_on_edge": bool(r["k_star_on_edge"][i]),
        "k_star_free": _f(r["k_star_free"][i]),
        "v_long_wave": _f(r["v_long_wave"][i]),
        "jerk_wavelength": None,
    }
    if e["v_c"] is not None:
        e["jerk_wavelength"] = _f(jerk_wavelength(m, e["v_c"], c["chi"], c["mu"], c["rho"], g))
    if unc is not None and st in ("inside", "extrapolated"):
        e["v_c_stderr"] = _f(unc["linear"][0, i])
        # A mode pinned at the k range's edge has no spread: say so rather than print 0.
        e["k_star_stderr"] = None if e["k_star_on_edge"] else _f(unc["linear"][1, i])
        e["v_c_stderr_sampled"] = _f(unc["sampled"][0, i])
        e["k_star_stderr_sampled"] = None if e["k_star_on_edge"] else _f(unc["sampled"][1, i])
        e["fraction_samples_with_v_c"] = _f(unc["fraction_finite"][0, i])
    notes = {
        "inside": "v_c inside the domain",
        "edge": (
            f"already unstable at the domain's lowest velocity {dom.velocity[0]} m/s: "
            f"v_c <= {dom.velocity[0]} m/s, not determined"
        ),
        "extrapolated": (
            f"no instability for v <= {dom.velocity[1]} m/s; the model's v_c lies above the "
            "domain: an extrapolation of the laws"
        ),
        "stable": f"no instability up to {10 * dom.velocity[1]} m/s in k = {dom.wavenumber} m-1",
    }
    e["reason"] = notes[st]
    if e["k_star_on_edge"]:
        e["reason"] += (
            f"; the onset mode is pinned at the k range's edge (free maximum at "
            f"k = {e['k_star_free']:.3g} m-1, outside the domain)"
            if e["k_star_free"]
            else "; the onset mode is pinned at the k range's edge"
        )
    return e


def _drift(k, m, v, c, g):
    """-arg R / k of mode k at (m, v) (:func:`washfit.model.drift.drift_per_lap`), or None. [m]"""
    if not (k is not None and np.isfinite(k) and k > 0 and v > 0):
        return None
    return _f(drift_per_lap(k, m, v, **c, g=g))


def _fastest_mode_entries(M, vels, pc, dom, track_length, with_errors, n_samples, seed, g):
    """The fastest_modes entries: k*(m, v) for every mass and velocity, with their spread."""
    c = pc["values"]
    cargs = [c[n] for n in CONSTANT_NAMES]
    MM, VV = np.meshgrid(M, np.asarray(vels), indexing="ij")
    fm = fastest_mode(MM, VV, *cargs, k_range=dom.wavenumber, track_length=track_length, g=g)
    unc = None
    if with_errors:
        unc = _mode_spread(M, vels, fm["k_star_track"], pc, dom, n_samples, seed, g)
    out = []
    for i, m in enumerate(M.tolist()):
        for jv, v in enumerate(vels):
            e = {
                "plow_mass": m,
                "velocity": v,
                "k_star": _f(fm["k_star"][i, jv]),
                "k_star_stderr": None,
                "sigma_star": _f(fm["sigma_star"][i, jv]),
                # the drift per lap the same model gives the fastest mode (washfit's reading)
                "drift_star": _drift(fm["k_star"][i, jv], m, v, c, g),
                "drift_star_stderr": None,
                "drift_star_track": _drift(fm["k_star_track"][i, jv], m, v, c, g),
                "drift_star_track_stderr": None,
                "k_star_track": _f(fm["k_star_track"][i, jv]),
                "sigma_track": _f(fm["sigma_track"][i, jv]),
                "on_edge": bool(fm["on_edge"][i, jv]),
                "extrapolated": not (dom.velocity[0] <= v <= dom.velocity[1]),
                "jerk_wavelength": _f(jerk_wavelength(m, v, c["chi"], c["mu"], c["rho"], g))
                if v > 0
                else None,
            }
            if unc is not None:
                e.update(_mode_errors(unc, i, jv, e["on_edge"]))
            out.append(e)
    return out


# the rows of _mode_spread's result, and the fastest_modes fields their errors go to
_MODE_ROWS = ("k_star", "drift_star", "drift_star_track")


def _mode_spread(M, vels, k_track, pc, dom, n_samples, seed, g):
    """Linear and sampled spread of k*, of the drift at k* and of the drift at the track's mode.

    One :func:`propagate` for the three (rows of :data:`_MODE_ROWS`, then masses, velocities):
    the drift at k* is taken at each draw's own k*(c), so k*'s dependence on the constants is in
    its error; the track's mode is discrete, so its drift is at the best values' k_star_track.
    """

    def fun(**cc):
        # one velocity at a time: all at once, the (samples x masses x velocities x grid)
        # arrays and their temporaries would grow with the number of velocities
        cc = {k: np.asarray(x)[..., None] for k, x in cc.items()}
        return np.stack(
            [_modes_at(M[None, :], v, k_track[:, j], cc, dom, g) for j, v in enumerate(vels)],
            axis=-1,
        )

    return propagate(
        fun,
        pc["basis"],
        pc["basis_values"],
        pc["covariance"],
        n_samples=n_samples,
        seed=seed,
        rel_step=_ARGMAX_STEP,
        g=g,
    )


# Central-difference step for k*: sigma is flat at its maximum, so k* is found to ~1e-8
# relative only (sqrt of the rounding of sigma); propagate's 1e-5 step would turn that into
# ~1e-3 noise in dk*/dc, 1e-3 leaves ~1e-5 (and a truncation error of ~1e-6).
_ARGMAX_STEP = 1e-3


def _modes_at(m, v, k_track, cc, dom, g):
    """k*, the drift at k* and the drift at `k_track` at velocity v, stacked on axis -2."""
    k = fastest_mode(m, v, **cc, k_range=dom.wavenumber, n_grid=96, g=g)["k_star"]
    if not v > 0:  # no drift without motion (as _drift)
        return np.stack([k, np.full_like(k, np.nan), np.full_like(k, np.nan)], axis=-2)
    d = drift_per_lap(k, m, v, **cc, g=g)
    dt = drift_per_lap(k_track, m, v, **cc, g=g)
    return np.stack(np.broadcast_arrays(k, d, dt), axis=-2)


def _mode_errors(unc, i, jv, on_edge):
    """The _stderr and _stderr_sampled fields of fastest_modes entry (mass i, velocity jv)."""
    e = {}
    for r, name in enumerate(_MODE_ROWS):
        # k* pinned at the range's edge has no meaningful spread, nor has the drift there;
        # the track's mode is one of the discrete 2 pi j / L, wherever k* lies
        pinned = on_edge and name != "drift_star_track"
        e[f"{name}_stderr"] = None if pinned else _f(unc["linear"][r, i, jv])
        e[f"{name}_stderr_sampled"] = None if pinned else _f(unc["sampled"][r, i, jv])
    return e
