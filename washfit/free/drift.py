"""The drift test: each free run's measured drift per lap against the model's -arg R / k.

A second test of the model beside sigma (washfit's, not the paper's; docs/physics.md, "The
one-passage factor R"). runs.csv holds the measured drift of every free run (``drift``,
``drift_stderr``: the analysed mode's phase advance per lap over its linear window,
:mod:`washfit.free.freeplow`); this module sets it against the prediction from the fitted
constants at the run's (v, m, k), with the prediction's error propagated from the constants'
covariance, and sums the campaign's agreement into one chi-square.

The statistic: z_i = r_i / sd(r_i), r_i = drift_i - drift_predicted_i, whose covariance is the
measurements' variances on the diagonal plus J C J^T (J the gradient of the predictions in the
constants, C their covariance): the prediction errors of all runs share the constants, so the z's
are correlated. chi2 = sum z_i^2 (nothing is fitted to the drifts, so its mean is n); under the
model it is a sum of eigenvalue-weighted chi2_1 variables (the eigenvalues of the z's correlation
matrix), whose tail p is taken from the scaled chi-square of the same mean and variance
(Satterthwaite): chi2 / g ~ chi2_h, g = sum lambda^2 / n, h = n^2 / sum lambda^2 (the effective
number of independent runs). A p below :data:`P_FAIL` says the measured drifts are not the model's
within their errors. Beside it, ``chi2_full`` = r^T Cov^-1 r on n degrees of freedom: it asks
whether the residuals lie along the constants' directions, and when the measurements are far more
precise than the constants it also rejects approximations below the constants' errors (-arg R / k
is the first order in the track's delay of the exact per-lap drift, ~0.3 % off), so it is reported,
not used for the verdict.
"""

from __future__ import annotations

import numpy as np

from washfit.records import schema

__all__ = ["P_FAIL", "drift_table", "drift_test"]

#: Below this p the drift test fails (the drifts disagree with the model). [1]
P_FAIL = 0.01

_COLUMNS = [
    "run_id",
    "scene",
    "velocity",
    "plow_mass",
    "wavenumber",
    "drift",
    "drift_stderr",
    "drift_predicted",
    "drift_predicted_stderr",
    "z",
]


def _rows(runs):
    # free runs (the scenes routed to the free-plow analysis) with a finite drift and k
    if runs is None or len(runs) == 0 or "drift" not in runs or "scene" not in runs:
        return None
    free = [s for s in schema.scene_names() if schema.scene(s).route == "freeplow"]
    r = runs[runs["scene"].isin(free)].copy()
    for c in ("drift", "drift_stderr", "wavenumber", "velocity", "plow_mass"):
        if c not in r:
            return None
        r[c] = r[c].astype(float)
    ok = (
        np.isfinite(r["drift"])
        & (r["drift_stderr"] > 0)
        & (r["wavenumber"] > 0)
        & (r["velocity"] > 0)
        & (r["plow_mass"] > 0)
    )
    r = r[ok]
    return None if r.empty else r.reset_index(drop=True)


def _prediction(r, pc, g):
    """Predicted drifts, their gradient in the basis parameters and the basis covariance."""
    from washfit.model.drift import drift_per_lap
    from washfit.model.stability import _to_constants

    k, m, v = (r[c].to_numpy(float) for c in ("wavenumber", "plow_mass", "velocity"))
    x0 = np.asarray(pc["basis_values"], dtype=float)

    def fun(x):
        return drift_per_lap(k, m, v, **_to_constants(pc["basis"], x, g), g=g)

    d0 = fun(x0)
    C = pc["covariance"]
    if C is None:
        return d0, None, None
    h = 1e-6 * np.where(x0 != 0, np.abs(x0), 1.0)
    J = np.empty((d0.size, x0.size))
    for i in range(x0.size):
        e = np.zeros(x0.size)
        e[i] = h[i]
        J[:, i] = (fun(x0 + e) - fun(x0 - e)) / (2 * h[i])
    return d0, J, np.asarray(C, dtype=float)


def drift_table(runs, constants, g=None):
    """Measured drift per lap of every free run against the model's prediction.

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows; free runs with a finite ``drift``, ``drift_stderr`` and ``wavenumber``
        are used.
    constants : dict or washfit.records.results.Constants
        constants.json content (values, standard errors and correlations).
    g : float, optional
        Gravity (default the glossary's). [m s-2]

    Returns
    -------
    pandas.DataFrame
        run_id, scene, velocity [m s-1], plow_mass [kg], wavenumber [m-1], drift and
        drift_stderr (measured) [m], drift_predicted and drift_predicted_stderr [m],
        z = (drift - drift_predicted) / sqrt(drift_stderr^2 + drift_predicted_stderr^2) [1];
        the attribute ``attrs["covariance"]`` holds the residuals' covariance [m2].

    Raises
    ------
    washfit.core.errors.StabilityError
        When `constants` cannot be read or a constant is missing.
    """
    import pandas as pd

    from washfit.core.errors import StabilityError
    from washfit.core.glossary import G
    from washfit.model.stability import parse_constants

    g = G if g is None else g
    r = _rows(runs)
    if r is None:
        return pd.DataFrame(columns=_COLUMNS)
    pc = parse_constants(constants, g)
    if pc["missing"]:
        raise StabilityError("drift_predicted needs " + ", ".join(sorted(pc["missing"])))
    d0, J, C = _prediction(r, pc, g)
    r["drift_predicted"] = d0
    se_m = r["drift_stderr"].to_numpy(float)
    cov = np.diag(se_m**2)
    if J is not None:
        cp = J @ C @ J.T
        r["drift_predicted_stderr"] = np.sqrt(np.maximum(np.diag(cp), 0.0))
        cov = cov + cp
    else:
        r["drift_predicted_stderr"] = 0.0
    r["z"] = (r["drift"] - d0) / np.sqrt(np.diag(cov))
    out = r[_COLUMNS].copy()
    out.attrs["covariance"] = cov
    return out


def drift_test(runs, constants, g=None):
    """The campaign's drift test: per run measured vs predicted, and one chi-square.

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows (see :func:`drift_table`).
    constants : dict or washfit.records.results.Constants
        constants.json content.
    g : float, optional
        Gravity. [m s-2]

    Returns
    -------
    dict
        For stability.json: ``status`` ("passed", "failed", or "undetermined" with ``reason``),
        ``chi2`` (sum of z^2; also ``chi2_diagonal``) [1], ``dof`` (runs) [1],
        ``effective_dof`` [1], ``p`` (Satterthwaite, the verdict's) [1], ``chi2_full`` and
        ``p_full`` (r^T Cov^-1 r on dof) [1], ``p_fail`` [1], ``meaning`` (in words), ``runs``
        (one entry per run: the columns of :func:`drift_table`).

    Raises
    ------
    This function does not raise: a missing constant or no free run gives "undetermined".
    """
    from washfit.core.checks import finite_or_none
    from washfit.core.errors import StabilityError

    out = {
        "status": "undetermined",
        "reason": "",
        "chi2": None,
        "chi2_diagonal": None,
        "dof": 0,
        "effective_dof": None,
        "p": None,
        "chi2_full": None,
        "p_full": None,
        "p_fail": P_FAIL,
        "meaning": "",
        "runs": [],
    }
    try:
        tab = drift_table(runs, constants, g)
    except StabilityError as exc:
        out["reason"] = f"no predicted drift: {exc}"
        return out
    if tab.empty:
        out["reason"] = "no free run with a measured drift"
        return out
    out["runs"] = [
        {c: (finite_or_none(v) if isinstance(v, float) else v) for c, v in row.items()}
        for row in tab.to_dict(orient="records")
    ]
    from scipy.stats import chi2 as chi2_dist  # here: not on the fast path

    rvec = (tab["drift"] - tab["drift_predicted"]).to_numpy(float)
    cov = tab.attrs["covariance"]
    z = tab["z"].to_numpy(float)
    n = int(rvec.size)
    chi2 = float(np.sum(z**2))
    sd = np.sqrt(np.diag(cov))
    lam = np.clip(np.linalg.eigvalsh(cov / np.outer(sd, sd)), 0.0, None)
    g = float(np.sum(lam**2)) / n
    h = n * n / float(np.sum(lam**2))
    p = float(chi2_dist.sf(chi2 / g, h))
    try:
        full = float(rvec @ np.linalg.solve(cov, rvec))
        p_full = float(chi2_dist.sf(full, n))
    except np.linalg.LinAlgError:
        full = p_full = None
    out.update(
        chi2=chi2,
        chi2_diagonal=chi2,
        dof=n,
        effective_dof=h,
        p=p,
        chi2_full=full,
        p_full=p_full,
        status="failed" if p < P_FAIL else "passed",
    )
    verdict = (
        f"p = {p:.2g} < {P_FAIL}: the drifts disagree with the model's -arg R / k"
        if p < P_FAIL
        else f"p = {p:.2g}: the drifts agree with the model's -arg R / k"
    )
    out["meaning"] = (
        f"sum of z^2 = {chi2:.3g} over {n} runs (mean {n} when the measured drifts are the "
        f"model's within their errors; the z's share the constants' errors, worth {h:.3g} "
        f"independent runs): {verdict}"
    )
    return out
