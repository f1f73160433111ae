"""Demodulation (washfit.demod.lockin) at the extremes: the exact value, a flag, or a clear error.

Already covered in tests/demod/test_lockin_extremes.py (not repeated here): near Nyquist (0.97 of
it, the 1e-4 / 1e-9 / 1e-12 quadrature cases), at and above Nyquist, fewer than one period,
ω = 0 and NaN, one period, non-integer periods, 1e-9 on an offset of 1e3, large amplitudes,
float32 input, NaN gaps, a dead channel (|Y| → 0), infinite and complex samples, all-NaN records
and the 1e8-sample chunked record with bounded memory. This module adds the rescalings (time by
10^±6, amplitude by 10^±6, with the errors), absolute times of a Unix epoch, integer ADC codes,
tiny records, almost-all-NaN records and the empty record.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from washfit.core.errors import DemodulationError
from washfit.demod import lockin as L

TIERS = L.TIERS
A0 = 0.3 - 0.4j


def sine(A, omega, t, offset=0.0):
    return np.real(A * np.exp(1j * np.remainder(omega * t, 2 * np.pi))) + offset


def noisy(n=8000, dt=1e-3, omega=2 * np.pi * 7.3, sigma=0.05, seed=0, t0=0.0):
    t = t0 + np.arange(n) * dt
    return sine(A0, omega, t, 0.2) + sigma * np.random.default_rng(seed).standard_normal(n), t


# (case, time scale lambda: omega -> omega * lambda, dt -> dt / lambda)
TIME_SCALES = [("omega_to_0_1e-6", 1e-6), ("omega_large_1e6", 1e6), ("omega_1e-3", 1e-3)]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("case,lam", TIME_SCALES, ids=[c[0] for c in TIME_SCALES])
def test_time_rescaling_gives_the_same_amplitude_and_error(tier, case, lam):
    # omega -> 0 with the record lengthened to match (or omega -> large with dt -> 0): only
    # omega dt and the sample values matter, so the result must be the same numbers.
    x, _ = noisy()
    ref = L.demodulate(x, 2 * np.pi * 7.3, 1e-3, tier=tier)
    r = L.demodulate(x, 2 * np.pi * 7.3 * lam, 1e-3 / lam, tier=tier)
    assert abs(r.amplitude - ref.amplitude) <= 1e-9 * abs(ref.amplitude)
    assert float(r.stderr) == pytest.approx(float(ref.stderr), rel=1e-6)
    assert r.n_periods == pytest.approx(ref.n_periods, rel=1e-12) and r.flags == ref.flags


AMP_SCALES = [("amplitude_1e-6", 1e-6), ("amplitude_1e6", 1e6), ("amplitude_1e-12", 1e-12)]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("case,lam", AMP_SCALES, ids=[c[0] for c in AMP_SCALES])
def test_amplitude_rescaling_scales_value_and_error_exactly(tier, case, lam):
    x, _ = noisy(seed=1)
    omega = 2 * np.pi * 7.3
    ref = L.demodulate(x, omega, 1e-3, tier=tier)
    r = L.demodulate(x * lam, omega, 1e-3, tier=tier)
    assert abs(r.amplitude - lam * ref.amplitude) <= 1e-10 * lam * abs(ref.amplitude)
    assert float(r.stderr) == pytest.approx(lam * float(ref.stderr), rel=1e-8)
    assert float(r.snr) == pytest.approx(float(ref.snr), rel=1e-8)
    assert r.flags == ref.flags and r.model.get("terms") == ref.model.get("terms")


@pytest.mark.parametrize("tier", TIERS)
def test_absolute_time_of_a_unix_epoch_keeps_the_phase(tier):
    # t0 = 1.7e9 s (a timestamp): omega t ~ 1e11 rad. Phase from float64 time must stay within
    # the rounding of t itself (|t| eps ~ 2e-7 s, i.e. omega * 2e-7 rad).
    t0 = 1.7e9
    omega = 2 * np.pi * 7.3
    t = t0 + np.arange(8000) * 1e-3
    x = sine(A0, omega, t)
    r = L.demodulate(x, omega, 1e-3, t0=t0, tier=tier)
    assert abs(np.angle(r.amplitude / A0)) < omega * 4e-7
    assert abs(abs(r.amplitude) - abs(A0)) < 1e-9


@pytest.mark.parametrize("tier", TIERS)
def test_integer_adc_codes_demodulate_as_their_values(tier):
    omega, dt = 2 * np.pi * 7.3, 1e-3
    x, _ = noisy(sigma=0.0)
    codes = np.round(x * 3000).astype(np.int16)
    a = L.demodulate(codes, omega, dt, tier=tier)
    b = L.demodulate(codes.astype(np.float64), omega, dt, tier=tier)
    assert a.amplitude == b.amplitude and float(a.stderr) == float(b.stderr)
    assert abs(a.amplitude / 3000 - A0) < 1e-4  # quantisation, averaged


# (case, n samples, periods in the record, tier, expectation)
TINY = [
    ("4_samples_1.2_periods", 4, 1.2, "fast", "few_periods"),
    ("4_samples_1.2_periods", 4, 1.2, "accurate", "error"),
    ("8_samples_3.5_periods", 8, 3.5, "fast", "few_periods"),
    ("8_samples_3.5_periods", 8, 3.5, "accurate", "error"),
    ("16_samples_5_periods", 16, 5.0, "fast", "exact"),
    ("16_samples_5_periods", 16, 5.0, "accurate", "exact"),
    ("40_samples_12_periods", 40, 12.0, "fast", "exact"),
    ("40_samples_12_periods", 40, 12.0, "accurate", "exact"),
]


@pytest.mark.parametrize("case,n,periods,tier,expect", TINY)
def test_tiny_records_exact_flagged_or_refused(case, n, periods, tier, expect):
    dt = 1e-3
    omega = 2 * np.pi * periods / (n * dt)
    x = sine(A0, omega, np.arange(n) * dt)
    if expect == "error":
        with pytest.raises(DemodulationError, match="samples"):
            L.demodulate(x, omega, dt, tier=tier)
        return
    r = L.demodulate(x, omega, dt, tier=tier)
    assert abs(r.amplitude - A0) < 1e-9
    assert np.isfinite(r.stderr)
    assert ("few_periods" in r.flags) == (expect == "few_periods")


@pytest.mark.parametrize("tier", TIERS)
def test_almost_all_nan_record_is_flagged_or_refused_never_nan(tier):
    rng = np.random.default_rng(4)
    x, _ = noisy(n=20000, seed=2)
    keep = rng.random(x.size) < 0.002  # ~40 valid samples left
    y = np.where(keep, x, np.nan)
    try:
        r = L.demodulate(y, 2 * np.pi * 7.3, 1e-3, tier=tier)
    except DemodulationError as exc:
        assert "valid" in str(exc) or "samples" in str(exc)
        return
    assert "masked_samples" in r.flags
    assert np.isfinite(r.amplitude) and np.isfinite(r.stderr) and r.stderr > 0
    assert abs(r.amplitude - A0) < 5 * math.sqrt(2) * float(r.stderr)


EMPTY = [("empty_1d", (0,)), ("empty_channels", (2, 0))]


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("case,shape", EMPTY, ids=[c[0] for c in EMPTY])
def test_empty_record_is_a_clear_error(tier, case, shape):
    with pytest.raises(DemodulationError):
        L.demodulate(np.zeros(shape), 2 * np.pi * 7.3, 1e-3, tier=tier)
