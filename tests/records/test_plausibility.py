"""Plausibility, not only convertibility (issue 27): the physical ranges of
``data_schema/plausibility.json`` against a run whose units convert but are not the data's.

Before: a sidecar whose stage_command said "mm" (the data are in m) gave that run chi = 899.98
with status ok, and the campaign chi = 129.3 ± 140 (truth 0.9); force_a in "kN" gave mu = 292.6,
ok.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jsonschema
import pandas as pd
import pytest

from washfit.cli import main
from washfit.records import plausibility
from washfit.records._paths import schema_file

EXAMPLE = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign"
CSV = "IF-M0.30-v0.60-k002.01"


def _campaign(folder, channel=None, unit=None):
    folder.mkdir()
    for f in sorted(EXAMPLE.glob("IF-M0.58-v0.30-k0*.tdms")):
        shutil.copy(f, folder / f.name)
    shutil.copy(EXAMPLE / f"{CSV}.csv", folder / f"{CSV}.csv")
    meta = json.loads((EXAMPLE / f"{CSV}.json").read_text())
    if channel:
        meta["channels"][channel]["physical_unit"] = unit
    (folder / f"{CSV}.json").write_text(json.dumps(meta))
    return folder


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    root = tmp_path_factory.mktemp("plausible")
    out = root / "out"
    assert (
        main(
            [
                "analyze",
                str(_campaign(root / "c")),
                "--out",
                str(out),
                "-q",
                "--no-report",
                "--tier",
                "fast",
            ]
        )
        == 0
    )
    return out


def test_the_ranges_file_has_its_schema_form():
    data = json.loads(schema_file("plausibility.json").read_text())
    jsonschema.validate(data, json.loads(schema_file("plausibility.schema.json").read_text()))
    assert set(plausibility.ranges()["quantities"]) >= {
        "chi",
        "mu",
        "H_over_v",
        "G",
        "reference_amplitude",
        "track_length",
        "scan_height",
    }


@pytest.mark.parametrize(
    ("channel", "unit", "quantity", "words"),
    [
        ("stage_command", "mm", "chi", "stage_command's physical_unit 'mm' (the data look like m)"),
        ("force_a", "kN", "mu", "force_a's physical_unit 'kN' (the data look like N)"),
    ],
)
def test_a_unit_that_converts_but_is_wrong_fails_the_run_and_stays_out_of_the_constants(
    clean, tmp_path, channel, unit, quantity, words
):
    out = tmp_path / "out"
    camp = _campaign(tmp_path / "c", channel, unit)
    assert (
        main(["analyze", str(camp), "--out", str(out), "-q", "--no-report", "--tier", "fast"]) == 1
    )
    runs = pd.read_csv(out / "runs.csv", keep_default_na=False).set_index("file")
    bad = runs.loc[f"{CSV}.csv"]
    assert bad["status"] == "failed" and f"implausible_{quantity}" in bad["flags"].split(";")
    assert f"{quantity} = " in bad["reason"] and words in bad["reason"]
    assert "about 1000 times too" in bad["reason"] and "kept out of the constants" in bad["reason"]
    # The other runs are those of the clean campaign; the constants come from them alone.
    good = pd.read_csv(clean / "runs.csv", keep_default_na=False).set_index("file")
    assert runs.drop(f"{CSV}.csv").equals(good.drop(f"{CSV}.csv"))
    groups = pd.read_csv(out / "groups.csv")
    assert groups["n_runs"].sum() == len(runs) - 1
    chi = json.loads((out / "constants.json").read_text())["chi"]
    assert abs(chi["value"] - 0.9) < 1e-3  # before: 129.3 ± 140 with stage_command in mm


def test_a_plausible_value_passes_and_a_scaled_one_is_named():
    assert plausibility.check_quantity("chi", 0.9) is None
    assert plausibility.check_quantity("mu", 0.56) is None
    p = plausibility.check_quantity(
        "scan_height", 4.2, {"height_unit": ("m", "m", 1.0)}
    )  # heights in mm read as m
    assert p.flag == "implausible_scan_height"
    assert "about 1000 times too large" in p.message
    assert "the height unit 'm' (the heights look like mm)" in p.message
    p = plausibility.check_quantity("track_length", 500.0, properties={"track_length": 500.0})
    assert "track_length = 500 (it looks like cm, not m)" in p.message
    # Off its range but by no power of ten: said, without guessing a unit.
    p = plausibility.check_quantity("chi", 4.0)
    assert p is not None and "times too" not in p.message


def test_the_check_of_a_run_reads_the_declared_units_from_the_calibrations():
    attrs = {
        "scene": "imposed_flat",
        "excitation_amplitude": 0.002,
        "track_length": 5.0,
        "calibrations": json.dumps(
            {
                "stage_command": {"physical_unit": "mm", "si_unit": "m", "si_factor": 0.001},
                "telemeter_rear": {"physical_unit": "m", "si_unit": "m", "si_factor": 1.0},
            }
        ),
    }
    row = {"scene": "imposed_flat", "chi": 900.0, "mu": 0.56, "ref_re": 2e-6, "ref_im": 0.0}
    problems = plausibility.check_run(row, attrs)
    assert [p.quantity for p in problems] == ["chi", "reference_amplitude"]
    for p in problems:
        assert "stage_command's physical_unit 'mm' (the data look like m)" in p.message
    row.update(chi=0.9, ref_re=2e-3)
    assert plausibility.check_run(row, attrs) == []
