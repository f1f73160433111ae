"""washfit.free.growth: windowed mode amplitudes, the AR(1) fit with telemeter noise, linear
window, verdict."""

import math

import numpy as np
import pytest

from washfit.free import growth as gr
from washfit.io.canonical import lap_and_position
from washfit.simulate.freeplow import discrete_growth, integrate_free_plow, samples_per_lap
from washfit.simulate.truth import PAPER_CONSTANTS

L = 5.0


def _eigen_record(sigma, drift, j, v=1.2, fs=100.0, n_laps=12, a0=1e-3, phase=0.4):
    """Samples of an exact eigenmode h = Re(a0 e^{(ln lam / L + i k) xi}) over n_laps laps."""
    T = L / v
    t = np.arange(int(n_laps * T * fs)) / fs
    pulses = np.arange(1, n_laps + 1) * T - 0.37 * T  # the tip starts 0.37 lap before the origin
    lap, x = lap_and_position(t, pulses, v, L)
    xi = v * t + 0.63 * L  # the path coordinate from the lap origin (x = 0 at the pulses)
    s = (sigma + 1j * drift) / L + 2j * np.pi * j / L
    return x, lap, (a0 * np.exp(1j * phase) * np.exp(s * xi)).real


def test_exact_eigenmode_gives_lambda_to_rounding():
    # 416.67 samples per lap (not an integer): the windows in the mode's own basis still give
    # the ratio lambda exactly.
    x, lap, h = _eigen_record(0.0345, -0.4466, 32)
    res = gr.record_growth(x, lap, {"bed_behind": (h, 0)}, L, [32], min_bed=1)
    f = res["fits"][0]
    assert f["sigma"] == pytest.approx(0.0345, abs=1e-9)
    assert f["drift"] == pytest.approx(-0.4466, abs=1e-9)
    assert f["growth"] == "grew" and f["window_passed"]


def test_two_lap_window_removes_the_one_lap_seam_bias():
    """Noiseless simulator beds (m = 0.25 kg, v = 1.2 m/s, j = 32): the one-lap DFT's per-lap
    ln-ratio is off the exact growth by up to ~1e-3 and by -3e-4 on average over 20 laps; the
    windows in the mode's basis by < 1e-5."""
    v, j, m = 1.2, 32, 0.25
    k = 2 * np.pi * j / L
    n = samples_per_lap(L, v, 2000.0)
    xs = np.arange(n) * L / n
    _, beds = integrate_free_plow(1e-3 * np.cos(k * xs), m, v, L, 22)
    truth, _ = discrete_growth(m, v, k, L, L / v / n, PAPER_CONSTANTS)
    one_lap = np.abs(2.0 / n * beds[1:] @ np.exp(-1j * k * xs))
    old = np.mean(np.diff(np.log(one_lap)))
    assert abs(old - truth) > 1.5e-4
    # the beds as one record along the path (sample i of lap n at xi = n L + x_i)
    xi = (np.arange(1, 23)[:, None] * L + xs[None, :]).ravel()
    x = np.mod(xi, L)
    lap = np.floor(xi / L).astype(int)
    res = gr.record_growth(x, lap, {"bed_behind": (beds[1:].ravel(), 0)}, L, [j])
    assert abs(res["fits"][0]["sigma"] - truth) < 1e-5


def _ar1(lam, n, q, r=0.0, z0=0.0, rng=None):
    """Z_n = A_n + w_n, A_n = lam A_{n-1} + e_n, circular complex noises of variance q and r."""
    A = np.empty(n, complex)
    A[0] = z0
    e = np.sqrt(q / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    for i in range(1, n):
        A[i] = lam * A[i - 1] + e[i]
    return A + np.sqrt(r / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


@pytest.mark.slow
def test_ar1_errors_cover_the_truth_68_percent():
    """400 noise-driven series (|lambda| = 0.95, 80 ratios) of independent amplitudes
    (overlap 0): the sandwich interval of sigma (regressors fixed, exact for independent
    innovations) holds the truth 68 +- 5 % of the time; the plug-in bootstrap's, drawn at the
    fitted lambda (an AR fit's lambda is biased towards 0 on a stationary series, and the draws'
    spread is larger there), holds it at least as often. (The plug-in one: over 80 ratios the
    variances are well determined, and the bootstrap-t's re-estimation of them in every draw
    costs O(n^3) a draw; the bootstrap-t is scored on the dozen-lap series below.)"""
    rng = np.random.default_rng(7)
    lam = 0.95 * np.exp(0.3j)
    hits, boot = [], []
    for _ in range(400):
        Z = _ar1(lam, 81, 1.0, z0=3.0, rng=rng)
        f = gr.ar1_fit(Z, overlap=0.0, bootstrap=False)
        hits.append(abs(f["sigma"] - math.log(0.95)) <= f["sigma_stderr"])
        f = gr.ar1_fit(Z, overlap=0.0, bootstrap="plain")
        boot.append(abs(f["sigma"] - math.log(0.95)) <= f["sigma_stderr"])
    assert 0.63 <= np.mean(hits) <= 0.73
    assert 0.63 <= np.mean(boot) <= 0.85


_K = 16  # positions per lap of the windowed toy


def _windowed(sigma, drift, n_laps, proc, meas, rng, runs, a0=1.0):
    """Two-lap Hann windows of a toy bed, as washfit takes them: each of _K positions u along the
    lap follows X_n(u) = lam X_{n-1}(u) + proc e (force noise, white along the track), the
    telemeter reads lam^(u/K) X_n(u) + meas e' (white); window n is the Hann-weighted amplitude
    over laps n, n + 1 in the mode's own basis. Returns (runs, n_laps) amplitudes and the
    telemeter-noise variance of one amplitude."""
    lam = np.exp(sigma + 1j * drift)

    def cn(*shape):
        return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / math.sqrt(2)

    X = np.empty((runs, n_laps + 1, _K), complex)
    X[:, 0] = a0
    for n in range(1, n_laps + 1):
        X[:, n] = lam * X[:, n - 1] + proc * cn(runs, _K)
    h = (X * lam ** (np.arange(_K) / _K) + meas * cn(runs, n_laps + 1, _K)).reshape(runs, -1)
    w = np.sin(np.pi * np.arange(2 * _K) / (2 * _K)) ** 2
    basis = lam ** (-np.arange(2 * _K) / _K) * w / w.sum()
    Z = np.stack([h[:, n * _K : (n + 2) * _K] @ basis for n in range(n_laps)], axis=1)
    return Z, meas**2 * np.sum(w**2) / np.sum(w) ** 2


@pytest.mark.slow
@pytest.mark.parametrize(
    "proc,meas",
    [(0.2, 0.0), (0.0, 0.4), (0.14, 0.28)],
    ids=["force-driven", "telemeter-only", "mixed"],
)
def test_windowed_errors_cover_the_truth_for_either_noise(proc, meas):
    """Overlapping two-lap windows, 14 laps, sigma = 0.03: force noise (which stays in the bed)
    or telemeter noise (which does not), the 1-sigma interval of sigma holds the truth 68 +- 5 %
    of the time, with the telemeter-noise variance given (on 10 draws) or not. Where the two are
    comparable, splitting a dozen residuals between them leaves the interval a little short
    (the low bound 0.58). With telemeter noise alone the bootstrap-t, which re-estimates both
    variances in every draw, is conservative on this toy (0.745 of 400, MC error 0.023; the
    simulator's telemeter-dominated runs cover 0.71, reports/free_growth_coverage.md): the
    upper bound there is 0.76."""
    rng = np.random.default_rng(12)
    Z, nv = _windowed(0.03, 0.2, 14, proc, meas, rng, 400)
    low = 0.58 if proc and meas else 0.63
    high = 0.76 if meas and not proc else 0.73
    for noise in ({}, {"noise_var": nv, "noise_dof": 10} if nv > 0 else {}):
        f = [gr.ar1_fit(z, **noise) for z in Z]
        hits = [abs(x["sigma"] - 0.03) <= x["sigma_stderr"] for x in f]
        assert low <= np.mean(hits) <= high, noise


def test_window_overlap_is_the_hann_windows_shared_lap():
    # sum sin^2 cos^2 / sum sin^4 over two laps = 1/6, turned by lambda in the mode's basis
    assert gr.window_overlap(1.0) == pytest.approx(1 / 6, rel=1e-4)
    lam = np.exp(0.05 - 0.3j)
    rho = gr.window_overlap(lam)
    assert abs(rho) == pytest.approx(1 / 6, rel=0.02)
    assert np.angle(rho) == pytest.approx(-0.3, abs=1e-9)
    assert gr.window_overlap(lam, window_laps=1) == 0


def test_window_overlap_matches_windowed_noise():
    """White noise through the toy's windows: consecutive amplitudes correlate by rho."""
    rng = np.random.default_rng(4)
    Z, _ = _windowed(0.05, -0.3, 30, 0.0, 1.0, rng, 300, a0=0.0)
    g0 = np.mean(np.abs(Z) ** 2)
    g1 = np.mean(Z[:, 1:] * np.conj(Z[:, :-1])) / g0
    g2 = np.mean(Z[:, 2:] * np.conj(Z[:, :-2])) / g0
    assert abs(g1 - gr.window_overlap(np.exp(0.05 - 0.3j))) < 0.03 and abs(g2) < 0.04


def test_variance_components_tell_the_two_noises_apart():
    """Long residual series drawn from V_e Te + V_m Tm: REML gives both variances back."""
    rng = np.random.default_rng(8)
    n = 400
    lam = np.exp(0.02 + 0.3j)
    Te, Tm = gr.residual_covariance(np.full(n, lam), gr.window_overlap(lam))
    x = lam ** np.arange(n)
    for ve, vm in ((1.0, 0.0), (0.0, 1.0), (0.3, 1.0)):
        C = np.linalg.cholesky(ve * Te + vm * Tm)
        u = C @ ((rng.standard_normal(n) + 1j * rng.standard_normal(n)) / math.sqrt(2))
        u = u - x * np.vdot(x, u) / np.vdot(x, x)
        got = gr.variance_components(u, x[:, None], Te, Tm)
        assert got[0] == pytest.approx(ve, abs=0.12) and got[1] == pytest.approx(vm, abs=0.12)
        # with the telemeter-noise variance known, V_m is held there
        if vm > 0:
            held = gr.variance_components(u, x[:, None], Te, Tm, noise_var=vm)[1]
            assert held == pytest.approx(vm, rel=1e-12)


def test_growth_that_speeds_up_does_not_cut_the_window():
    """Saturation slows growth; a trend the other way (here a real one) leaves the window whole,
    where the two-sided test cut linear runs whose noise looked like a trend, and those cut
    windows' sigma fell outside its error far more often than 32 % (a choice made on the noise)."""
    n = np.arange(20)
    Z = 1e-3 * np.exp(np.cumsum(0.02 + 0.002 * n + 0.2j))
    rng = np.random.default_rng(2)
    Z = Z * (1 + 1e-4 * (rng.standard_normal(20) + 1j * rng.standard_normal(20)))
    assert gr.trend_test(Z)[0] > 3
    assert gr.linear_window(Z)[:2] == (0, 20)


def test_relaxation_to_a_floor_is_not_growth():
    """A bed below v_c started smoother than the floor its force noise sustains: |Z| rises over
    the first laps (an exponential fit of ln|Z| calls it growth), the AR(1) fit says
    |lambda| < 1."""
    rng = np.random.default_rng(3)
    lam = math.exp(-0.07) * np.exp(-0.2j)
    Z = _ar1(lam, 40, q=1.0, z0=0.05, rng=rng)
    early = np.polyfit(np.arange(8), np.log(np.abs(Z[:8])), 1)[0]
    assert early > 0.05  # what the old slope fit would have reported as growth
    f = gr.ar1_fit(Z)
    assert f["sigma"] < 0 and gr.verdict(f["sigma"], f["sigma_stderr"]) in (
        "decayed",
        "undetermined",
    )
    assert abs(f["sigma"] + 0.07) < 3 * f["sigma_stderr"]


def test_trend_test_finds_saturation_and_passes_one_exponential():
    rng = np.random.default_rng(5)
    n = np.arange(30)
    steady = 1e-3 * np.exp((0.05 + 0.2j) * n) * (1 + 1e-4 * rng.standard_normal(30))
    z_steady, _ = gr.trend_test(steady)
    sigma_n = 0.05 - 0.002 * n  # growth slowing by 0.002 per lap
    sat = 1e-3 * np.exp(np.cumsum(sigma_n + 0.2j)) * (1 + 1e-4 * rng.standard_normal(30))
    z_sat, slope = gr.trend_test(sat)
    assert abs(z_steady) < 3
    assert z_sat < -10 and slope == pytest.approx(-0.002, rel=0.1)
    # slowing from the first lap on: no window of >= 4 ratios is one exponential
    assert gr.linear_window(sat)[3] is False
    assert gr.linear_window(steady)[:2] == (0, 30)


def test_saturating_window_reports_sigma_at_its_start():
    rng = np.random.default_rng(11)
    n = np.arange(26)
    sigma_n = 0.05 - 2e-4 * np.maximum(n - 8, 0) ** 2  # linear for 8 laps, then saturating
    Z = 1e-3 * np.exp(np.cumsum(sigma_n + 0.2j)) * (1 + 2e-5 * rng.standard_normal(26))
    f = gr.growth_of_mode(np.arange(26.0), Z)
    assert f["saturates"] and f["window"][1] < 25
    assert abs(f["sigma"] - 0.05) < max(3 * f["sigma_stderr"], 2e-4)


@pytest.mark.parametrize(
    "sigma,se,want",
    [
        (0.01, 0.001, "grew"),
        (-0.01, 0.001, "decayed"),
        (0.001, 0.001, "undetermined"),
        (-0.001, 0.001, "undetermined"),
        (float("nan"), 0.1, ""),
        (0.1, float("nan"), "undetermined"),
    ],
)
def test_verdict_follows_sigma_and_its_error(sigma, se, want):
    assert gr.verdict(sigma, se) == want


def test_reader_puts_a_sample_on_a_pulse_in_the_lap_its_position_says():
    """A lap of exactly 625 samples (v = 0.8 m/s, L = 5 m, 100 Hz) puts a sample on every pulse;
    pulse times off by +-1e-9 s (the pulse channel's quantisation) used to put that sample in
    lap n with x = L - 1e-15 m, or in lap n - 1 with x = 0: lap L + x stepped back by L."""
    v, fs = 0.8, 100.0
    t = np.arange(int(8 * L / v * fs)) / fs
    exact = 0.5 + np.arange(8) * L / v  # every pulse of the record
    rng = np.random.default_rng(2)
    for _ in range(20):
        pulses = exact + rng.choice([-1e-9, 1e-9], exact.size)
        lap, x = lap_and_position(t, pulses, v, L)
        xi = lap * L + x
        assert np.all(np.diff(xi) > 0.5 * v / fs)  # one step of v dt per sample, never back
        on = np.searchsorted(t, exact - 1e-6)  # the samples on the pulses
        # the sample on pulse k sits at xi = k L (lap k, x = 0, or lap k - 1, x = L - 1e-9 m)
        np.testing.assert_allclose(xi[on], np.arange(1, 9) * L, atol=1e-8)
        assert set(lap[on] - np.arange(1, 9)) <= {0, -1}
    # and the counter is unchanged away from the pulses
    lap, x = lap_and_position(t, exact + 0.3 / fs, v, L)
    np.testing.assert_array_equal(lap, np.searchsorted(exact + 0.3 / fs, t, side="right"))


def test_simulated_free_run_lap_and_position_agree():
    """A simulated free_growth run read back: lap L + x increases through every boundary."""
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run
    from washfit.simulate.config import load_config

    cfg = load_config(
        {
            "campaign": {"name": "t", "seed": 1},
            "defaults": {"n_laps": 6},
            "group": [{"scene": "free_growth", "velocity": 0.8, "plow_mass": 0.25, "modes": [20]}],
        }
    )
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        ds = read_run(str(write_simulated_run(simulate_run(cfg.runs[0], cfg, seed=3), tmp)[0]))
    xi, _ = gr.unwrap_position(ds["x"].values, ds["lap"].values, L)
    assert np.all(np.diff(xi) > 0)


def test_window_amplitudes_report_missing_weight():
    x, lap, h = _eigen_record(0.0, 0.0, 20, n_laps=5)
    xi, _ = gr.unwrap_position(x, lap, L)
    h = h.copy()
    mid = np.flatnonzero((xi > 2.5 * L) & (xi < 2.5 * L + 0.05))
    h[mid] = np.nan
    _, Z, miss = gr.window_amplitudes(xi, h, L, [20], return_missing=True)
    assert miss.max() > 0.002 and np.count_nonzero(miss) == 2  # the two windows holding lap 2
    np.testing.assert_allclose(np.abs(Z[:, 0]), 1e-3, rtol=1e-3)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="differ in length"):
        gr.unwrap_position([0.0, 1.0], [0], 5.0)
    with pytest.raises(ValueError, match="track_length"):
        gr.window_amplitudes([0.0], [0.0], 0.0, [1])
    with pytest.raises(ValueError, match="one-dimensional"):
        gr.ar1_fit(np.ones((2, 2)))


def test_fastest_mode_of_a_band_narrower_than_its_average():
    # three modes, a five-mode average: once a broadcasting error (convolve's 'same' output
    # takes the longer input's length)
    j, s, e = gr.fastest_measured_mode([20, 21, 22], [-0.03, -0.02, -0.005], [1e-3, 1e-3, 1e-3])
    assert (j, s, e) == (22, -0.005, 1e-3)
    assert gr.fastest_measured_mode([20], [-0.02], [1e-3])[0] == 20


def _lap_and_position_every_sample(time, crossings, velocity, track_length):
    # lap_and_position before the tie test looked only near pulses: the reference
    t = np.asarray(time, dtype=float)
    c = np.asarray(crossings, dtype=float)
    lap = np.searchsorted(c, t, side="right").astype(np.int32)
    t_ref = c[0] if c.size else t[0]
    L = float(track_length)
    x = np.mod(velocity * (t - t_ref), L)
    x[x >= L] = 0.0
    if c.size and t.size > 1:
        tol = float(np.median(np.diff(t)))
        prev = c[np.clip(lap - 1, 0, c.size - 1)]
        nxt = c[np.clip(lap, 0, c.size - 1)]
        late = (lap > 0) & (t - prev < tol) & (x > 0.5 * L)
        early = (lap < c.size) & (nxt - t < tol) & (x < 0.5 * L)
        lap[late] -= 1
        lap[early] += 1
    return lap, x


def test_lap_ties_looked_at_near_pulses_only_are_the_same():
    rng = np.random.default_rng(8)
    cases = 0
    for _ in range(300):
        fs = rng.choice([50.0, 100.0, 1000.0, 1234.5])
        n = int(rng.integers(2, 4000))
        t = rng.uniform(-5, 5) + np.arange(n) / fs
        v, L = rng.uniform(0.1, 2), rng.uniform(0.5, 5)
        period = L / v
        c = (
            t[0]
            + rng.uniform(-period, period)
            + period * np.arange(int((t[-1] - t[0]) / period) + 3)
        )
        # ties: some pulses moved onto a sample, or a hair off it, as the quantised channel puts
        # them
        on = rng.random(c.size) < 0.5
        k = np.clip(np.searchsorted(t, c[on]), 0, n - 1)
        c[on] = t[k] + rng.choice([0.0, 1e-9, -1e-9, 1e-15], size=k.size)
        c = np.sort(c)
        if rng.random() < 0.1:
            c = np.concatenate([c, c[:1] + 0.2 / fs])[
                np.argsort(np.concatenate([c, c[:1] + 0.2 / fs]))
            ]
        got, want = lap_and_position(t, c, v, L), _lap_and_position_every_sample(t, c, v, L)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        cases += int(np.any(want[0] != np.searchsorted(c, t, side="right")))
    assert cases > 20  # the tie correction was exercised
    # decreasing or repeated times: every sample is looked at, as before
    t = np.array([0.0, 0.01, 0.01, 0.005, 0.02])
    for a, b in zip(
        lap_and_position(t, [0.01], 1.0, 1.0), _lap_and_position_every_sample(t, [0.01], 1.0, 1.0)
    ):
        np.testing.assert_array_equal(a, b)
