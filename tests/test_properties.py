"""Property-based tests (hypothesis) of the invariances washfit's numerics must keep.

- σ(0) = 0 exactly, σ even in k, and σ, v_c invariant under the rescaling that leaves the
  dimensionless groups α, β, γ of eq. growth unchanged;
- G(ω) = −H(ω) when χ = 1 (the symmetry the paper proposes), in the model functions, the law
  functions, the simulator's truth and on simulated files analysed end to end;
- demodulation linear and shift-covariant (random signals and coefficients;
  tests/demod/test_lockin.py checks one fixed case of each,
  tests/demod/test_lockin.py::test_noiseless_sine_recovered_exactly exact recovery of noiseless
  sines);
- results independent of the file format (TDMS vs CSV + JSON of the same simulated run, and the
  canonical netCDF written from the TDMS) and of the executor (serial vs processes on a tiny
  simulated campaign; tests/campaign/test_campaign.py compares serial, processes and dask on its
  TDMS fixture campaign).

Example counts are small (the suite's budget); seeds are derandomised so the runs are repeatable.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from washfit.core.glossary import G as GRAVITY
from washfit.demod import lockin as L
from washfit.model import stability as S
from washfit.model.models import G_law, G_model, H_law, H_model

PROPS = settings(max_examples=25, deadline=None, derandomize=True)
FEW = settings(
    max_examples=4,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

pos = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
log_uniform = lambda lo, hi: st.floats(math.log(lo), math.log(hi)).map(math.exp)

constants = st.fixed_dictionaries(
    {
        "B0": log_uniform(1.0, 1e5),
        "C0": log_uniform(1e-4, 10.0),
        "v0": log_uniform(1e-3, 1.0),
        "chi": pos(0.05, 1.0),
        "mu": pos(0.05, 2.0),
        "rho": log_uniform(1.0, 1e4),
    }
)


# ----------------------------------------------------------------------------- σ and v_c


@PROPS
@given(c=constants, m=log_uniform(1e-3, 100.0), v=log_uniform(1e-3, 10.0), k=log_uniform(1e-6, 1e6))
def test_sigma_zero_at_k_zero_and_even(c, m, v, k):
    assert S.growth_rate(0.0, m, v, **c) == 0.0
    s = S.growth_rate(np.array([k, -k]), m, v, **c)
    assert np.isfinite(s).all() and s[0] == s[1]


@PROPS
@given(
    c=constants,
    m=log_uniform(1e-2, 10.0),
    v=log_uniform(0.05, 5.0),
    k=log_uniform(1e-2, 1e3),
    lam=st.sampled_from([1e-6, 1e-3, 1e3, 1e6]),
)
def test_sigma_invariant_under_rescaling_of_m_B0_rho_C0(c, m, v, k, lam):
    # α = μgρ/(m v²), β = B0/(m v), γ = C0 g ρ χ/(v + v0)² are unchanged by
    # (m, B0, ρ, C0) -> (λ m, λ B0, λ ρ, C0/λ): so is σ(k).
    scaled = dict(c, B0=c["B0"] * lam, rho=c["rho"] * lam, C0=c["C0"] / lam)
    a = S.growth_rate(k, m, v, **c)
    b = S.growth_rate(k, m * lam, v, **scaled)
    assert b == pytest.approx(a, rel=1e-9, abs=1e-13)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(c=constants, m=log_uniform(0.05, 2.0), lam=st.sampled_from([1e-6, 1e6]))
def test_critical_velocity_invariant_under_the_same_rescaling(c, m, lam):
    a = S.critical_velocity(m, **c, extrapolate=True)
    scaled = dict(c, B0=c["B0"] * lam, rho=c["rho"] * lam, C0=c["C0"] / lam)
    b = S.critical_velocity(m * lam, **scaled, extrapolate=True)
    assert str(a["status"]) == str(b["status"])
    if np.isfinite(a["v_c"]):
        assert float(b["v_c"]) == pytest.approx(float(a["v_c"]), rel=1e-9)
    else:
        assert not np.isfinite(b["v_c"])


# ----------------------------------------------------------------------------- G = −H at χ = 1


@PROPS
@given(
    omega=log_uniform(1e-3, 1e3),
    b=log_uniform(1e-3, 1e4),
    c=log_uniform(1e-6, 1e3),
    P=log_uniform(1e-3, 1e5),
    v=log_uniform(1e-3, 10.0),
)
def test_G_is_minus_H_when_chi_is_one_in_the_model_functions(omega, b, c, P, v):
    H = H_model(omega, b, c, P, v)
    G = G_model(omega, b, c, P, 1.0, v)
    assert G == -H  # exactly: the same operations on the same numbers


@PROPS
@given(
    omega=log_uniform(1e-2, 1e3), v=log_uniform(1e-3, 10.0), M=log_uniform(1e-3, 100.0), c=constants
)
def test_G_is_minus_H_when_chi_is_one_in_the_laws_and_the_simulator_truth(omega, v, M, c):
    from washfit.simulate.truth import Constants, transfer_G, transfer_H

    P = c["mu"] * GRAVITY * c["rho"] * 1.0
    H = H_law(omega, v, M, c["B0"], c["C0"], c["v0"], P)
    G = G_law(omega, v, M, 1.0, c["B0"], c["C0"], c["v0"], P)
    assert abs(G + H) <= 1e-12 * abs(H)
    const = Constants(mu=c["mu"], chi=1.0, B0=c["B0"], C0=c["C0"], v0=c["v0"], rho=c["rho"])
    Ht, Gt = complex(transfer_H(omega, v, M, const)), complex(transfer_G(omega, v, M, const))
    assert abs(Gt + Ht) <= 1e-12 * abs(Ht)
    assert abs(Ht - H) <= 1e-12 * abs(H)  # the simulator's truth and the fits' law agree


def _pair_config(j, v, M):
    # One imposed_flat and one rippled_horizontal run at the same ω = v 2πj/L, noiseless, χ = 1,
    # records of whole laps.
    k = 2 * math.pi * j / 5.0
    dur = 4 * 5.0 / v
    runs = [
        {
            "run_id": "IF",
            "scene": "imposed_flat",
            "velocity": v,
            "plowed_mass": M,
            "duration": dur,
            "amplitude": 2e-3,
            "wavenumber": k,
            "format": "tdms",
        },
        {
            "run_id": "RH",
            "scene": "rippled_horizontal",
            "velocity": v,
            "plowed_mass": M,
            "duration": dur,
            "amplitude": 1e-3,
            "wavenumber": k,
            "format": "tdms",
        },
    ]
    sensors = {
        key: 0
        for key in (
            "granular_relative_scatter",
            "free_force_rms",
            "electronic_noise",
            "lap_disturbance",
            "sand_loss_rate",
            "quantization_bits",
            "dropout_rate",
            "bed_roughness",
        )
    }
    return {
        "campaign": {"name": "chi_one", "seed": 3},
        "truth": {"chi": 1.0},
        "sensors": sensors,
        "defaults": {"sample_rate": 200.0},
        "run": runs,
    }


@FEW
@given(
    j=st.integers(4, 40), v=st.sampled_from([0.3, 0.6, 1.0]), M=st.sampled_from([0.3, 0.58, 1.0])
)
def test_G_is_minus_H_on_simulated_runs_with_chi_one(tmp_path_factory, j, v, M):
    from washfit.demod.transfer import analyze_run
    from washfit.io import read_run
    from washfit.simulate import simulate_campaign

    folder = tmp_path_factory.mktemp("chi1")
    simulate_campaign(_pair_config(j, v, M), folder)
    h = analyze_run(read_run(folder / "IF.tdms"), tier="fast")
    g = analyze_run(read_run(folder / "RH.tdms"), tier="fast")
    H = complex(h["H_re"], h["H_im"])
    G = complex(g["G_re"], g["G_im"])
    # noiseless: the telemeters' sub-sample shift and the mass balance's start leave ~1e-3
    assert abs(G + H) < 5e-3 * abs(H), (G, H)


# ----------------------------------------------------------------------------- demodulation

DT = 1e-3


@PROPS
@given(
    seed=st.integers(0, 2**31 - 1),
    a=pos(-1e3, 1e3),
    b=pos(-1e3, 1e3),
    periods=pos(1.5, 200.0),
    n=st.integers(256, 6000),
)
def test_fast_demodulation_is_linear(seed, a, b, periods, n):
    assume(periods < 0.45 * n)  # omega below Nyquist (periods = n / 2 is Nyquist: an error)
    rng = np.random.default_rng(seed)
    x, y = rng.standard_normal((2, n))
    omega = 2 * math.pi * periods / (n * DT)
    rx, ry, rz = (L.demodulate_fast(s, omega, DT).amplitude for s in (x, y, a * x + b * y))
    assert abs(rz - (a * rx + b * ry)) <= 1e-11 * (abs(a) + abs(b) + 1)


@PROPS
@given(
    seed=st.integers(0, 2**31 - 1),
    a=pos(-1e3, 1e3),
    b=pos(-1e3, 1e3),
    periods=pos(2.0, 200.0),
    n=st.integers(512, 6000),
)
def test_accurate_demodulation_is_linear_for_a_fixed_design(seed, a, b, periods, n):
    # The information criterion chooses terms from the data (a non-linear step); with the design
    # fixed the estimator is a linear least-squares fit and must be exactly linear.
    rng = np.random.default_rng(seed)
    x, y = rng.standard_normal((2, n))
    omega = 2 * math.pi * periods / (n * DT)
    kw = dict(max_drift_degree=0, max_excitation_harmonics=1)
    rx, ry, rz = (
        L.demodulate_accurate(s, omega, DT, **kw).amplitude for s in (x, y, a * x + b * y)
    )
    assert abs(rz - (a * rx + b * ry)) <= 1e-11 * (abs(a) + abs(b) + 1)


@PROPS
@given(
    seed=st.integers(0, 2**31 - 1),
    periods=pos(1.5, 100.0),
    n=st.integers(256, 5000),
    t0=pos(-1e3, 1e3),
    tau=pos(-50.0, 50.0),
    tier=st.sampled_from(L.TIERS),
)
def test_demodulation_is_shift_covariant(seed, periods, n, t0, tau, tier):
    # The same samples taken tau later describe a signal delayed by tau: A -> A exp(-i omega tau),
    # whatever the samples (noise included).
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n) + np.cos(2 * math.pi * periods * np.arange(n) / n + 0.4)
    omega = 2 * math.pi * periods / (n * DT)
    r1 = L.demodulate(x, omega, DT, t0=t0, tier=tier)
    r2 = L.demodulate(x, omega, DT, t0=t0 + tau, tier=tier)
    expect = r1.amplitude * np.exp(-1j * omega * tau)
    # float64 phase of omega (t0 + tau): rounding grows with |omega t|
    tol = 1e-12 * abs(r1.amplitude) * (1 + omega * (abs(t0) + abs(tau)))
    assert abs(r2.amplitude - expect) <= tol + 1e-14
    assert float(r2.stderr) == pytest.approx(float(r1.stderr), rel=1e-9)
    assert r1.flags == r2.flags


# ----------------------------------------------------------------------------- file format


def _format_config(fmt, v, ratio, seed):
    return {
        "campaign": {"name": "fmt", "seed": seed},
        "defaults": {"sample_rate": 100.0, "min_duration": 10.0},
        "group": [
            {
                "scene": "imposed_flat",
                "velocity": v,
                "plowed_mass": 0.58,
                "omega_over_omega_c": [ratio],
                "format": fmt,
            },
            {
                "scene": "rippled_horizontal",
                "velocity": v,
                "plowed_mass": 0.58,
                "modes": [7],
                "format": fmt,
            },
        ],
    }


NUMERIC = (
    "H_re",
    "H_im",
    "G_re",
    "G_im",
    "chi",
    "chi_phase",
    "mean_lift",
    "mu",
    "omega",
    "n_periods",
)


@FEW
@given(v=st.sampled_from([0.3, 0.6, 1.2]), ratio=pos(0.4, 2.5), seed=st.integers(0, 1000))
def test_results_independent_of_the_file_format(tmp_path_factory, v, ratio, seed):
    from washfit.demod.transfer import analyze_run
    from washfit.io import list_runs, read_run, write_run
    from washfit.simulate import simulate_campaign

    rows = {}
    for fmt in ("tdms", "csv"):
        folder = tmp_path_factory.mktemp(fmt)
        simulate_campaign(_format_config(fmt, v, ratio, seed), folder)
        paths = list_runs(folder)
        assert {p.suffix for p in paths} == {f".{fmt}"}
        for tier in L.TIERS:
            rows[fmt, tier] = {
                r["run_id"]: r for r in (analyze_run(read_run(p), tier=tier) for p in paths)
            }
        if fmt == "tdms":
            # washfit's own netCDF of the same datasets: the very same numbers
            nc = tmp_path_factory.mktemp("nc")
            for p in paths:
                write_run(read_run(p), nc / f"{p.stem}.nc")
            for tier in L.TIERS:
                got = {
                    r["run_id"]: r
                    for r in (analyze_run(read_run(p), tier=tier) for p in list_runs(nc))
                }
                for rid, r in got.items():
                    ref = rows["tdms", tier][rid]
                    for key in ("status", "flags", "nuisance"):
                        assert r[key] == ref[key], key
                    for key in NUMERIC:
                        assert r[key] == pytest.approx(
                            ref[key], rel=1e-12, abs=1e-15, nan_ok=True
                        ), key
    for tier in L.TIERS:
        a, b = rows["tdms", tier], rows["csv", tier]
        assert a.keys() == b.keys() and len(a) == 2
        for rid in a:
            ra, rb = a[rid], b[rid]
            assert (ra["status"], ra["flags"]) == (rb["status"], rb["flags"])
            same_model = ra["nuisance"] == rb["nuisance"]
            # The fast tier has no model choice; the accurate tier's information criterion may
            # flip a marginal nuisance term on the CSV's rounding (see below): then the estimate
            # moves by a small fraction of its error bar, never more.
            assert same_model or tier == "accurate"
            frac = 1e-3 if same_model else 0.1
            key_H = "H" if ra["scene"] == "imposed_flat" else "G"
            for key in NUMERIC:
                x, y = ra[key], rb[key]
                if isinstance(x, float) and math.isnan(x):
                    assert math.isnan(y), key
                    continue
                se = {
                    "H_re": ra[f"{key_H}_stderr"],
                    "H_im": ra[f"{key_H}_stderr"],
                    "G_re": ra[f"{key_H}_stderr"],
                    "G_im": ra[f"{key_H}_stderr"],
                    "chi": ra["chi_stderr"],
                    "chi_phase": ra["chi_phase_stderr"],
                    "mean_lift": ra["mean_lift_stderr"],
                    "mu": ra.get("mu_stderr"),
                }.get(key)
                # CSV keeps 1 µV of each 16-bit (305 µV) voltage code: far below every error bar
                tol = frac * se if se is not None else 1e-12 * max(abs(x), 1.0)
                assert abs(x - y) <= tol, (tier, rid, key, x, y, se)


# ----------------------------------------------------------------------------- executor


def test_results_independent_of_the_executor(tmp_path):
    from washfit.campaign import analyze_campaign
    from washfit.simulate import simulate_campaign

    cfg = {
        "campaign": {"name": "exec", "seed": 5},
        "defaults": {"sample_rate": 100.0, "min_duration": 10.0},
        "group": [
            {
                "scene": "imposed_flat",
                "velocity": v,
                "plowed_mass": 0.58,
                "omega_over_omega_c": [0.5, 1.0, 2.0],
                "format": ["tdms", "csv"],
            }
            for v in (0.3, 0.8)
        ],
    }
    simulate_campaign(cfg, tmp_path / "camp")
    out = {}
    for ex, kw in (("serial", {}), ("processes", {"workers": 2})):
        res = analyze_campaign(
            tmp_path / "camp",
            tmp_path / ex,
            tier="fast",
            executor=ex,
            progress=False,
            report=False,
            **kw,
        )
        assert res.summary.counts["failed"] == 0
        out[ex] = (
            pd.read_csv(tmp_path / ex / "runs.csv"),
            json.loads((tmp_path / ex / "constants.json").read_text()),
        )
    (rs, cs), (rp, cp) = out["serial"], out["processes"]
    pd.testing.assert_frame_equal(rs, rp)
    for name in ("B0", "C0", "v0", "chi", "mu", "rho", "P"):
        assert cs[name] == cp[name], name
