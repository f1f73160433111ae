"""Scans in a campaign: the simulator's ``[[scans]]`` config section."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from washfit.errors import ConfigError
from washfit.profiles.workflow import run_profiles
from washfit.simulate import load_config, simulate_campaign

SCANS_ONLY = {
    "campaign": {"name": "labscans", "seed": 4},
    "scans": [
        {"series": "v1.2", "laps": [5, 12], "mode": 12, "sigma": 0.04, "velocity": 1.2, "n_points": 3000},
        {"series": "v0.6", "laps": [3, 9, 15], "mode": 9, "sigma": -0.02, "velocity": 0.6, "n_points": 3000,
         "layout": "semicolon_comma_mm_um", "unevenness": [[2, 1e-3, 0.4]]},
    ],
}


def test_scans_section_writes_scans_a_manifest_and_their_truth(tmp_path):
    truth = simulate_campaign(SCANS_ONLY, tmp_path / "camp")
    assert sorted(p.name for p in (tmp_path / "camp").iterdir()) == ["scans", "scans_manifest.csv", "truth.json"]
    man = pd.read_csv(tmp_path / "camp" / "scans_manifest.csv")
    assert list(man["file"]) == ["scans/v1.2/Vuelta5.txt", "scans/v1.2/Vuelta12.txt", "scans/v0.6/Vuelta3.txt",
                                 "scans/v0.6/Vuelta9.txt", "scans/v0.6/Vuelta15.txt"]
    assert json.loads((tmp_path / "camp" / "truth.json").read_text())["scans"] == truth["scans"]
    run = run_profiles([tmp_path / "camp" / "scans_manifest.csv"], tmp_path / "out", report=False)
    ser = run.series.set_index("series")
    for t in truth["scans"]:
        s = ser.loc[t["series"]]
        assert s["dominant_mode"] == t["mode"] and s["velocity"] == t["velocity"]
        assert abs(s["sigma_mode"] - t["sigma"]) < 4 * s["sigma_mode_stderr"]
    assert ser.loc["v0.6", "fixed_modes"] == "2" and ser.loc["v0.6", "n_scans"] == 3


@pytest.mark.parametrize("bad, match", [
    ({"series": "a", "colour": 1}, r"\[\[scans\]\] #1: unknown field\(s\) \['colour'\]"),
    ({"laps": [5, 80]}, "'series'.* is required"),
    ({"series": "a", "laps": [80, 5]}, "laps must be increasing"),
    ({"series": "a", "layout": "xlsx"}, "layout 'xlsx' is not one of"),
    ({"series": "a", "mode": 0}, "mode in 1 .. n_points/2"),
])
def test_scans_section_errors_name_the_field(bad, match):
    with pytest.raises(ConfigError, match=match):
        load_config({"scans": [bad]})
    with pytest.raises(ConfigError, match="series named twice"):
        load_config({"scans": [{"series": "a"}, {"series": "a"}]})
