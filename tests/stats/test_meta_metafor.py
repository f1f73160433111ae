"""washfit.stats.meta against metafor's printed results (Viechtbauer 2010, metafor's rma.uni and
confint examples, and its tests of Viechtbauer 2005's examples): the BCG vaccine trials
(dat.bcg, log risk ratios), 4 printed digits."""

import numpy as np
import pytest

from washfit.stats import meta

# dat.bcg: TB cases and non-cases, vaccinated (t) and not (c); absolute latitude, year
TPOS = [4, 6, 3, 62, 33, 180, 8, 505, 29, 17, 186, 5, 27]
TNEG = [119, 300, 228, 13536, 5036, 1361, 2537, 87886, 7470, 1699, 50448, 2493, 16886]
CPOS = [11, 29, 11, 248, 47, 372, 10, 499, 45, 65, 141, 3, 29]
CNEG = [128, 274, 209, 12619, 5761, 1079, 619, 87892, 7232, 1600, 27197, 2338, 17825]
ABLAT = [44, 55, 42, 52, 13, 44, 19, 13, 27, 42, 18, 33, 33]
YEAR = [1948, 1949, 1960, 1977, 1973, 1953, 1973, 1980, 1968, 1961, 1974, 1969, 1976]


def _bcg():
    """escalc(measure="RR"): log risk ratio and its sampling variance per trial."""
    a, b, c, d = (np.array(x, dtype=float) for x in (TPOS, TNEG, CPOS, CNEG))
    yi = np.log(a / (a + b)) - np.log(c / (c + d))
    vi = 1 / a - 1 / (a + b) + 1 / c - 1 / (c + d)
    return yi, np.sqrt(vi)


def _printed(x, printed):
    """x agrees with metafor's printed figure to half a unit of its last digit, or 1e-4 relative
    (metafor stops REML's iteration when tau^2 changes by less than 1e-5)."""
    want = float(printed)
    half = 0.51 * 10.0 ** -len(printed.partition(".")[2])
    assert x == pytest.approx(want, abs=max(half, 1e-4 * abs(want)))


def test_escalc_values():
    yi, sei = _bcg()
    _printed(yi[0], "-0.8893")
    _printed(sei[0] ** 2, "0.3256")
    _printed(yi[7], "0.0120")
    _printed(sei[7] ** 2, "0.0040")


def test_reml_random_effects_model():
    # rma(yi, vi, data=dat): tau^2 0.3132 (SE = 0.1664), I^2 92.22%, Q(df = 12) = 152.2330,
    # estimate -0.7145, se 0.1798, ci -1.0669 -0.3622
    yi, sei = _bcg()
    p = meta.pool(yi, sei, stderr="re")
    _printed(p.tau2, "0.3132")
    _printed(p.tau2_stderr, "0.1664")
    _printed(p.tau, "0.5597")
    _printed(100 * p.I2_tau2, "92.22")
    _printed(p.Q, "152.2330")
    assert p.df == 12 and p.stderr_df is None
    _printed(p.estimate[0], "-0.7145")
    _printed(p.stderr[0], "0.1798")
    lo, hi = p.interval(0.95)
    _printed(lo[0], "-1.0669")
    _printed(hi[0], "-0.3622")


def test_q_profile_interval_of_tau2():
    # confint(rma(yi, vi, data=dat)): tau^2 0.3132 [0.1197, 1.1115], tau 0.5597 [0.3460, 1.0543]
    yi, sei = _bcg()
    y, v, X = meta._inputs(yi, sei, None)
    lo, hi = meta._tau_interval(y, v, X, 12, level=0.95)
    _printed(lo**2, "0.1197")
    _printed(hi**2, "1.1115")
    _printed(lo, "0.3460")
    _printed(hi, "1.0543")


def test_knapp_hartung():
    # rma(yi, vi, data=dat, test="knha"): se 0.1808, tval -3.9522, df 12, pval 0.0019,
    # ci -1.1084 -0.3206: the standard error is plain, its t degrees of freedom separate
    yi, sei = _bcg()
    p = meta.pool(yi, sei, stderr="hk")
    _printed(p.stderr[0], "0.1808")
    assert p.stderr_df == 12
    _printed(p.estimate[0] / p.stderr[0], "-3.9522")
    _printed(p.p_value_of(0.0), "0.0019")
    lo, hi = p.interval(0.95)
    _printed(lo[0], "-1.1084")
    _printed(hi[0], "-0.3206")
    # q = 1.011 > 1: the modified Hartung-Knapp error is the same here
    assert meta.pool(yi, sei, stderr="mhk").stderr[0] == p.stderr[0]


def test_dersimonian_laird_and_paule_mandel():
    # method="DL": tau^2 0.3088, I^2 92.1173 (equal to the Q-based one for DL), estimate
    # -0.7141, ci -1.0644 -0.3638, zval -3.9952; method="DLIT" / "SJIT" (which converge to
    # Paule-Mandel): tau^2 0.3181
    yi, sei = _bcg()
    dl = meta.pool(yi, sei, method="dl", stderr="re")
    _printed(dl.tau2, "0.3088")
    _printed(100 * dl.I2_tau2, "92.1173")
    _printed(100 * dl.I2_Q, "92.1173")
    _printed(dl.estimate[0], "-0.7141")
    _printed(dl.estimate[0] / dl.stderr[0], "-3.9952")
    lo, hi = dl.interval(0.95)
    _printed(lo[0], "-1.0644")
    _printed(hi[0], "-0.3638")
    _printed(meta.pool(yi, sei, method="pm").tau2, "0.3181")


def test_meta_regression_on_latitude_and_year():
    # rma(yi, vi, mods = ~ ablat + year, data=dat): tau^2 0.1108 (SE = 0.0845), I^2 71.98%,
    # QE(df = 10) = 28.3251; intrcpt -3.5455 (29.0959), ablat -0.0280 (0.0102), year 0.0019
    # (0.0147)
    yi, sei = _bcg()
    X = np.column_stack([np.ones(13), ABLAT, YEAR])
    p = meta.pool(yi, sei, X=X, stderr="re")
    _printed(p.tau2, "0.1108")
    _printed(p.tau2_stderr, "0.0845")
    _printed(100 * p.I2_tau2, "71.98")
    _printed(p.Q, "28.3251")
    assert p.df == 10
    for got, want in zip(p.estimate, ["-3.5455", "-0.0280", "0.0019"], strict=True):
        _printed(got, want)
    for got, want in zip(p.stderr, ["29.0959", "0.0102", "0.0147"], strict=True):
        _printed(got, want)


# Viechtbauer (2005), examples 1 and 2, as in metafor's tests (page 271 and 272 of the paper)
EX1 = (
    [-0.581, 0.530, 0.771, 1.031, 0.553, 0.295, 0.078, 0.573, -0.176, -0.232],
    [0.023, 0.052, 0.060, 0.115, 0.095, 0.203, 0.200, 0.211, 0.051, 0.040],
    {"dl": ("0.2768", "0.1841", "80.4447"), "reml": ("0.2232", "0.1464", "76.8399")},
)
EX2 = (
    [0.100, -0.162, -0.090, -0.049, -0.046, -0.010, -0.431, -0.261, 0.134]
    + [0.019, 0.175, 0.056, 0.045, 0.103, 0.121, -0.482, 0.290, 0.342],
    [0.016, 0.015, 0.050, 0.050, 0.032, 0.052, 0.036, 0.024, 0.034]
    + [0.033, 0.031, 0.034, 0.039, 0.167, 0.134, 0.096, 0.016, 0.035],
    {"dl": ("0.0126", "0.0159", "27.5275"), "reml": ("0.0157", "0.0167", "32.0203")},
)


@pytest.mark.parametrize("example", [EX1, EX2], ids=["example1", "example2"])
def test_each_estimator_has_its_own_tau2_standard_error(example):
    # DL's error is the moment estimator's variance, REML's the restricted information, each at
    # its own tau^2 (not REML's at REML's tau^2 for both)
    y, vi, want = example
    se = np.sqrt(vi)
    for method, (t2, t2se, i2) in want.items():
        p = meta.pool(y, se, method=method)
        _printed(p.tau2, t2)
        _printed(p.tau2_stderr, t2se)
        _printed(100 * p.I2_tau2, i2)
