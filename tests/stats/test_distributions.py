"""washfit.stats.distributions: the same floats as scipy.stats' norm, chi2 and t."""

import math

import numpy as np
import pytest
from scipy import stats

from washfit.stats import distributions as d


def test_normal_bit_for_bit():
    for x in np.concatenate(
        [np.linspace(-40, 40, 4001), [0.0, -0.0, 1.0, 1e-300, np.inf, -np.inf]]
    ):
        assert d.norm_cdf(x) == float(stats.norm.cdf(x))
        assert d.norm_sf(x) == float(stats.norm.sf(x))


def test_chi2_bit_for_bit():
    rng = np.random.default_rng(2)
    for df in [1, 2, 3, 5.5, 12, 31, 64, 1000]:
        for x in np.concatenate([rng.uniform(0, 3 * df, 200), [0.0, -1.0, 1e-12, np.inf]]):
            assert d.chi2_sf(x, df) == float(stats.chi2.sf(x, df))
        for q in np.concatenate([rng.uniform(0, 1, 200), [0.0, 1.0, 1 - 0.3173, 0.3173, 1e-12]]):
            assert d.chi2_ppf(q, df) == float(stats.chi2.ppf(q, df))


def test_t_bit_for_bit():
    rng = np.random.default_rng(3)
    one_sigma = float(stats.norm.cdf(1.0))
    for df in [1, 2, 2.5, 4, 7, 15, 29, 30, 200]:
        for q in np.concatenate([rng.uniform(0, 1, 200), [one_sigma, 0.0, 1.0, 0.5]]):
            assert d.t_ppf(q, df) == float(stats.t.ppf(q, df))


def test_t_cdf_sf_and_two_sided_p_bit_for_bit():
    rng = np.random.default_rng(4)
    for df in [1, 2.5, 4, 12, 29, 200, np.inf]:
        for x in np.concatenate([rng.normal(0, 3, 200), [0.0, 1.0, -1.0, np.inf, -np.inf]]):
            assert d.t_cdf(x, df) == float(stats.t.cdf(x, df))
            assert d.t_sf(x, df) == float(stats.t.sf(x, df))
            if np.isfinite(x) and np.isfinite(df):
                assert d.two_sided_p(x, df) == 2 * float(stats.t.sf(abs(x), df))
    # no degrees of freedom: the normal
    assert d.two_sided_p(1.5) == 2 * float(stats.norm.sf(1.5)) == d.two_sided_p(1.5, np.inf)
    assert d.two_sided_p(-1.5, 4) == d.two_sided_p(1.5, 4) > d.two_sided_p(1.5)
    assert math.isnan(d.two_sided_p(math.nan, 4)) and math.isnan(d.t_cdf(0.0, 0))


def test_outside_the_domain_as_scipy():
    for f, args in [
        (d.chi2_sf, (1.0, 0)),
        (d.chi2_sf, (math.nan, 3)),
        (d.chi2_ppf, (1.5, 3)),
        (d.chi2_ppf, (0.5, -1)),
        (d.t_ppf, (-0.1, 3)),
        (d.t_ppf, (0.5, 0)),
    ]:
        assert math.isnan(f(*args))
    assert math.isnan(float(stats.chi2.ppf(1.5, 3))) and math.isnan(float(stats.t.ppf(0.5, 0)))
    assert d.chi2_sf(-2.0, 4) == float(stats.chi2.sf(-2.0, 4)) == 1.0
    with pytest.raises(TypeError):
        d.norm_cdf("1")
