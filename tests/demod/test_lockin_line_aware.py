"""The fast tier's line-aware noise estimate (block products) against its definition: the
residual (record less the fitted sine and its mean, NaN left out) Fourier-summed sample by
sample at :func:`washfit.demod.lockin.noise_frequencies`, density scaled by the fit's unit
covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.demod import lockin as L


def _reference_cov(x, res, omega, dt, t0, lap_omega):
    """cov from an explicit N × F DFT of the residual (the definition, no block tricks)."""
    _c, n_all = x.shape
    n = L.whole_period_samples(n_all, omega, dt)[0]
    freqs = L.noise_frequencies(omega, dt, n, (), 10, lap_omega)
    k = np.arange(n)
    th = np.remainder(omega * dt * k + omega * t0, 2 * math.pi)
    ph = np.exp(-1j * np.remainder(np.outer(k * dt, freqs), 2 * math.pi))
    rdft, tr, nv = [], [], []
    for ci, a in enumerate(np.ravel(res.amplitude)):
        row = x[ci, :n]
        ok = np.isfinite(row)
        r = row - (a * np.exp(1j * th)).real
        r = np.where(ok, r - r[ok].mean(), 0.0)
        rdft.append(r @ ph)
        design = np.stack([np.ones(ok.sum()), np.cos(th[ok]), np.sin(th[ok])], axis=1)
        ginv = np.linalg.inv(design.T @ design)
        tr.append(ginv[1, 1] + ginv[2, 2])
        nv.append(ok.sum())
    rdft, tr, nv = np.array(rdft), np.array(tr), np.array(nv, dtype=float)
    dens = rdft @ rdft.conj().T / freqs.size / np.sqrt(np.outer(nv, nv))
    return np.sqrt(np.outer(tr, tr)) * dens


@pytest.mark.parametrize(
    "n, dt, omega, lap_omega, offset, nan_fraction, block",
    [
        (40_003, 1e-3, 37.3, 2.1, 1e3, 0.0, None),  # large offset, odd length
        (30_011, 1e-2, 12.345, 1.234, 1.0, 0.01, None),  # NaN samples
        (20_000, 2e-3, 1500.0, 3.0, -7.0, 0.0, 333),  # near Nyquist-ish, odd block
    ],
)
def test_line_aware_cov_equals_the_explicit_residual_dft(
    n, dt, omega, lap_omega, offset, nan_fraction, block
):
    rng = np.random.default_rng(11)
    t0 = 0.37
    t = t0 + dt * np.arange(n)
    x = (
        offset
        + np.cos(omega * t + 0.4)[None] * np.array([[1.0], [0.3]])
        + 0.3 * np.cos(3 * lap_omega * t)
        + 0.05 * rng.standard_normal((2, n))
    )
    if nan_fraction:
        x[rng.random(x.shape) < nan_fraction] = np.nan
    res = L.demodulate_fast(x, omega, dt, t0=t0, lap_omega=lap_omega, block=block)
    assert "residual density" in res.model["noise"]
    ref = _reference_cov(x, res, omega, dt, t0, lap_omega)
    np.testing.assert_allclose(res.cov, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("nudge", [-2e-16, 0.0, 2e-16])
def test_a_bin_exactly_one_resolution_from_a_lap_line_is_kept_whatever_the_rounding(nudge):
    # 1000 samples of 10 ms: resolution 2π/10 s; laps of 2 s put lap lines every 5 resolutions.
    # The signal at 16 resolutions has bins at 19 and 21 exactly one resolution from the line at
    # 20; a change of the velocity in its last bit must not move them in or out.
    dt, n = 0.01, 1000
    res = 2 * np.pi / (n * dt)
    omega, lap = 16 * res * (1 + nudge), 5 * res * (1 - nudge)
    got = np.round(L.noise_frequencies(omega, dt, n, (), 10, lap) / res, 6)
    assert {19.0, 21.0} <= set(got)
    assert not {15.0, 20.0, 25.0} & set(got)
    assert got.size == 20
