"""Coverage of the per-run chi_stderr over many simulated seeds: z = (chi - chi_true)/stderr has
RMS ~1 per component. The simulator's rear telemeter sees the bed's roughness, a lap-periodic
comb of lines far above its electronic noise; lines that do not leak into omega must not count
as noise there (they made the stderr ~10x too large: RMS z ~0.1)."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from washfit.demod.transfer import analyze_run
from washfit.io import list_runs, read_run
from washfit.simulate import simulate_campaign

N_SEEDS = 50


def _config(example_config):
    with open(example_config, "rb") as f:
        cfg = {k: v for k, v in tomllib.load(f).items() if k != "group"}
    cfg = copy.deepcopy(cfg)
    cfg["group"] = [
        {
            "scene": "imposed_flat",
            "velocity": 0.6,
            "plowed_mass": 0.58,
            "omega_over_omega_c": [0.5, 3.0],
            "snap": "laps",
        }
    ]
    return cfg


@pytest.fixture(scope="module")
def runs(example_config, tmp_path_factory):
    out = []
    cfg = _config(example_config)
    for seed in range(N_SEEDS):
        d = tmp_path_factory.mktemp(f"s{seed}")
        truth = simulate_campaign(cfg, d, seed=1000 + seed)["runs"]
        for p in list_runs(d):
            ds = read_run(p)
            out.append((ds, truth[ds.attrs["run_id"]]))
    return out


@pytest.mark.parametrize("tier", ["fast", "accurate"])
def test_chi_stderr_is_calibrated_over_seeds(runs, tier):
    z, zphase = [], []
    for ds, truth in runs:
        row = analyze_run(ds, tier=tier)
        assert row["status"] in ("ok", "warn"), row["reason"]
        z += [
            (row["chi_re"] - truth["chi"]) / row["chi_stderr"],
            (row["chi_im"] - 0.0) / row["chi_stderr"],
        ]
        zphase.append((row["chi_phase"] - truth["chi_phase"]) / row["chi_phase_stderr"])
    z, zphase = np.array(z), np.array(zphase)
    assert z.size == 4 * N_SEEDS
    rms = float(np.sqrt(np.mean(z**2)))
    # 200 components: the RMS of unit normals is 1 +- 0.05; 0.1 before the fix
    assert 0.8 < rms < 1.25, rms
    assert 0.7 < float(np.sqrt(np.mean(zphase**2))) < 1.35
    assert np.mean(np.abs(z) < 1) == pytest.approx(0.683, abs=0.1)
