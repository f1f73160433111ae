"""washfit.stats.difference against scipy.stats' Welch and one-sample t tests, and Holm by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from washfit.stats.difference import difference, holm, mean_difference, welch_df


def test_welch_matches_scipy_ttest_ind():
    rng = np.random.default_rng(1)
    x, y = rng.normal(1.0, 1.0, 7), rng.normal(0.0, 2.5, 11)
    se_x, se_y = x.std(ddof=1) / math.sqrt(x.size), y.std(ddof=1) / math.sqrt(y.size)
    d = difference(x.mean(), se_x, y.mean(), se_y, x.size - 1, y.size - 1)
    ref = stats.ttest_ind(x, y, equal_var=False)
    assert d["z"] == pytest.approx(ref.statistic, rel=1e-12)
    assert d["p_value"] == pytest.approx(ref.pvalue, rel=1e-10)
    assert d["df"] == pytest.approx(ref.df, rel=1e-12) and d["test"] == "t"


def test_normal_errors_give_a_z_test():
    d = difference(3.0, 1.0, 0.0, 1.0)
    assert d["df"] is None and d["test"] == "z"
    assert d["z"] == pytest.approx(3 / math.sqrt(2))
    assert d["p_value"] == pytest.approx(2 * stats.norm.sf(3 / math.sqrt(2)), rel=1e-12)
    # A normal error beside a t one: only the t one counts in Satterthwaite's denominator.
    assert welch_df(1.0, 1.0, None, 4) == pytest.approx(4 * 4)
    assert math.isnan(difference(None, 1.0, 0.0, 1.0)["p_value"])
    with pytest.raises(ValueError, match="positive"):
        welch_df(1.0, 1.0, 0, None)


def test_holm_by_hand():
    p = [0.01, 0.04, 0.03, np.nan, 0.005]
    # sorted 0.005, 0.01, 0.03, 0.04 (m = 4): 0.02, 0.03, 0.06, 0.06 (monotone)
    np.testing.assert_allclose(holm(p), [0.03, 0.06, 0.06, np.nan, 0.02])
    assert holm([0.5, 0.9]).tolist() == [1.0, 1.0]
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        holm([1.5])


def test_mean_difference_without_errors_is_the_one_sample_t():
    d = np.array([0.3, 0.1, 0.25, 0.4, np.nan])
    r = mean_difference(d)
    ref = stats.ttest_1samp(d[:4], 0.0)
    assert r["k"] == 4 and r["df"] == 3
    assert r["z"] == pytest.approx(ref.statistic) and r["p_value"] == pytest.approx(ref.pvalue)


def test_mean_difference_with_errors_pools_with_a_random_effect():
    # Homogeneous differences with equal errors: the pooled mean is their mean, τ = 0.
    d, se = np.array([1.0, 1.2, 0.8]), np.full(3, 0.5)
    r = mean_difference(d, se)
    assert r["difference"] == pytest.approx(1.0) and r["tau"] == pytest.approx(0.0, abs=1e-9)
    assert r["stderr"] >= 0.5 / math.sqrt(3) - 1e-12  # mhk never shrinks the error
    with pytest.raises(ValueError, match="se has"):
        mean_difference(d, se[:2])
