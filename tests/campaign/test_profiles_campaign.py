"""Scans in a campaign: the simulator's ``[[scans]]`` config section, and ``washfit analyze`` on a
campaign folder that holds a scan manifest beside its runs (outputs, exit status, report)."""

from __future__ import annotations

import json
import shutil
import subprocess

import jsonschema
import pandas as pd
import pytest

from washfit.campaign.profiles import run_profiles
from washfit.campaign.runner import default_campaign_dir
from washfit.cli import main
from washfit.core.errors import ConfigError
from washfit.records.results import Summary, read_profile_table, read_runs, schema_path
from washfit.simulate import load_config, simulate_campaign
from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign

SCANS_ONLY = {
    "campaign": {"name": "labscans", "seed": 4},
    "scans": [
        {
            "series": "v1.2",
            "laps": [5, 12],
            "mode": 12,
            "sigma": 0.04,
            "velocity": 1.2,
            "n_points": 3000,
        },
        {
            "series": "v0.6",
            "laps": [3, 9, 15],
            "mode": 9,
            "sigma": -0.02,
            "velocity": 0.6,
            "n_points": 3000,
            "layout": "semicolon_comma_mm_um",
            "unevenness": [[2, 1e-3, 0.4]],
        },
    ],
}


def test_scans_section_writes_scans_a_manifest_and_their_truth(tmp_path):
    truth = simulate_campaign(SCANS_ONLY, tmp_path / "camp")
    assert sorted(p.name for p in (tmp_path / "camp").iterdir()) == [
        "scans",
        "scans_manifest.csv",
        "truth.json",
    ]
    man = pd.read_csv(tmp_path / "camp" / "scans_manifest.csv")
    assert list(man["file"]) == [
        "scans/v1.2/Vuelta5.txt",
        "scans/v1.2/Vuelta12.txt",
        "scans/v0.6/Vuelta3.txt",
        "scans/v0.6/Vuelta9.txt",
        "scans/v0.6/Vuelta15.txt",
    ]
    assert json.loads((tmp_path / "camp" / "truth.json").read_text())["scans"] == truth["scans"]
    run = run_profiles([tmp_path / "camp" / "scans_manifest.csv"], tmp_path / "out", report=False)
    ser = run.series.set_index("series")
    for t in truth["scans"]:
        s = ser.loc[t["series"]]
        assert s["dominant_mode"] == t["mode"] and s["velocity"] == t["velocity"]
        assert abs(s["sigma_mode"] - t["sigma"]) < 4 * s["sigma_mode_stderr"]
    assert ser.loc["v0.6", "fixed_modes"] == "2" and ser.loc["v0.6", "n_scans"] == 3


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"series": "a", "colour": 1}, r"\[\[scans\]\] #1: unknown field\(s\) \['colour'\]"),
        ({"laps": [5, 80]}, "'series'.* is required"),
        ({"series": "a", "laps": [80, 5]}, "laps must be increasing"),
        ({"series": "a", "layout": "xlsx"}, "layout 'xlsx' is not one of"),
        ({"series": "a", "mode": 0}, "mode in 1 .. n_points/2"),
    ],
)
def test_scans_section_errors_name_the_field(bad, match):
    with pytest.raises(ConfigError, match=match):
        load_config({"scans": [bad]})
    with pytest.raises(ConfigError, match="series named twice"):
        load_config({"scans": [{"series": "a"}, {"series": "a"}]})


# ----------------------------------------------------------------------------- washfit analyze

RUNS = [
    "IF-M0.30-v0.60-k002.01.csv",
    "IF-M0.30-v0.60-k002.01.json",
    "IF-M0.30-v0.60-k004.40.tdms",
    "IF-M0.30-v0.60-k006.91.csv",
    "IF-M0.30-v0.60-k006.91.json",
    "IF-M0.30-v0.60-k011.94.tdms",
]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Six rig runs of the example campaign, plus scans of two experiments and their manifest."""
    folder = tmp_path_factory.mktemp("camp") / "with_scans"
    folder.mkdir()
    for name in RUNS:
        shutil.copy(default_campaign_dir() / name, folder / name)
    specs = [
        ScanSeriesSpec(
            series="v1.2", laps=(5, 12), mode=12, sigma=0.04, velocity=1.2, n_points=3000
        ),
        ScanSeriesSpec(
            series="v0.8", laps=(5, 12), mode=10, sigma=0.02, velocity=0.8, n_points=3000
        ),
    ]
    truth = write_scan_campaign(folder, specs, seed=5, subfolder="scans", truth=None)
    out = tmp_path_factory.mktemp("out") / "out"
    code = main(["analyze", str(folder), "--out", str(out), "--tier", "fast", "--quiet"])
    return folder, out, truth, code


def test_analyze_includes_the_scans_in_its_outputs(campaign):
    _, out, truth, code = campaign
    assert code == 0
    runs = read_runs(out / "runs.csv")
    assert sorted(runs["file"]) == sorted(
        n for n in RUNS if not n.endswith(".json")
    )  # manifest: no run
    summary = Summary.read(out / "summary.json")
    stage = summary.stages["scans"]
    assert stage["status"] == "done" and stage["counts"] == {"ok": 4, "warn": 0, "failed": 0}
    assert stage["manifests"] == ["scans_manifest.csv"] and stage["n_series"] == 2
    assert summary.ignored_files == []  # the manifest and scans/ are used
    schema = json.loads(schema_path("summary").read_text())
    assert jsonschema.Draft202012Validator(schema).is_valid(summary.to_json())
    series = read_profile_table(out / "series.csv").set_index("series")
    for t in truth:
        assert series.loc[t["series"], "dominant_mode"] == t["mode"]
        assert (
            abs(series.loc[t["series"], "sigma_mode"] - t["sigma"])
            < 4 * series.loc[t["series"], "sigma_mode_stderr"]
        )


def test_analyze_report_shows_the_scans(campaign):
    _, out, truth, _ = campaign
    html = (out / "report.html").read_text(encoding="utf-8")
    assert '<section id="scans">' in html and "<h2>Lab profile scans</h2>" in html
    for t in truth:
        assert f'id="series_{t["series"].replace(".", "_")}"' in html
    assert 'id="sigma_velocity"' in html and 'id="wavelength_velocity"' in html
    if shutil.which("pdftotext"):
        txt = subprocess.run(
            ["pdftotext", str(out / "report.pdf"), "-"], capture_output=True, check=True
        ).stdout.decode()
        assert "Lab profile scans" in txt and "Series v1.2: first and last scan" in txt


def test_analyze_a_failed_scan_fails_the_command_and_old_scans_go(campaign, tmp_path):
    folder, _, _, _ = campaign
    work = tmp_path / "c"
    shutil.copytree(folder, work)
    (work / "scans" / "v0.8" / "Vuelta12.txt").write_text("x [m]\th [mm]\n0\t1\n0.1\t2\t3\n")
    out = tmp_path / "out"
    assert (
        main(["analyze", str(work), "--out", str(out), "--tier", "fast", "--quiet", "--no-report"])
        == 1
    )
    scans = read_profile_table(out / "scans.csv").set_index("file")
    assert "line 3: 3 field(s)" in scans.loc["scans/v0.8/Vuelta12.txt", "reason"]
    assert Summary.read(out / "summary.json").stages["scans"]["counts"]["failed"] == 1
    # Without the manifest the scans' outputs of the previous run are removed.
    (work / "scans_manifest.csv").unlink()
    assert (
        main(["analyze", str(work), "--out", str(out), "--tier", "fast", "--quiet", "--no-report"])
        == 0
    )
    assert (
        not (out / "scans.csv").exists()
        and "scans" not in Summary.read(out / "summary.json").stages
    )
