"""Run-to-run random effects of the lift-force laws: the sand's spread in B0, C0 and P.

Each run sees its own sand (PHYSICS-NOTES.md): its b, c and P are the campaign's times
(1 + u), with u ~ N(0, τ²) per run and constant. A run's H = −b + i (P v/ω − c ω) then scatters
around the laws by more than its own standard error s: to first order in u (the first-order
linearisation of a nonlinear mixed-effects model, Lindstrom & Bates' FO method)

    δ Re H = −b u_B0,        δ Im H = Im H · u_P − c ω · u_C0

(c = C0 ⟨M⟩ P v/(v + v0)² carries both u_C0 and u_P), so the real part of run i gets the extra
variance b_i² τ_B0² and the imaginary part (Im H_i)² τ_P² + (c_i ω_i)² τ_C0², independent of each
other. A G run (G = b + i(c ω − P v/(χ ω))) gets the same with G's own parts. The three relative
variances are estimated by REML over every run of the campaign
(``washfit.stats.meta.variance_components`` with the linearised model's Jacobian as the fixed-effect
design), the constants refitted with weights 1/(s² + extra), and that repeated until τ² settles. The
constants' covariance is then (Jᵀ V⁻¹ J)⁻¹: the sand's spread is in it, so no Birge scale is applied
on top. With τ² = 0 every step reduces to the fixed-effect weighted fit.

A run's s is estimated by the lock-in from ν noise degrees of freedom (runs.csv's
``H_stderr_dof``, 2 per DFT bin of the residual density): given ν, its variance enters every step
(REML's τ² included) as s² ν/(ν − 2), the variance of the t_ν error it implies
(``washfit.stats.meta``'s module docstring: Welch 1951; Böhning et al. 2002). Taking s as exact
would make E[Σ r²/s²] ≈ n ν/(ν − 2), 5 % high at ν = 40, and REML would read the excess as a
spread of sand-free runs; what is left with the correction is REML's second-order excess (its
score weighs r² by 1/v², and E[1/s⁴] > E[1/s²]²), measured in tests/stats/test_meta_dof.py.

The spread of B0 is τ_B0 B0 (the sand's run-to-run standard deviation of B0), of C0 τ_C0 C0, of P
τ_P P. χ and μ are measured run by run, so their spread is the τ of a random-effects pool of the
runs' values (:func:`pool_runs`). This module is plain numpy (and ``washfit.stats.meta``).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.errors import FitError
from washfit.model.models import H_law_jacobian
from washfit.stats import distributions, meta

__all__ = [
    "RUN_EFFECTS",
    "effect_coefficients",
    "global_random_effects",
    "phase_check",
    "pool_runs",
    "relative_spread",
    "shared_run_covariance",
]

#: The run-to-run random effects of the H model (relative), in the columns' order.
RUN_EFFECTS = ("B0", "C0", "P")
_NAMES = ("B0", "C0", "v0", "P")
_MAX_ROUNDS = 12


def _model(omega, v, M, B0, C0, v0, P, is_g, chi):
    """Flattened model [Re; Im] of H (or G for the `is_g` runs), and c ω per run."""
    c = C0 * M * P * v / (v + v0) ** 2
    re = -B0 * v
    im = P * v / omega - c * omega
    if is_g is not None and np.any(is_g):
        re = np.where(is_g, B0 * v, re)
        im = np.where(is_g, c * omega - P * v / (chi * omega), im)
    return np.concatenate([re, im]), c * omega


def effect_coefficients(omega, velocity, plowed_mass, B0, C0, v0, P, is_g=None, chi=1.0):
    """Extra variance of each flattened H (or G) component per unit relative variance of B0, C0, P.

    Parameters
    ----------
    omega, velocity, plowed_mass : array_like, shape (n,)
        Design of each run. [rad s-1], [m s-1], [kg]
    B0, C0, v0, P : float
        Where to linearise. [kg m-1 s-1], [m2 kg-1], [m s-1], [N m-2]
    is_g : array_like of bool, optional
        G runs (rippled_horizontal).
    chi : float
        Imprint ratio of the G runs. [1]

    Returns
    -------
    numpy.ndarray, shape (2 n, 3)
        Rows: real parts, then imaginary parts; columns τ_B0², τ_C0², τ_P² (RUN_EFFECTS). [N2 m-2]
    """
    w, v, M = (np.asarray(a, dtype=float) for a in (omega, velocity, plowed_mass))
    g = None if is_g is None else np.asarray(is_g, dtype=bool)
    f, cw = _model(w, v, M, B0, C0, v0, P, g, chi)
    n = w.size
    A = np.zeros((2 * n, 3))
    A[:n, 0] = f[:n] ** 2
    A[n:, 1] = cw**2
    A[n:, 2] = f[n:] ** 2
    return A


def _gauss_newton(w, v, M, y, var, theta, vary, is_g, chi, n_iter=30):
    """Weighted Gauss–Newton of the flattened laws from `theta`; returns θ, Jacobian, residual."""
    theta = dict(theta)
    cols = [i for i, k in enumerate(_NAMES) if k in vary]
    wt = 1 / var
    for _ in range(n_iter):
        f, _ = _model(w, v, M, *(theta[k] for k in _NAMES), is_g, chi)
        r = y - f
        J = H_law_jacobian(w, v, M, *(theta[k] for k in _NAMES), is_g=is_g, chi=chi)[:, cols]
        sc = np.sqrt(np.sum(wt[:, None] * J**2, axis=0))
        if not np.all(sc > 0):
            raise FitError("run-to-run effects: a constant does not enter the model at these runs")
        Jw = (J / sc) * np.sqrt(wt)[:, None]
        sol, _, rank, sv = np.linalg.lstsq(Jw, r * np.sqrt(wt), rcond=None)
        if rank < len(cols) or sv[-1] < 1e-10 * sv[0]:
            raise FitError(
                "run-to-run effects: collinear design (the runs do not separate the constants)"
            )
        step = sol / sc
        for i, k in enumerate(vary):
            theta[k] += step[i]
        if np.all(np.abs(step) <= 1e-10 * np.maximum(np.abs([theta[k] for k in vary]), 1e-300)):
            break
    f, _ = _model(w, v, M, *(theta[k] for k in _NAMES), is_g, chi)
    J = H_law_jacobian(w, v, M, *(theta[k] for k in _NAMES), is_g=is_g, chi=chi)[:, cols]
    return theta, J, y - f


def global_random_effects(
    omega, velocity, plowed_mass, H, stderr, start, vary=_NAMES, is_g=None, chi=1.0, dof=None
):
    """The global fit with per-run random effects on B0, C0 and P (module docstring).

    Parameters
    ----------
    omega, velocity, plowed_mass : array_like, shape (n,)
        Design of each run. [rad s-1], [m s-1], [kg]
    H : array_like of complex, shape (n,)
        Measured H (G for the `is_g` runs). [N m-1]
    stderr : array_like, shape (n,)
        Per-component standard error of each run. [N m-1]
    start : dict
        B0, C0, v0, P of the fixed-effect fit (where the iteration starts). [SI]
    vary : sequence of str
        The constants fitted (v0 is held when the design has a single velocity).
    is_g : array_like of bool, optional
        G runs.
    chi : float
        Imprint ratio of the G runs. [1]
    dof : array_like, shape (n,), optional
        Noise degrees of freedom of each run's `stderr` (module docstring); None, NaN or inf:
        taken as exact. [1]

    Returns
    -------
    dict
        ``values`` (B0, C0, v0, P), ``covar`` (of `vary`, in that order), ``names``, ``gain``
        (dθ/dy, p × 2n: how each run's Re and Im move the constants), ``model_im`` (Im of the
        model per run), ``tau2`` {B0, C0, P} relative variances [1] and ``tau2_covar`` (3×3, NaN
        rows at 0), ``chisqr`` (of the final weights), ``nfree``, and ``heterogeneity``: Cochran's Q
        (the fixed-effect χ² at `start`), its degrees of freedom and p-value, and the Q-based I²
        (``I2_Q``).

    Raises
    ------
    FitError
        When the Fisher information is singular.
    """
    w, v, M = (np.asarray(a, dtype=float) for a in (omega, velocity, plowed_mass))
    Hc = np.asarray(H, dtype=complex)
    y = np.concatenate([Hc.real, Hc.imag])
    s = np.asarray(stderr, dtype=float)
    # the within-run variances as used in every step: s² ν/(ν − 2) when s is estimated from ν dof
    se = np.tile(s * np.sqrt(meta.dof_factor(dof, s.size)), 2)
    g = None if is_g is None else np.asarray(is_g, dtype=bool)
    vary = [k for k in _NAMES if k in vary]
    theta, J, r = _gauss_newton(w, v, M, y, se**2, start, vary, g, chi, n_iter=3)
    Q = float(np.sum(r**2 / se**2))
    df = y.size - len(vary)
    tau2 = np.zeros(3)
    for _ in range(_MAX_ROUNDS):
        A = effect_coefficients(w, v, M, *(theta[k] for k in _NAMES), is_g=g, chi=chi)
        new, tcov = meta.variance_components(r, se, X=J, A=A, start=tau2)
        var = se**2 + A @ new
        theta, J, r = _gauss_newton(w, v, M, y, var, theta, vary, g, chi)
        done = np.all(np.abs(new - tau2) <= 1e-6 * np.maximum(new, 1e-8))
        tau2 = new
        if done:
            break
    A = effect_coefficients(w, v, M, *(theta[k] for k in _NAMES), is_g=g, chi=chi)
    var = se**2 + A @ tau2
    try:
        cov = np.linalg.inv(J.T @ (J / var[:, None]))
    except np.linalg.LinAlgError:
        raise FitError(
            "global fit: singular Fisher information with the run-to-run effects"
        ) from None
    f, _ = _model(w, v, M, *(theta[k] for k in _NAMES), g, chi)
    return {
        "values": theta,
        "covar": cov,
        "names": vary,
        # how each run's components move the constants: d theta / d y (p x 2n)
        "gain": cov @ (J.T / var),
        "model_im": f[w.size :],
        "tau2": dict(zip(RUN_EFFECTS, tau2.tolist())),
        "tau2_covar": tcov,
        "chisqr": float(np.sum(r**2 / var)),
        "nfree": int(df),
        "heterogeneity": {
            "Q": Q,
            "df": int(df),
            "p_value": distributions.chi2_sf(Q, df) if df > 0 else None,
            "I2_Q": max(0.0, (Q - df) / Q) if Q > 0 else 0.0,
            "model": "per-run relative random effects on B0, C0, P (FO "
            "linearisation), tau2 by REML",
            "within_dof": meta.median_dof(dof),
        },
    }


def shared_run_covariance(gain, model_im, h_ids, pooled, value, tau2):
    """Covariance of the global fit's constants with a per-run mean (χ or μ) through the sand.

    A run's sand moves its χ (or μ) and its P = μ g ρ χ together: δP_i / P = δχ_i / χ + ..., so
    Im H_i moves by Im H_i δχ_i / χ. Over the runs that enter both the global fit and the pool,
    cov(θ̂_j, χ̂) = Σ_i gain_j,Im(i) · Im H_i · h_i · τ_χ² / χ, with h_i the run's weight in χ̂.

    Parameters
    ----------
    gain : numpy.ndarray, shape (p, 2 n)
        dθ/dy of the global fit (:func:`global_random_effects`).
    model_im : numpy.ndarray, shape (n,)
        Im of the model per H run. [N m-1]
    h_ids : sequence, shape (n,)
        run_id of each H run (the global fit's order).
    pooled : dict
        {run_id: weight h_i} of the per-run mean (weights summing to 1). [1]
    value : float
        The pooled mean (χ or μ). [1]
    tau2 : float
        Its between-run variance τ². [1]

    Returns
    -------
    numpy.ndarray, shape (p,)
        cov(θ̂_j, mean). [unit of θ_j]
    """
    n = len(h_ids)
    h = np.array([pooled.get(r, 0.0) for r in h_ids])
    if not (tau2 > 0 and value and np.any(h)):
        return np.zeros(gain.shape[0])
    return gain[:, n : 2 * n] @ (np.asarray(model_im, float)[:n] * h) * tau2 / value


def relative_spread(value, value_stderr, tau2, tau2_var):
    """Spread τ |θ| of a constant from its relative variance τ², with a delta-method stderr.

    Parameters
    ----------
    value, value_stderr : float
        The constant and its standard error. [unit]
    tau2 : float
        Relative between-run variance. [1]
    tau2_var : float
        Variance of the τ² estimate (NaN at τ² = 0). [1]

    Returns
    -------
    (float, float or None)
        Spread [unit] and its stderr [unit] (None at τ² = 0).
    """
    tau = math.sqrt(max(tau2, 0.0))
    if tau == 0 or not np.isfinite(tau2_var):
        return 0.0 if tau == 0 else tau * abs(value), None
    se_tau = math.sqrt(tau2_var) / (2 * tau)
    return tau * abs(value), math.hypot(se_tau * value, tau * (value_stderr or 0.0))


def pool_runs(x, stderr, method="reml", dof=None):
    """Random-effects mean of per-run values (χ, μ, a phase): estimate, stderr, spread, test.

    Parameters
    ----------
    x : array_like
        Per-run values. [unit]
    stderr : array_like
        Their standard errors. [unit]
    method : {"reml", "pm", "dl", "fixed"}
        τ² estimator (``washfit.stats.meta.pool``).
    dof : array_like, optional
        Noise degrees of freedom of each stderr (``washfit.stats.meta.pool``); None: exact. [1]

    Returns
    -------
    dict
        ``value``, ``stderr`` (a plain standard error), ``stderr_df`` (its Student-t degrees of
        freedom, None when normal: ``washfit.stats.meta.Pooled.stderr_df``), ``spread``,
        ``spread_stderr`` (None at 0), ``weights`` (each run's weight in the mean, summing to 1),
        ``spread_interval_68`` (Q-profile), ``heterogeneity`` (Q, df, p_value, I2_Q, I2_tau2,
        tau2, ...), ``n_runs``.

    Raises
    ------
    ValueError
        On non-finite values or non-positive stderr (``washfit.stats.meta``).
    """
    p = meta.pool(x, stderr, method=method, dof=dof)
    s = np.asarray(stderr, float)
    w = 1 / (s**2 * meta.dof_factor(dof, s.size) + p.tau2)
    return {
        "value": float(p.estimate[0]),
        "stderr": float(p.stderr[0]),
        "stderr_df": p.stderr_df,
        "spread": p.tau,
        "weights": w / w.sum(),
        "spread_stderr": None if p.tau2 == 0 else p.tau_stderr,
        "spread_interval_68": list(p.tau_interval),
        "heterogeneity": p.heterogeneity(),
        "n_runs": p.k,
    }


def phase_check(phase, stderr, alpha=0.01, dof=None):
    """The paper's "no phase lag" of the imprint (h_n = χ y, χ real), at campaign level.

    A telemeter offset or sign error gives every run the same phase: |χ| alone would hide it.

    Parameters
    ----------
    phase : array_like
        Per-run arg χ. [rad]
    stderr : array_like
        Its standard error. [rad]
    alpha : float
        Significance level of the flag. [1]
    dof : array_like, optional
        Noise degrees of freedom of each stderr (:func:`pool_runs`); None: exact. [1]

    Returns
    -------
    dict
        ``mean`` [rad], ``stderr`` [rad] (random-effects pool), ``df`` (its t degrees of freedom,
        None: normal), ``z``, ``p_value`` (two-sided, from t_df or the normal), ``spread``
        [rad], ``consistent_with_zero`` and ``flag`` ("" or "chi_phase_not_zero"), ``n_runs``;
        or ``mean`` None with a reason.
    """
    ph = np.asarray(phase, dtype=float)
    se = np.asarray(stderr, dtype=float)
    nu = None if dof is None else np.broadcast_to(np.asarray(dof, dtype=float), ph.shape)
    ok = np.isfinite(ph) & np.isfinite(se) & (se > 0)
    if ok.sum() < 2:
        return {
            "mean": None,
            "stderr": None,
            "reason": f"{int(ok.sum())} run(s) with a finite chi_phase and chi_phase_stderr: "
            "the phase of chi cannot be checked",
        }
    # a sign error puts the phases near ±π: wrap about their circular mean, not about 0
    ref = math.atan2(np.sum(np.sin(ph[ok]) / se[ok] ** 2), np.sum(np.cos(ph[ok]) / se[ok] ** 2))
    d = np.angle(np.exp(1j * (ph[ok] - ref))) + ref
    r = pool_runs(d, se[ok], dof=None if nu is None else nu[ok])
    z = r["value"] / r["stderr"]
    p = distributions.two_sided_p(z, r["stderr_df"])
    return {
        "mean": r["value"],
        "stderr": r["stderr"],
        "df": r["stderr_df"],
        "unit": "rad",
        "z": z,
        "p_value": p,
        "spread": r["spread"],
        "consistent_with_zero": bool(p >= alpha),
        "flag": "" if p >= alpha else "chi_phase_not_zero",
        "n_runs": r["n_runs"],
        "method": "random-effects mean of the imposed_flat runs' arg chi; flagged when "
        f"p < {alpha:g} against 0 (the paper: no phase lag)",
    }
