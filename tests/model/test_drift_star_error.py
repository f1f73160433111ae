"""stability.json's drift_star_stderr: the drift of k* with k* moving with the constants.

The truth is computed apart from washfit's propagate and fastest_mode: k* as the root of
dsigma/dk (brentq), its gradient in the constants by the implicit function theorem,
dk*/dc = -sigma_kc / sigma_kk, and the drift's total gradient dD/dc + dD/dk dk*/dc, all from
central differences of growth_rate and drift_per_lap at fixed k.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from washfit.core.glossary import symbol
from washfit.model import stability as st
from washfit.model.drift import drift_per_lap

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)
NAMES = st.CONSTANT_NAMES
SD = dict(B0=20.0, C0=0.004, v0=0.01, chi=0.02, mu=0.01, rho=6.0)
# a made-up correlation: C0 and v0 strongly tied (as the global fit gives them), B0 a little
R = np.eye(6)
for a, b, r in (("C0", "v0", 0.8), ("B0", "C0", -0.3), ("mu", "rho", 0.4)):
    i, j = NAMES.index(a), NAMES.index(b)
    R[i, j] = R[j, i] = r


def _constants(sd, corr=None):
    c = {n: {"value": PAPER[n], "stderr": sd.get(n), "unit": symbol(n).unit} for n in NAMES}
    if corr is not None:
        c["correlation"] = {"names": list(NAMES), "matrix": corr.tolist()}
    return c


def _sigma(k, m, v, c):
    return float(st.growth_rate(k, m, v, **c))


def _sigma_k(k, m, v, c, h=1e-4):
    return (_sigma(k * (1 + h), m, v, c) - _sigma(k * (1 - h), m, v, c)) / (2 * h * k)


def _k_star(m, v, c):
    """The interior maximum of sigma in 10-125 m-1: a root of dsigma/dk, bracketed on a grid."""
    kg = np.geomspace(10.0, 125.0, 2001)
    i = int(np.argmax(st.growth_rate(kg, m, v, **c)))
    assert 0 < i < kg.size - 1, "the case must have an interior maximum"
    return brentq(lambda k: _sigma_k(k, m, v, c), kg[i - 1], kg[i + 1], xtol=1e-13, rtol=1e-14)


def _gradients(m, v, k_fixed=None):
    """d drift / dc with k* moving (total), with k frozen at k*(c0) or `k_fixed` (partial), and
    dk*/dc. [m / unit], [m-1 / unit]"""
    k0 = _k_star(m, v, PAPER)
    kf = k0 if k_fixed is None else k_fixed
    hk = 1e-4 * k0
    dD_dk = (drift_per_lap(k0 + hk, m, v, **PAPER) - drift_per_lap(k0 - hk, m, v, **PAPER)) / (
        2 * hk
    )
    s_kk = (_sigma_k(k0 + hk, m, v, PAPER) - _sigma_k(k0 - hk, m, v, PAPER)) / (2 * hk)
    total, partial, dk = [], [], []
    for n in NAMES:
        h = 1e-5 * PAPER[n]
        cp, cm = {**PAPER, n: PAPER[n] + h}, {**PAPER, n: PAPER[n] - h}
        s_kc = (_sigma_k(k0, m, v, cp) - _sigma_k(k0, m, v, cm)) / (2 * h)
        dD_dc = (drift_per_lap(k0, m, v, **cp) - drift_per_lap(k0, m, v, **cm)) / (2 * h)
        dk.append(-s_kc / s_kk)
        total.append(dD_dc + dD_dk * dk[-1])
        partial.append((drift_per_lap(kf, m, v, **cp) - drift_per_lap(kf, m, v, **cm)) / (2 * h))
    return k0, np.array(total), np.array(partial), np.array(dk)


def _sd(grad, cov):
    return float(np.sqrt(grad @ cov @ grad))


def _entry(constants, m, v, n_samples=50):
    rep = st.stability_report(constants, [m], velocities=[v], n_samples=n_samples)
    (e,) = rep["fastest_modes"]
    return e, rep


@pytest.mark.parametrize("m,v", [(0.25, 1.2), (0.1, 1.5), (1.0, 1.0)])
def test_linear_drift_error_is_the_covariance_through_the_moving_k_star(m, v):
    s = np.array([SD[n] for n in NAMES])
    cov = R * np.outer(s, s)
    e, _ = _entry(_constants(SD, R), m, v)
    k0, total, _, dk = _gradients(m, v)
    # sigma is flat at k*: its maximum is found to ~1e-8 relative
    assert e["k_star"] == pytest.approx(k0, rel=1e-7)
    assert e["k_star_stderr"] == pytest.approx(_sd(dk, cov), rel=1e-4)
    assert e["drift_star_stderr"] == pytest.approx(_sd(total, cov), rel=1e-4)
    # the track's mode is discrete: its drift's error is the one at k fixed at k_star_track
    _, _, at_track, _ = _gradients(m, v, k_fixed=e["k_star_track"])
    assert e["drift_star_track_stderr"] == pytest.approx(_sd(at_track, cov), rel=1e-4)


def test_sampled_drift_error_agrees_with_the_linear_one_for_small_errors():
    small = {n: 0.1 * x for n, x in SD.items()}  # 10x smaller: the linear regime
    e, _ = _entry(_constants(small, R), 0.25, 1.2, n_samples=4000)
    # sd of a 4000-draw standard deviation ~1.1 %: 5 % is > 4 of them
    assert e["drift_star_stderr_sampled"] == pytest.approx(e["drift_star_stderr"], rel=0.05)
    assert e["drift_star_track_stderr_sampled"] == pytest.approx(
        e["drift_star_track_stderr"], rel=0.05
    )


def test_leaving_out_k_stars_dependence_gives_another_error():
    """Only B0 uncertain at (0.25 kg, 1.2 m/s): k* moves with B0 and its move cancels most of
    the drift's direct dependence, so the frozen-k error is ~5x the right one."""
    m, v = 0.25, 1.2
    e, _ = _entry(_constants({"B0": SD["B0"]}), m, v)
    _, total, frozen, _ = _gradients(m, v)
    right, wrong = abs(total[0]) * SD["B0"], abs(frozen[0]) * SD["B0"]
    assert wrong > 3 * right
    assert e["drift_star_stderr"] == pytest.approx(right, rel=1e-4)


def test_null_on_the_range_edge_and_without_errors():
    # 2 kg at 1 m/s: sigma's maximum lies below 10 m-1, k* pinned at the range's end
    e, _ = _entry(_constants(SD, R), 2.0, 1.0)
    assert e["on_edge"] and e["k_star"] == pytest.approx(10.0)
    assert e["drift_star"] > 0
    assert e["drift_star_stderr"] is None and e["drift_star_stderr_sampled"] is None
    assert e["k_star_stderr"] is None
    # the track's mode is a discrete 2 pi j / L, its drift's error is there all the same
    assert e["drift_star_track_stderr"] > 0
    e, rep = _entry(_constants({}), 0.25, 1.2)
    assert e["drift_star"] > 0 and e["k_star"] > 0
    assert e["drift_star_stderr"] is None and e["drift_star_track_stderr"] is None
    assert "drift_star_stderr_sampled" not in e
    assert any("drift_star_stderr are null" in n for n in rep["notes"])
