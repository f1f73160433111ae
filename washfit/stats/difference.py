"""Is one estimate different from another? Tests of differences, and Holm's adjustment.

Two campaigns (two sands, two rigs) each report a constant with its standard error, which
already carries the sand's run-to-run scatter when it was pooled with a random effect
(:mod:`washfit.stats.meta`), and sometimes Student-t degrees of freedom (a Hartung–Knapp error
of k − 1). The two estimates are independent, so the difference d = a − b has

    se_d² = se_a² + se_b²,

and d / se_d is normal when both errors are, else Student-t with the Welch–Satterthwaite degrees
of freedom (Welch 1947)

    ν = se_d⁴ / (se_a⁴/ν_a + se_b⁴/ν_b),

an error with ν = ∞ (normal) adding nothing to the denominator. When many constants are compared
at once, one p below 0.05 is expected by chance among twenty: :func:`holm` adjusts the family's
p-values (Holm 1979), which controls the chance of any false finding without assuming the tests
independent (the constants of one fit are correlated).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.stats.distributions import two_sided_p

__all__ = ["difference", "holm", "mean_difference", "welch_df"]


def _df(df):
    # None, NaN or inf: a normal error (infinite degrees of freedom).
    return math.inf if df is None or not math.isfinite(float(df)) else float(df)


def welch_df(se_a, se_b, df_a=None, df_b=None):
    """Welch–Satterthwaite degrees of freedom of se_a² + se_b². [1]

    Parameters
    ----------
    se_a, se_b : float
        The two standard errors. [any unit, the same]
    df_a, df_b : float or None
        Their Student-t degrees of freedom; None (or inf): normal. [1]

    Returns
    -------
    float or None
        ν, None when both errors are normal (the difference is then normal too).

    Raises
    ------
    ValueError
        When a degree of freedom is not positive.
    """
    fa, fb = _df(df_a), _df(df_b)
    if fa <= 0 or fb <= 0:
        raise ValueError(f"degrees of freedom must be positive, got {df_a!r} and {df_b!r}")
    if math.isinf(fa) and math.isinf(fb):
        return None
    den = (0.0 if math.isinf(fa) else se_a**4 / fa) + (0.0 if math.isinf(fb) else se_b**4 / fb)
    if den == 0:  # the t-distributed error is 0: only the normal one counts
        return None
    return float((se_a**2 + se_b**2) ** 2 / den)


def difference(a, se_a, b, se_b, df_a=None, df_b=None):
    """The difference a − b of two independent estimates, its error and its two-sided test.

    Parameters
    ----------
    a, b : float
        The estimates. [any unit, the same]
    se_a, se_b : float
        Their standard errors. [unit of a]
    df_a, df_b : float or None
        Their Student-t degrees of freedom; None: normal errors. [1]

    Returns
    -------
    dict
        ``difference`` a − b [unit of a], ``stderr`` [unit of a], ``df`` (None: normal) [1],
        ``z`` = difference / stderr [1], ``p_value`` of |z| this large when a = b [1],
        ``test`` ("z" or "t"). NaN where an input is missing or an error is not positive.

    Raises
    ------
    ValueError
        When a degree of freedom is not positive.
    """
    vals = [float("nan") if x is None else float(x) for x in (a, se_a, b, se_b)]
    a, se_a, b, se_b = vals
    d = a - b
    if not all(math.isfinite(x) for x in vals) or se_a < 0 or se_b < 0 or se_a + se_b == 0:
        return {
            "difference": d,
            "stderr": math.nan,
            "df": None,
            "z": math.nan,
            "p_value": math.nan,
            "test": None,
        }
    se = math.hypot(se_a, se_b)
    df = welch_df(se_a, se_b, df_a, df_b)
    z = d / se
    return {
        "difference": d,
        "stderr": se,
        "df": df,
        "z": z,
        "p_value": two_sided_p(z, df),
        "test": "z" if df is None else "t",
    }


def mean_difference(d, se=None):
    """The mean of paired differences d_i (one per matched condition) and its two-sided test.

    With errors, the d_i are pooled with a random effect (:func:`washfit.stats.meta.pool`,
    REML τ², the modified Hartung–Knapp error with k − 1 degrees of freedom below 30): the
    conditions may differ by more than their errors say. Without, the one-sample t test: mean,
    s/√k, k − 1 degrees of freedom.

    Parameters
    ----------
    d : array_like
        Differences, NaN ones dropped. [any unit]
    se : array_like, optional
        Their standard errors. [unit of d]

    Returns
    -------
    dict
        ``difference`` (mean) [unit of d], ``stderr`` [unit of d], ``df`` (None: normal) [1],
        ``z``, ``p_value`` [1], ``test`` ("z" or "t"), ``k`` differences used [1], ``tau`` the
        conditions' spread of d (None without errors) [unit of d]. NaN when fewer than two
        differences (one: its own test, when it has an error).

    Raises
    ------
    ValueError
        When `se` has another length than `d`.
    """
    d = np.asarray(d, float).ravel()
    s = None if se is None else np.asarray(se, float).ravel()
    if s is not None and s.shape != d.shape:
        raise ValueError(f"se has {s.size} values for {d.size} differences")
    ok = np.isfinite(d) if s is None else np.isfinite(d) & np.isfinite(s) & (s > 0)
    d = d[ok]
    s = None if s is None else s[ok]
    k = int(d.size)
    out = {"k": k, "tau": None}
    if s is not None and k >= 2:
        from washfit.stats.meta import pool

        p = pool(d, s)
        mean, err, df = float(p.estimate[0]), float(p.stderr[0]), p.stderr_df
        out["tau"] = math.sqrt(p.tau2)
    elif s is not None and k == 1:
        mean, err, df = float(d[0]), float(s[0]), None
    elif k >= 2 and np.std(d, ddof=1) > 0:
        mean, err, df = float(d.mean()), float(np.std(d, ddof=1) / math.sqrt(k)), k - 1
    else:
        mean = float(d.mean()) if k else math.nan
        return {
            **out,
            "difference": mean,
            "stderr": math.nan,
            "df": None,
            "z": math.nan,
            "p_value": math.nan,
            "test": None,
        }
    z = mean / err
    return {
        **out,
        "difference": mean,
        "stderr": err,
        "df": None if df is None else float(df),
        "z": z,
        "p_value": two_sided_p(z, df),
        "test": "z" if df is None else "t",
    }


def holm(p_values):
    """Holm's step-down adjustment of a family of p-values (NaN ones left out, kept NaN). [1]

    The i-th smallest of the m finite p-values becomes max over j ≤ i of min(1, (m − j + 1) p_(j)):
    reject where the adjusted p is below the level, and the chance of any false rejection in the
    family stays below it.

    Parameters
    ----------
    p_values : array_like
        The family's p-values. [1]

    Returns
    -------
    numpy.ndarray
        Adjusted p-values, in the input's order. [1]

    Raises
    ------
    ValueError
        When a p-value lies outside [0, 1].
    """
    p = np.asarray(p_values, float).ravel()
    fin = np.isfinite(p)
    if np.any((p[fin] < 0) | (p[fin] > 1)):
        raise ValueError(f"p-values must lie in [0, 1], got {p[fin].tolist()}")
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(fin)
    order = idx[np.argsort(p[idx], kind="stable")]
    m = order.size
    adj = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(adj)
    return out
