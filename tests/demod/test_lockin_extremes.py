"""Numerical extremes of the lock-in kernels: the exact value, a flag, or a clear error."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from washfit.core.errors import DemodulationError
from washfit.demod import lockin as L

TIERS = L.TIERS
DT = 1e-3


def record(A=0.3 - 0.4j, omega=2 * np.pi * 7.3, n=10007, t0=0.5, offset=0.2):
    t = t0 + np.arange(n) * DT
    return np.real(A * np.exp(1j * omega * t)) + offset, t


# (name, kwargs of record, how to call, expected relative error)
EXACT = [
    ("near_nyquist", dict(omega=0.97 * np.pi / DT), {}, 1e-10),
    ("non_integer_periods", dict(n=10007), {"whole_periods": False}, 1e-12),
    ("tiny_on_large_offset", dict(A=1e-9 * np.exp(-1.1j), offset=1e3), {}, 1e-4),
    ("large_amplitude", dict(A=3e8 + 1e8j, offset=-5e9), {}, 1e-12),
    ("one_period", dict(omega=2 * np.pi / (10007 * DT) * 1.01), {}, 1e-10),
]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("name,rec,kw,tol", EXACT, ids=[e[0] for e in EXACT])
def test_exact_values(tier, name, rec, kw, tol):
    A = rec.get("A", 0.3 - 0.4j)
    omega = rec.get("omega", 2 * np.pi * 7.3)
    x, t = record(**rec)
    r = L.demodulate(x, omega, DT, t0=t[0], tier=tier, **kw)
    assert abs(r.amplitude - A) / abs(A) < tol
    assert np.isfinite(r.stderr)


@pytest.mark.parametrize("tier", TIERS)
def test_float32_input(tier):
    x, t = record()
    x32 = x.astype(np.float32)
    r32 = L.demodulate(x32, 2 * np.pi * 7.3, DT, t0=t[0], tier=tier)
    r64 = L.demodulate(x32.astype(np.float64), 2 * np.pi * 7.3, DT, t0=t[0], tier=tier)
    assert abs(r32.amplitude - r64.amplitude) < 1e-14  # summed in float64
    assert abs(r32.amplitude - (0.3 - 0.4j)) < 1e-7  # float32's own rounding, averaged


@pytest.mark.parametrize("tier", TIERS)
def test_nan_gaps(tier):
    rng = np.random.default_rng(0)
    x, t = record()
    x[100:900] = np.nan
    x[rng.random(x.size) < 0.05] = np.nan
    r = L.demodulate(x, 2 * np.pi * 7.3, DT, t0=t[0], tier=tier)
    assert abs(r.amplitude - (0.3 - 0.4j)) < 1e-12
    assert "masked_samples" in r.flags
    assert r.n_masked == int(np.isnan(x[: r.n_samples + r.n_masked]).sum())
    # With noise, the gaps cost what the lost samples carried, no more.
    noise = 0.1 * rng.standard_normal(x.size)
    full = L.demodulate(record()[0] + noise, 2 * np.pi * 7.3, DT, tier=tier)
    gappy = L.demodulate(x + noise, 2 * np.pi * 7.3, DT, tier=tier)
    ratio = float(gappy.stderr / full.stderr)
    expected = math.sqrt((full.n_samples) / gappy.n_samples)
    assert abs(ratio / expected - 1) < 0.35


@pytest.mark.parametrize("tier", TIERS)
def test_no_signal_at_omega_is_flagged_without_blow_up(tier):
    rng = np.random.default_rng(1)
    x = 0.1 * rng.standard_normal((2, 10000))
    x[1] = 0.0  # a dead channel
    r = L.demodulate(x, 2 * np.pi * 7.3, DT, tier=tier)
    assert "no_signal" in r.flags
    assert r.snr[0] < L.NO_SIGNAL_SNR and np.isfinite(r.stderr[0]) and r.stderr[0] > 0
    assert r.snr[1] == 0.0 and r.amplitude[1] == 0.0


@pytest.mark.parametrize("tier", TIERS)
def test_few_periods_flag(tier):
    x, t = record(omega=2 * np.pi * 0.25)  # 2.5 periods in 10 s
    r = L.demodulate(x, 2 * np.pi * 0.25, DT, t0=t[0], tier=tier)
    assert "few_periods" in r.flags and r.n_periods == pytest.approx(2.0, abs=1e-3)
    assert abs(r.amplitude - (0.3 - 0.4j)) < 1e-10


ERRORS = [
    ("less_than_one_period", dict(omega=2 * np.pi * 0.09), "one whole period"),
    ("at_nyquist", dict(omega=np.pi / DT), "Nyquist"),
    ("above_nyquist", dict(omega=1.5 * np.pi / DT), "Nyquist"),
    ("zero_omega", dict(omega=0.0), "positive"),
    ("nan_omega", dict(omega=float("nan")), "positive"),
    ("negative_dt", dict(dt=-1e-3), "positive"),
]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("name,kw,match", ERRORS, ids=[e[0] for e in ERRORS])
def test_clear_errors(tier, name, kw, match):
    x, _t = record()
    args = {"omega": 2 * np.pi * 7.3, "dt": DT}
    args.update(kw)
    with pytest.raises(DemodulationError, match=match):
        L.demodulate(x, args["omega"], args["dt"], tier=tier)


@pytest.mark.parametrize("tier", TIERS)
def test_bad_samples_are_clear_errors(tier):
    x, _ = record()
    x[5000] = np.inf
    with pytest.raises(DemodulationError, match="infinite"):
        L.demodulate(x, 2 * np.pi * 7.3, DT, tier=tier)
    with pytest.raises(DemodulationError, match="valid"):
        L.demodulate(np.full(10000, np.nan), 2 * np.pi * 7.3, DT, tier=tier)
    with pytest.raises(DemodulationError, match="real numbers"):
        L.demodulate(np.ones(10000, dtype=complex), 2 * np.pi * 7.3, DT, tier=tier)


def test_nyquist_quadrature_unresolvable_in_a_short_record():
    # 1e-9 below Nyquist, cos and sin of ω are nearly the same samples up to sign: flagged, and
    # the error bars say the quadrature is not known; 1e-12 below, the fast tier refuses.
    rng = np.random.default_rng(3)
    for eps, inflated in ((1e-4, 2.0), (1e-9, 1e4)):
        omega = np.pi / DT * (1 - eps)
        x, t = record(omega=omega, n=1000)
        x = x + 1e-3 * rng.standard_normal(x.size)
        crb = L.crb_stderr(1e-3, 1000)
        for tier in TIERS:
            r = L.demodulate(x, omega, DT, t0=t[0], tier=tier)
            assert "near_nyquist" in r.flags
            assert r.stderr > inflated * crb
            assert abs(r.amplitude - (0.3 - 0.4j)) < 4 * r.stderr
    omega = np.pi / DT * (1 - 1e-12)
    x, _ = record(omega=omega, n=1000)
    with pytest.raises(DemodulationError, match="Nyquist"):
        L.demodulate_fast(x, omega, DT)


@pytest.mark.slow
def test_1e8_samples_chunked_with_bounded_memory():
    n, chunk = 100_000_000, 1 << 20
    omega, A, sigma = 2 * np.pi * 3.7, 1e-3 * np.exp(0.3j), 0.1
    dt = 1e-4

    def chunks():
        rng = np.random.default_rng(9)
        for a in range(0, n, chunk):
            i = np.arange(a, min(a + chunk, n), dtype=np.float64)
            x = rng.standard_normal(i.size)
            x *= sigma
            x += abs(A) * np.cos(np.remainder(omega * dt * i, 2 * np.pi) + np.angle(A))
            yield x

    tracemalloc.start()
    try:
        r = L.demodulate_chunks(chunks(), omega, dt, n_samples=n)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 150e6  # the record alone would be 800 MB
    crb = L.crb_stderr(sigma, r.n_samples)
    assert abs(r.amplitude[0] - A) < 5 * crb
    assert r.stderr[0] == pytest.approx(crb, rel=0.4)  # 16 batch means: ±25 % is 1σ
    assert r.n_samples > 0.9999 * n
