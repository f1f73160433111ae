"""The simulator's run-to-run sand variation ([sand_variation]): off by default, each run's draw
recorded in truth.json and used for that run's physics, a draw's spread as configured."""

import json
import tomllib

import numpy as np
import pytest

from washfit.core.errors import ConfigError
from washfit.simulate import load_config, simulate_campaign, simulate_run
from washfit.simulate.config import SandVariation
from washfit.simulate.truth import PAPER_CONSTANTS, transfer_H

SAND = {"B0_relative": 0.05, "C0_relative": 0.08, "rho_relative": 0.03, "chi": 0.02, "mu": 0.01}


def _cfg(example_config, sand=None):
    cfg = tomllib.loads(example_config.read_text())
    if sand is not None:
        cfg["sand_variation"] = sand
    return cfg


def test_off_by_default_and_no_sand_in_truth(example_config):
    cfg = load_config(_cfg(example_config))
    assert not cfg.sand.enabled
    run = simulate_run(cfg.runs[0], cfg)
    assert "sand" not in run.truth
    assert run.truth["chi"] == PAPER_CONSTANTS.chi


def test_a_run_uses_its_draw_and_keeps_every_other_draw(example_config):
    on, off = load_config(_cfg(example_config, SAND)), load_config(_cfg(example_config))
    spec = on.runs[3]
    a, b = simulate_run(spec, on), simulate_run(spec, off)
    s = a.truth["sand"]
    assert s["chi"] != PAPER_CONSTANTS.chi and s["B0"] != PAPER_CONSTANTS.B0
    assert s["v0"] == PAPER_CONSTANTS.v0 and s["g"] == PAPER_CONSTANTS.g
    assert s["P"] == pytest.approx(s["mu"] * s["g"] * s["rho"] * s["chi"], rel=1e-12)
    const = on.constants.__class__(**{k: s[k] for k in ("mu", "chi", "B0", "C0", "v0", "rho", "g")})
    H = complex(transfer_H(spec.velocity * spec.wavenumber, spec.velocity, spec.plowed_mass, const))
    assert a.truth["H_re"] == pytest.approx(H.real, rel=1e-12)
    assert a.truth["H_im"] == pytest.approx(H.imag, rel=1e-12)
    assert a.truth["chi"] == s["chi"]
    # the sand has its own stream: dropouts (drawn from the run's stream) are unchanged
    assert a.truth["dropped_samples"] == b.truth["dropped_samples"]
    assert a.truth["lap_passages"] == b.truth["lap_passages"]
    assert not np.array_equal(a.volts["force_a"], b.volts["force_a"])


def test_draws_have_the_configured_spread():
    sand = SandVariation(**SAND)
    rng = np.random.default_rng(7)
    d = [sand.draw(PAPER_CONSTANTS, rng) for _ in range(4000)]
    for name, sd in (
        ("B0", 0.05 * 560.0),
        ("C0", 0.08 * 0.087),
        ("rho", 0.03 * 180.0),
        ("chi", 0.02),
        ("mu", 0.01),
    ):
        x = np.array([getattr(c, name) for c in d])
        assert abs(x.mean() - getattr(PAPER_CONSTANTS, name)) < 4 * sd / np.sqrt(x.size)
        assert x.std(ddof=1) == pytest.approx(sd, rel=0.05)


def test_truth_json_records_population_and_each_draw(example_config, tmp_path):
    cfg = load_config(_cfg(example_config, SAND))
    ids = [cfg.runs[0].run_id, cfg.runs[1].run_id]
    truth = simulate_campaign(cfg, tmp_path, only=ids)
    on_disk = json.loads((tmp_path / "truth.json").read_text())
    sv = on_disk["sand_variation"]
    assert sv["standard_deviation"] == SAND
    assert sv["population"]["chi"] == 0.9 and sv["population"]["B0"] == 560.0
    draws = [on_disk["runs"][i]["sand"]["B0"] for i in ids]
    assert draws[0] != draws[1]
    assert truth["runs"][ids[0]]["sand"] == on_disk["runs"][ids[0]]["sand"]


@pytest.mark.parametrize(
    "sand, match",
    [
        ({"chi": 0.03}, "chi = 0.03 is too wide"),
        ({"B0_relative": 0.25}, "B0_relative"),
        ({"mu": -0.01}, "mu must be >= 0"),
        ({"v0": 0.01}, "unknown field"),
        ({"chi": "0.02"}, "must be a number"),
    ],
)
def test_bad_sand_section_names_the_field(example_config, sand, match):
    with pytest.raises(ConfigError, match=match) as exc:
        load_config(_cfg(example_config, sand))
    assert "sand_variation" in str(exc.value)
