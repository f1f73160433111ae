"""Model functions of the lift-force transfer functions: plain numpy, no lmfit.

The paper's linear response of the lift force (docs/physics.md):

- flat bed, imposed height y:   H(ω) = f_l / y       = −b + i (P v / ω − c ω)
- rippled bed, y = 0:           G(ω) = f_l / h_{n−1} =  b + i (c ω − P v / (χ ω))

with P = μ g ρ χ.  Across a campaign the empirical laws b = B0 v and
c = C0 ⟨M⟩ P v / (v + v0)² give the campaign model :func:`H_law`.

Model functions are plain numpy functions (complex output).  The lmfit models
(:mod:`washfit.laws.fitmodels`) fit their *flattened* form (the ``_*_flat`` functions here),
``[real parts, imaginary parts]``, with real per-component weights ``1/stderr``: lmfit 1.3 does not
apply complex weights per component, so washfit never hands it complex data.
"""

from __future__ import annotations

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.errors import FitError

__all__ = [
    "G_law",
    "G_model",
    "H_law",
    "H_law_jacobian",
    "H_model",
    "check_stderr",
    "component_weights",
    "flatten_complex",
    "omega_c_law",
    "wls_H",
]


# ----------------------------------------------------------------------------- numpy functions
@fill_doc
def H_model(omega, b, c, P, v):
    """Transfer function of the lift over the plow height on a flat bed.

    Parameters
    ----------
    %(model_coefficients)s
    v : float or array_like
        Plow velocity. [m s-1]

    Returns
    -------
    numpy.ndarray of complex
        H = −b + i (P v / ω − c ω). [N m-1]
    """
    omega = np.asarray(omega, dtype=float)
    return -b + 1j * (P * v / omega - c * omega)


@fill_doc
def G_model(omega, b, c, P, chi, v):
    """Transfer function of the lift over the previous bed (horizontal trajectory, y = 0).

    Parameters
    ----------
    %(model_coefficients)s
    chi : float or array_like
        Imprint ratio. [1]
    v : float or array_like
        Plow velocity. [m s-1]

    Returns
    -------
    numpy.ndarray of complex
        G = b + i (c ω − P v / (χ ω)). [N m-1]
    """
    omega = np.asarray(omega, dtype=float)
    return b + 1j * (c * omega - P * v / (chi * omega))


def _c_law(velocity, plowed_mass, C0, v0, P):
    return C0 * plowed_mass * P * velocity / (velocity + v0) ** 2


def omega_c_law(velocity, plowed_mass, C0, v0):
    """Crossover angular frequency of the campaign laws, ω_c = (v + v0) / (C0 ⟨M⟩)^{1/2}.

    Parameters
    ----------
    velocity : float or array_like
        Plow velocity. [m s-1]
    plowed_mass : float or array_like
        Mean plowed mass ⟨M⟩. [kg]
    C0 : float
        Constant of the damping law. [m2 kg-1]
    v0 : float
        Velocity offset of the damping law. [m s-1]

    Returns
    -------
    float or numpy.ndarray
        ω_c. [rad s-1]
    """
    return (np.asarray(velocity, dtype=float) + v0) / np.sqrt(
        C0 * np.asarray(plowed_mass, dtype=float)
    )


@fill_doc
def H_law(omega, velocity, plowed_mass, B0, C0, v0, P):
    """H of every run from the campaign laws b = B0 v, c = C0 ⟨M⟩ P v / (v + v0)².

    Parameters
    ----------
    %(law_design)s
    B0 : float
        Slope of b = B0 v. [kg m-1 s-1]
    C0 : float
        Constant of the damping law. [m2 kg-1]
    v0 : float
        Velocity offset of the damping law. [m s-1]
    P : float
        μ g ρ χ. [N m-2]

    Returns
    -------
    numpy.ndarray of complex
        H per run. [N m-1]
    """
    velocity = np.asarray(velocity, dtype=float)
    c = _c_law(velocity, np.asarray(plowed_mass, dtype=float), C0, v0, P)
    return H_model(omega, B0 * velocity, c, P, velocity)


@fill_doc
def G_law(omega, velocity, plowed_mass, chi, B0, C0, v0, P):
    """G of every run from the campaign laws (see :func:`H_law`).

    Parameters
    ----------
    %(law_design)s
    chi : float
        Imprint ratio. [1]
    B0, C0, v0, P : float
        Campaign constants. [kg m-1 s-1], [m2 kg-1], [m s-1], [N m-2]

    Returns
    -------
    numpy.ndarray of complex
        G per run. [N m-1]
    """
    velocity = np.asarray(velocity, dtype=float)
    c = _c_law(velocity, np.asarray(plowed_mass, dtype=float), C0, v0, P)
    return G_model(omega, B0 * velocity, c, P, chi, velocity)


def H_law_jacobian(omega, velocity, plowed_mass, B0, C0, v0, P, is_g=None, chi=1.0):
    """Derivatives of the flattened campaign model with respect to (B0, C0, v0, P).

    Parameters
    ----------
    omega, velocity, plowed_mass : array_like
        Design of each run. [rad s-1], [m s-1], [kg]
    B0, C0, v0, P : float
        Where to evaluate. [kg m-1 s-1], [m2 kg-1], [m s-1], [N m-2]
    is_g : array_like of bool, optional
        Runs that measure G (rippled_horizontal) rather than H; None for all H.
    chi : float
        Imprint ratio used by the G runs. [1]

    Returns
    -------
    numpy.ndarray, shape (2 n, 4)
        Rows: real parts of the n runs, then imaginary parts; columns B0, C0, v0, P.
    """
    w = np.asarray(omega, dtype=float)
    v = np.asarray(velocity, dtype=float)
    m = np.asarray(plowed_mass, dtype=float)
    n = w.size
    s = v + v0
    jac = np.zeros((2 * n, 4))
    jac[:n, 0] = -v
    g = m * v * w / s**2  # c / (C0 P) times ω
    jac[n:, 1] = -P * g
    jac[n:, 2] = 2.0 * C0 * P * g / s
    jac[n:, 3] = v / w - C0 * g
    if is_g is not None:
        # G = b + i(c ω − P v/(χ ω)) is −H with P v/ω divided by χ.
        k = np.asarray(is_g, dtype=bool)
        jac[n:, 3] = np.where(k, v / (chi * w), v / w) - C0 * g
        sign = np.where(k, -1.0, 1.0)
        jac *= np.concatenate([sign, sign])[:, None]
    return jac


# ----------------------------------------------------------------------------- helpers
def flatten_complex(z):
    """Flatten complex values into ``[real parts, imaginary parts]``.

    Parameters
    ----------
    z : array_like of complex
        Values. [any]

    Returns
    -------
    numpy.ndarray of float, shape (2 n,)
    """
    z = np.asarray(z).ravel()
    return np.concatenate([z.real, z.imag]).astype(float)


def check_stderr(stderr, field="stderr"):
    """Return `stderr` as a float array, or raise if an entry is not finite and positive.

    Parameters
    ----------
    stderr : array_like
        Per-component standard errors. [same unit as the data]
    field : str
        Name of the column, for the error message.

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    FitError
        When an entry is zero, negative, NaN or infinite.
    """
    se = np.asarray(stderr, dtype=float).ravel()
    bad = ~(np.isfinite(se) & (se > 0))
    if bad.any():
        raise FitError(
            f"{field}: {bad.sum()} of {se.size} standard errors are not finite and "
            f"positive (first bad value {se[bad][0]!r}); a weighted fit needs them all"
        )
    return se


def component_weights(stderr, field="stderr"):
    """Real weights of a flattened complex residual: ``[1/stderr, 1/stderr]``.

    Parameters
    ----------
    stderr : array_like
        Standard error per component (real and imaginary each). [unit of the data]
    field : str
        Name of the column, for the error message.

    Returns
    -------
    numpy.ndarray, shape (2 n,)

    Raises
    ------
    FitError
        When a standard error is not finite and positive.
    """
    se = check_stderr(stderr, field)
    return np.concatenate([1.0 / se, 1.0 / se])


def wls_H(omega, H, stderr, v, stderr_im=None):
    """Closed-form weighted least squares of H(ω) = −b + i (P v/ω − c ω) for (b, c, P).

    The real part gives b alone; the imaginary part is linear in (P, c).  Columns are scaled
    before solving, so units of any size (1e±6) keep full precision.

    Parameters
    ----------
    omega : array_like
        Excitation angular frequency of each run. [rad s-1]
    H : array_like of complex
        Measured transfer function. [N m-1]
    stderr : array_like
        Per-component standard error of H. [N m-1]
    v : float
        Plow velocity of the group. [m s-1]
    stderr_im : array_like, optional
        Standard error of the imaginary parts when it differs from the real parts' (`stderr`
        then applies to the real parts only; the run-to-run random effects of
        ``washfit.laws.randeff`` add different variances to the two). [N m-1]

    Returns
    -------
    dict
        ``b, c, P`` [kg s-2, kg s-1, N m-2], ``cov`` (3×3 covariance in that order), ``chisqr``,
        ``nfree``, ``redchi`` (NaN when nfree = 0).

    Raises
    ------
    FitError
        With fewer than two distinct frequencies (c and P cannot be separated) or bad stderr.
    """
    w = np.asarray(omega, dtype=float).ravel()
    H = np.asarray(H, dtype=complex).ravel()
    se = check_stderr(stderr, "H_stderr")
    se_im = se if stderr_im is None else check_stderr(stderr_im, "H_stderr")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise FitError("omega: every excitation frequency must be finite and positive")
    if not np.all(np.isfinite(H)):
        raise FitError("H_re/H_im: non-finite transfer function values")
    if np.unique(w).size < 2:
        raise FitError(
            f"omega: {w.size} run(s) at a single frequency {w[0]:.6g} rad/s cannot "
            "separate c from P (H needs at least two distinct frequencies)"
        )
    wt = 1.0 / se**2
    b = -np.sum(wt * H.real) / np.sum(wt)
    var_b = 1.0 / np.sum(wt)
    X = np.column_stack([v / w, -w]) / se_im[:, None]
    y = H.imag / se_im
    scale = np.sqrt(np.sum(X**2, axis=0))
    Xs = X / scale
    sol, _, rank, sv = np.linalg.lstsq(Xs, y, rcond=None)
    if rank < 2 or sv[-1] / sv[0] < 1e-12:
        raise FitError(
            "omega: the frequencies are too close together to separate c from P "
            f"(condition number {sv[0] / max(sv[-1], 1e-300):.3g})"
        )
    covs = np.linalg.inv(Xs.T @ Xs)
    P, c = sol / scale
    cov_pc = covs / np.outer(scale, scale)
    cov = np.zeros((3, 3))
    cov[0, 0] = var_b
    cov[1, 1] = cov_pc[1, 1]
    cov[2, 2] = cov_pc[0, 0]
    cov[1, 2] = cov[2, 1] = cov_pc[0, 1]
    resid = np.concatenate([(H.real + b) / se, y - X @ np.array([P, c])])
    chisqr = float(resid @ resid)
    nfree = 2 * w.size - 3
    redchi = chisqr / nfree if nfree > 0 else float("nan")
    return dict(
        b=float(b), c=float(c), P=float(P), cov=cov, chisqr=chisqr, nfree=nfree, redchi=redchi
    )


# ------------------------------------------------------------ flattened, for washfit.laws.fitmodels
# Private but used by washfit.laws.fitmodels: lmfit records a model function by module and name in
# every saved fit (fits/*.json: "washfit.model.models", "_H_law_flat"), so they stay here, named so.
def _H_flat(omega, b, c, P, v):
    return flatten_complex(H_model(omega, b, c, P, v))


def _G_flat(omega, b, c, P, chi, v):
    return flatten_complex(G_model(omega, b, c, P, chi, v))


def _H_law_flat(omega, velocity, plowed_mass, B0, C0, v0, P, is_g=None, chi=1.0):
    H = H_law(omega, velocity, plowed_mass, B0, C0, v0, P)
    if is_g is not None:
        H = np.where(
            np.asarray(is_g, dtype=bool), G_law(omega, velocity, plowed_mass, chi, B0, C0, v0, P), H
        )
    return flatten_complex(H)
