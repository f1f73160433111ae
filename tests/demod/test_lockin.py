"""Lock-in demodulation against analytic signals, Cramér–Rao bounds and coverage."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import xarray as xr

from washfit.core.errors import DemodulationError
from washfit.demod import lockin as L

TIERS = L.TIERS


def sine(A, omega, t):
    return np.real(A * np.exp(1j * omega * t))


# ------------------------------------------------------------------ analytic signals


@pytest.mark.parametrize("tier", TIERS)
def test_convention_and_absolute_time(tier):
    # A_y cos(ωt + φ) has A = A_y e^{iφ}, with t the absolute time (the record starts at 7.3 s).
    dt, omega = 1e-3, 2 * np.pi * 4.7
    t = 7.3 + np.arange(9000) * dt
    x = 2.5 * np.cos(omega * t + 0.8) + 3.0
    r = L.demodulate(x, omega, dt, t0=t[0], tier=tier)
    assert abs(r.amplitude - 2.5 * np.exp(0.8j)) < 1e-11
    assert r.tier == tier
    assert r.n_periods == pytest.approx(math.floor(9000 * dt * 4.7), abs=omega * dt / (2 * np.pi))


@pytest.mark.parametrize("tier", TIERS)
def test_many_channels_at_once(tier):
    dt, omega = 2e-3, 5.0
    t = np.arange(20000) * dt
    amps = np.array([[1 + 2j, -0.5j], [3.0, 1e-3 - 1e-3j]])
    x = np.real(amps[..., None] * np.exp(1j * omega * t)) + np.arange(4).reshape(2, 2, 1)
    r = L.demodulate(x, omega, dt, tier=tier)
    assert r.amplitude.shape == (2, 2) and r.cov.shape == (4, 4)
    np.testing.assert_allclose(r.amplitude, amps, atol=1e-12)


@pytest.mark.parametrize("tier", TIERS)
def test_linear_and_shift_covariant(tier):
    rng = np.random.default_rng(5)
    dt, omega = 1e-3, 2 * np.pi * 3.1
    n = 8000
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    ra = L.demodulate(a, omega, dt, tier="fast").amplitude
    rb = L.demodulate(b, omega, dt, tier="fast").amplitude
    rab = L.demodulate(2 * a - 3 * b, omega, dt, tier="fast").amplitude
    assert abs(rab - (2 * ra - 3 * rb)) < 1e-12
    # A record starting later by τ has the same absolute-time amplitude.
    t = 0.25 + np.arange(n) * dt
    x = sine(0.4 - 0.2j, omega, t)
    r1 = L.demodulate(x, omega, dt, t0=t[0], tier=tier).amplitude
    r2 = L.demodulate(x[123:], omega, dt, t0=t[123], tier=tier).amplitude
    assert abs(r1 - r2) < 1e-12 and abs(r1 - (0.4 - 0.2j)) < 1e-12


def test_fast_tier_equals_single_bin_dft_on_whole_periods():
    # On whole periods the three-parameter fit is the single-bin DFT (2/N) Σ x e^{-iωt}.
    rng = np.random.default_rng(1)
    n, k = 4096, 37
    dt = 1e-3
    omega = 2 * np.pi * k / (n * dt)
    x = rng.standard_normal(n) + 4.0
    t = np.arange(n) * dt
    dft = 2.0 / n * np.sum(x * np.exp(-1j * omega * t))
    r = L.demodulate_fast(x, omega, dt)
    assert r.n_samples == n
    assert abs(r.amplitude - dft) < 1e-12


def _split(x, sizes):
    # consecutive chunks of x along its last axis, of the given lengths
    edges = np.cumsum([0] + list(sizes))
    return [x[:, a:b] for a, b in itertools.pairwise(edges)]


def test_streaming_equals_whole_array():
    rng = np.random.default_rng(2)
    dt, omega = 1e-3, 13.0
    x = rng.standard_normal((2, 50001)) + sine(0.3, omega, np.arange(50001) * dt)
    whole = L.demodulate_fast(x, omega, dt)
    sizes = [1, 4095, 4097, 10000, 7, 40000]
    streamed = L.demodulate_chunks(_split(x, sizes), omega, dt, n_samples=x.shape[1], n_channels=2)
    np.testing.assert_allclose(streamed.amplitude, whole.amplitude, rtol=0, atol=1e-13)
    # Blocks (hence batch-means segments) start where the chunks do: same scale, other draw.
    np.testing.assert_allclose(streamed.stderr, whole.stderr, rtol=0.3)
    # NaN gaps that straddle chunk boundaries.
    x[:, 4090:4100] = np.nan
    x[1, 30000:30500] = np.nan
    whole = L.demodulate_fast(x, omega, dt)
    streamed = L.demodulate_chunks(_split(x, sizes), omega, dt, n_samples=x.shape[1], n_channels=2)
    np.testing.assert_allclose(streamed.amplitude, whole.amplitude, rtol=0, atol=1e-13)
    assert streamed.n_masked == whole.n_masked == 510


def test_refine_omega_from_reference_channel():
    dt = 1e-3
    omega_true = 6.0 * 1.004  # the motor ran 0.4 % fast
    t = np.arange(60000) * dt
    y = sine(1e-3, omega_true, t) + 1e-7 * np.random.default_rng(0).standard_normal(t.size)
    w = L.refine_omega(y, 6.0, dt)
    assert abs(w - omega_true) < 1e-5
    y[1000:3000] = np.nan  # telemeter dropouts in a reference channel
    assert abs(L.refine_omega(y, 6.0, dt) - omega_true) < 1e-5
    r = L.demodulate_fast(y, w, dt)
    assert abs(abs(r.amplitude) - 1e-3) < 1e-8


# ------------------------------------------------------------------ efficiency and coverage


def test_fast_tier_white_noise_efficiency_and_coverage():
    # 2000 noisy records as channels of one call: rms error against the CRB σ (2/N)^{1/2}.
    rng = np.random.default_rng(11)
    dt, n, sigma = 1e-3, 4096, 0.1
    omega = 2 * np.pi * 9.37
    A = 0.7 * np.exp(0.4j)
    x = sine(A, omega, np.arange(n) * dt) + sigma * rng.standard_normal((2000, n))
    r = L.demodulate_fast(x, omega, dt)
    crb = L.crb_stderr(sigma, r.n_samples)
    err = r.amplitude - A
    eff = np.sqrt(np.mean(np.abs(err) ** 2) / 2) / crb
    assert 0.95 < eff < 1.05
    assert np.mean(r.stderr) / crb == pytest.approx(1.0, abs=0.05)
    cover = np.mean(np.r_[np.abs(err.real) < r.stderr, np.abs(err.imag) < r.stderr])
    assert abs(cover - 0.68) < 0.05


def test_fast_tier_coverage_in_coloured_noise(ar1, ar1_white_equiv):
    # AR(1) noise: the white-noise formula would be off by |1 - a e^{-iωdt}|^{-1} ≈ 2.5;
    # the batch-means error measures the density at ω.
    rng = np.random.default_rng(12)
    dt, n, a = 1e-2, 8192, 0.6
    omega = 2.0
    A = 0.05 + 0.02j
    x = sine(A, omega, np.arange(n) * dt) + ar1(rng, n, a, 0.05, shape=(1000,))
    r = L.demodulate_fast(x, omega, dt)
    crb = L.crb_stderr(math.sqrt(ar1_white_equiv(a, 0.05, omega, dt)), r.n_samples)
    err = r.amplitude - A
    assert np.sqrt(np.mean(np.abs(err) ** 2) / 2) / crb < 1.05
    cover = np.mean(np.r_[np.abs(err.real) < r.stderr, np.abs(err.imag) < r.stderr])
    assert abs(cover - 0.68) < 0.05


def test_accurate_tier_white_noise_efficiency():
    rng = np.random.default_rng(13)
    dt, n, sigma = 1e-2, 2000, 0.2
    omega = 2 * np.pi * 1.37
    A = 0.3 - 0.1j
    t = np.arange(n) * dt
    errs = []
    for _ in range(150):
        x = sine(A, omega, t) + sigma * rng.standard_normal(n)
        errs.append(L.demodulate_accurate(x, omega, dt).amplitude - A)
    r = L.demodulate_accurate(x, omega, dt)
    crb = L.crb_stderr(sigma, r.n_samples)
    eff = np.sqrt(np.mean(np.abs(np.array(errs)) ** 2) / 2) / crb
    assert eff < 1.1  # a spurious nuisance term (BIC) costs little


@pytest.fixture(scope="module")
def disturbed_runs(ar1, ar1_white_equiv):
    """300 records with quadratic drift, a lap-periodic disturbance and AR(1) noise."""
    rng = np.random.default_rng(21)
    fs, duration, v, length = 100.0, 40.0, 0.3, 5.0
    dt = 1 / fs
    n = int(duration * fs)
    w_lap = 2 * np.pi * v / length
    omega = 15.5 * w_lap  # half-way between two lap harmonics: separable
    t = np.arange(n) * dt
    lap_phase = np.mod(w_lap * t + 0.3, 2 * np.pi)
    A, a, se = 0.2 * np.exp(0.7j), 0.6, 0.05
    out = {"fast": [], "accurate": [], "fast_se": [], "accurate_se": [], "terms": []}
    for _ in range(300):
        x = (
            sine(A, omega, t)
            + 0.3 * np.cos(lap_phase)
            + 0.2 * np.sin(2 * lap_phase + 1)
            + 0.15 * np.cos(3 * lap_phase)
            + 0.5 * (t / duration) ** 2
            + ar1(rng, n, a, se)
        )
        rf = L.demodulate_fast(x, omega, dt)
        ra = L.demodulate_accurate(x, omega, dt, lap_phase=lap_phase, lap_omega=w_lap)
        out["fast"].append(rf.amplitude - A)
        out["accurate"].append(ra.amplitude - A)
        out["fast_se"].append(rf.stderr)
        out["accurate_se"].append(ra.stderr)
        out["terms"].append(ra.model)
    out = {k: (np.array(v) if k != "terms" else v) for k, v in out.items()}
    out["crb"] = L.crb_stderr(math.sqrt(ar1_white_equiv(a, se, omega, dt)), ra.n_samples)
    return out


def test_accurate_tier_within_coloured_bound_where_dft_is_biased(disturbed_runs):
    d = disturbed_runs
    crb = d["crb"]
    rms_acc = np.sqrt(np.mean(np.abs(d["accurate"]) ** 2) / 2)
    assert rms_acc / crb < 1.3
    # The plain DFT (fast tier) is biased by the drift and the lap disturbance's leakage:
    # its mean error is many standard errors of the mean away from zero.
    bias_fast = abs(np.mean(d["fast"]))
    assert bias_fast > 10 * crb / math.sqrt(len(d["fast"]))
    assert np.sqrt(np.mean(np.abs(d["fast"]) ** 2) / 2) / crb > 1.3
    assert abs(np.mean(d["accurate"])) < 3 * crb * math.sqrt(2 / len(d["accurate"]))


def test_accurate_tier_finds_the_nuisance_terms(disturbed_runs):
    models = disturbed_runs["terms"]
    with_laps = [m for m in models if {1, 2, 3} <= set(m["lap_harmonics"])]
    assert len(with_laps) == len(models)
    assert all(m["drift_degree"] >= 2 for m in models)
    assert all(m["criterion"] == "bic" for m in models)


def test_accurate_tier_coverage(disturbed_runs):
    e, s = disturbed_runs["accurate"], disturbed_runs["accurate_se"]
    cover = np.mean(np.r_[np.abs(e.real) < s, np.abs(e.imag) < s])
    assert abs(cover - 0.68) < 0.05


def test_information_criterion_adds_nothing_to_a_clean_record():
    rng = np.random.default_rng(4)
    dt, n = 1e-2, 6000
    omega, w_lap = 3.2, 0.377  # 8.5 lap harmonics: not confounded
    t = np.arange(n) * dt
    x = sine(1.0, omega, t) + 0.1 * rng.standard_normal(n)
    for crit in ("bic", "aic"):
        r = L.demodulate_accurate(x, omega, dt, lap_omega=w_lap, criterion=crit)
        assert r.model["criterion"] == crit
    r = L.demodulate_accurate(x, omega, dt, lap_omega=w_lap)
    assert r.model["terms"] == ["offset"] and r.model["drift_degree"] == 0


def _fresh_accurate(*args, **kwargs):
    L._LAST_DESIGN.design = None  # nothing kept from an earlier demodulation
    return L.demodulate_accurate(*args, **kwargs)


def _same_result(a, b):
    return (
        a.amplitude.tobytes() == b.amplitude.tobytes()
        and a.cov.tobytes() == b.cov.tobytes()
        and a.flags == b.flags
        and repr(a.model) == repr(b.model)
    )


@pytest.mark.parametrize("keep_bytes", [0, L._DESIGN_KEEP_BYTES])
def test_accurate_demodulations_sharing_a_clock_equal_fresh_ones(monkeypatch, keep_bytes):
    # A run's second accurate demodulation reuses the first one's design rows (and its Gram
    # matrix when the same samples are valid): bit for bit what a fresh demodulation gives,
    # with other samples masked, with the design too large to keep, and when the caller
    # changes its lap phase array in place between the two.
    monkeypatch.setattr(L, "_DESIGN_KEEP_BYTES", keep_bytes)
    rng = np.random.default_rng(8)
    dt, n, w_lap = 1e-2, 40000, 0.377
    t = np.arange(n) * dt
    lap_phase = np.mod(w_lap * t + 0.2, 2 * np.pi)
    omega = 9.5 * w_lap
    first = sine(0.3, omega, t) + 0.2 * np.cos(2 * lap_phase) + 0.1 * rng.standard_normal(n)
    second = np.stack(
        [
            sine(0.1j, omega, t) + 0.3 * np.sin(lap_phase) + 0.1 * rng.standard_normal(n),
            sine(1.0, omega, t) + 0.05 * rng.standard_normal(n),
        ]
    )
    masked = second.copy()
    masked[0, 1000:1300] = np.nan
    kw = {"lap_phase": lap_phase, "lap_omega": w_lap}
    fresh = [_fresh_accurate(x, omega, dt, **kw) for x in (second, masked)]
    for x, want in zip((second, masked, second), fresh + fresh[:1]):
        L.demodulate_accurate(first, omega, dt, **kw)
        got = L.demodulate_accurate(x, omega, dt, **kw)
        assert _same_result(got, want)
        assert 1 in got.model["lap_harmonics"]  # the design's lap terms were used
    L.demodulate_accurate(first, omega, dt, **kw)
    moved = lap_phase.copy()
    lap_phase += 0.5  # in place: the kept design no longer matches
    got = L.demodulate_accurate(second, omega, dt, **kw)
    assert _same_result(got, _fresh_accurate(second, omega, dt, **kw))
    assert not _same_result(
        got, _fresh_accurate(second, omega, dt, lap_phase=moved, lap_omega=w_lap)
    )


# ------------------------------------------------------------------ flags the covariance shows


def test_lap_harmonic_confusion_is_flagged_and_inflates_the_error():
    rng = np.random.default_rng(6)
    fs, duration, v, length = 100.0, 30.0, 0.3, 5.0
    dt, n = 1 / fs, int(duration * fs)
    w_lap = 2 * np.pi * v / length
    t = np.arange(n) * dt
    lap_phase = w_lap * t
    noise = 0.05 * rng.standard_normal(n)
    # ω a quarter of a resolution bin from the 16th lap harmonic, which carries a disturbance.
    res = 2 * np.pi / duration
    omega = 16 * w_lap + 0.25 * res
    x = sine(0.2, omega, t) + 0.1 * np.cos(16 * lap_phase) + noise
    r = L.demodulate_accurate(x, omega, dt, lap_phase=lap_phase, lap_omega=w_lap)
    assert "confounded_lap_harmonic" in r.flags
    assert 16 in r.model["lap_harmonics"]
    clean = L.demodulate_accurate(sine(0.2, omega, t) + noise, omega, dt)
    assert r.stderr > 2 * clean.stderr  # the covariance shows it (sinc(1/4) correlation)
    assert abs(r.amplitude - 0.2) < 3 * r.stderr  # and is honest about it
    # Exactly on the harmonic: unidentifiable, never a confident number.
    x = sine(0.2, 16 * w_lap, t) + noise
    r = L.demodulate_accurate(x, 16 * w_lap, dt, lap_phase=lap_phase, lap_omega=w_lap)
    assert "unidentifiable" in r.flags and np.isinf(r.stderr) and np.isnan(r.amplitude)
    fast = L.demodulate_fast(x, 16 * w_lap, dt)
    assert "confounded_lap_harmonic" not in fast.flags  # the fast tier knows nothing of laps


def test_few_periods_is_flagged_and_inflates_the_error():
    rng = np.random.default_rng(7)
    dt, omega = 1e-2, 2 * np.pi * 0.1  # 10 s period
    t = np.arange(2500) * dt  # 2.5 periods
    x = sine(1.0, omega, t) + 0.3 * t / t[-1] + 0.01 * rng.standard_normal(t.size)
    for tier in TIERS:
        r = L.demodulate(x, omega, dt, tier=tier)
        assert "few_periods" in r.flags
        assert r.n_periods == pytest.approx(2.0, abs=1e-3)
    acc = L.demodulate_accurate(x, omega, dt)
    assert acc.model["drift_degree"] >= 1
    assert abs(acc.amplitude - 1.0) < 4 * acc.stderr


# ------------------------------------------------------------------ xarray wrapper


def test_xarray_wrapper_matches_numpy_kernel():
    dt, omega = 1e-3, 11.0
    t = 0.5 + np.arange(12000) * dt
    amps = np.array([0.3 + 0.1j, -2.0j, 1.0])
    data = np.real(amps[:, None] * np.exp(1j * omega * t)) + 0.01 * np.random.default_rng(
        3
    ).standard_normal((3, t.size))
    names = ["a", "b", "c"]
    da = xr.DataArray(
        data, dims=("channel", "time"), coords={"time": t, "channel": names}, attrs={"units": "N"}
    )
    for tier in TIERS:
        out = L.demodulate_xr(da, omega, tier=tier)
        ref = L.demodulate(data, omega, dt, t0=t[0], tier=tier)
        expected = xr.DataArray(ref.amplitude, dims=("channel",), coords={"channel": names})
        xr.testing.assert_allclose(out["amplitude"], expected)
        assert out["amplitude"].attrs["units"] == "N"
        assert out.attrs["tier"] == tier
        np.testing.assert_allclose(out["amplitude"].values, amps, atol=2e-3)
    ds = xr.Dataset({"a": ("time", data[0]), "b": ("time", data[1])}, coords={"time": t})
    both = L.demodulate_xr(ds, omega)
    assert set(both) == {"a", "b"}
    assert abs(complex(both["b"]["amplitude"]) + 2.0j) < 2e-3
    bad = da.assign_coords(time=np.r_[t[:-1], t[-1] + 1.0])
    with pytest.raises(DemodulationError, match="uniformly"):
        L.demodulate_xr(bad, omega)


# ------------------------------------------------------------------ properties (hypothesis)

from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None)
@given(
    mag=st.floats(1e-6, 1e6),
    phase=st.floats(-np.pi, np.pi),
    periods=st.floats(1.2, 300.0),
    offset=st.floats(-1e3, 1e3),
    n=st.integers(64, 20000),
    t0=st.floats(-100.0, 1e4),
)
def test_noiseless_sine_recovered_exactly(mag, phase, periods, offset, n, t0):
    dt = 1e-3
    omega = 2 * np.pi * periods / (n * dt)
    if omega >= 0.9 * np.pi / dt:
        return
    A = mag * np.exp(1j * phase)
    t = t0 + np.arange(n) * dt
    x = np.real(A * np.exp(1j * omega * t)) + offset
    for tier in TIERS:
        r = L.demodulate(x, omega, dt, t0=t0, tier=tier)
        # float64 rounding of ω t (|t| up to 1e4 s) and of the offset bound the error.
        tol = 1e-9 * (mag + abs(offset)) + 1e-12 * mag * omega * (abs(t0) + n * dt)
        assert abs(r.amplitude - A) < tol
