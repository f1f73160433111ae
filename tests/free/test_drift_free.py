"""Free runs' drift per lap: a static pattern reads 0 through the rig's files, a moving one its
shift, the simulator's runs their truth, and the drift test tells a drift-off campaign apart."""

import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from washfit.free import drift as fd
from washfit.free import freeplow as fp
from washfit.io import read_run

L = 5.0
PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)


@pytest.mark.parametrize("front,rear", [(0.05, 0.04), (0.3, 0.2)])
def test_static_pattern_reads_zero_drift_through_the_rig_files(rig_file, front, rear):
    """The rig files' free_growth pattern grows in place (y = A e^{s t} cos(k x + phase), the
    telemeters at their own distances ahead and behind the tip): drift 0, whatever the distances."""
    path = rig_file(
        "g.tdms",
        "free_growth",
        duration=8 * L / 1.0,
        telemeter_front_offset=front,
        telemeter_rear_offset=rear,
        sample_rate=200.0,
    )
    r = fp.analyze_free_run(read_run(path))
    assert r["sigma"] == pytest.approx(0.05, abs=2e-3)
    assert abs(r["drift_phase"]) < 2e-3
    assert abs(r["drift"]) < 2e-3 / r["wavenumber"]
    assert len(r["amplitude_phase"]) == len(r["amplitude"])


def _moving(d, sigma=0.03, n_laps=14, v=1.0, fs=200.0, j=24, noise=2e-5, seed=0):
    """A canonical free run whose ripple h_n = A e^{sigma n} cos(k (x - n d) + 0.3) moves by d
    per lap along the travel (telemeters in the tip's frame, the front one a lap behind)."""
    rng = np.random.default_rng(seed)
    T = L / v
    t = np.arange(-0.4 * T, n_laps * T, 1 / fs)
    lap = np.maximum(np.floor(t / T).astype(int) + 1, 0)
    x = np.mod(v * t, L)
    k = 2 * np.pi * j / L

    def bed(n):
        # continuous along the path: the bed written at xi = n L + x moves with n + x / L
        u = n + x / L
        return 1e-3 * np.exp(sigma * u) * np.cos(k * (x - u * d) + 0.3)

    data = {
        "bed_ahead": bed(np.maximum(lap - 1, 0)) + noise * rng.standard_normal(t.size),
        "bed_behind": bed(lap) + noise * rng.standard_normal(t.size),
    }
    return xr.Dataset(
        {n: ("time", a, {"units": "m"}) for n, a in data.items()},
        coords={"time": t, "x": ("time", x), "lap": ("time", lap.astype(np.int32))},
        attrs={
            "scene": "free_growth",
            "track_length": L,
            "velocity": v,
            "plow_mass": 0.25,
            "excitation_wavenumber": k,
            "run_id": "moving",
        },
    )


@pytest.mark.parametrize("d", [8e-3, -3e-3, 0.0])
def test_moving_pattern_reads_its_shift(d):
    r = fp.analyze_free_run(_moving(d))
    assert r["drift"] == pytest.approx(d, abs=max(4 * r["drift_stderr"], 2e-5))
    assert r["drift_stderr"] < 1e-4
    assert r["drift_phase"] == pytest.approx(-r["drift"] * r["wavenumber"])
    assert r["drift_phase_stderr"] == pytest.approx(r["drift_stderr"] * r["wavenumber"])


def _simulated(tmp_path, drift, seed, v=1.2, j=24):
    from benchmarks.drift import CELLS, _config, _truth, trial

    cell = dict(CELLS[1], drift=drift)  # telemeter-dominated noise
    cfg, spec = _config(v, j, cell)
    return trial(cfg, spec, seed, tmp_path), _truth(cfg, spec), spec


def test_simulated_runs_recover_the_simulators_drift_and_its_switch(tmp_path):
    """Drift on: the measured drift is the discrete delay system's within 4 stderr and 5 %;
    off: it reads 0 (a few hundredths of a mm)."""
    on, truth, _ = _simulated(tmp_path, True, 3)
    assert 5e-3 < truth < 15e-3
    assert on["drift"] == pytest.approx(truth, abs=4 * on["drift_stderr"], rel=0.05)
    off, zero, _ = _simulated(tmp_path, False, 3)
    assert zero == 0.0
    assert abs(off["drift"]) < max(4 * off["drift_stderr"], 1e-4)


def _rows(tmp_path, drift):
    from washfit.model.drift import drift_per_lap  # noqa: F401 (the prediction's module)

    rows = []
    for i, (v, j) in enumerate([(1.2, 24), (1.1, 24), (1.2, 16)]):
        r, _, spec = _simulated(tmp_path, drift, 40 + i, v, j)
        rows.append(
            {
                "run_id": f"r{i}",
                "scene": "free_growth",
                "velocity": v,
                "plow_mass": spec.plow_mass,
                "wavenumber": spec.wavenumber,
                "drift": r["drift"],
                "drift_stderr": r["drift_stderr"],
            }
        )
    return pd.DataFrame(rows)


def test_drift_test_passes_the_model_and_fails_a_campaign_without_drift(tmp_path):
    """The paper's constants with 2 % errors: the simulator's runs pass; the same campaign with
    its drift switched off reads drift ~ 0 and fails by far."""
    constants = {n: {"value": x, "stderr": 0.02 * x} for n, x in PAPER.items()}
    good = fd.drift_test(_rows(tmp_path, True), constants)
    assert good["status"] == "passed" and good["dof"] == 3 and good["p"] > fd.P_FAIL
    assert all(abs(e["z"]) < 4 for e in good["runs"])
    bad = fd.drift_test(_rows(tmp_path, False), constants)
    assert bad["status"] == "failed" and bad["p"] < 1e-6
    assert all(abs(e["drift"]) < 1e-4 for e in bad["runs"])
    assert "disagree" in bad["meaning"]


def test_drift_table_prediction_and_its_error():
    from washfit.model.drift import drift_per_lap

    runs = pd.DataFrame(
        {
            "run_id": ["a", "b", "c"],
            "scene": ["free_growth", "free_flat", "imposed_flat"],
            "velocity": [1.2, 1.0, 0.3],
            "plow_mass": [0.25, 0.25, math.nan],
            "wavenumber": [30.16, 37.7, 20.0],
            "drift": [9e-3, 7e-3, math.nan],
            "drift_stderr": [1e-4, 1e-4, math.nan],
        }
    )
    exact = {n: {"value": x} for n, x in PAPER.items()}
    t = fd.drift_table(runs, exact)
    assert list(t["run_id"]) == ["a", "b"]
    np.testing.assert_allclose(
        t["drift_predicted"], drift_per_lap(t["wavenumber"], t["plow_mass"], t["velocity"], **PAPER)
    )
    assert (t["drift_predicted_stderr"] == 0).all()
    # a 5 % error on B0 alone: the linear error is |d drift / d B0| 0.05 B0
    one = {**exact, "B0": {"value": 560.0, "stderr": 28.0}}
    t1 = fd.drift_table(runs, one)
    h = 1e-3 * 560.0
    grad = (
        drift_per_lap(30.16, 0.25, 1.2, **{**PAPER, "B0": 560.0 + h})
        - drift_per_lap(30.16, 0.25, 1.2, **{**PAPER, "B0": 560.0 - h})
    ) / (2 * h)
    assert t1["drift_predicted_stderr"][0] == pytest.approx(abs(grad) * 28.0, rel=1e-4)
    und = fd.drift_test(runs, {n: {"value": x} for n, x in PAPER.items() if n != "rho"})
    assert und["status"] == "undetermined" and "rho" in und["reason"]
