"""washfit.brent.brentq against scipy.optimize.brentq: the same float, step for step."""

import math

import numpy as np
import pytest
from scipy import optimize

from washfit.brent import brentq


def _cases():
    rng = np.random.default_rng(11)
    for _ in range(300):
        c = rng.uniform(-3, 3, size=4)
        root = rng.uniform(-2, 2)
        # smooth, flat-near-root, kinked and exponential functions, each with a root in [-5, 5]
        yield lambda x, c=c, r=root: (x - r) * (1 + c[0] ** 2) + c[1] * (x - r) ** 3
        yield lambda x, r=root: math.copysign(abs(x - r) ** 0.3, x - r)
        yield lambda x, c=c, r=root: math.expm1(c[2] * (x - r)) if c[2] else x - r
        yield lambda x, c=c, r=root: (x - r) ** 3 - 1e-9 * c[3]


@pytest.mark.parametrize("tols", [(2e-12, 4 * np.finfo(float).eps), (1e-10, 1e-12), (1e-3, 1e-6)])
def test_same_float_as_scipy(tols):
    xtol, rtol = tols
    n = 0
    for f in _cases():
        a, b = -5.0, 5.0
        if math.copysign(1, f(a)) == math.copysign(1, f(b)):
            continue
        assert brentq(f, a, b, xtol=xtol, rtol=rtol) == optimize.brentq(
            f, a, b, xtol=xtol, rtol=rtol
        )
        n += 1
    assert n > 1000


def test_the_pools_use():
    # meta._root_q's form: Brent on log tau2 of a decreasing function
    f = lambda lt: 40.0 / (1 + math.exp(lt) / 0.3) - 17.0
    lo, hi = math.log(1e-12), math.log(1e3)
    mine = brentq(f, lo, hi, xtol=1e-10, rtol=1e-12)
    assert mine == optimize.brentq(f, lo, hi, xtol=1e-10, rtol=1e-12)
    assert f(mine) == pytest.approx(0, abs=1e-9)


def test_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1, -1, 1)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.5 else x, -1, 1)
    with pytest.raises(ValueError, match="xtol"):
        brentq(lambda x: x, -1, 1, xtol=0)
    with pytest.raises(ValueError, match="rtol"):
        brentq(lambda x: x, -1, 1, rtol=1e-17)
    step = lambda x: 1.0 if x > 0.123456789 else -1.0
    with pytest.raises(RuntimeError, match="converge after 3"):
        brentq(step, -1e6, 1, maxiter=3)
    with pytest.raises(RuntimeError):
        optimize.brentq(step, -1e6, 1, maxiter=3)
    assert brentq(step, -1e6, 1) == optimize.brentq(step, -1e6, 1)
    assert brentq(lambda x: x, 0.0, 1.0) == 0.0 and brentq(lambda x: x - 1, 0.0, 1.0) == 1.0
