"""The lift-force laws of a campaign: b, c, ω_c per group, then B0, C0, v0, P, χ, μ, ρ.

Two tiers (docs/physics.md for the physics):

- ``fast``: per (⟨M⟩, v) group the closed-form weighted least squares of
  H(ω) = −b + i (P v/ω − c ω) (the model is linear in b, c, P), ω_c = (P v/c)^{1/2}; then the laws
  by weighted straight lines: b = B0 v through the origin, ω_c ⟨M⟩^{1/2} = (v + v0)/C0^{1/2}.
- ``accurate``: the groups fitted by lmfit (the record), and one global weighted fit of every H run
  for (B0, C0, v0, P) with an analytic Jacobian, its covariance and correlation matrix, reduced χ²
  and a profile-likelihood interval of v0.

Both then take χ from the imposed_flat runs' telemeter ratio, μ from the mean lift over the
plowed mass, ρ = P/(μ g χ), and check G against its prediction from b and c (the paper's Fig. 7).
A constant the campaign's design cannot determine is reported as ``null`` with the reason.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from washfit.core import atomic
from washfit.core.checks import finite_or_none
from washfit.core.docs import fill_doc
from washfit.core.errors import FitError
from washfit.core.glossary import SYMBOLS
from washfit.core.glossary import G as GRAVITY
from washfit.core.tiers import TIERS, resolve_tier
from washfit.laws import randeff
from washfit.model.models import (
    G_law,
    check_stderr,
    component_weights,
    flatten_complex,
    wls_H,
)
from washfit.records import schema
from washfit.records.results import GROUP_COLUMNS, Constants, Spread
from washfit.stats import distributions, meta

__all__ = [
    "CARRIED",
    "CONSTANTS",
    "LACK_OF_FIT_ALPHA",
    "TIERS",
    "CampaignFit",
    "LazyFits",
    "fit_b_law",
    "fit_campaign",
    "fit_chi",
    "fit_group",
    "fit_groups",
    "fit_mu",
    "fit_omega_c_law",
    "g_check",
    "global_fit",
    "group_pooling",
    "omega_c_from_fit",
    "phase_crossing",
    "select_runs",
    "test_c_mass",
]

#: The constants of constants.json, in order.
CONSTANTS = ("B0", "C0", "v0", "chi", "mu", "rho", "P")
_GLOBAL = ("B0", "C0", "v0", "P")
#: constants.json's method.groups, per group engine.
_GROUP_METHOD = {"wls": "closed-form WLS", "lmfit": "lmfit HModel"}
_OK = ("ok", "warn")
#: Significance level of the law tests (b vs ⟨M⟩, χ vs v and k, c ∝ ⟨M⟩).
ALPHA = 0.01
#: How aggregates over runs and groups are pooled: "random_effects" (τ² by REML, washfit.stats.meta
#: and washfit.laws.randeff; the default) or "weighted" (inverse-variance weights and the Birge
#: scale max(1, sqrt(redchi)), washfit's route before the sand's run-to-run spread was modelled).
POOLINGS = ("random_effects", "weighted")
#: Group-level pooling of the "random_effects" route once the runs' random effects are in the
#: groups' errors (:func:`fit_groups` with `run_effects`): the sand is a per-run effect, so the
#: groups scatter by their errors and nothing more; τ² between groups is held at 0 (no Birge
#: scale either), Cochran's Q, its p-value and I² are still recorded. A REML τ² between 5-7
#: groups on top of the runs' own is positive about half the time when the model holds, which
#: counts the sand twice and makes the two-stage C0 and v0 over-cover. A law whose Q rejects it
#: (p < :data:`LACK_OF_FIT_ALPHA`) is the exception: its groups scatter about it by more than
#: the sand, and it gets the REML τ² and Hartung–Knapp t error (constants.json laws.lack_of_fit).
CARRIED = "carried"
#: A law whose Cochran's Q has p below this is taken not to describe its points within their
#: errors: under :data:`CARRIED` its errors then get a τ² between the points (``lack_of_fit``).
LACK_OF_FIT_ALPHA = 0.05
#: Effective t degrees of freedom above which an error is reported as normal (df None): t_1000's
#: 1σ quantile is within 0.1 % of the normal's.
_NORMAL_DF = 1000.0


# ----------------------------------------------------------------------------- small helpers
_f = finite_or_none  # float, or None for NaN/inf/None (JSON-ready)


def _entry(name, value, stderr, method, reason=None, df=None, **extra):
    """A constants.json estimate: value, stderr, unit, method; with its error's t df and the
    68 % interval value ± t_df(0.8413) stderr (± stderr when df is None: a normal error)."""
    value, stderr = _f(value), _f(stderr)
    if value is None:
        e = {
            "value": None,
            "stderr": None,
            "unit": SYMBOLS[name].unit,
            "reason": reason or "not determined",
        }
    else:
        e = {"value": value, "stderr": stderr, "unit": SYMBOLS[name].unit, "method": method}
        if reason:
            e["note"] = reason
        e["df"] = _df_json(df)
        if stderr is not None:
            h = meta.interval_factor(meta.ONE_SIGMA_LEVEL, df) * stderr
            e["interval_68"] = [value - h, value + h]
    e.update(extra)
    return e


def _df_json(df):
    """t degrees of freedom for JSON: an int when whole, None when normal (None, inf or NaN)."""
    df = _f(df)
    return None if df is None else (int(df) if float(df).is_integer() else df)


def _clean(obj):
    """JSON-ready copy: numpy scalars/arrays to Python, NaN/inf to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_clean(v) for v in (obj.tolist() if isinstance(obj, np.ndarray) else obj)]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    return obj


def _null(name, reason):
    return _entry(name, None, None, None, reason)


def _key(x):
    # Group keys: runs of one group may carry float noise in their metadata.
    return float(f"{float(x):.6g}")


def _wls_line(x, y, se, through_origin=False):
    """Weighted straight line y = a + s x (or y = s x). Returns (coef, cov, chisqr, nfree)."""
    x, y, se = (np.asarray(a, dtype=float) for a in (x, y, se))
    cols = [x] if through_origin else [np.ones_like(x), x]
    X = np.column_stack(cols) / se[:, None]
    yw = y / se
    scale = np.sqrt(np.sum(X**2, axis=0))
    if np.any(scale == 0):
        raise FitError("a straight-line fit needs non-zero abscissae")
    Xs = X / scale
    coef, _, rank, sv = np.linalg.lstsq(Xs, yw, rcond=None)
    if rank < Xs.shape[1] or sv[-1] / sv[0] < 1e-10:
        raise FitError("collinear design: the abscissae do not vary enough for a straight-line fit")
    cov = np.linalg.inv(Xs.T @ Xs) / np.outer(scale, scale)
    coef = coef / scale
    r = yw - X @ coef
    return coef, cov, float(r @ r), x.size - Xs.shape[1]


def _correlation(cov):
    """Correlation matrix of a covariance, its diagonal exactly 1 (sqrt(x)**2 need not be x)."""
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    np.fill_diagonal(corr, 1.0)
    return corr


def _scale_factor(chisqr, nfree):
    # PDG-style: inflate errors when the data scatter more than their stderr say, never shrink.
    if nfree <= 0:
        return 1.0
    return max(1.0, math.sqrt(chisqr / nfree))


@dataclass
class _Fit:
    """A pooled linear fit: β̂, its covariance, t degrees of freedom, heterogeneity, lack of fit."""

    coef: np.ndarray
    cov: np.ndarray
    redchi: float | None
    heterogeneity: dict | None
    #: Student-t degrees of freedom of coef's errors (Hartung–Knapp), None when normal.
    df: int | None = None
    lack_of_fit: dict | None = None
    #: Covariance of the plain inverse-variance fit (no τ², no scale): what lack of fit inflates.
    cov_plain: np.ndarray | None = None

    def named_lack_of_fit(self, names, J=None):
        """``lack_of_fit`` with ``stderr_factor`` per name, of coef or of J coef (derived)."""
        if self.lack_of_fit is None:
            return None
        J = np.eye(self.coef.size) if J is None else np.asarray(J, float)
        got = np.sqrt(np.diag(J @ self.cov @ J.T))
        plain = np.sqrt(np.diag(J @ self.cov_plain @ J.T))
        return self.lack_of_fit | {"stderr_factor": dict(zip(names, (_f(x) for x in got / plain)))}


def _lack_of_fit(Q, df, inflated, how):
    """The lack-of-fit record of a law across groups or runs: Q, df, p and what it did."""
    p = distributions.chi2_sf(Q, df) if df > 0 else None
    return {
        "Q": _f(Q),
        "df": int(df),
        "p_value": _f(p),
        "alpha": LACK_OF_FIT_ALPHA,
        "inflated": bool(inflated),
        "inflation": how if inflated else "none",
    }


def _pooled_fit(X, y, se, pooling, dof=None):
    """Linear fit y = X β over runs or groups (:class:`_Fit`), with its lack of fit.

    `dof`: the noise degrees of freedom of each `se` (runs.csv's ``*_stderr_dof``), used by the
    random-effects pool (``washfit.stats.meta``: variances s² ν/(ν − 2)); the weighted route
    ignores it.

    "weighted": inverse-variance weights, covariance times the Birge scale². "random_effects":
    ``washfit.stats.meta.pool`` (REML τ² between the points, the default error: modified
    Hartung–Knapp with its t degrees of freedom below ``meta.HK_MAX_DF``, random effects from
    there on), which needs at least one degree of freedom; with none it is the weighted fit,
    unscaled. :data:`CARRIED`: τ² = 0 (the runs' random effects are in `se`) unless Cochran's
    Q rejects the law at :data:`LACK_OF_FIT_ALPHA`; then the points scatter about the law by
    more than the runs' sand explains, and the "random_effects" pool is used (τ² between them
    by REML, Hartung–Knapp error). ``lack_of_fit`` says which (Q, its df and p), and
    :meth:`_Fit.named_lack_of_fit` by how much each error grew against the plain weighted fit's.
    """
    X = np.asarray(X, float).reshape(len(y), -1)
    y, se = np.asarray(y, float), np.asarray(se, float)
    Xw = X / se[:, None]
    coef, *_ = np.linalg.lstsq(Xw, y / se, rcond=None)
    cov = np.linalg.inv(Xw.T @ Xw)
    r = y / se - Xw @ coef
    nfree = y.size - X.shape[1]
    chisqr = float(r @ r)
    redchi = chisqr / nfree if nfree > 0 else None
    if pooling == "weighted" or nfree <= 0:
        s = _scale_factor(chisqr, nfree)
        lof = None
        if nfree > 0:
            lof = _lack_of_fit(chisqr, nfree, s > 1, "Birge scale max(1, sqrt(redchi))")
        return _Fit(coef, cov * s**2, redchi, None, None, lof, cov)
    fixed = meta.pool(y, se, X, method="fixed", stderr="re", dof=dof)
    if pooling == CARRIED and not fixed.p_value < LACK_OF_FIT_ALPHA:
        lof = _lack_of_fit(fixed.Q, fixed.df, False, "")
        het = fixed.heterogeneity()
        return _Fit(fixed.estimate, fixed.cov, redchi, het, None, lof, fixed.cov)
    p = meta.pool(y, se, X, dof=dof)
    how = (
        "tau2 between the points (REML), "
        + {"re": "random-effects", "hk": "Hartung-Knapp", "mhk": "modified Hartung-Knapp"}[
            p.stderr_method
        ]
        + " error"
        + (f" with t on {p.stderr_df} df" if p.stderr_df else "")
    )
    grew = bool(np.any(p.stderr > fixed.stderr * (1 + 1e-12))) or p.stderr_df is not None
    lof = _lack_of_fit(p.Q, p.df, grew, how)
    return _Fit(p.estimate, p.cov, redchi, p.heterogeneity(), p.stderr_df, lof, fixed.cov)


def _stderr_dof(rows, column):
    """The noise degrees of freedom of a stderr column (``<column>_dof``), or None without it.

    Parameters
    ----------
    rows : pandas.DataFrame
        Rows of the runs table.
    column : str
        A stderr column, e.g. ``"H_stderr"``.

    Returns
    -------
    numpy.ndarray or None
        ν per row [1] (NaN where unknown: that run's error is taken as exact), or None when
        the table has no such column (an older runs.csv: every error taken as exact).
    """
    col = f"{column}_dof"
    if col not in rows:
        return None
    return pd.to_numeric(rows[col], errors="coerce").to_numpy(float)


def group_pooling(pooling, effects):
    """How the groups are pooled: :data:`CARRIED` when the runs' random effects are in their errors.

    Parameters
    ----------
    pooling : {"random_effects", "weighted"}
        The campaign's pooling (:data:`POOLINGS`).
    effects : dict or None
        :func:`run_effects` of the campaign.

    Returns
    -------
    str
        `pooling`, or :data:`CARRIED` for "random_effects" with estimated run effects (without
        them the groups get a REML τ² of their own).
    """
    if pooling == "random_effects" and effects and effects.get("values") is not None:
        return CARRIED
    return pooling


def _check_pooling(pooling):
    if pooling not in POOLINGS:
        raise ValueError(f"pooling must be one of {POOLINGS}, got {pooling!r}")


# ----------------------------------------------------------------------------- run selection
def select_runs(runs):
    """Split a runs table into the rows each law uses (status "ok" or "warn" only).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs.csv table (docs/contract.md columns).

    Returns
    -------
    dict of pandas.DataFrame
        ``H`` (finite H, omega, velocity, plowed_mass, H_stderr > 0), ``G`` (same for G),
        ``chi`` (imposed_flat runs with finite chi and chi_stderr > 0), ``mu`` (finite mu);
        and ``n_ok``, the number of rows with status ok or warn.

    Raises
    ------
    FitError
        When a needed column is missing.
    """
    if not isinstance(runs, pd.DataFrame):
        raise FitError(f"runs: expected a pandas.DataFrame, got {type(runs).__name__}")
    need = ["status", "velocity", "plowed_mass", "omega"]
    missing = [c for c in need if c not in runs.columns]
    if missing:
        raise FitError(f"runs table: missing column(s) {', '.join(missing)}")
    df = runs[runs["status"].astype(str).str.strip().str.lower().isin(_OK)].copy()
    for c in df.columns:
        if c not in ("run_id", "scene", "status", "reason", "flags", "growth"):
            df[c] = pd.to_numeric(df[c], errors="coerce")
    if "run_id" not in df.columns:
        df["run_id"] = [f"row{i}" for i in df.index]
    if "scene" not in df.columns:
        df["scene"] = "imposed_flat"

    def _pos(*cols):
        m = np.ones(len(df), dtype=bool)
        for c in cols:
            if c not in df.columns:
                return np.zeros(len(df), dtype=bool)
            m &= np.isfinite(df[c].to_numpy(dtype=float))
        return m

    design = _pos("omega", "velocity", "plowed_mass")
    design &= (
        (df["omega"].to_numpy(float) > 0)
        & (df["velocity"].to_numpy(float) > 0)
        & (df["plowed_mass"].to_numpy(float) > 0)
        if design.any()
        else design
    )
    out = {}
    for name in ("H", "G"):
        m = design & _pos(f"{name}_re", f"{name}_im", f"{name}_stderr")
        if m.any():
            m &= df[f"{name}_stderr"].to_numpy(float) > 0
        out[name] = df[m].copy()
    m = _pos("chi", "chi_stderr") & df["scene"].isin(schema.scenes_yielding("chi")).to_numpy()
    if m.any():
        m &= df["chi_stderr"].to_numpy(float) > 0
    out["chi"] = df[m].copy()
    out["mu"] = df[_pos("mu")].copy()
    out["n_ok"] = len(df)
    return out


# ----------------------------------------------------------------------------- per group
def omega_c_from_fit(P, c, v, cov_pc):
    """ω_c = (P v / c)^{1/2} with its propagated standard error.

    Parameters
    ----------
    P : float
        μ g ρ χ. [N m-2]
    c : float
        Damping coefficient. [kg s-1]
    v : float
        Velocity. [m s-1]
    cov_pc : array_like, shape (2, 2)
        Covariance of (c, P). [kg2 s-2, ...]

    Returns
    -------
    (float, float, str)
        ω_c [rad s-1], its stderr [rad s-1], and a flag ("" when fine). ω_c is NaN, flagged, when
        c or P is not positive (H never turns real: c → 0 or a wrong sign).
    """
    if not (c > 0 and P > 0):
        return float("nan"), float("nan"), "omega_c_undefined(c<=0 or P<=0)"
    wc = math.sqrt(P * v / c)
    var_c, var_P, cov = cov_pc[0][0], cov_pc[1][1], cov_pc[0][1]
    var_ln = 0.25 * (var_P / P**2 + var_c / c**2 - 2 * cov / (P * c))
    flag = ""
    if c < 2 * math.sqrt(var_c):
        flag = "c_not_significant"
    return wc, wc * math.sqrt(max(var_ln, 0.0)), flag


def phase_crossing(omega, H, stderr):
    """The paper's ω_c: where arg H crosses π, linearly interpolated between frequencies.

    Parameters
    ----------
    omega : array_like
        Frequencies. [rad s-1]
    H : array_like of complex
        Measured H. [N m-1]
    stderr : array_like
        Per-component stderr of H. [N m-1]

    Returns
    -------
    (float, float, str)
        ω_c [rad s-1], stderr [rad s-1] propagated from the two bracketing phases (the
        interpolation error itself is not included), flag ("" when fine; "no_phase_crossing"
        with NaN when arg H does not cross π inside the measured band).
    """
    w = np.asarray(omega, float)
    H = np.asarray(H, complex)
    se = np.asarray(stderr, float)
    # Average repeated frequencies first (weighted), so the bracketing is well defined.
    uw = np.unique(w)
    Hm = np.empty(uw.size, complex)
    sm = np.empty(uw.size)
    for i, x in enumerate(uw):
        k = w == x
        wt = 1 / se[k] ** 2
        Hm[i] = np.sum(wt * H[k]) / wt.sum()
        sm[i] = 1 / math.sqrt(wt.sum())
    psi = np.mod(np.angle(Hm), 2 * np.pi)
    for i in range(uw.size - 1):
        p1, p2 = psi[i], psi[i + 1]
        if Hm[i].real < 0 and Hm[i + 1].real < 0 and p1 <= np.pi < p2:
            d = p2 - p1
            wc = uw[i] + (np.pi - p1) * (uw[i + 1] - uw[i]) / d
            s1, s2 = sm[i] / abs(Hm[i]), sm[i + 1] / abs(Hm[i + 1])
            d1 = -(uw[i + 1] - uw[i]) * (p2 - np.pi) / d**2
            d2 = -(uw[i + 1] - uw[i]) * (np.pi - p1) / d**2
            return float(wc), float(math.hypot(d1 * s1, d2 * s2)), ""
    return float("nan"), float("nan"), "no_phase_crossing"


def fit_group(omega, H, stderr, v, engine="wls", stderr_im=None):
    """Fit one (⟨M⟩, v) group's H(ω) for b, c, P and derive ω_c both ways.

    Parameters
    ----------
    omega : array_like
        Frequencies of the group's runs. [rad s-1]
    H : array_like of complex
        Measured H. [N m-1]
    stderr : array_like
        Per-component stderr of H. [N m-1]
    v : float
        Velocity of the group. [m s-1]
    engine : {"wls", "lmfit"}
        Closed form, or lmfit's :class:`~washfit.laws.fitmodels.HModel` (same numbers, plus
        a record).
    stderr_im : array_like, optional
        Standard error of the imaginary parts when it differs from `stderr` (which then applies to
        the real parts): the runs' random effects add different variances to the two. [N m-1]

    Returns
    -------
    (dict, str or None)
        The groups-table row (b, b_stderr, c, c_stderr, P, P_stderr, omega_c, omega_c_stderr,
        omega_c_phase, omega_c_phase_stderr, redchi, n_omega, flags), and the lmfit JSON
        (``ModelResult.dumps``) or None. With a single frequency only b is fitted; c, P, ω_c are
        NaN and the row is flagged "single_frequency".

    Raises
    ------
    FitError
        On non-positive or non-finite stderr.
    """
    w = np.asarray(omega, float)
    H = np.asarray(H, complex)
    se = check_stderr(stderr, "H_stderr")
    se_im = se if stderr_im is None else check_stderr(stderr_im, "H_stderr")
    row = dict(n_omega=int(np.unique(w).size))
    flags = []
    try:
        sol = wls_H(w, H, se, v, stderr_im=se_im)
    except FitError as exc:
        if "single frequency" not in str(exc) and "too close" not in str(exc):
            raise
        wt = 1 / se**2
        b = -np.sum(wt * H.real) / wt.sum()
        row.update(
            b=b,
            b_stderr=1 / math.sqrt(wt.sum()),
            c=np.nan,
            c_stderr=np.nan,
            P=np.nan,
            P_stderr=np.nan,
            omega_c=np.nan,
            omega_c_stderr=np.nan,
            omega_c_phase=np.nan,
            omega_c_phase_stderr=np.nan,
            redchi=np.nan,
            flags="single_frequency",
        )
        return row, None
    record = None
    if engine == "lmfit":
        from washfit.laws.fitmodels import HModel

        model = HModel()
        params = model.make_params(b=sol["b"], c=sol["c"], P=sol["P"])
        res = model.fit(
            flatten_complex(H),
            params,
            omega=w,
            v=v,
            weights=np.concatenate([1 / se, 1 / se_im]),
            scale_covar=False,
        )
        if res.covar is None:
            raise FitError("lmfit could not estimate the covariance of a group fit")
        sol = dict(
            b=res.params["b"].value,
            c=res.params["c"].value,
            P=res.params["P"].value,
            cov=np.array(res.covar),
            chisqr=res.chisqr,
            nfree=res.nfree,
            redchi=res.redchi if res.nfree > 0 else np.nan,
        )
        record = res  # serialised lazily (lmfit's dumps is slow: see LazyFits)
    cov = sol["cov"]
    wc, wc_se, fl = omega_c_from_fit(sol["P"], sol["c"], v, cov[1:, 1:])
    if fl:
        flags.append(fl)
    wp, wp_se, fl = phase_crossing(w, H, se)
    if fl:
        flags.append(fl)
    row.update(
        b=sol["b"],
        b_stderr=math.sqrt(cov[0, 0]),
        c=sol["c"],
        c_stderr=math.sqrt(cov[1, 1]),
        P=sol["P"],
        P_stderr=math.sqrt(cov[2, 2]),
        omega_c=wc,
        omega_c_stderr=wc_se,
        omega_c_phase=wp,
        omega_c_phase_stderr=wp_se,
        redchi=sol["redchi"],
        flags=";".join(flags),
    )
    return row, record


def fit_groups(h_runs, engine="wls", run_effects=None):
    """Fit every (plowed_mass, velocity) group of the H runs.

    Parameters
    ----------
    h_runs : pandas.DataFrame
        Rows with finite H (see :func:`select_runs`).
    engine : {"wls", "lmfit"}
        See :func:`fit_group`.
    run_effects : dict, optional
        The campaign's run-to-run random effects (:func:`run_effects`): each run's H components
        then count with their variance plus the sand's, so that b, c and P of a group carry it.

    Returns
    -------
    (pandas.DataFrame, dict)
        The groups table (docs/contract.md columns, plus n_omega and flags) and the lmfit records.

    Raises
    ------
    FitError
        When there is no H run.
    """
    if len(h_runs) == 0:
        raise FitError("runs table: no usable imposed_flat run with finite H_re, H_im, H_stderr")
    keyM = h_runs["plowed_mass"].map(_key)
    keyv = h_runs["velocity"].map(_key)
    rows, records = [], {}
    se_re, se_im = _effective_stderr(h_runs, run_effects)
    for (M, v), g in h_runs.groupby([keyM, keyv], sort=True):
        H = g["H_re"].to_numpy(float) + 1j * g["H_im"].to_numpy(float)
        at = h_runs.index.get_indexer(g.index)
        row, rec = fit_group(
            g["omega"].to_numpy(float),
            H,
            se_re[at],
            float(g["velocity"].mean()),
            engine=engine,
            stderr_im=se_im[at],
        )
        row = dict(
            plowed_mass=float(g["plowed_mass"].mean()),
            velocity=float(g["velocity"].mean()),
            n_runs=len(g),
            **row,
        )
        rows.append(row)
        if rec is not None:
            records[f"group_M{M:g}_v{v:g}"] = rec
    return pd.DataFrame(rows)[list(GROUP_COLUMNS)], records


def _effective_stderr(h_runs, run_effects):
    """Per-run standard errors of Re H and Im H with the sand's run-to-run variance added.

    With the run effects (the random-effects route) a run's own error is s √(ν/(ν − 2)) where
    runs.csv gives ν (``H_stderr_dof``, :func:`washfit.laws.randeff.global_random_effects`).
    """
    se = h_runs["H_stderr"].to_numpy(float)
    if not run_effects or not run_effects.get("values"):
        return se, se
    se = se * np.sqrt(meta.dof_factor(_stderr_dof(h_runs, "H_stderr"), se.size))
    w, v, M = (h_runs[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    A = randeff.effect_coefficients(w, v, M, **run_effects["values"])
    extra = A @ np.array([run_effects["tau2"][k] for k in randeff.RUN_EFFECTS])
    n = w.size
    return np.sqrt(se**2 + extra[:n]), np.sqrt(se**2 + extra[n:])


def run_effects(h_runs, pooling="random_effects"):
    """The campaign's run-to-run random effects on B0, C0 and P from every H run.

    :func:`washfit.laws.randeff.global_random_effects` started from the v0-grid's best point (the
    two-stage route uses it for its groups' weights and for the spreads of B0, C0 and P).

    Parameters
    ----------
    h_runs : pandas.DataFrame
        The H rows (see :func:`select_runs`).
    pooling : {"random_effects", "weighted"}
        "weighted" returns None (no random effects).

    Returns
    -------
    dict or None
        ``values`` (B0, C0, v0, P where linearised), ``tau2`` {B0, C0, P} [1], ``tau2_covar``,
        ``covar``, ``names``, ``heterogeneity``; or ``{"values": None, "reason": ...}`` when the
        design cannot carry the model (then no run effect is applied).
    """
    _check_pooling(pooling)
    if pooling == "weighted":
        return None
    try:
        w, v, M = (h_runs[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
        H = h_runs["H_re"].to_numpy(float) + 1j * h_runs["H_im"].to_numpy(float)
        se = check_stderr(h_runs["H_stderr"], "H_stderr")
        if 2 * w.size < 8:
            raise FitError(f"{w.size} H run(s) cannot determine B0, C0, v0, P and their spread")
        vary = ("B0", "C0", "P") if np.unique(np.round(v, 12)).size < 2 else _GLOBAL
        start = _profile_v0_grid(w, v, M, H, se)
        if len(vary) == 3:
            start["v0"] = 0.0
        return randeff.global_random_effects(
            w, v, M, H, se, start=start, vary=vary, dof=_stderr_dof(h_runs, "H_stderr")
        )
    except (FitError, ValueError, np.linalg.LinAlgError) as exc:
        return {"values": None, "reason": f"run-to-run effects not estimated: {exc}"}


# ----------------------------------------------------------------------------- campaign laws
def _slope_test(x, y, se, name, what, pooling="random_effects", dof=None):
    """Line y = a + s x (pooled): slope, stderr, df, z, p, verdict; or None-valued with a reason.

    z = slope/stderr is Student-t with the pool's df (Hartung–Knapp) or normal (df None), and p
    is taken from that distribution.
    """
    x = np.asarray(x, float)
    if np.unique(np.round(x, 12)).size < 2 or x.size < 3:
        return {
            "slope": None,
            "stderr": None,
            "p_value": None,
            "reason": f"needs at least 3 points at 2 or more distinct {name}; the campaign has "
            f"{x.size} point(s) at {np.unique(x).size} {name}: {what} cannot be tested",
        }
    _wls_line(x - x.mean(), y, se)  # its FitError names a collinear design
    fit = _pooled_fit(np.column_stack([np.ones_like(x), x - x.mean()]), y, se, pooling, dof)
    slope, sse = fit.coef[1], math.sqrt(fit.cov[1, 1])
    z = slope / sse
    p = distributions.two_sided_p(z, fit.df)
    return {
        "slope": _f(slope),
        "stderr": _f(sse),
        "df": fit.df,
        "z": _f(z),
        "p_value": p,
        "significant": bool(p < ALPHA),
        "n_points": int(x.size),
    }


@fill_doc
def fit_b_law(groups, pooling="random_effects"):
    """b = B0 v through the origin, and the test that b/v does not depend on ⟨M⟩.

    Parameters
    ----------
    %(groups_pooling)s

    Returns
    -------
    b_law : dict
        ``B0``, ``B0_stderr`` [kg m-1 s-1], ``df`` (t degrees of freedom of the stderr, None:
        normal), ``redchi``, ``heterogeneity`` (None when weighted), ``lack_of_fit`` (Cochran's
        Q of the line, its p and what it did to the error), and ``mass_test`` (slope of b/v
        against ⟨M⟩ [kg m-1 s-1 kg-1] with its significance, or a reason).

    Raises
    ------
    FitError
        When no group has a finite b.
    """
    g = groups[np.isfinite(groups["b"]) & (groups["b_stderr"] > 0)]
    if len(g) == 0:
        raise FitError("no group with a finite b: B0 cannot be fitted")
    v, b, se = (g[c].to_numpy(float) for c in ("velocity", "b", "b_stderr"))
    _wls_line(v, b, se, through_origin=True)  # its FitError names a degenerate design
    fit = _pooled_fit(v, b, se, pooling)
    out = {
        "B0": fit.coef[0],
        "B0_stderr": math.sqrt(fit.cov[0, 0]),
        "df": fit.df,
        "redchi": fit.redchi,
        "n_groups": len(g),
        "heterogeneity": fit.heterogeneity,
        "lack_of_fit": fit.named_lack_of_fit(["B0"]),
    }
    out["mass_test"] = _slope_test(
        g["plowed_mass"], b / v, se / v, "masses", "the independence of b on <M>", pooling
    )
    return out


@fill_doc
def fit_omega_c_law(groups, column="omega_c", pooling="random_effects"):
    """ω_c ⟨M⟩^{1/2} = (v + v0)/C0^{1/2}: a weighted line in v gives C0 and v0.

    Parameters
    ----------
    %(groups)s
    column : {"omega_c", "omega_c_phase"}
        Which ω_c to use: from the (b, c, P) fit or the paper's phase crossing. [-]
    %(pooling)s

    Returns
    -------
    dict
        ``C0`` [m2 kg-1], ``v0`` [m s-1], their stderr, ``df`` (t degrees of freedom of the
        stderr, None: normal) and covariance, ``redchi``, ``heterogeneity``, ``lack_of_fit``; or
        ``C0`` and ``v0`` None with a ``reason`` (fewer than two velocities, or no group with an
        ω_c).
    """
    ok = np.isfinite(groups[column]) & (groups[f"{column}_stderr"] > 0)
    # ω_c of a group whose c is compatible with 0 is unbounded and far from Gaussian.
    weak = ok & groups["flags"].astype(str).str.contains("c_not_significant")
    g = groups[ok & ~weak]
    nv = np.unique(g["velocity"].map(_key)).size
    if nv == 0:
        return {
            "C0": None,
            "v0": None,
            "reason": f"no group has a defined {column} (c compatible with 0 or negative, a "
            "single frequency, or no phase crossing): C0 and v0 are not determined",
        }
    if nv < 2:
        return {
            "C0": None,
            "v0": None,
            "reason": f"a single velocity with a defined {column}: one velocity cannot "
            "separate v0 from C0 (omega_c = (v + v0)/sqrt(C0 <M>))",
        }
    sq = np.sqrt(g["plowed_mass"].to_numpy(float))
    y = g[column].to_numpy(float) * sq
    se = g[f"{column}_stderr"].to_numpy(float) * sq
    vg = g["velocity"].to_numpy(float)
    try:
        _wls_line(vg, y, se)
    except FitError as exc:
        return {"C0": None, "v0": None, "reason": str(exc)}
    fit = _pooled_fit(np.column_stack([np.ones_like(vg), vg]), y, se, pooling)
    a, beta = fit.coef
    if beta <= 0:
        return {
            "C0": None,
            "v0": None,
            "reason": f"omega_c sqrt(<M>) does not grow with v (slope {beta:.3g}): no C0",
        }
    J = np.array([[0.0, -2 / beta**3], [1 / beta, -a / beta**2]])
    c2 = J @ fit.cov @ J.T
    out = {
        "C0": 1 / beta**2,
        "v0": a / beta,
        "C0_stderr": math.sqrt(c2[0, 0]),
        "v0_stderr": math.sqrt(c2[1, 1]),
        "df": fit.df,
        "cov": c2,
        "redchi": fit.redchi,
        "heterogeneity": fit.heterogeneity,
        "lack_of_fit": fit.named_lack_of_fit(["C0", "v0"], J),
        "n_groups": len(g),
        "n_groups_c_not_significant": int(weak.sum()),
    }
    return out


@fill_doc
def test_c_mass(groups, pooling="random_effects"):
    """Test c ∝ ⟨M⟩: the common exponent p of c = A_v ⟨M⟩^p over velocities with ≥ 2 masses.

    Parameters
    ----------
    %(groups_pooling)s

    Returns
    -------
    mass_test : dict
        ``exponent`` [1] with stderr, ``df`` (its t degrees of freedom, None: normal), z against
        1 and its two-sided p-value (t_df or normal); or None with a reason.
    """
    g = groups[np.isfinite(groups["c"]) & (groups["c"] > 0) & (groups["c_stderr"] > 0)].copy()
    g["kv"] = g["velocity"].map(_key)
    g["kM"] = g["plowed_mass"].map(_key)
    keep = [v for v, gg in g.groupby("kv") if gg["kM"].nunique() >= 2]
    g = g[g["kv"].isin(keep)]
    if len(keep) == 0:
        return {
            "exponent": None,
            "stderr": None,
            "reason": "no velocity has groups at two or more plowed masses (with c > 0): "
            "c proportional to <M> cannot be tested",
        }
    X = np.column_stack(
        [np.log(g["plowed_mass"].to_numpy(float))] + [(g["kv"] == v).to_numpy(float) for v in keep]
    )
    y = np.log(g["c"].to_numpy(float))
    se = (g["c_stderr"] / g["c"]).to_numpy(float)
    fit = _pooled_fit(X, y, se, pooling)
    p_, sp = fit.coef[0], math.sqrt(fit.cov[0, 0])
    z = (p_ - 1) / sp
    pv = distributions.two_sided_p(z, fit.df)
    return {
        "exponent": _f(p_),
        "stderr": _f(sp),
        "df": fit.df,
        "lack_of_fit": fit.named_lack_of_fit(["exponent"], np.eye(fit.coef.size)[:1]),
        "z_vs_1": _f(z),
        "p_value": pv,
        "consistent_with_1": bool(pv >= ALPHA),
        "n_groups": len(g),
    }


def _pooled_mean(x, se, pooling, dof=None):
    """Mean of per-run values: {value, stderr, stderr_df, redchi, spread, spread_stderr, ...}.

    "random_effects": :func:`washfit.laws.randeff.pool_runs` (REML τ², the spread τ between runs;
    `dof`, the noise degrees of freedom of each se, makes its variance s² ν/(ν − 2)).
    "weighted": inverse-variance mean, stderr times the Birge scale; no spread (`dof` unused).
    """
    w = 1 / se**2
    m = float(np.sum(w * x) / w.sum())
    nfree = x.size - 1
    chisqr = float(np.sum(w * (x - m) ** 2))
    out = {"redchi": chisqr / nfree if nfree > 0 else None}
    if pooling == "weighted":
        return out | {
            "value": m,
            "stderr": _scale_factor(chisqr, nfree) / math.sqrt(w.sum()),
            "stderr_df": None,
            "spread": None,
            "spread_stderr": None,
            "heterogeneity": None,
            "weights": w / w.sum(),
        }
    r = randeff.pool_runs(x, se, dof=dof)
    return out | {
        k: r[k]
        for k in (
            "value",
            "stderr",
            "stderr_df",
            "spread",
            "spread_stderr",
            "heterogeneity",
            "weights",
        )
    }


def fit_chi(chi_runs, pooling="random_effects"):
    """χ as the pooled mean of the imposed_flat runs, with its dependence on v and k tested.

    Parameters
    ----------
    chi_runs : pandas.DataFrame
        Rows with finite chi and chi_stderr (see :func:`select_runs`).
    pooling : {"random_effects", "weighted"}
        How the runs are pooled (:data:`POOLINGS`).

    Returns
    -------
    dict
        ``chi``, ``chi_stderr`` [1] and ``chi_stderr_df`` (its t degrees of freedom, None:
        normal), ``redchi``, ``n_runs``, ``spread`` and ``spread_stderr``
        (the runs' standard deviation τ [1], None when weighted), ``heterogeneity`` (Cochran's Q,
        p-value, I², τ²), ``phase`` (the check that arg χ = 0,
        :func:`washfit.laws.randeff.phase_check`), ``velocity_test`` and ``wavenumber_test`` (slopes
        [s m-1] and [m] with significance), or ``chi`` None with a reason.
    """
    if len(chi_runs) == 0:
        return {"chi": None, "reason": "no imposed_flat run with a finite chi and chi_stderr"}
    x = chi_runs["chi"].to_numpy(float)
    se = chi_runs["chi_stderr"].to_numpy(float)
    dof = _stderr_dof(chi_runs, "chi_stderr")  # chi_phase_stderr's too
    pm = _pooled_mean(x, se, pooling, dof)
    v = chi_runs["velocity"].to_numpy(float)
    if "wavenumber" in chi_runs and np.all(np.isfinite(chi_runs["wavenumber"])):
        k = chi_runs["wavenumber"].to_numpy(float)
    else:
        k = chi_runs["omega"].to_numpy(float) / v
    phase = (
        {"mean": None, "reason": "the runs table has no chi_phase, chi_phase_stderr"}
        if "chi_phase" not in chi_runs or "chi_phase_stderr" not in chi_runs
        else randeff.phase_check(
            chi_runs["chi_phase"].to_numpy(float),
            chi_runs["chi_phase_stderr"].to_numpy(float),
            ALPHA,
            dof=dof,
        )
    )
    return {
        "chi": pm["value"],
        "chi_stderr": pm["stderr"],
        "chi_stderr_df": pm["stderr_df"],
        "redchi": pm["redchi"],
        "weights": dict(zip(chi_runs["run_id"], pm["weights"])) if "run_id" in chi_runs else {},
        "n_runs": int(x.size),
        "spread": pm["spread"],
        "spread_stderr": pm["spread_stderr"],
        "heterogeneity": pm["heterogeneity"],
        "phase": phase,
        "velocity_test": _slope_test(
            v, x, se, "velocities", "the dependence of chi on v", pooling, dof
        ),
        "wavenumber_test": _slope_test(
            k, x, se, "wavenumbers", "the dependence of chi on k", pooling, dof
        ),
    }


def fit_mu(mu_runs, pooling="random_effects"):
    """μ as the (pooled, when mu_stderr is given) mean of the runs' ⟨f_l⟩/(⟨M⟩ g).

    Parameters
    ----------
    mu_runs : pandas.DataFrame
        Rows with finite mu.
    pooling : {"random_effects", "weighted"}
        How the runs are pooled when they carry mu_stderr (:data:`POOLINGS`).

    Returns
    -------
    dict
        ``mu``, ``mu_stderr`` [1], ``mu_stderr_df`` (its t degrees of freedom, None: normal),
        ``n_runs``, ``weighted``, and with mu_stderr ``spread``,
        ``spread_stderr`` [1] and ``heterogeneity``; or ``mu`` None with a reason.
    """
    if len(mu_runs) == 0:
        return {
            "mu": None,
            "reason": "no run with a finite mu (mean lift over the weighed plowed mass)",
        }
    x = mu_runs["mu"].to_numpy(float)
    if (
        "mu_stderr" in mu_runs
        and np.all(np.isfinite(mu_runs["mu_stderr"]))
        and np.all(mu_runs["mu_stderr"] > 0)
    ):
        pm = _pooled_mean(x, mu_runs["mu_stderr"].to_numpy(float), pooling)
        return {
            "mu": pm["value"],
            "mu_stderr": pm["stderr"],
            "mu_stderr_df": pm["stderr_df"],
            "n_runs": int(x.size),
            "weighted": True,
            "spread": pm["spread"],
            "spread_stderr": pm["spread_stderr"],
            "heterogeneity": pm["heterogeneity"],
            "weights": dict(zip(mu_runs["run_id"], pm["weights"])) if "run_id" in mu_runs else {},
        }
    if x.size < 2:
        return {
            "mu": float(x[0]),
            "mu_stderr": None,
            "n_runs": 1,
            "weighted": False,
            "note": "a single run and no mu_stderr: no standard error",
        }
    return {
        "mu": float(x.mean()),
        "mu_stderr": float(x.std(ddof=1) / math.sqrt(x.size)),
        "mu_stderr_df": int(x.size - 1),  # a sample standard deviation's
        "n_runs": int(x.size),
        "weighted": False,
    }


# ----------------------------------------------------------------------------- global fit
def _profile_v0_grid(w, v, M, H, se, n=240):
    """Best (B0, C0, v0, P) on a v0 grid: for fixed v0 the model is linear in (B0, P, P C0)."""
    wt = 1 / se**2
    B0 = -np.sum(wt * H.real * v) / np.sum(wt * v**2)
    vmin, vmax = v.min(), v.max()
    grid = np.concatenate(
        [
            -vmin * (1 - np.geomspace(1e-3, 1, n // 3)),
            np.geomspace(1e-3 * vmax, 20 * vmax, n - n // 3),
        ]
    )
    best = None
    for v0 in np.sort(grid):
        X = np.column_stack([v / w, -M * v * w / (v + v0) ** 2]) / se[:, None]
        sc = np.sqrt(np.sum(X**2, axis=0))
        coef, *_ = np.linalg.lstsq(X / sc, H.imag / se, rcond=None)
        coef = coef / sc
        r = H.imag / se - X @ coef
        chi2 = float(r @ r)
        if coef[0] > 0 and (best is None or chi2 < best[0]):
            best = (chi2, B0, coef[1] / coef[0], v0, coef[0])
    if best is None:
        raise FitError("global fit: no v0 gives a positive P; the H data do not follow the model")
    return dict(zip(_GLOBAL, best[1:]))


def _identifiability(jac, names):
    """Names of parameters in a (near) null direction of the weighted Jacobian, or []."""
    sc = np.sqrt(np.sum(jac**2, axis=0))
    if np.any(sc == 0):
        return [n for n, s in zip(names, sc) if s == 0]
    _, sv, vt = np.linalg.svd(jac / sc, full_matrices=False)
    if sv[-1] / sv[0] > 1e-7:
        return []
    null = vt[-1]
    return [n for n, c in zip(names, null) if abs(c) > 0.1]


def _global_effects(w, v, M, H, se, vals, names, is_g, chi, null, nfree, dof=None):
    """The global fit's run-to-run effects, or {"values": None, "reason"} when there are none."""
    if nfree <= 0 or any(n in null for n in names):
        return {
            "values": None,
            "reason": "run-to-run effects not estimated: the design does not "
            "determine every constant (or has no degree of freedom)",
        }
    try:
        return randeff.global_random_effects(
            w,
            v,
            M,
            H,
            se,
            start=vals,
            vary=names,
            is_g=is_g if is_g.any() else None,
            chi=chi,
            dof=dof,
        )
    except (FitError, ValueError, np.linalg.LinAlgError) as exc:
        return {"values": None, "reason": f"run-to-run effects not estimated: {exc}"}


def global_fit(h_runs, profile=True, start=None, g_runs=None, chi=None, pooling="random_effects"):
    """One weighted lmfit fit of every H run for (B0, C0, v0, P), analytic Jacobian.

    Parameters
    ----------
    h_runs : pandas.DataFrame
        The H rows (see :func:`select_runs`).
    g_runs : pandas.DataFrame, optional
        G rows to fit together with H (G = b + i(c ω − P v/(χ ω)) with χ fixed at `chi`).
    chi : float, optional
        Imprint ratio for the G rows (required with `g_runs`; its error is not propagated). [1]
    profile : bool
        Also compute the profile-likelihood interval of v0 (lmfit ``conf_interval``).
    start : dict, optional
        Starting values; by default the best point of a v0 grid (the model is linear in the
        others at fixed v0), so no starting guess in the user's units is needed.
    pooling : {"random_effects", "weighted"}
        "random_effects": after the weighted lmfit fit, the runs' random effects on B0, C0 and P
        (:func:`washfit.laws.randeff.global_random_effects`: τ² by REML, constants refitted,
        covariance with the sand's spread in it, no Birge scale unless the law's χ² at those
        weights has p < :data:`LACK_OF_FIT_ALPHA`). "weighted": the lmfit fit, covariance times
        the Birge scale.

    Returns
    -------
    dict
        ``values``, ``stderr`` (with "weighted": unscaled covariance times the scale factor
        max(1, sqrt(redchi)); with "random_effects" the random-effects covariance), ``run_effects``
        (τ² of B0, C0, P relative [1], its covariance, Cochran's Q of the weighted fit; None when
        weighted),
        ``covar``, ``correlation`` (names + matrix), ``chisqr``, ``redchi``, ``nfree``, ``ndata``,
        ``stderr_scale``, ``lack_of_fit`` (the χ² of the law, at the random-effects weights when
        the run effects are estimated, its p, and whether the Birge scale was applied: always
        above 1 when "weighted", only for p < :data:`LACK_OF_FIT_ALPHA` on top of the random
        effects), ``null`` (name -> reason for undetermined parameters), ``profile_v0``,
        ``n_g_runs``, ``record`` (the lmfit ModelResult; ``.dumps()`` gives its JSON).

    Raises
    ------
    FitError
        With fewer runs than parameters, or when the fit fails.
    """
    w, v, M, H, se, is_g, p0 = _global_data(h_runs, start, g_runs, chi)
    null = {}
    single_v = np.unique(np.round(v, 12)).size < 2
    chi = 1.0 if chi is None else float(chi)
    from washfit.laws.fitmodels import HLawModel

    model = HLawModel()
    params = model.make_params(**p0)
    if single_v:
        # c depends on v0 only through (v + v0)^2: fix it, and report C0 and v0 as undetermined.
        params["v0"].set(value=0.0, vary=False)
        reason = (
            "the campaign has a single velocity: v0 and C0 cannot be separated "
            "(c = C0 <M> P v/(v+v0)^2 fixes only C0/(v+v0)^2)"
        )
        null["v0"] = null["C0"] = reason
    res = model.fit(
        flatten_complex(H),
        params,
        omega=w,
        velocity=v,
        plowed_mass=M,
        is_g=is_g,
        chi=chi,
        weights=component_weights(se, "H_stderr"),
        scale_covar=False,
        fit_kws={"Dfun": HLawModel.dfun},
    )
    if not res.success:
        raise FitError(f"global fit did not converge: {res.message}")
    names = list(res.var_names)
    vals = {k: res.params[k].value for k in _GLOBAL}
    if np.any(v + vals["v0"] <= 0):
        raise FitError(f"global fit: v + v0 <= 0 for some runs (v0 = {vals['v0']:.4g} m/s)")
    jac = HLawModel.dfun(res.params, None, component_weights(se), w, v, M, is_g, chi)
    for n in _identifiability(jac, names):
        null.setdefault(
            n,
            "collinear design: the runs do not separate this constant from the "
            "others (near-singular Fisher information)",
        )
    fisher = jac.T @ jac
    try:
        cov = np.linalg.inv(fisher)
    except np.linalg.LinAlgError:
        raise FitError(
            "global fit: singular Fisher information (design cannot determine the constants)"
        ) from None
    nfree = res.nfree
    s = _scale_factor(res.chisqr, nfree)
    lof_Q, how = float(res.chisqr), "Birge scale max(1, sqrt(redchi))"
    effects = None
    if pooling != "weighted":
        effects = _global_effects(
            w, v, M, H, se, vals, names, is_g, chi, null, nfree, _global_dof(h_runs, g_runs, w.size)
        )
        effects["run_ids"] = list(h_runs["run_id"]) + (
            list(g_runs["run_id"]) if g_runs is not None and len(g_runs) else []
        )
        if effects.get("values") is not None:
            vals, cov = dict(effects["values"]), effects.pop("covar")
            # the law's lack of fit beyond the runs' sand: χ² at the random-effects weights
            lof_Q, how = (
                float(effects["chisqr"]),
                ("Birge scale sqrt(chisqr/nfree) on top of the run-to-run random effects"),
            )
            s = 1.0
            if nfree > 0 and distributions.chi2_sf(lof_Q, nfree) < LACK_OF_FIT_ALPHA:
                s = _scale_factor(lof_Q, nfree)
    lack = _lack_of_fit(lof_Q, nfree, s > 1, how) if nfree > 0 else None
    if lack is not None:
        lack["stderr_factor"] = {n: _f(s) for n in names}
    sd = np.sqrt(np.clip(np.diag(cov), 0, None)) * s
    stderr = dict(zip(names, sd))
    _undetermined(null, vals, stderr, names)
    corr = _correlation(cov)
    prof = None
    if profile and "v0" in names and "v0" not in null:
        prof = _profile_v0(res, vals["v0"])
    return {
        "values": vals,
        "stderr": stderr,
        "covar": cov * s**2,
        "names": names,
        "correlation": {"names": names, "matrix": corr.tolist()},
        "chisqr": float(res.chisqr),
        "redchi": float(res.redchi) if nfree > 0 else None,
        "nfree": int(nfree),
        "ndata": int(res.ndata),
        "stderr_scale": s,
        "lack_of_fit": lack,
        "null": null,
        "profile_v0": prof,
        "n_g_runs": int(is_g.sum()),
        "run_effects": effects,
        "record": res,
    }


def _global_data(h_runs, start, g_runs, chi):
    """The global fit's data: ω, v, ⟨M⟩, H (then G), stderr, is-G mask, starting point."""
    w = h_runs["omega"].to_numpy(float)
    v = h_runs["velocity"].to_numpy(float)
    M = h_runs["plowed_mass"].to_numpy(float)
    H = h_runs["H_re"].to_numpy(float) + 1j * h_runs["H_im"].to_numpy(float)
    se = check_stderr(h_runs["H_stderr"], "H_stderr")
    if 2 * w.size < 5:
        raise FitError(f"global fit: {w.size} H run(s) cannot determine B0, C0, v0 and P")
    # The start comes from the H runs alone (the model is linear in the others at fixed v0).
    p0 = dict(start) if start else _profile_v0_grid(w, v, M, H, se)
    is_g = np.zeros(w.size, dtype=bool)
    if g_runs is not None and len(g_runs):
        if chi is None or not np.isfinite(chi) or chi <= 0:
            raise FitError("global fit with G runs needs a finite, positive chi")
        w, v, M = (
            np.concatenate([a, g_runs[c].to_numpy(float)])
            for a, c in ((w, "omega"), (v, "velocity"), (M, "plowed_mass"))
        )
        H = np.concatenate(
            [H, g_runs["G_re"].to_numpy(float) + 1j * g_runs["G_im"].to_numpy(float)]
        )
        se = np.concatenate([se, check_stderr(g_runs["G_stderr"], "G_stderr")])
        is_g = np.concatenate([is_g, np.ones(len(g_runs), dtype=bool)])
    return w, v, M, H, se, is_g, p0


def _global_dof(h_runs, g_runs, n):
    """Noise degrees of freedom of the global fit's H (then G) errors, or None when unknown."""
    parts = [_stderr_dof(h_runs, "H_stderr")]
    if g_runs is not None and len(g_runs):
        parts.append(_stderr_dof(g_runs, "G_stderr"))
    if all(p is None for p in parts):
        return None
    rows = (h_runs, g_runs)
    return np.concatenate(
        [np.full(len(r), np.nan) if p is None else p for p, r in zip(parts, rows)]
    )[:n]


def _undetermined(null, vals, stderr, names):
    """Add to `null` the constants the global fit's design does not determine, with reasons."""
    for n in ("B0", "P"):
        if n in stderr and n not in null and not stderr[n] < abs(vals[n]):
            null[n] = (
                f"not determined by the design: its standard error ({stderr[n]:.3g}) is "
                f"not smaller than its value ({vals[n]:.3g})"
            )
    if "P" in null:
        # c = C0 <M> P v/(v+v0)^2: without P, C0 and v0 are only known in combination with it.
        for n in ("C0", "v0"):
            null.setdefault(n, "P is not determined, and C0 enters H only through C0 P")
    if "C0" in names and "v0" in names and "v0" not in null:
        zc = vals["C0"] / stderr["C0"]
        if zc < 3:
            null["v0"] = (
                f"C0 is not significantly positive (C0/stderr = {zc:.2g}): the damping c is "
                "compatible with 0, so v0 is not determined"
            )


def _profile_v0(res, v0):
    """The 1σ and 2σ profile-likelihood interval of v0 (or the reason it failed)."""
    try:
        import lmfit

        ci = lmfit.conf_interval(res, res, p_names=["v0"], sigmas=[1, 2])
        pts = sorted(ci["v0"], key=lambda t: t[1])
        lo = [val for p, val in pts if val < v0]
        hi = [val for p, val in pts if val > v0]
        # conf_interval lists the limits from the widest below to the widest above.
        return {
            "2sigma": [lo[0], hi[-1]],
            "1sigma": [lo[-1], hi[0]],
            "method": "lmfit.conf_interval (F-test profile of chi-square)",
        }
    except Exception as exc:  # noqa: BLE001 - an interval that fails is reported, not fatal
        return {"reason": f"profile interval failed: {exc}"}


# ----------------------------------------------------------------------------- G check
def g_check(g_runs, values, covar=None, names=(), tau2=None):
    """G predicted from b = B0 v, c (the law) and P/χ against the measured G (the paper's Fig. 7).

    Parameters
    ----------
    g_runs : pandas.DataFrame
        The G rows (see :func:`select_runs`).
    values : dict
        B0 [kg m-1 s-1], C0 [m2 kg-1], v0 [m s-1], P [N m-2], chi [1].
    covar : array_like, optional
        Covariance of the parameters `names` (propagated into the prediction's uncertainty).
    names : sequence of str
        Order of `covar`.
    tau2 : dict, optional
        Relative run-to-run variances {B0, C0, P} of the sand (:func:`run_effects`): a G run is a
        single run, so its prediction's uncertainty includes the sand's spread. [1]

    Returns
    -------
    (pandas.DataFrame, dict)
        Per run: run_id, omega, G_re, G_im, G_stderr, G_pred_re, G_pred_im, z_re, z_im and
        z = sqrt((z_re² + z_im²)/2) (RMS of the two components' residuals in σ, ~1 when G follows
        the laws); and the summary: chisqr, ndata (2 per run), p_value.
    """
    cols = [
        "run_id",
        "omega",
        "velocity",
        "plowed_mass",
        "G_re",
        "G_im",
        "G_stderr",
        "G_pred_re",
        "G_pred_im",
        "z_re",
        "z_im",
        "z",
    ]
    if len(g_runs) == 0:
        return pd.DataFrame(columns=cols), {"reason": "no rippled_horizontal run with a finite G"}
    if any(
        values.get(k) is None or not np.isfinite(values.get(k))
        for k in ("B0", "C0", "v0", "P", "chi")
    ):
        return pd.DataFrame(columns=cols), {
            "reason": "G cannot be predicted: B0, C0, v0, P or chi is undetermined"
        }
    if not values["chi"] > 0:
        return pd.DataFrame(columns=cols), {
            "reason": f"G cannot be predicted: G = b + i(c w - P v/(chi w)) needs chi > 0, "
            f"measured chi = {values['chi']:.3g}"
        }
    w, v, M = (g_runs[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    Gp = G_law(w, v, M, values["chi"], values["B0"], values["C0"], values["v0"], values["P"])
    var_re = var_im = 0.0
    if covar is not None and len(names):
        # Numerical derivatives of the prediction (chi included when it is in `names`).
        base = dict(values)
        J = []
        for n in names:
            h = 1e-6 * (abs(base[n]) or 1.0)
            up = dict(base, **{n: base[n] + h})
            J.append((G_law(w, v, M, up["chi"], up["B0"], up["C0"], up["v0"], up["P"]) - Gp) / h)
        J = np.array(J)  # (p, n)
        C = np.asarray(covar)
        var_re = np.einsum("in,ij,jn->n", J.real, C, J.real)
        var_im = np.einsum("in,ij,jn->n", J.imag, C, J.imag)
    se = g_runs["G_stderr"].to_numpy(float)
    if tau2:
        # one run's own sand: its b, c, P deviate from the laws' by the spread (randeff)
        A = randeff.effect_coefficients(
            w,
            v,
            M,
            values["B0"],
            values["C0"],
            values["v0"],
            values["P"],
            is_g=np.ones(w.size, bool),
            chi=values["chi"],
        )
        extra = A @ np.array([tau2[k] for k in randeff.RUN_EFFECTS])
        var_re, var_im = var_re + extra[: w.size], var_im + extra[w.size :]
    zr = (g_runs["G_re"].to_numpy(float) - Gp.real) / np.sqrt(se**2 + var_re)
    zi = (g_runs["G_im"].to_numpy(float) - Gp.imag) / np.sqrt(se**2 + var_im)
    df = pd.DataFrame(
        {
            "run_id": g_runs["run_id"].to_numpy(),
            "omega": w,
            "velocity": v,
            "plowed_mass": M,
            "G_re": g_runs["G_re"].to_numpy(float),
            "G_im": g_runs["G_im"].to_numpy(float),
            "G_stderr": se,
            "G_pred_re": Gp.real,
            "G_pred_im": Gp.imag,
            "z_re": zr,
            "z_im": zi,
            "z": np.sqrt((zr**2 + zi**2) / 2),
        }
    )
    chisqr = float(np.sum(zr**2 + zi**2))
    nd = 2 * len(df)
    return df[cols], {
        "chisqr": chisqr,
        "ndata": nd,
        "redchi": chisqr / nd,
        "p_value": distributions.chi2_sf(chisqr, nd),
        "method": "G = b + i(c w - P v/(chi w)) with b, c from the fitted laws; "
        "z includes the prediction's propagated uncertainty"
        + (" and the sand's run-to-run spread of b, c, P (one run)" if tau2 else ""),
    }


# ----------------------------------------------------------------------------- result object
class LazyFits(Mapping):
    """Name -> lmfit JSON string, serialising each lmfit result only when first read.

    lmfit's ``ModelResult.dumps`` pickles its symbol table, which costs more than the fits
    themselves; a campaign only pays it when the JSON is read or saved, and
    :meth:`CampaignFit.save` encodes each of the symbols once for all its fits.
    """

    def __init__(self, items=None):
        self._items = dict(items or {})

    def __getitem__(self, name):
        val = self._items[name]
        if not isinstance(val, str):
            val = self._items[name] = val.dumps()
        return val

    def __iter__(self):
        return iter(self._items)

    def __len__(self):
        return len(self._items)

    def __setitem__(self, name, value):
        self._items[name] = value

    def __reduce__(self):
        return (dict, (dict(self.items()),))

    def __repr__(self):
        return f"LazyFits({list(self._items)})"


@dataclass
class CampaignFit:
    """The result of :func:`fit_campaign`.

    Attributes
    ----------
    constants : dict
        The constants.json content.
    groups : pandas.DataFrame
        One row per (plowed_mass, velocity) group.
    g_check : pandas.DataFrame
        Measured against predicted G, per rippled_horizontal run.
    fits : dict
        Name -> lmfit JSON string (ModelResult.dumps or Parameters.dumps).
    tier : str
        "fast" or "accurate".
    """

    constants: dict
    groups: pd.DataFrame
    g_check: pd.DataFrame
    fits: Mapping = field(default_factory=LazyFits)
    tier: str = "accurate"

    @property
    def record(self):
        """The constants as the results layer's :class:`~washfit.records.results.Constants`."""
        return Constants.from_json(self.constants)

    def value(self, name):
        """Value of constant `name` (None when undetermined)."""
        return self.record.value(name)

    def stderr(self, name):
        """Standard error of constant `name` (None when undetermined)."""
        return self.record.stderr(name)

    def save(self, out_dir):
        """Write constants.json, groups.csv, gcheck.csv and ``fits/*.json`` atomically.

        Parameters
        ----------
        out_dir : str or path-like
            Destination folder (created).

        Returns
        -------
        list of pathlib.Path
            The files written.

        Raises
        ------
        OSError
            When a file cannot be written (earlier files stay complete).
        """
        out = Path(out_dir)
        written = [out / "constants.json", out / "groups.csv", out / "gcheck.csv"]
        self.record.write(written[0])
        atomic.write_text(written[1], self.groups.to_csv(index=False))
        atomic.write_text(written[2], self.g_check.to_csv(index=False))
        with _callables_encoded_once():
            for name, text in self.fits.items():
                p = out / "fits" / f"{name}.json"
                atomic.write_text(p, text if text.endswith("\n") else text + "\n")
                written.append(p)
        return written


@contextlib.contextmanager
def _callables_encoded_once():
    """lmfit's JSON encoding of each callable computed once while the block runs.

    ``Parameters.dumps`` encodes its interpreter's symbols (scipy.special's erf, wofz, ...: the
    same objects in every fit) with dill, whose pickler looks each ufunc up in every loaded
    module, for two ``Parameters`` per fit: most of a laws stage's time. One object's encoding
    does not change while nothing is imported, so reusing it writes the same bytes. Without lmfit
    loaded (no lmfit result to dump) this does nothing.
    """
    parameter = sys.modules.get("lmfit.parameter")
    encode = getattr(parameter, "encode4js", None)
    if encode is None:
        yield
        return
    memo = {}

    def once(obj):
        if not callable(obj):
            return encode(obj)
        hit = memo.get(id(obj))
        if hit is None:
            hit = memo[id(obj)] = (obj, encode(obj))  # obj held: its id stays its own
        return dict(hit[1])

    parameter.encode4js = once
    try:
        yield
    finally:
        parameter.encode4js = encode


def _params_json(values, stderr, units=None):
    """Fixed values and stderr as lmfit ``Parameters`` JSON, written without importing lmfit.

    The fast tier fits in closed form: importing lmfit (and scipy.stats with it) only to
    serialise its numbers would cost more than its laws stage. The record is what
    ``Parameters.dumps`` writes, less the interpreter's default symbols (lmfit's scipy
    functions, pickled), which ``Parameters().loads`` provides itself (tests/laws/test_laws.py).
    """
    params = []
    for k, val in values.items():
        if val is None or not np.isfinite(val):
            continue
        v = float(val)
        # Parameter.__getstate__: name, value, vary, expr, min, max, brute_step, stderr,
        # correl, init_value, user_data
        params.append(
            [
                k,
                v,
                False,
                None,
                -math.inf,
                math.inf,
                None,
                finite_or_none(stderr.get(k)),
                None,
                v,
                None,
            ]
        )
    return json.dumps({"unique_symbols": {p[0]: p[1] for p in params}, "params": params})


_STDERR_METHOD = {
    "random_effects": "random effects: each run (or group) counts with its variance plus the "
    "between-run variance tau2 (REML), which is in the stderr; spread = tau. A mean of fewer "
    f"than {meta.HK_MAX_DF + 1} runs has a modified Hartung-Knapp error: a plain stderr whose t "
    "degrees of freedom are its df (interval_68 the 1 sigma interval). A law whose Q has "
    f"p < {LACK_OF_FIT_ALPHA:g} is widened as laws.lack_of_fit records",
    "weighted": "from the runs' stderr, scaled by max(1, sqrt(redchi))",
}


def _sub_covariance(names, cov, want, stderr):
    """Covariance of `want` from (names, cov); a name outside it is independent with `stderr`."""
    names = list(names)
    C = np.zeros((len(want), len(want)))
    for i, a in enumerate(want):
        for j, b in enumerate(want):
            if cov is not None and a in names and b in names:
                C[i, j] = cov[names.index(a), names.index(b)]
            elif i == j:
                C[i, j] = stderr.get(a, 0.0) ** 2
    return C


def _full_covariance(names, cov, corr, effects, chi, mu):
    """The global fit's covariance extended by χ and μ, with their covariance through the sand.

    The sand of a run moves its χ (or μ) and its P together (:func:`washfit.laws.randeff.shared_run_
    covariance`), so the constants of one campaign are correlated with its χ and μ when the
    runs' spread is not 0. Returns (names, cov, correlation record); unchanged without χ or μ.
    """
    extra = [
        (n, r)
        for n, r in (("chi", chi), ("mu", mu))
        if r.get(n) is not None and r.get(f"{n}_stderr")
    ]
    if cov is None or not extra:
        return names, cov, corr
    names = list(names)
    k = len(names)
    full = np.zeros((k + len(extra), k + len(extra)))
    full[:k, :k] = cov
    usable = bool(effects) and effects.get("gain") is not None
    for j, (n, r) in enumerate(extra):
        full[k + j, k + j] = r[f"{n}_stderr"] ** 2
        if usable and (r.get("spread") or 0) > 0:
            cross = randeff.shared_run_covariance(
                effects["gain"],
                effects["model_im"],
                effects["run_ids"],
                r.get("weights") or {},
                r[n],
                r["spread"] ** 2,
            )
            full[:k, k + j] = full[k + j, :k] = cross
    names += [n for n, _ in extra]
    return names, full, {"names": names, "matrix": _correlation(full).tolist()}


def _tau2(effects):
    """{B0, C0, P} relative τ² of the run-to-run effects, or None."""
    return effects.get("tau2") if effects and effects.get("values") is not None else None


def _add_spreads(const, effects, chi, mu):
    """The constants' ``spread`` {value, stderr, unit}: the sand's run-to-run standard deviation."""
    t2 = _tau2(effects)
    if t2 is not None:
        tcov = np.asarray(effects["tau2_covar"], float)
        for i, k in enumerate(randeff.RUN_EFFECTS):
            e = const[k]
            if e["value"] is None:
                continue
            sp, sp_se = randeff.relative_spread(e["value"], e["stderr"], t2[k], tcov[i, i])
            e["spread"] = Spread(
                sp,
                _f(sp_se),
                e["unit"],
                "run-to-run standard deviation: relative random effect of every "
                "H run (REML) times the value",
            ).to_json()
    for name, res in (("chi", chi), ("mu", mu)):
        if const[name]["value"] is not None and res.get("spread") is not None:
            const[name]["spread"] = Spread(
                float(res["spread"]),
                _f(res.get("spread_stderr")),
                const[name]["unit"],
                "run-to-run standard deviation tau of the runs' values (REML)",
            ).to_json()


def _heterogeneity(effects, chi, mu, blaw, wlaw):
    """The heterogeneity tests of every pool (Cochran's Q, p-value, I², τ²), by aggregate."""
    out = {
        "chi": chi.get("heterogeneity"),
        "mu": mu.get("heterogeneity"),
        "b_law": blaw.get("heterogeneity"),
        "omega_c_law": wlaw.get("heterogeneity"),
    }
    if effects:
        out["runs_H"] = (
            {"reason": effects["reason"]}
            if effects.get("values") is None
            else effects["heterogeneity"] | {"tau2_relative": effects["tau2"]}
        )
    return out


def fit_campaign(runs, tier="accurate", profile=True, use_g=False, pooling="random_effects"):
    """Fit the campaign's lift-force laws: B0, C0, v0, P, χ, μ, ρ with uncertainties.

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (runs.csv columns); only rows with status "ok" or "warn" are used.
    tier : str or washfit.core.tiers.Tier
        ``fast``: closed-form group fits and two-stage laws. ``accurate``: lmfit group fits and
        one global weighted fit of every H run (analytic Jacobian) with a v0 profile interval
        (the tier's ``group_engine`` and ``laws_route``). [-]
    profile : bool
        Accurate tier: compute the v0 profile-likelihood interval (a few extra fits).
    use_g : bool
        Accurate tier: fit the rippled_horizontal G runs together with H (χ fixed at its
        telemeter value). Off by default, so that the G check stays an independent test.
    pooling : {"random_effects", "weighted"}
        How every aggregate over runs and groups is pooled (:data:`POOLINGS`): by default with
        the sand's run-to-run random effects (``spread`` of χ, μ, B0, C0, P in constants.json);
        "weighted" is the inverse-variance route with Birge-scaled errors. [-]

    Returns
    -------
    CampaignFit

    Raises
    ------
    FitError
        When the table has no usable H run or lacks needed columns, or the fits fail.
    washfit.core.tiers.TierError
        When `tier` is unknown (a ValueError).
    """
    tier = resolve_tier(tier)
    _check_pooling(pooling)
    sel = select_runs(runs)
    effects = run_effects(sel["H"], pooling)
    groups, records = fit_groups(sel["H"], engine=tier.group_engine, run_effects=effects)
    gpool = group_pooling(pooling, effects)
    chi = fit_chi(sel["chi"], pooling)
    mu = fit_mu(sel["mu"], pooling)
    blaw = fit_b_law(groups, gpool)
    wlaw = fit_omega_c_law(groups, pooling=gpool)
    if tier.laws_route == "two_stage":
        law = _two_stage_laws(groups, blaw, wlaw, records, gpool)
        _two_stage_covariance(law, sel["H"], groups, effects, chi, mu)
    else:
        law = _global_laws(sel, groups, chi, mu, profile, use_g, records, pooling)
    # the global fit's own run effects (with the G runs when they take part), else the H runs'
    law["effects"] = law["effects"] or effects
    law["pooling"], law["group_pooling"] = pooling, gpool
    const = _law_constants(law, chi, mu)
    gdf, gsum = _g_check_of(sel["G"], const, law)
    const.update(_fit_provenance(runs, sel, groups, tier, law, chi, mu, blaw, wlaw, gsum))
    return CampaignFit(
        constants=_clean(const), groups=groups, g_check=gdf, fits=LazyFits(records), tier=tier.name
    )


def _law(
    vals,
    se,
    nulls,
    method,
    stats_,
    corr=None,
    profile_v0=None,
    cov_names=(),
    cov=None,
    use_g=False,
    effects=None,
):
    """What a laws route hands on: values, errors, reasons, method, statistics, covariance."""
    return {
        "vals": vals,
        "se": se,
        "nulls": nulls,
        "method": method,
        "stats": stats_,
        "corr": corr,
        "profile_v0": profile_v0,
        "cov_names": cov_names,
        "cov": cov,
        "use_g": use_g,
        "effects": effects,
    }


def _two_stage_laws(groups, blaw, wlaw, records, pooling="random_effects"):
    """Fast route: B0, C0, v0 from (pooled) lines through the groups, P their pooled mean."""
    vals = {"B0": blaw["B0"], "C0": wlaw.get("C0"), "v0": wlaw.get("v0")}
    se = {"B0": blaw["B0_stderr"], "C0": wlaw.get("C0_stderr"), "v0": wlaw.get("v0_stderr")}
    dfs = {"B0": blaw.get("df"), "C0": wlaw.get("df"), "v0": wlaw.get("df")}
    gP = groups[np.isfinite(groups["P"]) & (groups["P_stderr"] > 0)]
    if len(gP):
        Pg = gP["P"].to_numpy(float)
        fitP = _pooled_fit(np.ones(Pg.size), Pg, gP["P_stderr"].to_numpy(float), pooling)
        vals["P"], se["P"], hetP = (
            float(fitP.coef[0]),
            math.sqrt(fitP.cov[0, 0]),
            fitP.heterogeneity,
        )
        dfs["P"], lofP = fitP.df, fitP.named_lack_of_fit(["P"])
    else:
        vals["P"], se["P"], hetP, lofP = None, None, None, None
    nulls = {}
    if vals["C0"] is None:
        nulls["C0"] = nulls["v0"] = wlaw["reason"]
    elif vals["C0"] < 3 * se["C0"]:
        nulls["v0"] = (
            f"C0 is not significantly positive (C0/stderr = {vals['C0'] / se['C0']:.2g}):"
            " the damping c is compatible with 0, so v0 is not determined"
        )
    if vals["P"] is None:
        nulls["P"] = "no group with two or more frequencies: P is not determined"

    def how(lack):
        if pooling == CARRIED and lack and lack["inflated"]:
            return (
                "random-effects (the runs' sand in the groups' errors, and for the law's lack "
                f"of fit, p = {lack['p_value']:.2g}, a tau2 between groups by REML)"
            )
        return {
            "random_effects": "random-effects (REML)",
            CARRIED: "random-effects (the runs' sand in the groups' errors, tau2 0 between groups)",
        }.get(pooling, "weighted")

    method = {
        "B0": f"{how(blaw.get('lack_of_fit'))} line b = B0 v through the origin over the groups",
        "C0": f"{how(wlaw.get('lack_of_fit'))} line omega_c sqrt(<M>) = (v + v0)/sqrt(C0) over "
        "the groups",
        "P": f"{how(lofP)} mean of the groups' P",
    }
    method["v0"] = method["C0"]
    stats_ = {
        "b_law_redchi": blaw["redchi"],
        "omega_c_law_redchi": wlaw.get("redchi"),
        "n_groups": len(groups),
    }
    corr = None
    if "cov" in wlaw:
        cc = wlaw["cov"]
        r = cc[0, 1] / math.sqrt(cc[0, 0] * cc[1, 1])
        corr = {"names": ["C0", "v0"], "matrix": [[1.0, r], [r, 1.0]]}
    records["constants_fast"] = _params_json(vals, se)
    out = _law(vals, se, nulls, method, stats_, corr)
    out["P_heterogeneity"], out["cov_lines"] = hetP, wlaw.get("cov")
    out["df"] = dfs
    out["lack_of_fit"] = {
        "b_law": _applies(blaw.get("lack_of_fit"), ["B0"]),
        "omega_c_law": _applies(wlaw.get("lack_of_fit"), ["C0", "v0"]),
        "P_groups": _applies(lofP, ["P"]),
    }
    return out


def _applies(lack, constants):
    """A lack-of-fit record with the constants whose error bars it sets (None stays None)."""
    return None if lack is None else lack | {"constants": list(constants)}


def _p_gain(h_runs, groups, effects, law):
    """dP/d(Im H_i) of the two-stage P over the H runs, and each run's model Im H.

    A group's P is linear in its runs' Im H (the closed-form WLS of Im H = P v/ω − c ω, which
    b does not enter), and the two-stage P a weighted mean of the groups' P.
    """
    _, se_im = _effective_stderr(h_runs, effects)
    w = h_runs["omega"].to_numpy(float)
    gain, model_im = np.zeros(len(h_runs)), np.full(len(h_runs), np.nan)
    het = law.get("P_heterogeneity") or {}
    tau2 = float(het.get("tau2") or 0.0)
    key = list(zip(groups["plowed_mass"].map(_key), groups["velocity"].map(_key)))
    ok = np.isfinite(groups["P"]) & (groups["P_stderr"] > 0)
    wg = np.where(ok, 1 / (groups["P_stderr"].to_numpy(float) ** 2 + tau2), 0.0)
    wg = wg / wg.sum()
    for (M, v), g in h_runs.groupby(
        [h_runs["plowed_mass"].map(_key), h_runs["velocity"].map(_key)], sort=True
    ):
        at = h_runs.index.get_indexer(g.index)
        if (M, v) not in key:
            continue
        gi = key.index((M, v))
        X = np.column_stack([float(g["velocity"].mean()) / w[at], -w[at]]) / se_im[at, None]
        try:
            G = np.linalg.solve(X.T @ X, X.T / se_im[at])  # rows P, c: d(P, c)/d Im H
        except np.linalg.LinAlgError:
            continue
        row = groups.iloc[gi]
        gain[at] = wg[gi] * G[0]
        model_im[at] = row["P"] * row["velocity"] / w[at] - row["c"] * w[at]
    return gain, model_im


def _two_stage_covariance(law, h_runs, groups, effects, chi, mu):
    """The two-stage route's covariance of P with χ and μ through the runs' shared sand.

    A run's sand moves its χ (or μ) and its P together (:func:`washfit.laws.randeff.shared_run_
    covariance`, the global route's formula, here with the two-stage P's gain). C0 and v0 keep
    their covariance from the ω_c line; the covariances of B0 (Re H only), C0 and v0 with χ and
    μ are 0 to first order (a run's sand on P moves its P and c together, not ω_c), and those
    between the lines and P are not carried (independent, as before).
    """
    if law["vals"].get("P") is None or "P" in law["nulls"]:
        return
    extra = [
        (n, r)
        for n, r in (("chi", chi), ("mu", mu))
        if r.get(n) is not None and r.get(f"{n}_stderr")
    ]
    lines = law.get("cov_lines") is not None and law["vals"].get("C0") is not None
    names = (["C0", "v0"] if lines else []) + ["P"]
    names += [n for n, _ in extra]
    sd = {
        **{k: law["se"][k] for k in ("C0", "v0", "P") if k in names},
        **{n: r[f"{n}_stderr"] for n, r in extra},
    }
    cov = np.diag([sd[n] ** 2 for n in names])
    if lines:
        cov[:2, :2] = law["cov_lines"]
    crossed = False
    if any((r.get("spread") or 0) > 0 for _, r in extra):
        gain, model_im = _p_gain(h_runs, groups, effects, law)
        full_gain = np.concatenate([np.zeros_like(gain), gain])[None, :]
        ip = names.index("P")
        for n, r in extra:
            if (r.get("spread") or 0) > 0:
                c = randeff.shared_run_covariance(
                    full_gain,
                    model_im,
                    list(h_runs["run_id"]),
                    r.get("weights") or {},
                    r[n],
                    r["spread"] ** 2,
                )
                cov[ip, names.index(n)] = cov[names.index(n), ip] = float(c[0])
                crossed = True
    law["cov_names"], law["cov"] = names, cov
    if crossed or law["corr"]:
        law["corr"] = {"names": names, "matrix": _correlation(cov).tolist()}


def _global_laws(sel, groups, chi, mu, profile, use_g, records, pooling="random_effects"):
    """Accurate route: one global fit of every H run (and the G runs with `use_g`)."""
    # G = b + i(c w - P v/(chi w)) divides by chi: a chi of 0 (or below) cannot take part.
    use = use_g and len(sel["G"]) > 0 and chi.get("chi") is not None and chi["chi"] > 0
    gf = global_fit(
        sel["H"],
        profile=profile,
        g_runs=sel["G"] if use else None,
        chi=chi.get("chi") if use else None,
        pooling=pooling,
    )
    records["global"] = gf.pop("record")
    m = "global weighted lmfit fit of every H run, H = -B0 v + i(P v/w - C0 <M> P v w/(v+v0)^2)"
    if use:
        m += "; and every G run, G = B0 v + i(C0 <M> P v w/(v+v0)^2 - P v/(chi w)), chi fixed"
    stats_ = {k: gf[k] for k in ("chisqr", "redchi", "nfree", "ndata", "stderr_scale", "n_g_runs")}
    stats_["n_groups"] = len(groups)
    stats_["n_runs"] = len(sel["H"])
    effects = gf["run_effects"]
    names, cov, corr = _full_covariance(
        gf["names"], gf["covar"], gf["correlation"], effects, chi, mu
    )
    out = _law(
        dict(gf["values"]),
        dict(gf["stderr"]),
        dict(gf["null"]),
        {k: m for k in _GLOBAL},
        stats_,
        corr,
        gf["profile_v0"],
        names,
        cov,
        use,
        effects,
    )
    out["df"] = {}  # the global fit's errors are normal (hundreds of degrees of freedom)
    out["lack_of_fit"] = {"H_law": _applies(gf["lack_of_fit"], gf["names"])}
    return out


def _law_constants(law, chi, mu):
    """The constants' entries (B0, C0, v0, P from the route; chi, mu measured; rho derived)."""
    const = {}
    vals, se, nulls = law["vals"], law["se"], law["nulls"]
    for k in _GLOBAL:
        if k in nulls or vals.get(k) is None:
            const[k] = _null(k, nulls.get(k, "not determined"))
        else:
            const[k] = _entry(k, vals[k], se.get(k), law["method"][k], df=law["df"].get(k))
    if law["profile_v0"] and const["v0"]["value"] is not None:
        const["v0"]["profile_interval"] = law["profile_v0"]
    mean_of = (
        "random-effects mean (REML tau2)" if law["pooling"] == "random_effects" else "weighted mean"
    )
    const["chi"] = (
        _entry(
            "chi",
            chi["chi"],
            chi["chi_stderr"],
            f"{mean_of} of the imposed_flat runs' telemeter ratio",
            df=chi.get("chi_stderr_df"),
        )
        if chi.get("chi") is not None
        else _null("chi", chi["reason"])
    )
    const["mu"] = (
        _entry(
            "mu",
            mu["mu"],
            mu.get("mu_stderr"),
            f"{mean_of} of the runs' mean lift / (<M> g)",
            df=mu.get("mu_stderr_df"),
        )
        if mu.get("mu") is not None
        else _null("mu", mu["reason"])
    )
    const["rho"] = _rho_entry(const, law["cov_names"], law["cov"])
    _add_spreads(const, law["effects"], chi, mu)
    return const


def _rho_entry(const, cov_names=(), cov=None):
    """rho = P/(mu g chi) with its error, or null with the reason."""
    miss = [k for k in ("P", "mu", "chi") if const[k]["value"] is None]
    # mu and chi divide: a measured value of 0 (or below, unphysical) leaves rho undefined.
    bad = [
        f"{k} = {const[k]['value']:.3g}"
        for k in ("mu", "chi")
        if k not in miss and not const[k]["value"] > 0
    ]
    if miss:
        return _null("rho", f"rho = P/(mu g chi) needs {', '.join(miss)}, undetermined")
    if bad:
        return _null(
            "rho", f"rho = P/(mu g chi) is undefined: measured {', '.join(bad)} (must be positive)"
        )
    P_, m_, c_ = (const[k]["value"] for k in ("P", "mu", "chi"))
    rho = P_ / (m_ * GRAVITY * c_)
    # Delta method in absolute form for P (P = 0 is allowed), relative for mu and chi.
    keys = ("P", "mu", "chi")
    se_ = {k: const[k]["stderr"] or 0.0 for k in keys}
    grad = np.array([1 / (m_ * GRAVITY * c_), -rho / m_, -rho / c_])
    C = _sub_covariance(cov_names, cov, ("P", "mu", "chi"), se_)
    var = max(float(grad @ C @ grad), 0.0)
    rho_se = math.sqrt(var)
    return _entry(
        "rho",
        rho,
        rho_se,
        "rho = P/(mu g chi), delta method with "
        + (
            "the covariance of P, mu, chi (shared runs)"
            if "chi" in cov_names
            else "errors of P, mu, chi independent"
        ),
        df=_welch_satterthwaite(var, grad**2 * np.diag(C), [const[k].get("df") for k in keys]),
    )


def _welch_satterthwaite(var, parts, dfs):
    """Effective t degrees of freedom of a sum of error contributions (Welch–Satterthwaite).

    `parts` are the contributions' variances, `dfs` their t degrees of freedom (None: normal,
    infinitely many); None when every contribution is normal, or when the effective df exceeds
    :data:`_NORMAL_DF` (a t that close to the normal).
    """
    finite = [(p, d) for p, d in zip(parts, dfs) if d is not None and p > 0]
    if not finite or not var > 0:
        return None
    df = float(var**2 / sum(p**2 / d for p, d in finite))
    return None if df > _NORMAL_DF else df


def _g_check_of(g_runs, const, law):
    """The G check from the constants, with the global fit's covariance when there is one."""
    gvals = {k: const[k]["value"] for k in ("B0", "C0", "v0", "P", "chi")}
    gnames, gcov = (), None
    cov = law["cov"]
    if cov is not None and all(gvals[k] is not None for k in gvals):
        names = law["cov_names"]
        gnames = [n for n in names if n != "mu"] + ([] if "chi" in names else ["chi"])
        gcov = _sub_covariance(names, cov, gnames, {"chi": const["chi"]["stderr"] or 0.0})
    gdf, gsum = g_check(g_runs, gvals, gcov, gnames, tau2=_tau2(law["effects"]))
    if law["use_g"]:
        gsum["note"] = "the G runs were part of the global fit: this check is not independent"
    return gdf, gsum


def _fit_provenance(runs, sel, groups, tier, law, chi, mu, blaw, wlaw, gsum):
    """constants.json's tier, method, fit statistics, correlation, law tests and G check."""
    wlaw_phase = fit_omega_c_law(groups, "omega_c_phase", pooling=law["group_pooling"])
    nM = sel["H"]["plowed_mass"].map(_key).nunique()
    nv = sel["H"]["velocity"].map(_key).nunique()
    laws = {
        "b_vs_mass": blaw["mass_test"],
        "c_vs_mass": test_c_mass(groups, law["group_pooling"]),
        "chi_vs_velocity": chi.get("velocity_test"),
        "chi_vs_wavenumber": chi.get("wavenumber_test"),
        "omega_c_law": {
            k: _f(wlaw.get(k)) for k in ("C0", "v0", "C0_stderr", "v0_stderr", "df", "redchi")
        }
        | ({"reason": wlaw["reason"]} if "reason" in wlaw else {}),
        "omega_c_phase_law": {
            k: _f(wlaw_phase.get(k)) for k in ("C0", "v0", "C0_stderr", "v0_stderr", "df")
        }
        | ({"reason": wlaw_phase["reason"]} if "reason" in wlaw_phase else {}),
        "b_law": {
            "B0": _f(blaw["B0"]),
            "B0_stderr": _f(blaw["B0_stderr"]),
            "df": _f(blaw.get("df")),
            "redchi": _f(blaw["redchi"]),
        },
        "chi_phase": chi.get("phase"),
    }
    cmass = laws["c_vs_mass"]
    if nM < 2:
        laws["c_vs_mass"] = {
            "exponent": None,
            "stderr": None,
            "reason": "the campaign has a single plowed mass: c proportional to "
            "<M> cannot be tested",
        }
    # each law's lack of fit: the route's laws set the constants' error bars, the others are
    # checks (their own constants in laws.*)
    lack = dict(law.get("lack_of_fit") or {})
    for name, res in (("b_law", blaw), ("omega_c_law", wlaw), ("omega_c_phase_law", wlaw_phase)):
        lack.setdefault(name, _applies(res.get("lack_of_fit"), []))
    lack["c_vs_mass"] = _applies(cmass.pop("lack_of_fit", None) if nM >= 2 else None, [])
    laws["lack_of_fit"] = {k: v for k, v in lack.items() if v is not None}
    return {
        "tier": tier.name,
        "method": {
            "tier": tier.name,
            "groups": _GROUP_METHOD[tier.group_engine],
            "stderr": _STDERR_METHOD[law["pooling"]],
            "pooling": law["pooling"],
            "G_runs_in_fit": bool(law["use_g"]),
        },
        "fit_statistics": law["stats"]
        | {
            "chi_redchi": _f(chi.get("redchi")),
            "n_velocities": int(nv),
            "heterogeneity": _heterogeneity(law["effects"], chi, mu, blaw, wlaw),
            "n_masses": int(nM),
            "n_rows": {
                "input": len(runs),
                "ok_or_warn": int(sel["n_ok"]),
                **{k: len(sel[k]) for k in ("H", "G", "chi", "mu")},
            },
        },
        "correlation": law["corr"],
        "laws": laws,
        "g_check": gsum,
    }
