"""Random-effects pooling of estimates that come with standard errors (plain numpy + scipy.special).

The sand is not the same from run to run (PHYSICS-NOTES.md): a run's χ, μ, b, c, P scatter
around the population value by more than their own standard errors say. The weighted mean with
weights 1/s_i² then leans on the few most precise runs while assuming that each of them sees the
population value, and its Birge-scaled error (× max(1, √χ²_red)) cannot fix that when the s_i
differ. The random-effects model says it outright:

    y_i = x_iᵀβ + u_i + ε_i,    u_i ~ N(0, τ²),  ε_i ~ N(0, s_i²),

so each estimate counts with weight 1/(s_i² + τ²), τ is the between-run (or between-group)
standard deviation (the *spread*, a physical result), and Var β̂ = (Xᵀ W X)⁻¹ with W = diag
1/(s_i² + τ²). With X a column of ones it is the classic random-effects meta-analysis; other X
give the weighted lines of the laws (b = B0 v, ω_c √⟨M⟩ = (v + v0)/√C0). The conventions are
metafor's (Viechtbauer 2010), and tests/stats/test_meta_metafor.py holds its printed values.

τ² estimators (all truncated at 0), each with the standard error of its own τ̂², evaluated at
its own τ̂²:

- ``"reml"`` (default): restricted maximum likelihood by Fisher scoring. Least biased for small k,
  and the only one that generalises to several variance components (:func:`variance_components`,
  used by the global fit with per-run random effects on B0, C0 and P). Its error is the inverse
  restricted information, √(2 / tr(P²)) (P the projection of the weighted fit at τ̂²).
- ``"pm"``: Paule–Mandel, the τ² at which the generalised Q statistic equals its degrees of
  freedom k − p (a moment estimator that needs no normality of u). Its error is metafor's,
  √(2 k² / (k − p)) / Σ w_i with w_i = 1/(s_i² + τ̂²).
- ``"dl"``: DerSimonian–Laird, the closed-form one-step moment estimator: the documented fast
  route (no iteration), biased low when the s_i differ much. Its error is the variance of the
  moment estimator (Viechtbauer 2005): (2(k − p) + 4 τ̂² tr P₀ + 2 τ̂⁴ tr P₀²) / (tr P₀)², P₀
  the projection with the fixed-effect weights 1/s_i².

Standard error of β̂: the plain ``"re"`` error √(Xᵀ W X)⁻¹ treats τ² as known, and
(β̂ − β)/stderr is taken as normal; it under-covers when τ² is estimated from few estimates.
Hartung–Knapp (``"hk"``) multiplies the covariance by q = rᵀ W r / (k − p), and
(β̂ − β)/stderr then follows Student's t with k − p degrees of freedom; ``"mhk"`` (modified
Hartung–Knapp, Röver, Knapp & Friede 2015) uses max(1, q), so that q never shrinks the error
below the random-effects one. Both are reported as plain standard errors with their t degrees
of freedom (``Pooled.stderr_df``, None for ``"re"``): a 68 % interval is β̂ ± t_df(0.8413)
stderr (:meth:`Pooled.interval`), a test of β = β₀ takes its p-value from t_df
(``distributions.two_sided_p``). The default is ``"mhk"`` below :data:`HK_MAX_DF` = 30
degrees of freedom and ``"re"`` from there on. No choice gives both 1σ coverage and RMS
z = (β̂ − β)/stderr of 1 at k = 5 with τ > 0: an error estimated from 4 degrees of freedom has
heavy (t) tails, so its RMS z stays above 1 however it is scaled. "mhk" is the compromise that
keeps the t interval's coverage near its level at every k, at the cost of over-covering small
homogeneous pools; the fixed-effect weighted mean with the Birge scale max(1, √χ²_red)
under-covers when τ is large.

Heterogeneity: Cochran's Q = Σ w_i r_i² (fixed-effect weights), its χ²_{k−p} p-value, and two
I² (metafor prints the second):

- ``I2_Q`` = max(0, (Q − (k − p))/Q), the Q-based share of the scatter that is between-run
  variance (Higgins & Thompson 2002);
- ``I2_tau2`` = τ̂² / (τ̂² + s̃²), the τ²-based one, with the typical within-run variance
  s̃² = (k − p) / tr P₀ (metafor's ``i2def = "1"``); it depends on the τ² estimator.

Estimated within-run variances (``dof``): a run's s_i² is itself estimated by the lock-in from
ν_i noise degrees of freedom (ν s²/σ² ~ χ²_ν: 2 per DFT bin of the residual density, runs.csv's
``H_stderr_dof``), so ε_i/s_i has t_ν tails and, since E[1/s²] = ν/((ν − 2) σ²), the weights
1/s_i² are too large on average: under homogeneity E[Q] = (k − p) ν/(ν − 2), not k − p (Welch
1951 derived this first-order excess for the test of equal means with estimated variances), and
REML, PM and DL read the excess as between-run variance (Böhning, Malzahn, Dietz, Schlattmann,
Viwatwongkasem & Biggeri 2002 show the bias of moment τ² estimators when the s_i² are
estimated; Malzahn, Böhning & Holling 2000 correct it for standardised differences). Given ν_i,
every step here (the τ² estimate, its Q-profile interval, the weights, Q, I² and q) takes the
within-run variance as s_i² ν_i/(ν_i − 2), the variance of the t_ν error it implies (the
moment-matched normal): E[ε²/(s² ν/(ν − 2))] = 1 exactly, so Q, the Paule–Mandel τ² and the
Hartung–Knapp q are centred to first order, and E[1/v_i] = 1/σ_i², so the pooled value's
variance (Σ 1/v_i)⁻¹ is unbiased to first order too. One convention throughout keeps the
Q-profile interval about the τ̂² it is quoted with (tests/stats/test_meta_dof.py measures how
often REML's τ̂ falls outside its own interval, and the bias of τ̂² where τ² is that of the
noise). Without ``dof`` (or with ν = inf) the variances are taken as known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washfit.core.docs import fill_doc
from washfit.stats import distributions

__all__ = [
    "HK_MAX_DF",
    "ONE_SIGMA_LEVEL",
    "STDERR_METHODS",
    "TAU2_METHODS",
    "Pooled",
    "cochran_q",
    "dof_factor",
    "i2_tau2",
    "interval_factor",
    "median_dof",
    "pool",
    "tau2_dl",
    "tau2_pm",
    "tau2_reml",
    "variance_components",
]

TAU2_METHODS = ("reml", "pm", "dl")
STDERR_METHODS = ("re", "hk", "mhk")
#: Below this many degrees of freedom (k − p) the default stderr is the modified Hartung–Knapp one.
HK_MAX_DF = 30
#: Probability of a 1σ interval (Φ(1) − Φ(−1)): the level of the intervals quoted by default.
ONE_SIGMA_LEVEL = 1 - 2 * distributions.norm_sf(1.0)
_MAX_ITER = 200


@dataclass(frozen=True)
class Pooled:
    """A random-effects pool of k estimates.

    Attributes
    ----------
    estimate : ndarray, shape (p,)
        β̂ (for a plain mean, p = 1). [unit of y per unit of X]
    cov : ndarray, shape (p, p)
        Its covariance, as used for the stderr (see the module docstring). [...]
    stderr : ndarray, shape (p,)
        √diag(cov): a plain standard error (no quantile folded in). [...]
    stderr_df : int or None
        Student-t degrees of freedom of (β̂ − β)/stderr: k − p for "hk" and "mhk", None for "re"
        (normal). Every interval and test of β̂ uses it (:meth:`interval`, :meth:`p_value_of`).
    tau2 : float
        Between-estimate variance τ². [unit of y squared]
    tau2_stderr : float
        Its standard error, the τ² estimator's own at its own τ̂² (module docstring; NaN at τ² = 0,
        where the estimate sits on the boundary: see ``tau_interval``). [unit of y squared]
    tau_interval : tuple of float
        68 % Q-profile interval of τ (Viechtbauer 2007), with the same within-run variances as
        τ̂²: exact under the model with known variances, also at τ = 0; with variances estimated
        from few degrees of freedom (``dof``) it covers somewhat less than 68 %. [unit of y]
    Q, df, p_value : float, int, float
        Cochran's Q, its degrees of freedom k − p, P(χ²_df > Q). [1]
    I2_Q : float
        Q-based I² = max(0, (Q − df)/Q). [1]
    I2_tau2 : float
        τ²-based I² = τ̂²/(τ̂² + s̃²), the one metafor prints (module docstring). [1]
    hk_factor : float
        Hartung–Knapp's q = rᵀ W r / (k − p). [1]
    k : int
        Number of estimates.
    method : str
        τ² estimator ("reml", "pm", "dl", or "fixed" for τ² = 0 imposed).
    stderr_method : str
        "re", "hk" or "mhk" (see the module docstring).
    within_dof : float or None
        Median noise degrees of freedom of the s_i² when they were estimated (each taken as
        s_i² ν_i/(ν_i − 2)); None when known. [1]
    """

    estimate: np.ndarray
    cov: np.ndarray
    stderr: np.ndarray
    stderr_df: int | None
    tau2: float
    tau2_stderr: float
    tau_interval: tuple
    Q: float
    df: int
    p_value: float
    I2_Q: float
    I2_tau2: float
    hk_factor: float
    k: int
    method: str
    stderr_method: str
    within_dof: float | None = None

    @property
    def tau(self):
        """The spread τ = √τ². [unit of y]"""
        return math.sqrt(self.tau2)

    @property
    def tau_stderr(self):
        """Standard error of τ (delta method, NaN at τ = 0). [unit of y]"""
        return self.tau2_stderr / (2 * self.tau) if self.tau2 > 0 else float("nan")

    def quantile(self, level=ONE_SIGMA_LEVEL):
        """Half-width of a two-sided `level` interval in stderr units: t_df or normal. [1]"""
        return interval_factor(level, self.stderr_df)

    def interval(self, level=ONE_SIGMA_LEVEL):
        """Two-sided `level` interval of each coefficient: β̂ ± t_df((1 + level)/2) stderr.

        Returns
        -------
        (ndarray, ndarray)
            Lower and upper ends, shape (p,). [unit of β]
        """
        h = self.quantile(level) * self.stderr
        return self.estimate - h, self.estimate + h

    def p_value_of(self, value=0.0, i=0):
        """Two-sided p-value of β_i = `value` from (β̂_i − value)/stderr_i and :attr:`stderr_df`."""
        z = (self.estimate[i] - value) / self.stderr[i]
        return distributions.two_sided_p(z, self.stderr_df)

    def heterogeneity(self):
        """Heterogeneity record, JSON-ready: Q, df, p_value, I2_Q, I2_tau2, tau2, ..., stderr_df."""
        return {
            "Q": float(self.Q),
            "df": int(self.df),
            "p_value": float(self.p_value),
            "I2_Q": float(self.I2_Q),
            "I2_tau2": float(self.I2_tau2),
            "tau2": float(self.tau2),
            "tau2_stderr": float(self.tau2_stderr),
            "tau": float(self.tau),
            "tau_interval_68": [float(t) for t in self.tau_interval],
            "k": int(self.k),
            "tau2_method": self.method,
            "stderr_method": self.stderr_method,
            "stderr_df": self.stderr_df,
            "hartung_knapp_q": float(self.hk_factor),
            "within_dof": self.within_dof,
        }


def interval_factor(level=ONE_SIGMA_LEVEL, df=None):
    """Half-width of a two-sided `level` interval in units of a stderr with t degrees of freedom.

    Parameters
    ----------
    level : float
        Probability of the interval (default the 1σ one, 0.6827). [1]
    df : float or None
        Student-t degrees of freedom of the stderr; None or inf: normal. [1]

    Returns
    -------
    float
        t_df((1 + level)/2) (1 at the 1σ level for a normal error). [1]
    """
    q = 0.5 * (1 + level)
    if df is None or math.isinf(df):
        return 1.0 if level == ONE_SIGMA_LEVEL else distributions.t_ppf(q, math.inf)
    return distributions.t_ppf(q, df)


def _dof_array(dof, size):
    """ν as a float array, a scalar broadcast to `size` estimates (ValueError on a mismatch)."""
    nu = np.asarray(dof, dtype=float)
    if size is not None:
        nu = np.broadcast_to(nu, (size,)) if nu.ndim == 0 else nu.ravel()
        if nu.size != size:
            raise ValueError(f"dof has {nu.size} entries for {size} estimates")
    return nu


def dof_factor(dof, size=None):
    """ν/(ν − 2): a variance estimated from ν degrees of freedom, as a t_ν error's variance.

    Parameters
    ----------
    dof : None, float or array_like
        Degrees of freedom ν of each variance estimate; None, NaN or inf: known (factor 1). [1]
    size : int, optional
        Number of estimates (a scalar `dof` is broadcast to it).

    Returns
    -------
    numpy.ndarray or float
        The factor per estimate (1 where ν is unknown or infinite). [1]

    Raises
    ------
    ValueError
        When a finite ν is <= 2 (a t_ν error with no finite variance) or the shapes differ.
    """
    if dof is None:
        return 1.0 if size is None else np.ones(size)
    nu = _dof_array(dof, size)
    known = ~np.isfinite(nu)
    if np.any(nu[~known] <= 2):
        raise ValueError(
            "a variance estimated from <= 2 degrees of freedom has no finite t "
            "variance: dof must be > 2 (or NaN/inf when known)"
        )
    f = np.where(known, 1.0, nu / np.where(known, 3.0, nu - 2))
    return float(f) if f.ndim == 0 else f


def _inputs(y, se, X, dof=None):
    """Checked float arrays y (k,), within-run variances (k,), X (k, p).

    The variances are s² ν/(ν − 2) where `dof` gives ν (module docstring), s² otherwise.
    """
    y = np.asarray(y, dtype=float).ravel()
    se = np.asarray(se, dtype=float).ravel()
    if y.shape != se.shape:
        raise ValueError(f"y and se differ in length ({y.size} and {se.size})")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(se)) and np.all(se > 0)):
        raise ValueError("every estimate must be finite and every standard error finite and > 0")
    X = np.ones((y.size, 1)) if X is None else np.asarray(X, dtype=float).reshape(y.size, -1)
    if y.size <= X.shape[1] - 1 or y.size == 0:
        raise ValueError(f"{y.size} estimate(s) cannot determine {X.shape[1]} coefficient(s)")
    return y, se**2 * dof_factor(dof, y.size), X


def _wls(y, X, w):
    """Weighted least squares: β̂, (Xᵀ W X)⁻¹, residuals. Columns scaled for conditioning."""
    sc = np.sqrt(np.sum(w[:, None] * X**2, axis=0))
    if np.any(sc == 0):
        raise ValueError("a column of X is zero wherever the weights are positive")
    Xs = X / sc
    A = Xs.T @ (w[:, None] * Xs)
    try:
        Ai = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        raise ValueError("collinear design: X does not determine the coefficients") from None
    beta = Ai @ (Xs.T @ (w * y))
    r = y - Xs @ beta
    return beta / sc, Ai / np.outer(sc, sc), r


@fill_doc
def cochran_q(y, se, X=None, dof=None):
    """Cochran's Q test of homogeneity (fixed-effect weights 1/s_i²).

    Parameters
    ----------
    %(meta_estimates)s

    Returns
    -------
    (float, int, float, float)
        Q [1], degrees of freedom k − p, p-value P(χ²_{k−p} > Q) [1] (NaN at 0 degrees of
        freedom), the Q-based I² = max(0, (Q − df)/Q) [1] (the τ²-based one: :func:`i2_tau2`).

    Raises
    ------
    ValueError
        On non-finite input, non-positive se, or fewer estimates than coefficients.
    """
    y, v, X = _inputs(y, se, X, dof)
    _, _, r = _wls(y, X, 1 / v)
    Q = float(np.sum(r**2 / v))
    df = y.size - X.shape[1]
    p = distributions.chi2_sf(Q, df) if df > 0 else float("nan")
    I2 = max(0.0, (Q - df) / Q) if Q > 0 else 0.0
    return Q, df, p, I2


def _q_gen(y, v, X, tau2):
    """Generalised Q: Σ (y_i − x_iᵀβ̂)² / (s_i² + τ²) with β̂ at τ². Decreasing in τ²."""
    w = 1 / (v + tau2)
    _, _, r = _wls(y, X, w)
    return float(np.sum(w * r**2))


@fill_doc
def tau2_dl(y, se, X=None, dof=None):
    """DerSimonian–Laird τ²: (Q − (k − p)) / (Σ w − tr((Xᵀ W X)⁻¹ Xᵀ W² X)), at least 0.

    The fast route: one closed-form step, no iteration.

    Parameters
    ----------
    %(meta_estimates)s

    %(tau2_returns)s
    """
    y, v, X = _inputs(y, se, X, dof)
    w = 1 / v
    _, Ai, r = _wls(y, X, w)
    sc = np.sqrt(np.sum(w[:, None] * X**2, axis=0))
    Xs = X / sc
    denom = float(np.sum(w) - np.trace(Ai * np.outer(sc, sc) @ (Xs.T @ ((w**2)[:, None] * Xs))))
    Q = float(np.sum(w * r**2))
    df = y.size - X.shape[1]
    return max(0.0, (Q - df) / denom) if denom > 0 else 0.0


def _root_q(y, v, X, target):
    """τ² >= 0 where the generalised Q equals `target` (0 if Q(0) <= target), by Brent on log τ²."""
    if _q_gen(y, v, X, 0.0) <= target:
        return 0.0
    scale = float(np.median(v))
    lo = 1e-12 * scale
    if _q_gen(y, v, X, lo) <= target:
        return lo
    hi = max(float(np.var(y)), scale)
    while _q_gen(y, v, X, hi) > target:
        hi *= 10.0
        if hi > 1e300:
            return float("inf")
    from scipy.optimize import brentq  # nested: the fast tier does not pay for scipy.optimize

    f = lambda lt: _q_gen(y, v, X, math.exp(lt)) - target
    return math.exp(brentq(f, math.log(lo), math.log(hi), xtol=1e-10, rtol=1e-12))


@fill_doc
def tau2_pm(y, se, X=None, dof=None):
    """Paule–Mandel τ²: the root of Q_gen(τ²) = k − p (0 when Q_gen(0) is already below it).

    Parameters
    ----------
    %(meta_estimates)s

    Returns
    -------
    float
        τ² (to 1e-12 relative). [unit of y squared]

    %(meta_raises)s
    """
    y, v, X = _inputs(y, se, X, dof)
    df = y.size - X.shape[1]
    return _root_q(y, v, X, df) if df > 0 else 0.0


def variance_components(y, se, X=None, A=None, start=None, tol=1e-10, dof=None):
    """REML estimates of variance components τ_j² >= 0 in y ~ N(Xβ, diag(s² + A τ²)).

    Fisher scoring on the restricted likelihood, projected onto τ² >= 0 (a component at 0 whose
    score points below 0 stays there). With A a column of ones it is the REML τ² of a plain
    random-effects pool; the global fit uses one column per random effect (run-to-run variation
    of B0, C0 and P enters a run's H components with known coefficients, see ``washfit.laws.fit``).

    Parameters
    ----------
    y : array_like, shape (n,)
        Data (or residuals of a linearised model, with X its Jacobian). [any unit]
    se : array_like, shape (n,)
        Known standard errors. [unit of y]
    X : array_like, shape (n, p), optional
        Fixed-effect design (default: a common mean).
    A : array_like, shape (n, m), optional
        Non-negative coefficients: datum i gets extra variance Σ_j A_ij τ_j² (default: ones).
        [unit of y² per unit of τ²]
    start : array_like, shape (m,), optional
        Starting τ² (default: a moment guess).
    tol : float
        Convergence: relative change of every τ² (or absolute, in units of the mean s², at 0).
    dof : array_like, shape (n,), optional
        Noise degrees of freedom of each s_i²: the variance used is s_i² ν_i/(ν_i − 2), as in
        every other step (module docstring); None: known. [1]

    Returns
    -------
    tau2 : ndarray, shape (m,)
        τ² estimates. [unit of τ²]
    cov : ndarray, shape (m, m)
        Inverse restricted information of the components (rows/columns of components at 0 are
        NaN: a boundary estimate has no Gaussian error). [unit of τ² squared]

    Raises
    ------
    ValueError
        On bad input (see :func:`cochran_q`), or an A of the wrong shape or with negative entries.
    """
    y, v, X = _inputs(y, se, X, dof)
    A = np.ones((y.size, 1)) if A is None else np.asarray(A, dtype=float).reshape(y.size, -1)
    if np.any(A < 0) or not np.all(np.isfinite(A)):
        raise ValueError("A: variance-component coefficients must be finite and >= 0")
    m = A.shape[1]
    if y.size - X.shape[1] <= 0:
        return np.zeros(m), np.full((m, m), np.nan)
    vbar = float(np.mean(v))
    # moment start: the excess mean square, shared out over the components
    _, _, r0 = _wls(y, X, 1 / v)
    exc = max(0.0, float(np.mean(r0**2 - v)))
    t = (
        np.full(m, exc / max(float(A.mean(axis=0).sum()), 1e-300))
        if start is None
        else np.clip(np.asarray(start, float), 0, None)
    )
    for _ in range(_MAX_ITER):
        diag_p, Pr, info = _reml_parts(y, v, X, A, t)
        score = 0.5 * (A.T @ (Pr**2 - diag_p))
        free = (t > 0) | (score > 0)
        step = np.zeros(m)
        if free.any():
            fi = info[np.ix_(free, free)]
            step[free] = np.linalg.lstsq(fi, score[free], rcond=None)[0]
        new = np.clip(t + step, 0, None)
        done = np.all(np.abs(new - t) <= tol * np.maximum(new, vbar * 1e-6))
        t = new
        if done:
            break
    _, _, info = _reml_parts(y, v, X, A, t)
    cov = np.full((m, m), np.nan)
    pos = t > 0
    if pos.any():
        try:
            cov[np.ix_(pos, pos)] = np.linalg.inv(info[np.ix_(pos, pos)])
        except np.linalg.LinAlgError:
            pass
    return t, cov


def _reml_parts(y, v, X, A, tau2):
    """diag(P), P y and the restricted information ½ Aᵀ (P∘P) A at τ², without forming P.

    P = W − B C Bᵀ (W = V⁻¹ diagonal, B = W X scaled, C = (XᵀWX)⁻¹ scaled) is n × n: 20 MB for
    the 1600 components of an 800-run campaign's global fit, and Aᵀ(P∘P)A costs n² m. With
    D_k = diag(A[:, k]) and h = diag(B C Bᵀ), Aᵀ(P∘P)A_kl = tr(P D_k P D_l)
    = Σ a_k a_l w² − 2 Σ a_k a_l w h + tr(C G_k C G_l), G_k = Bᵀ D_k B: O(n p² m) time and
    O(n p) memory (agrees with the dense form to 1e-15 relative).
    """
    w = 1 / (v + A @ tau2)
    _, Ai, r = _wls(y, X, w)
    sc = np.sqrt(np.sum(w[:, None] * X**2, axis=0))
    B = (X / sc) * w[:, None]
    C = Ai * np.outer(sc, sc)
    h = np.einsum("ij,ij->i", B @ C, B)
    CG = np.matmul(C, np.einsum("ik,ip,iq->kpq", A, B, B))
    Aw = A * w[:, None]
    info = Aw.T @ Aw - 2 * (Aw * h[:, None]).T @ A + np.einsum("kpq,lqp->kl", CG, CG)
    return w - h, w * r, 0.5 * info


@fill_doc
def tau2_reml(y, se, X=None, dof=None):
    """REML τ² of a random-effects pool (Fisher scoring, truncated at 0).

    Parameters
    ----------
    %(meta_estimates)s

    %(tau2_returns)s
    """
    t, _ = variance_components(y, se, X, dof=dof)
    return float(t[0])


def _tau_interval(y, v, X, df, level=ONE_SIGMA_LEVEL):
    """Q-profile interval of τ: Q_gen(τ²) = χ²_df quantiles (upper, lower)."""
    if df <= 0:
        return (float("nan"), float("nan"))
    a = (1 - level) / 2
    lo2 = _root_q(y, v, X, distributions.chi2_ppf(1 - a, df))
    hi2 = _root_q(y, v, X, distributions.chi2_ppf(a, df))
    return (math.sqrt(lo2), math.sqrt(hi2))


def _fe_traces(y, v, X):
    """tr P₀ and tr P₀² of the fixed-effect projection P₀ = W − W X (Xᵀ W X)⁻¹ Xᵀ W, W = 1/v."""
    diag_p, _, info = _reml_parts(y, v, X, np.ones((y.size, 1)), np.zeros(1))
    return float(diag_p.sum()), float(2 * info[0, 0])


def _i2_tau2(y, v, X, tau2):
    """τ²-based I²: τ²/(τ² + s̃²), s̃² = (k − p)/tr P₀ (metafor's i2def "1")."""
    df = y.size - X.shape[1]
    if df <= 0:
        return float("nan")
    tr_p, _ = _fe_traces(y, v, X)
    typical = df / tr_p
    return float(tau2 / (tau2 + typical)) if tau2 > 0 else 0.0


@fill_doc
def i2_tau2(tau2, y, se, X=None, dof=None):
    """The τ²-based I² of a pool, τ²/(τ² + s̃²), as metafor prints it.

    s̃² = (k − p)/tr P₀ is the typical within-run variance (P₀ the projection of the fixed-effect
    weighted fit); with equal errors s it is s². Cochran's-Q-based I² is :func:`cochran_q`'s.

    Parameters
    ----------
    tau2 : float
        The between-run variance (of whichever estimator). [unit of y squared]
    %(meta_estimates)s

    Returns
    -------
    float
        I² in [0, 1) [1] (NaN with no degree of freedom).

    %(meta_raises)s
    """
    y, v, X = _inputs(y, se, X, dof)
    return _i2_tau2(y, v, X, float(tau2))


def _tau2_stderr(method, y, v, X, tau2, reml_cov):
    """Standard error of τ̂² of `method` at its own τ̂² (module docstring; NaN at τ̂² = 0)."""
    k, p = X.shape
    df = k - p
    if not (tau2 > 0 and df > 0):
        return float("nan")
    if method == "reml":
        c = reml_cov[0, 0]
        return float(math.sqrt(c)) if np.isfinite(c) else float("nan")
    if method == "pm":  # metafor's: 2 k²/(k − p) / (Σ w)² with w = 1/(v + τ̂²)
        return float(math.sqrt(2 * k**2 / df) / np.sum(1 / (v + tau2)))
    if method == "dl":  # the moment estimator's variance (Viechtbauer 2005, eq. 13)
        tr_p, tr_pp = _fe_traces(y, v, X)
        var = (2 * df + 4 * tau2 * tr_p + 2 * tau2**2 * tr_pp) / tr_p**2
        return float(math.sqrt(var))
    return float("nan")


def pool(y, se, X=None, method="reml", stderr=None, dof=None):
    """Random-effects pool (or meta-regression) of estimates with standard errors.

    Parameters
    ----------
    y : array_like, shape (k,)
        Estimates (a run's χ, a group's b, ...). [any unit]
    se : array_like, shape (k,)
        Their standard errors. [unit of y]
    X : array_like, shape (k, p), optional
        Design: default a common mean; a column v gives a line through the origin, etc.
    method : {"reml", "pm", "dl", "fixed"}
        τ² estimator ("fixed": τ² = 0, the inverse-variance weighted route).
    stderr : {"re", "hk", "mhk"}, optional
        The standard error of β̂ (module docstring); default "mhk" below HK_MAX_DF degrees of
        freedom, "re" from there on, and "re" for "fixed". "hk" and "mhk" are plain standard
        errors whose t degrees of freedom are ``Pooled.stderr_df``.
    dof : array_like, shape (k,), optional
        Noise degrees of freedom of each s_i²: every step uses s_i² ν_i/(ν_i − 2) (module
        docstring); None (or NaN/inf entries): the variances are known. [1]

    Returns
    -------
    Pooled

    Raises
    ------
    ValueError
        On bad input (see :func:`cochran_q`) or an unknown `method` / `stderr`.
    """
    y, v, X = _inputs(y, se, X, dof)
    sev = np.sqrt(v)  # the within-run variances as used (dof-corrected): no dof below
    k, p = X.shape
    df = k - p
    t2cov = None
    if method == "reml":
        t, t2cov = variance_components(y, sev, X)
        tau2 = float(t[0])
    elif method == "pm":
        tau2 = tau2_pm(y, sev, X)
    elif method == "dl":
        tau2 = tau2_dl(y, sev, X)
    elif method == "fixed":
        tau2 = 0.0
    else:
        raise ValueError(f"method must be one of {TAU2_METHODS + ('fixed',)}, got {method!r}")
    if stderr is None:
        stderr = "re" if (method == "fixed" or df >= HK_MAX_DF) else "mhk"
    if stderr not in STDERR_METHODS:
        raise ValueError(f"stderr must be one of {STDERR_METHODS}, got {stderr!r}")
    w = 1 / (v + tau2)
    beta, cov, r = _wls(y, X, w)
    q = float(np.sum(w * r**2) / df) if df > 0 else float("nan")
    t_df = None
    if stderr in ("hk", "mhk") and df > 0:
        cov = cov * (q if stderr == "hk" else max(1.0, q))
        t_df = int(df)
    Q, _, pval, I2 = cochran_q(y, sev, X)
    return Pooled(
        estimate=beta,
        cov=cov,
        stderr=np.sqrt(np.diag(cov)),
        stderr_df=t_df,
        tau2=float(tau2),
        tau2_stderr=_tau2_stderr(method, y, v, X, tau2, t2cov),
        tau_interval=_tau_interval(y, v, X, df),
        Q=Q,
        df=int(df),
        p_value=pval,
        I2_Q=I2,
        I2_tau2=_i2_tau2(y, v, X, tau2),
        hk_factor=q,
        k=int(k),
        method=method,
        stderr_method=stderr,
        within_dof=median_dof(dof),
    )


def median_dof(dof):
    """Median finite ν of the estimates (None when their variances are known)."""
    if dof is None:
        return None
    nu = np.asarray(dof, dtype=float).ravel()
    nu = nu[np.isfinite(nu)]
    return float(np.median(nu)) if nu.size else None
