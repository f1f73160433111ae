"""washfit.model.drift: the one-passage factor R and the drift -arg R / k against the truth."""

import numpy as np
import pytest

from washfit.core.errors import StabilityError
from washfit.model.drift import drift_per_lap, drift_phase, one_passage_factor
from washfit.model.stability import growth_rate
from washfit.simulate.truth import PAPER_CONSTANTS, free_plow_polynomials, sigma_delay

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)
L = 5.0


def test_modulus_is_the_papers_sigma():
    k = np.linspace(1.0, 200.0, 400)[:, None]
    m = np.array([0.1, 0.25, 1.0])[None, :]
    R = one_passage_factor(k, m, 1.1, **PAPER)
    np.testing.assert_allclose(np.log(np.abs(R)), growth_rate(k, m, 1.1, **PAPER), atol=1e-12)


def test_phase_is_the_free_plows_response_written_apart():
    """R = chi N(i v k) / D(i v k) of the simulator's own polynomials (written from the
    equations, independently of washfit.model)."""
    for m, v, k in [(0.25, 1.2, 40.2), (0.17, 0.8, 25.1), (0.5, 1.5, 90.0)]:
        num, _, den = free_plow_polynomials(m, v, PAPER_CONSTANTS)
        s = 1j * v * k
        ref = PAPER_CONSTANTS.chi * np.polyval(num, s) / np.polyval(den, s)
        assert one_passage_factor(k, m, v, **PAPER) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize(
    "m,v,j", [(0.25, 1.2, 24), (0.25, 1.2, 32), (0.17, 0.8, 20), (0.25, 1.3, 30), (0.5, 1.5, 30)]
)
def test_drift_matches_the_exact_delay_system(m, v, j):
    """-arg R / k is the first order of the delay system's drift: within 1 % of it, positive
    (along the plow's travel), a few mm a lap."""
    k = 2 * np.pi * j / L
    _, phase = sigma_delay(k, m, v, L)
    d = float(drift_per_lap(k, m, v, **PAPER))
    assert d == pytest.approx(-phase / k, rel=0.01)
    assert 2e-3 < d < 2e-2
    assert float(drift_phase(k, m, v, **PAPER)) == pytest.approx(-k * d, rel=1e-12)


def test_long_waves_do_not_move_and_bad_input_is_refused():
    assert abs(complex(one_passage_factor(1e-6, 0.25, 1.0, **PAPER)) - 1) < 1e-6  # O(k)
    with pytest.raises(StabilityError, match="k"):
        drift_per_lap(0.0, 0.25, 1.0, **PAPER)
    with pytest.raises(StabilityError, match="plow_mass"):
        drift_per_lap(30.0, -0.25, 1.0, **PAPER)
    with pytest.raises(StabilityError, match="v0"):
        drift_per_lap(30.0, 0.25, 0.1, **{**PAPER, "v0": -0.1})
