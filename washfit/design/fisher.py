"""Fisher information and Cramér–Rao bounds of the campaign model, and the accuracy study.

The global model (:func:`washfit.model.models.H_law`) with per-component Gaussian errors σ_i has the
Fisher information F = Jᵀ J of the weighted Jacobian J_ij = ∂H_ij/∂θ_j / σ_i, θ = (B0, C0, v0, P);
its inverse bounds the covariance of any unbiased estimator.  χ and μ are weighted means of
independent runs (bound 1/sqrt(Σ 1/σ²)); ρ = P/(μ g χ) follows by the delta method.

:func:`synthetic_runs` makes a runs table (docs/contract.md columns) from a known truth and a design
like the paper's, and :func:`accuracy_study` fits many of them with both tiers and compares each
constant's RMS error with its bound.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from washfit.core.errors import FitError
from washfit.core.glossary import G as GRAVITY
from washfit.model.models import G_law, H_law, H_law_jacobian, omega_c_law
from washfit.records import schema

__all__ = [
    "PAPER_TRUTH",
    "accuracy_study",
    "crb",
    "fisher_information",
    "paper_design",
    "summarize_accuracy",
    "synthetic_runs",
    "truth_P",
]

#: The paper's constants (docs/physics.md).
#: [B0 kg m-1 s-1, C0 m2 kg-1, v0 m s-1, mu 1, chi 1, rho kg m-2]
PAPER_TRUTH = {"B0": 560.0, "C0": 0.087, "v0": 0.10, "mu": 0.56, "chi": 0.9, "rho": 180.0}


def truth_P(truth):
    """P = μ g ρ χ of a truth dict. [N m-2]"""
    return truth["mu"] * GRAVITY * truth["rho"] * truth["chi"]


def paper_design(
    velocities=(0.2, 0.3, 0.5, 0.8, 1.2),
    mass_at_velocities=0.58,
    masses=(0.3, 0.58, 1.0, 1.5),
    velocity_at_masses=0.5,
    n_omega=6,
    span=3.0,
    truth=None,
    g_group=(1.0, 1.5),
    g_n_omega=6,
):
    """A design like the paper's: several v at one ⟨M⟩, several ⟨M⟩ at one v.

    Parameters
    ----------
    velocities : sequence of float
        Velocities of the first arm. [m s-1]
    mass_at_velocities : float
        ⟨M⟩ of the first arm. [kg]
    masses : sequence of float
        Masses of the second arm. [kg]
    velocity_at_masses : float
        Velocity of the second arm. [m s-1]
    n_omega : int
        Frequencies per group, log-spaced over ω_c/span .. span ω_c. [1]
    span : float
        Frequency span factor. [1]
    truth : dict, optional
        Constants used for ω_c (default :data:`PAPER_TRUTH`).
    g_group : (float, float) or None
        (⟨M⟩ [kg], v [m s-1]) of the rippled_horizontal runs (Fig. 7), None for none.
    g_n_omega : int
        Frequencies of the G group. [1]

    Returns
    -------
    pandas.DataFrame
        Columns scene, plowed_mass [kg], velocity [m s-1], omega [rad s-1].
    """
    t = truth or PAPER_TRUTH
    pairs = [(mass_at_velocities, v) for v in velocities]
    pairs += [(m, velocity_at_masses) for m in masses if (m, velocity_at_masses) not in pairs]
    rows = []
    for M, v in pairs:
        wc = omega_c_law(v, M, t["C0"], t["v0"])
        for w in np.geomspace(wc / span, wc * span, n_omega):
            rows.append(("imposed_flat", M, v, w))
    if g_group is not None:
        M, v = g_group
        wc = omega_c_law(v, M, t["C0"], t["v0"])
        for w in np.geomspace(wc / span, wc * span, g_n_omega):
            rows.append(("rippled_horizontal", M, v, w))
    return pd.DataFrame(rows, columns=["scene", "plowed_mass", "velocity", "omega"])


def synthetic_runs(
    truth=None, design=None, rel_noise=0.15, chi_stderr=0.02, mu_rel=0.02, seed=None
):
    """A runs table from known truth with Gaussian complex noise at the paper's level.

    Per run the per-component standard error is ``rel_noise |H_true|`` (15 % of |H| is a 15 %
    scatter of |H| and 0.15 rad ≈ 5 % of arg H ≈ π, the paper's figures), and the reported
    stderr equals it.

    Parameters
    ----------
    truth : dict, optional
        B0, C0, v0, mu, chi, rho (default :data:`PAPER_TRUTH`).
    design : pandas.DataFrame, optional
        From :func:`paper_design` (the default).
    rel_noise : float
        Per-component stderr over |H| (and |G|). [1]
    chi_stderr : float
        Per-run stderr of χ. [1]
    mu_rel : float
        Per-run relative stderr of μ (from the mean lift). [1]
    seed : int or numpy.random.Generator, optional
        Random source.

    Returns
    -------
    pandas.DataFrame
        runs.csv columns (run_id, scene, status, velocity, plowed_mass, wavenumber, omega, H_re,
        H_im, H_stderr, G_re, G_im, G_stderr, chi, chi_stderr, mean_lift, mu, mu_stderr).
    """
    t = dict(PAPER_TRUTH if truth is None else truth)
    d = paper_design(truth=t) if design is None else design
    rng = np.random.default_rng(seed)
    P = truth_P(t)
    n = len(d)
    w, v, M = (d[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    scene = d["scene"].to_numpy() if "scene" in d else np.full(n, "imposed_flat")
    isH = np.isin(scene, schema.scenes_yielding("H"))
    Ht = H_law(w, v, M, t["B0"], t["C0"], t["v0"], P)
    Gt = G_law(w, v, M, t["chi"], t["B0"], t["C0"], t["v0"], P)
    X = np.where(isH, Ht, Gt)
    se = rel_noise * np.abs(X)
    Xm = X + se * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    chi = t["chi"] + chi_stderr * rng.standard_normal(n)
    mu = t["mu"] * (1 + mu_rel * rng.standard_normal(n))
    nan = np.full(n, np.nan)
    return pd.DataFrame(
        {
            "run_id": [f"syn{i:04d}" for i in range(n)],
            "scene": scene,
            "status": "ok",
            "reason": "",
            "flags": "",
            "velocity": v,
            "plowed_mass": M,
            "plow_mass": nan,
            "wavenumber": w / v,
            "omega": w,
            "H_re": np.where(isH, Xm.real, np.nan),
            "H_im": np.where(isH, Xm.imag, np.nan),
            "H_stderr": np.where(isH, se, np.nan),
            "G_re": np.where(~isH, Xm.real, np.nan),
            "G_im": np.where(~isH, Xm.imag, np.nan),
            "G_stderr": np.where(~isH, se, np.nan),
            "chi": np.where(isH, chi, np.nan),
            "chi_stderr": np.where(isH, chi_stderr, np.nan),
            "mean_lift": mu * M * GRAVITY,
            "mu": mu,
            "mu_stderr": mu_rel * t["mu"],
        }
    )


def fisher_information(omega, velocity, plowed_mass, stderr, B0, C0, v0, P):
    """Fisher information of (B0, C0, v0, P) from H runs with per-component stderr.

    Parameters
    ----------
    omega, velocity, plowed_mass : array_like
        Design of the H runs. [rad s-1], [m s-1], [kg]
    stderr : array_like
        Per-component stderr of each run's H. [N m-1]
    B0, C0, v0, P : float
        Where to evaluate (the truth). [kg m-1 s-1], [m2 kg-1], [m s-1], [N m-2]

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        F in the order B0, C0, v0, P.
    """
    se = np.asarray(stderr, float)
    J = (
        H_law_jacobian(omega, velocity, plowed_mass, B0, C0, v0, P)
        / np.concatenate([se, se])[:, None]
    )
    return J.T @ J


#: Smallest singular value, relative to the largest, of the column-scaled weighted Jacobian
#: for the design to count as determining every constant (as the global fit's own test).
_RANK_RTOL = 1e-7


def _inverse_fisher(J, names):
    """(JᵀJ)⁻¹ of a weighted Jacobian, or a FitError when the design is (near) rank-deficient.

    np.linalg.inv accepts many numerically singular matrices and returns negative variances;
    the rank is judged instead from the singular values of J with its columns scaled to unit
    norm, so the constants' units do not matter.
    """
    J = np.asarray(J, float)
    sc = np.sqrt(np.sum(J**2, axis=0))
    if J.shape[0] < J.shape[1] or not np.all(np.isfinite(J)) or np.any(sc == 0):
        dead = [n for n, c in zip(names, sc) if c == 0]
        raise FitError(
            f"singular Fisher information: {J.shape[0]} real data cannot determine "
            f"{', '.join(names)}"
            + (f" ({', '.join(dead)} not in the model's response)" if dead else "")
        )
    _, sv, vt = np.linalg.svd(J / sc, full_matrices=False)
    if not sv[-1] > _RANK_RTOL * sv[0]:
        null = [n for n, c in zip(names, vt[-1]) if abs(c) > 0.1]
        raise FitError(
            f"singular Fisher information (condition number {sv[0] / sv[-1]:.3g} of "
            f"the scaled Jacobian): unidentifiable design, the runs cannot separate "
            f"{', '.join(null)}"
        )
    vs = vt.T / sv
    return (vs @ vs.T) / np.outer(sc, sc)


def crb(runs, truth=None, use_g=False):
    """Cramér–Rao bounds (1σ) of B0, C0, v0, P, χ, μ, ρ for a runs table's design and stderr.

    Parameters
    ----------
    runs : pandas.DataFrame
        A runs table (H rows with H_stderr; χ rows with chi_stderr; mu rows with mu_stderr).
    truth : dict, optional
        Constants where the bound is evaluated (default :data:`PAPER_TRUTH`).
    use_g : bool
        Include the G rows (rippled_horizontal, χ known) in the Fisher information, as
        ``fit_campaign(..., use_g=True)`` does.

    Returns
    -------
    pandas.Series
        Bound per constant (NaN for χ/μ/ρ when the table lacks their stderr).

    Raises
    ------
    FitError
        When the Fisher information is singular or nearly so (the design cannot determine
        B0, C0, v0 and P separately, e.g. a single (v, ⟨M⟩) group); the message names the
        constants in the undetermined direction.
    """
    t = dict(PAPER_TRUTH if truth is None else truth)
    P = truth_P(t)
    h = runs[np.isfinite(runs["H_re"]) & (runs["H_stderr"] > 0)]
    se = h["H_stderr"].to_numpy(float)
    J = (
        H_law_jacobian(h["omega"], h["velocity"], h["plowed_mass"], t["B0"], t["C0"], t["v0"], P)
        / np.concatenate([se, se])[:, None]
    )
    if use_g and "G_re" in runs:
        g = runs[np.isfinite(runs["G_re"]) & (runs["G_stderr"] > 0)]
        se = g["G_stderr"].to_numpy(float)
        Jg = (
            H_law_jacobian(
                g["omega"],
                g["velocity"],
                g["plowed_mass"],
                t["B0"],
                t["C0"],
                t["v0"],
                P,
                is_g=np.ones(len(g), bool),
                chi=t["chi"],
            )
            / np.concatenate([se, se])[:, None]
        )
        J = np.vstack([J, Jg])
    cov = _inverse_fisher(J, ("B0", "C0", "v0", "P"))
    out = dict(zip(("B0", "C0", "v0", "P"), np.sqrt(np.diag(cov))))

    def _mean_bound(col):
        if col not in runs:
            return np.nan
        s = runs[col].to_numpy(float)
        s = s[np.isfinite(s) & (s > 0)]
        return 1 / math.sqrt(np.sum(1 / s**2)) if s.size else np.nan

    chi_rows = runs[runs["scene"].isin(schema.scenes_yielding("chi")) & np.isfinite(runs["chi"])]
    out["chi"] = _mean_bound("chi_stderr") if len(chi_rows) else np.nan
    if len(chi_rows):
        s = chi_rows["chi_stderr"].to_numpy(float)
        out["chi"] = 1 / math.sqrt(np.sum(1 / s**2))
    out["mu"] = _mean_bound("mu_stderr")
    out["rho"] = t["rho"] * math.sqrt(
        (out["P"] / P) ** 2 + (out["mu"] / t["mu"]) ** 2 + (out["chi"] / t["chi"]) ** 2
    )
    return pd.Series(out)


def accuracy_study(
    n_campaigns=200,
    seed=0,
    truth=None,
    design=None,
    rel_noise=0.15,
    tiers=("fast", "accurate"),
    runs_factory=None,
):
    """Fit many synthetic campaigns with known truth and collect each constant's error.

    Parameters
    ----------
    n_campaigns : int
        Number of campaigns. [1]
    seed : int
        Seed of the random source (deterministic). [1]
    truth : dict, optional
        Constants (default :data:`PAPER_TRUTH`).
    design : pandas.DataFrame, optional
        Design (default :func:`paper_design`).
    rel_noise : float
        Per-component stderr over |H|. [1]
    tiers : sequence of str
        Tiers to run.
    runs_factory : callable, optional
        ``runs_factory(i, rng) -> runs DataFrame`` replacing :func:`synthetic_runs` (e.g. full
        simulator campaigns); the CRB is then computed from each table's own stderr.

    Returns
    -------
    pandas.DataFrame
        One row per (campaign, tier, constant): campaign, tier, name, truth, value, stderr,
        error, z, crb. With the fast tier, tier "fast_phase" rows give C0 and v0 from the
        paper's phase-crossing ω_c (interpolated arg H = π) for comparison.
    """
    from washfit.laws.fit import fit_campaign

    t = dict(PAPER_TRUTH if truth is None else truth)
    t_all = dict(t, P=truth_P(t))
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_campaigns):
        runs = (
            runs_factory(i, rng)
            if runs_factory is not None
            else synthetic_runs(t, design, rel_noise=rel_noise, seed=rng)
        )
        bound = crb(runs, t)
        for tier in tiers:
            try:
                fit = fit_campaign(runs, tier=tier, profile=False)
            except FitError:
                continue
            entries = [
                (tier, n, fit.constants[n]) for n in ("B0", "C0", "v0", "P", "chi", "mu", "rho")
            ]
            if tier == "fast":
                # The paper's own route: omega_c from the phase crossing arg H = pi.
                law = fit.constants["laws"]["omega_c_phase_law"]
                entries += [
                    ("fast_phase", n, {"value": law.get(n), "stderr": law.get(f"{n}_stderr")})
                    for n in ("C0", "v0")
                ]
            for tr, name, e in entries:
                val, se = e["value"], e["stderr"]
                err = np.nan if val is None else val - t_all[name]
                z = err / se if (se and val is not None) else np.nan
                rows.append((i, tr, name, t_all[name], val, se, err, z, bound[name]))
    return pd.DataFrame(
        rows, columns=["campaign", "tier", "name", "truth", "value", "stderr", "error", "z", "crb"]
    )


def summarize_accuracy(study):
    """RMS error, CRB, their ratio and RMS z per tier and constant.

    Parameters
    ----------
    study : pandas.DataFrame
        From :func:`accuracy_study`.

    Returns
    -------
    pandas.DataFrame
        Index (tier, name); columns n, rms_error, crb, ratio (RMS error / CRB), rms_z, bias.
    """

    def _agg(g):
        e = g["error"].dropna()
        return pd.Series(
            {
                "n": e.size,
                "rms_error": float(np.sqrt(np.mean(e**2))),
                "crb": float(np.sqrt(np.mean(g["crb"] ** 2))),
                "rms_z": float(np.sqrt(np.nanmean(g["z"] ** 2))),
                "bias": float(e.mean()),
            }
        )

    out = study.groupby(["tier", "name"]).apply(_agg, include_groups=False)
    out["ratio"] = out["rms_error"] / out["crb"]
    return out
