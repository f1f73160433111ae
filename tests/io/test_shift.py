"""The telemeter shift into the plow tip's frame: fractional delay against analytic sinusoids."""

import numpy as np
import pytest

from washfit.io import read_run
from washfit.io.shift import HALF_WIDTH, fractional_delay_kernel, shift_record, shift_samples


def _phasor(y, t, omega):
    """Least-squares complex amplitude A of y = Re(A e^{i omega t}) on the finite samples."""
    ok = np.isfinite(y)
    design = np.column_stack([np.cos(omega * t[ok]), -np.sin(omega * t[ok])])
    re, im = np.linalg.lstsq(design, y[ok], rcond=None)[0]
    return complex(re, im)


@pytest.mark.parametrize(
    "k, v, fs, d",
    [
        (
            125.0,
            2.0,
            1000.0,
            0.0537,
        ),  # the brief's case: omega = 250 rad/s, 0.04 cycles/sample, 26.85 samples
        (125.0, 2.0, 1000.0, 0.05),  # 25 samples exactly: an exact integer shift
        (125.0, 2.0, 1000.0, -0.0437),  # an advance (rear telemeter)
        (125.0, 0.2, 1000.0, 0.05),
        (20.0, 0.3, 1000.0, 0.05),  # 1 rad of phase at stake if the shift were ignored
        (125.0, 2.0, 250.0, 0.0512),  # 0.16 cycles/sample
        (60.0, 1.3, 2000.0, 0.0333),
    ],
)
def test_shift_phase_error_below_1_mrad(k, v, fs, d):
    omega = k * v
    t = np.arange(8000) / fs
    x = np.cos(omega * t + 0.7)
    tau = d / v
    y = shift_record(x, tau, fs)
    amp = _phasor(y, t, omega)
    expected = np.exp(1j * (0.7 - omega * tau))
    phase_error = abs(np.angle(amp / expected))
    assert phase_error < 1e-3
    # Measured: below 1e-5 rad and 3e-5 in amplitude for all these cases (HALF_WIDTH = 8).
    assert phase_error < 2e-5
    assert abs(abs(amp) - 1) < 5e-5
    # Pointwise, too.
    ok = np.isfinite(y)
    np.testing.assert_allclose(y[ok], np.cos(omega * (t[ok] - tau) + 0.7), atol=1e-4)


def test_integer_shift_is_exact_and_loses_only_the_ends():
    x = np.arange(10.0)
    np.testing.assert_array_equal(shift_samples(x, 3)[3:], x[:7])
    assert np.isnan(shift_samples(x, 3)[:3]).all()
    np.testing.assert_array_equal(shift_samples(x, -2)[:8], x[2:])
    assert np.isnan(shift_samples(x, -2)[8:]).all()
    assert np.isnan(shift_samples(x, 20)).all()


def test_kernel_reproduces_polynomials_and_sums_to_one():
    taps = fractional_delay_kernel(0.3)
    assert taps.size == 2 * HALF_WIDTH
    assert taps.sum() == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError):
        fractional_delay_kernel(1.0)


def test_nan_stays_local():
    t = np.arange(2000) / 1000.0
    x = np.sin(2 * np.pi * 5 * t)
    x[1000] = np.nan
    x[1500:1510] = np.nan
    y = shift_samples(x, 12.4)
    bad = np.isnan(y)
    # A delay of 12.4 samples: the first 12 + HALF_WIDTH outputs need samples before the record;
    # the end is covered. Each NaN spoils the 2 * HALF_WIDTH outputs whose taps reach it.
    assert bad[: 12 + HALF_WIDTH].all() and not bad[-HALF_WIDTH:].any()
    interior = bad[12 + HALF_WIDTH :]
    assert interior.sum() == 2 * HALF_WIDTH + (10 + 2 * HALF_WIDTH - 1)
    # An advance loses the end instead.
    assert np.isnan(shift_samples(x, -3.5)[-(3 + HALF_WIDTH) :]).all()
    # Away from the gaps the values are right.
    ok = ~bad
    np.testing.assert_allclose(y[ok], np.sin(2 * np.pi * 5 * (t[ok] - 0.0124)), atol=1e-6)


def test_reader_takes_the_telemeter_offset_out_at_k125(rig_file, rigfiles):
    # rippled_horizontal at k = 125 1/m, v = 2 m/s, fs = 1 kHz, front telemeter 5.37 cm ahead:
    # without the shift the phase error would be k d = 6.7 rad.
    props = dict(
        velocity=2.0,
        excitation_wavenumber=125.0,
        telemeter_front_offset=0.0537,
        telemeter_rear_offset=0.0411,
    )
    path = rig_file("r.tdms", "rippled_horizontal", duration=1.0, **props)
    ds = read_run(path)
    truth = rigfiles.make_run("rippled_horizontal", duration=1.0, **props)["truth"]
    t = ds["time"].values
    omega = 250.0
    got = _phasor(ds["bed_ahead"].values, t, omega)
    want = _phasor(truth["bed_ahead"], t, omega)
    assert abs(np.angle(got / want)) < 1e-3
    assert abs(abs(got) / abs(want) - 1) < 1e-4
    # The imposed_flat imprint behind the plow, shifted forward.
    path = rig_file("i.tdms", "imposed_flat", duration=1.0, **props)
    ds = read_run(path)
    chi = _phasor(ds["bed_behind"].values, t, omega) / _phasor(ds["plow_height"].values, t, omega)
    assert abs(np.angle(chi)) < 1e-3
    assert abs(chi) == pytest.approx(rigfiles.CONSTANTS["chi"], rel=1e-4)


from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    delay=st.floats(-300.0, 300.0, allow_nan=False),
    cycles=st.floats(0.001, 0.3),
    phase=st.floats(-3.14, 3.14),
)
def test_shift_matches_the_analytic_delay_for_any_delay(delay, cycles, phase):
    n = 1200
    j = np.arange(n, dtype=float)
    omega = 2 * np.pi * cycles  # rad per sample
    y = shift_samples(np.cos(omega * j + phase), delay)
    ok = np.isfinite(y)
    # NaN only where the taps leave the record: |delay| plus the interpolator's 2 * HALF_WIDTH - 1.
    assert (~ok).sum() <= abs(delay) + 2 * HALF_WIDTH
    assert ok[300 + HALF_WIDTH + 1 : n - 300 - HALF_WIDTH - 1].all()
    if ok.any():
        np.testing.assert_allclose(y[ok], np.cos(omega * (j[ok] - delay) + phase), atol=1e-4)


def _per_tap_reference(x, delay, half_width=HALF_WIDTH):
    # The implementation before issue 18 (one pass per tap over the whole record): the chunked
    # one must give the same bits, so that every run's numbers stay as they were.
    x = np.asarray(x, dtype=float)
    n, whole = x.size, int(np.floor(delay))
    frac = float(delay - whole)
    y = np.full(n, np.nan)
    taps = fractional_delay_kernel(frac, half_width)
    lo, hi = max(0, whole + half_width), min(n, n + whole - half_width + 1)
    if hi <= lo:
        return y
    acc = np.zeros(hi - lo)
    start = lo - whole
    for i, m in enumerate(range(-half_width + 1, half_width + 1)):
        acc += taps[i] * x[start - m : start - m + (hi - lo)]
    y[lo:hi] = acc
    return y


@pytest.mark.parametrize("n", [40, 1000, 70001])  # 70001: three chunks, the last one partial
def test_chunked_interpolator_gives_the_per_tap_loops_bits(n):
    rng = np.random.default_rng(n)
    x = 1e3 + rng.standard_normal(n)
    x[rng.integers(0, n, 3)] = np.nan
    for delay in (0.3, -2.7, 5.5, 13.99, n - 20.25):
        np.testing.assert_array_equal(shift_samples(x, delay), _per_tap_reference(x, delay))


def test_cached_kernel_cannot_be_changed_by_a_caller():
    taps = fractional_delay_kernel(0.25)
    taps[:] = 0.0
    assert fractional_delay_kernel(0.25).sum() == pytest.approx(1.0)
