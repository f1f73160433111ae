"""The few distribution functions washfit's pools and tests need, without scipy.stats.

Importing ``scipy.stats`` is slow (its distributions are built, and their docstrings
processed, at import); these are the same ``scipy.special`` kernels that
``scipy.stats``' ``norm``, ``chi2`` and ``t`` call for these quantities, so the values are the
same floats (tests/stats/test_distributions.py compares them bit for bit). Scalars in, floats out.
A Student-t function given ``df = inf`` is the normal one (``scipy.stats.t`` does the same).
"""

from __future__ import annotations

import math

from scipy import special

__all__ = ["chi2_ppf", "chi2_sf", "norm_cdf", "norm_sf", "t_cdf", "t_ppf", "t_sf", "two_sided_p"]


def norm_cdf(x):
    """Standard normal CDF Φ(x) (``scipy.stats.norm.cdf``). [1]

    Parameters
    ----------
    x : float
        Argument. [1]

    Returns
    -------
    float
    """
    return float(special.ndtr(x))


def norm_sf(x):
    """Standard normal survival function 1 − Φ(x) = Φ(−x) (``scipy.stats.norm.sf``), x as
    :func:`norm_cdf`. [1]
    """
    return float(special.ndtr(-x))


def chi2_sf(x, df):
    """χ² survival function P(X > x) with `df` degrees of freedom (``scipy.stats.chi2.sf``). [1]

    Parameters
    ----------
    x : float
        Argument (1 at and below 0, the support's edge, as ``scipy.stats``). [1]
    df : float
        Degrees of freedom, > 0. [1]

    Returns
    -------
    float
    """
    if math.isnan(x) or math.isnan(df) or not df > 0:
        return math.nan
    return 1.0 if x <= 0 else float(special.chdtrc(df, x))


def chi2_ppf(q, df):
    """χ² quantile: x with P(X ≤ x) = q (``scipy.stats.chi2.ppf``). [1]

    Parameters
    ----------
    q : float
        Probability in [0, 1]. [1]
    df : float
        Degrees of freedom, > 0. [1]

    Returns
    -------
    float
    """
    return _quantile(q, df, 0.0, math.inf, lambda: 2 * special.gammaincinv(df / 2, q))


def t_ppf(q, df):
    """Student-t quantile with `df` degrees of freedom (``scipy.stats.t.ppf``). [1]

    Parameters
    ----------
    q, df : float
        As :func:`chi2_ppf`: probability in [0, 1], degrees of freedom > 0. [1]

    Returns
    -------
    float
    """
    return _quantile(q, df, -math.inf, math.inf, lambda: special.stdtrit(df, q))


def t_cdf(x, df):
    """Student-t CDF with `df` degrees of freedom (``scipy.stats.t.cdf``; normal at df = inf). [1]

    Parameters
    ----------
    x : float
        Argument. [1]
    df : float
        Degrees of freedom, > 0 (inf: the normal). [1]

    Returns
    -------
    float
    """
    if math.isnan(df) or not df > 0:
        return math.nan
    return float(special.stdtr(df, x))


def t_sf(x, df):
    """Student-t survival function P(T > x) (``scipy.stats.t.sf``), x, df as :func:`t_cdf`. [1]"""
    return t_cdf(-x, df)


def two_sided_p(z, df=None):
    """Two-sided p-value P(|T| > |z|) of a statistic that is t_df (normal for df None or inf). [1]

    Parameters
    ----------
    z : float
        The statistic, e.g. (estimate − null value) / stderr. [1]
    df : float or None
        Its Student-t degrees of freedom (a Hartung–Knapp error's k − p); None or inf: normal. [1]

    Returns
    -------
    float
        NaN when z is NaN.
    """
    if math.isnan(z):
        return math.nan
    normal = df is None or math.isinf(df)
    return 2 * (norm_sf(abs(z)) if normal else t_sf(abs(z), df))


def _quantile(q, df, at_0, at_1, kernel):
    # scipy.stats' ppf: NaN outside the domain, the support's ends at q = 0 and 1, else the kernel
    if math.isnan(q) or not df > 0 or not 0 <= q <= 1:
        return math.nan
    if q == 0 or q == 1:
        return at_0 if q == 0 else at_1
    return float(kernel())
