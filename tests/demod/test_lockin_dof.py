"""The lock-in's noise degrees of freedom (LockinResult.noise_dof): what runs.csv's *_stderr_dof
carry. Scored against the scatter of the error estimate itself: ν s²/σ² ~ χ²_ν has
var(s²)/E[s²]² = 2/ν."""

import math

import numpy as np
import pytest

from washfit.demod import lockin
from washfit.demod.transfer import ratio

DT, N, OMEGA = 0.01, 6000, 2 * math.pi * 0.7


def _records(rng, n):
    t = DT * np.arange(N)
    for _ in range(n):
        ref = np.cos(OMEGA * t)
        sig = 0.3 * np.cos(OMEGA * t + 0.4) + rng.standard_normal(N)
        yield np.stack([sig, ref + 0.05 * rng.standard_normal(N)])


@pytest.mark.parametrize("route", ["batch_means", "noise_bins", "accurate"])
def test_noise_dof_is_the_scatter_of_the_error_estimate(route):
    rng = np.random.default_rng(4)
    s2, dofs = [], set()
    for x in _records(rng, 400):
        if route == "batch_means":
            r = lockin.demodulate_fast(x, OMEGA, DT)
        elif route == "noise_bins":  # three laps: the residual density in the bins next to ω
            r = lockin.demodulate_fast(x, OMEGA, DT, lap_omega=2 * math.pi / (N * DT / 3.2))
        else:
            r = lockin.demodulate_accurate(
                x, OMEGA, DT, max_drift_degree=0, max_lap_harmonics=0, max_excitation_harmonics=0
            )
        dofs.add(r.noise_dof)
        s2.append(ratio(r)[1] ** 2)  # the ratio's error: a combination of the two channels
    assert len(dofs) == 1
    nu = dofs.pop()
    assert {"batch_means": 30.0, "noise_bins": 40.0, "accurate": 40.0}[route] == nu
    s2 = np.array(s2)
    implied = 2 * np.mean(s2) ** 2 / np.var(s2)
    # the implied ν from 400 records is within ~15 % (its own sampling error ~ 7 %)
    assert implied == pytest.approx(nu, rel=0.2)
