"""washfit.free.freeruns and stability.json: measured v_c(m), k_exp against k_th, the campaign's
range."""

import json
import math
import tomllib

import jsonschema
import pandas as pd
import pytest

from benchmarks.ladder import mode_critical_velocity
from washfit.free import freeruns
from washfit.simulate import load_config, simulate_campaign


def _table():
    return pd.DataFrame(
        {
            "run_id": ["a", "b", "c", "d", "e", "s"],
            "scene": [
                "free_growth",
                "free_growth",
                "free_growth",
                "free_flat",
                "free_growth",
                "imposed_flat",
            ],
            "status": ["ok", "ok", "warn", "ok", "failed", "ok"],
            "plow_mass": [0.25, 0.25, 0.25, 0.25, 0.25, float("nan")],
            "velocity": [0.8, 0.9, 1.0, 1.1, 1.2, 0.6],
            "sigma": [-0.04, -0.02, 0.005, 0.03, 0.9, float("nan")],
            "sigma_stderr": [1e-4, 1e-4, 1e-4, 1e-3, 1e-4, float("nan")],
            "k_dominant": [float("nan")] * 3 + [30.0, float("nan"), float("nan")],
            "growth": ["decayed", "decayed", "grew", "grew", "grew", ""],
            "omega": [float("nan")] * 5 + [6.0],
        }
    )


def test_measured_v_c_from_the_ladder_leaves_failed_runs_out():
    (rec,) = freeruns.measured_critical_velocity(_table())
    assert rec["plow_mass"] == 0.25 and rec["status"] == "measured" and rec["n_runs"] == 4
    assert 0.9 < rec["v_c"] < 1.0 and rec["v_c_low"] < rec["v_c"] < rec["v_c_high"]
    assert 1.2 not in rec["velocities"]  # the failed run is not a rung


def test_k_exp_against_k_th():
    (w,) = freeruns.measured_wavenumbers(_table(), k_th=lambda m, v: 31.4)
    assert w["run_id"] == "d" and w["k_exp"] == 30.0 and w["ratio"] == pytest.approx(30.0 / 31.4)
    (w,) = freeruns.measured_wavenumbers(_table())
    assert w["k_th_track"] is None and w["ratio"] is None


@pytest.mark.slow
def test_free_runs_alone_give_a_measured_v_c_and_no_prediction(example_config, repo_root, tmp_path):
    """Four free_growth runs (j = 25, m = 0.25 kg) on a ladder around the mode's true v_c and no
    stage run: stability.json holds the measurement (its interval around the truth), every
    prediction null with the reason, and it follows its schema."""
    from washfit.campaign import analyze_campaign

    with open(example_config, "rb") as fh:
        cfg = tomllib.load(fh)
    cfg["group"] = [
        dict(scene="free_growth", velocity=v, plow_mass=0.25, modes=[25], n_laps=14)
        for v in (0.88, 0.95, 1.02, 1.09)
    ]
    camp = tmp_path / "camp"
    simulate_campaign(cfg, camp)
    truth = mode_critical_velocity(0.25, 25, load_config(cfg))
    out = tmp_path / "out"
    analyze_campaign(camp, out, report=False)
    st = json.loads((out / "stability.json").read_text())
    jsonschema.validate(
        st, json.loads((repo_root / "data_schema" / "stability.schema.json").read_text())
    )
    assert st["status"] == "undetermined" and all(e["v_c"] is None for e in st["critical_velocity"])
    (m,) = st["measured_critical_velocity"]
    assert m["status"] == "measured" and m["n_runs"] == 4
    assert abs(m["v_c"] - truth) < 3 * (m["v_c_high"] - m["v_c_low"]) / 2 + 1e-4
    assert math.isfinite(truth) and 0.95 < truth < 1.02
