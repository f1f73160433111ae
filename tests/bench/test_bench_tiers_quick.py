"""Smoke test of ``washfit bench --quick`` (= ``washfit bench tiers --quick``): the table's
columns, finite errors, constants near the simulator's truth. No timing assertions (speed is
measured by the bench, not tested)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from washfit.bench import tiers
from washfit.cli import main


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    code = main(["bench", "--quick", "--out", str(out)])
    assert code == 0
    return out


def test_quick_writes_its_own_files_and_never_the_full_runs(quick):
    names = sorted(p.name for p in quick.iterdir())
    assert names == [
        "bench_tiers_quick.csv",
        "bench_tiers_quick.json",
        "bench_tiers_quick.md",
        "bench_tiers_quick.png",
        "bench_tiers_quick_campaigns.csv",
    ]
    assert (quick / "bench_tiers_quick.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_columns_routes_and_constants(quick):
    t = pd.read_csv(quick / "bench_tiers_quick.csv")
    for col in (
        "noise",
        "route",
        "demod",
        "fit",
        "constant",
        "unit",
        "truth",
        "n_campaigns",
        "rms",
        "bias",
        "crb",
        "rms_over_crb",
        "coverage",
        "rms_z",
        "time_per_campaign",
        "peak_memory",
        "failed_runs",
    ):
        assert col in t.columns, col
    assert set(t["route"]) == set(tiers.ROUTE_NAMES.values())
    assert set(t["constant"]) == set(tiers.CONSTANTS)
    assert len(t) == len(tiers.ROUTES) * len(tiers.CONSTANTS)  # one noise level in --quick
    assert (t["n_campaigns"] == 3).all() and (t["n_estimated"] == 3).all()
    assert set(zip(t["demod"], t["fit"])) == set(tiers.ROUTES)


def test_errors_and_bounds_are_finite_and_coverage_a_fraction(quick):
    t = pd.read_csv(quick / "bench_tiers_quick.csv")
    for col in (
        "rms",
        "bias",
        "crb",
        "rms_over_crb",
        "coverage",
        "time_per_campaign",
        "peak_memory",
    ):
        assert np.isfinite(t[col]).all(), col
    assert ((t["coverage"] >= 0) & (t["coverage"] <= 1)).all()
    assert (t["crb"] > 0).all() and (t["peak_memory"] > 0).all()


def test_fitted_constants_near_truth(quick):
    rec = pd.read_csv(quick / "bench_tiers_quick_campaigns.csv")
    assert len(rec) == 3 * len(tiers.ROUTES)
    truth = {"B0": 560.0, "C0": 0.087, "v0": 0.10, "chi": 0.9, "mu": 0.56, "rho": 180.0}
    for name, value in truth.items():
        assert np.allclose(rec[f"{name}_truth"], value)
    # every route, every campaign: within 5 Cramér–Rao bounds of the truth (|z| < 5 is a loose,
    # deterministic check: seeds are fixed)
    for name in ("B0", "C0", "v0", "rho", "v_c"):
        z = (rec[name] - rec[f"{name}_truth"]) / rec[f"{name}_crb"]
        assert (np.abs(z) < 5).all(), (name, z.tolist())
    # chi and mu are bounded by the runs' own reported errors: their error stays below 1 %
    for name in ("chi", "mu"):
        assert (np.abs(rec[name] / rec[f"{name}_truth"] - 1) < 0.01).all(), name
    # the paper's constants (docs/physics.md) give v_c(0.25 kg) = 0.98 m/s (washfit.model.stability)
    assert rec["v_c_truth"].iloc[0] == pytest.approx(1.0, abs=0.05)


def test_markdown_has_the_tables_scaling_and_machine(quick):
    md = (quick / "bench_tiers_quick.md").read_text()
    for piece in (
        "## Speed per campaign",
        "## Accuracy at noise 0.15",
        "## Scaling",
        "## Machine",
        "log-log slope",
        "speed-up",
        "CPUs",
        "numpy",
    ):
        assert piece in md, piece
    for route in tiers.ROUTE_NAMES.values():
        assert f"| {route} |" in md


def test_scaling_and_machine_recorded(quick):
    res = json.loads((quick / "bench_tiers_quick.json").read_text())
    sc, machine = res["scaling"], res["machine"]
    n = [r["n_samples"] for r in sc["samples"]]
    assert n == sorted(n) and n[-1] >= 16 * n[0]
    for key in ("read", "fast", "accurate"):
        assert math.isfinite(sc["samples_slope"][key])
    assert all(math.isfinite(v) for v in sc["runs_slope"].values())
    assert sc["speedup"]["workers"] == 2 and sc["speedup"]["speedup_wall"] > 0
    assert machine["nproc"] >= 1 and machine["cpu_model"] and machine["numpy"] == np.__version__


def test_bad_noise_level_is_a_clear_error(capsys):
    assert main(["bench", "tiers", "--quick", "--noise", "-0.1", "--no-scaling"]) == 1
    assert "--noise" in capsys.readouterr().err
