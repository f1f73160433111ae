"""The fast tier's lap-aware noise estimate (issue 18): the block-moment DFT of the residual at
the noise bins against the sample-by-sample implementation it replaced (the
``reference_noise_dft`` fixture of tests/demod/conftest.py, washfit 0.1.0) and against an
extended-precision sum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.demod import lockin as L

DT, OMEGA, LAP = 1e-3, 2 * np.pi * 3.3, 0.377


def _record(rng, n, channels=1, offset=0.0, nan=0, dtype=np.float64, amplitude=0.5):
    t = np.arange(n) * DT
    x = offset + rng.standard_normal((channels, n)) + amplitude * np.cos(OMEGA * t + 0.3)
    if nan:
        x[:, rng.integers(0, n, nan)] = np.nan
    return x.astype(dtype)


def _both(reference_noise_dft, x, t0=0.0):
    demod = L.FastDemodulator(OMEGA, DT, x.shape[1], n_channels=x.shape[0], t0=t0)
    demod.update(x)
    res = demod.result()
    n = demod.n_use
    freqs = L.noise_frequencies(demod.omega, DT, n, (), 10, LAP)
    amp = np.ravel(res.amplitude)
    return (
        reference_noise_dft(x[:, :n], amp, demod, freqs),
        L._noise_bin_dft(x[:, :n], amp, demod, freqs),
        demod,
        amp,
        freqs,
    )


def _density(r):
    return r @ r.conj().T


@pytest.mark.parametrize(
    "case",
    [
        dict(n=40_000),
        dict(n=40_000, channels=3, t0=12.3),
        dict(n=100_000, offset=1e3),
        dict(n=100_000, offset=1e6),
        dict(n=200_000, channels=2, nan=50),
        dict(n=100_000, offset=5.0, dtype=np.float32),
        dict(n=1 << 20),
    ],
    ids=lambda c: "-".join(f"{k}{v}" for k, v in c.items()),
)
def test_covariance_equals_the_previous_implementation(reference_noise_dft, case):
    rng = np.random.default_rng(7)
    t0 = case.pop("t0", 0.0)
    (r0, n0), (r1, n1), *_ = _both(reference_noise_dft, _record(rng, **case), t0)
    np.testing.assert_array_equal(n1, n0)
    d0, d1 = _density(r0), _density(r1)
    assert np.abs(d1 - d0).max() <= 1e-10 * np.abs(d0).max()


def test_noise_bins_against_extended_precision(reference_noise_dft):
    # The residual x - Re(A e^{i(ω dt n)}) - mean, its DFT at the float64 bins, in long double:
    # the new sum is closer to it than 1e-11 relative (the previous one was 1e-12 .. 3e-11).
    rng = np.random.default_rng(3)
    x = _record(rng, 300_000, offset=100.0)
    _, (r1, _), demod, amp, freqs = _both(reference_noise_dft, x)
    ld = np.longdouble
    n = np.arange(demod.n_use, dtype=ld)
    ph = ld(demod.omega * demod.dt) * n  # the demodulator's phase step, as it computes it
    r = x[0, : demod.n_use].astype(ld) - (
        ld(amp[0].real) * np.cos(ph) - ld(amp[0].imag) * np.sin(ph)
    )
    r -= r.mean()
    truth = np.array(
        [
            complex((r * np.cos(ld(f) * ld(DT) * n)).sum(), -(r * np.sin(ld(f) * ld(DT) * n)).sum())
            for f in freqs
        ]
    )
    assert np.abs(r1[0] - truth).max() <= 1e-11 * np.abs(truth).max()


def test_demodulate_fast_reports_the_bins_covariance(reference_noise_dft):
    rng = np.random.default_rng(5)
    x = _record(rng, 60_000, channels=2)
    res = L.demodulate_fast(x, OMEGA, DT, lap_omega=LAP)
    (r0, n0), _, demod, _, freqs = _both(reference_noise_dft, x)
    dens = _density(r0) / freqs.size / np.sqrt(np.outer(n0, n0))
    cov = np.sqrt(np.outer(demod._tr, demod._tr)) * dens
    np.testing.assert_allclose(res.cov, cov, rtol=1e-10, atol=0)
    assert "lap lines left out" in res.model["noise"]


@pytest.mark.parametrize("n", [1, 1000, 10_000, 1 << 22])
def test_taylor_blocks_cut_the_series_below_tolerance(n):
    dmax = 30 * 2 * np.pi / (max(n, 2) * DT)
    bl, p = L._taylor_blocks(n, DT, dmax, 20)
    theta = dmax * DT * (bl - 1) / 2
    assert 1 <= bl <= L._LINE_BLOCK and 1 <= p <= L._TAYLOR_MAX
    assert theta ** (p + 1) / math.factorial(p + 1) <= L._TAYLOR_TOL
