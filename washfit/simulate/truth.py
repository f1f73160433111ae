"""The physics truth of a simulated run: the paper's linear model, evaluated exactly.

Everything here is a pure function of numbers or numpy arrays. These are *truth* values written
to ``truth.json`` next to the simulated runs; the analysis modules (``washfit.model.stability``, the
fits) compute their own estimates independently and are checked against these.

The model (docs/physics.md): P = mu g rho chi, b = B0 v,
c = C0 <M> P v / (v + v0)^2, H = -b + i (P v / omega - c omega),
G = b + i (c omega - mu g rho v / omega), and the free plow
m y''' + c y'' + b y' + chi mu g rho v y = mu g rho v h + b h' + c h'' (+ f'),
whose lap-to-lap gain for a mode e^{ikx} gives the paper's sigma(k) (eq. growth).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.glossary import G as GRAVITY

# Deliberately no import of washfit.model.models (H, G, the laws) or washfit.model.stability (sigma,
# track modes): these functions are the truth the analysis is tested against, so they are written
# again, from the equations, on their own (if they called the analysis code, a bug there would be in
# the truth too and every test comparing the two would pass).

__all__ = [
    "PAPER_CONSTANTS",
    "Constants",
    "free_plow_polynomials",
    "lift_coefficients",
    "omega_c",
    "sigma_delay",
    "sigma_paper",
    "track_modes",
    "transfer_G",
    "transfer_H",
]


@dataclass(frozen=True)
class Constants:
    """The constants of the paper's model (truth of a simulated campaign).

    Attributes
    ----------
    mu : float
        Effective friction coefficient. [1]
    chi : float
        Imprint ratio. [1]
    B0 : float
        Slope of b = B0 v. [kg m-1 s-1]
    C0 : float
        Constant of the damping law. [m2 kg-1]
    v0 : float
        Velocity offset of omega_c. [m s-1]
    rho : float
        2-D density of the sand. [kg m-2]
    g : float
        Gravity. [m s-2]
    """

    mu: float = 0.56
    chi: float = 0.9
    B0: float = 560.0
    C0: float = 0.087
    v0: float = 0.10
    rho: float = 180.0
    g: float = GRAVITY

    @property
    def P(self):
        """P = mu g rho chi. [N m-2]"""
        return self.mu * self.g * self.rho * self.chi

    def as_dict(self):
        """Constants as a plain dict, plus P."""
        d = asdict(self)
        d["P"] = self.P
        return d


#: The paper's values (rho from its jerk-equation example).
PAPER_CONSTANTS = Constants()


@fill_doc
def lift_coefficients(velocity, plowed_mass, const=PAPER_CONSTANTS):
    """The lift-force coefficients b, c and P of a (<M>, v) group.

    Parameters
    ----------
    velocity : float or array_like
        Plow velocity v. [m s-1]
    plowed_mass : float or array_like
        Mean plowed mass <M>. [kg]
    %(const)s

    Returns
    -------
    b : float or ndarray
        Restoring coefficient B0 v. [kg s-2]
    c : float or ndarray
        Damping coefficient C0 <M> P v / (v + v0)^2. [kg s-1]
    P : float
        mu g rho chi. [N m-2]
    """
    v = np.asarray(velocity, dtype=float)
    M = np.asarray(plowed_mass, dtype=float)
    b = const.B0 * v
    c = const.C0 * M * const.P * v / (v + const.v0) ** 2
    return b, c, const.P


@fill_doc
def omega_c(velocity, plowed_mass, const=PAPER_CONSTANTS):
    """Crossover angular frequency (v + v0) / sqrt(C0 <M>). [rad s-1]

    Parameters
    ----------
    velocity : float or array_like
        Plow velocity. [m s-1]
    plowed_mass : float or array_like
        Mean plowed mass. [kg]
    %(const)s

    Returns
    -------
    float or ndarray
        omega_c. [rad s-1]
    """
    return (np.asarray(velocity, float) + const.v0) / np.sqrt(
        const.C0 * np.asarray(plowed_mass, float)
    )


@fill_doc
def transfer_H(omega, velocity, plowed_mass, const=PAPER_CONSTANTS):
    """H = f_l / y = -b + i (P v / omega - c omega) on a flat bed (eq_H).

    Parameters
    ----------
    %(transfer_params)s

    Returns
    -------
    H : complex or ndarray
        f_l / y. [N m-1]
    """
    w = np.asarray(omega, dtype=float)
    b, c, P = lift_coefficients(velocity, plowed_mass, const)
    return -b + 1j * (P * velocity / w - c * w)


@fill_doc
def transfer_G(omega, velocity, plowed_mass, const=PAPER_CONSTANTS):
    """G = f_l / h_{n-1} = b + i (c omega - mu g rho v / omega) with y = 0 (eq_lift_2).

    Parameters
    ----------
    %(transfer_params)s

    Returns
    -------
    G : complex or ndarray
        f_l / h_{n-1}. [N m-1]
    """
    w = np.asarray(omega, dtype=float)
    b, c, _ = lift_coefficients(velocity, plowed_mass, const)
    return b + 1j * (c * w - const.mu * const.g * const.rho * velocity / w)


@fill_doc
def free_plow_polynomials(plow_mass, velocity, const=PAPER_CONSTANTS):
    """Numerator and denominator (in s) of the free plow's response y / h_{n-1}.

    From m y'' = mu g dM + b (h - y) + c (h' - y'), dM' = rho v (h - chi y), differentiated once:
    (m s^3 + c s^2 + b s + chi Q) Y = (c s^2 + b s + Q) H + s F, with Q = mu g rho v and <M> = m/mu.

    Parameters
    ----------
    plow_mass : float
        Free plow mass m. [kg]
    velocity : float
        Plow velocity. [m s-1]
    %(const)s

    Returns
    -------
    num_h : ndarray
        Numerator of y/h, highest power first. [N m-1 ...]
    num_f : ndarray
        Numerator of y/f (an extra vertical force f on the plow). [...]
    den : ndarray
        Common denominator, highest power first. [...]
    """
    m = float(plow_mass)
    b, c, _ = lift_coefficients(velocity, m / const.mu, const)
    Q = const.mu * const.g * const.rho * velocity
    num_h = np.array([c, b, Q], dtype=float)
    num_f = np.array([1.0, 0.0], dtype=float)
    den = np.array([m, c, b, const.chi * Q], dtype=float)
    return num_h, num_f, den


@fill_doc
def sigma_paper(k, plow_mass, velocity, const=PAPER_CONSTANTS):
    """Growth rate per passage sigma(k), the paper's eq. growth, evaluated as ln|chi Y/H|.

    Written as ln|chi N(i v k)| - ln|D(i v k)| with complex polynomials: the same number as
    eq. growth (identical algebra), without forming k^6. At k -> 0 both terms tend to ln(chi Q);
    this truth function is meant for k >= 1 m-1 (``washfit.model.stability`` owns the
    cancellation-free version).

    Parameters
    ----------
    k : float or array_like
        Wavenumber. [m-1]
    plow_mass : float
        Plow mass m. [kg]
    velocity : float
        Plow velocity. [m s-1]
    %(const)s

    Returns
    -------
    float or ndarray
        sigma. [1]
    """
    s = 1j * velocity * np.asarray(k, dtype=float)
    num, _, den = free_plow_polynomials(plow_mass, velocity, const)
    return (
        np.log(const.chi) + np.log(np.abs(np.polyval(num, s))) - np.log(np.abs(np.polyval(den, s)))
    )


@fill_doc
def sigma_delay(k, plow_mass, velocity, track_length, const=PAPER_CONSTANTS):
    """Exact per-lap growth of the lap-to-lap delay system for the track mode k = 2 pi j / L.

    The free plow on a periodic track is the delay system y(t) = chi F[y](t - T), T = L / v. Its
    modes e^{st} solve chi F(s) e^{-sT} = 1; the one next to i v k grows by e^{Re(s) T} per lap.
    eq. growth is its first-order approximation (F taken at i v k instead of at s); the two
    differ by O(|s - i v k| |F'/F|), a few 1e-4 per lap at the paper's constants.

    Parameters
    ----------
    k : float
        Track wavenumber 2 pi j / L. [m-1]
    plow_mass : float
        Plow mass. [kg]
    velocity : float
        Plow velocity. [m s-1]
    track_length : float
        Track length L. [m]
    %(const)s

    Returns
    -------
    sigma : float
        Re(s) T, growth per lap. [1]
    drift : float
        Im(s) T - 2 pi j: the mode's phase advance per lap. [rad]
    """
    T = track_length / velocity
    num, _, den = free_plow_polynomials(plow_mass, velocity, const)
    dnum, dden = np.polyder(num), np.polyder(den)
    w = velocity * k
    j2pi = w * T  # = 2 pi j on a track mode
    s = 1j * w + np.log(const.chi * np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) / T
    for _ in range(50):
        lnF = np.log(const.chi * np.polyval(num, s) / np.polyval(den, s))
        # the branch of the log is fixed by continuity from s = i w, where arg F is small
        gval = lnF - s * T + 1j * j2pi
        dg = np.polyval(dnum, s) / np.polyval(num, s) - np.polyval(dden, s) / np.polyval(den, s) - T
        step = gval / dg
        s = s - step
        if abs(step) < 1e-15 * max(1.0, abs(s)):
            break
    return float(s.real * T), float(s.imag * T - j2pi)


def track_modes(track_length, k_min=1.0, k_max=125.0):
    """Wavenumbers 2 pi j / L that fit the track, within [k_min, k_max]. [m-1]

    Parameters
    ----------
    track_length : float
        Track length. [m]
    k_min, k_max : float
        Range. [m-1]

    Returns
    -------
    ndarray
    """
    j = np.arange(
        max(1, int(np.ceil(k_min * track_length / (2 * np.pi)))),
        int(np.floor(k_max * track_length / (2 * np.pi))) + 1,
    )
    return 2 * np.pi * j / track_length
