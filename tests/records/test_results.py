"""The results layer: records round-trip, the real outputs of a campaign validate against the
schemas, the report built from memory equals the report built from disk."""

from __future__ import annotations

import json
import shutil

import jsonschema
import numpy as np
import pandas as pd
import pytest

from washfit.campaign import analyze_campaign
from washfit.campaign.runner import default_campaign_dir
from washfit.records.results import (
    Constants,
    ResultsError,
    RunRow,
    StabilityReport,
    Summary,
    read_runs,
    rows_from_frame,
    runs_frame,
    schema_path,
)
from washfit.report import load_results
from washfit.report.html import render_html
from washfit.report.tables import build_sections, key_results

RECORDS = {"constants": Constants, "stability": StabilityReport, "summary": Summary}


@pytest.fixture(scope="module")
def campaign_out(tmp_path_factory):
    """The shipped example campaign plus one unreadable run, analysed (fast tier, no report)."""
    folder = tmp_path_factory.mktemp("camp") / "example_plus_garbage"
    shutil.copytree(default_campaign_dir(), folder)
    (folder / "ZZ-garbage.tdms").write_bytes(np.random.default_rng(3).bytes(4000))
    out = tmp_path_factory.mktemp("out") / "out"
    result = analyze_campaign(
        folder, out, tier="fast", report=False, command=["washfit", "analyze"]
    )
    return out, result


@pytest.mark.parametrize("name", sorted(RECORDS))
def test_real_outputs_validate_against_their_schema(campaign_out, name):
    out, _ = campaign_out
    schema = json.loads(schema_path(name).read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    data = json.loads((out / f"{name}.json").read_text())
    errors = [
        f"{list(e.path)}: {e.message}"
        for e in jsonschema.Draft202012Validator(schema).iter_errors(data)
    ]
    assert errors == []
    # The schema is not vacuous: a missing required key and a wrong type are both caught.
    required = schema["required"][0]
    broken = {k: v for k, v in data.items() if k != required}
    assert not jsonschema.Draft202012Validator(schema).is_valid(broken)
    assert not jsonschema.Draft202012Validator(schema).is_valid({**data, required: 12345})


@pytest.mark.parametrize("name", sorted(RECORDS))
def test_records_round_trip_the_files_byte_for_byte(campaign_out, name, tmp_path):
    out, _ = campaign_out
    text = (out / f"{name}.json").read_text()
    record = RECORDS[name].read(out / f"{name}.json")
    assert record.extra == {}  # every key of the written file is modelled
    assert RECORDS[name].from_json(record.to_json()) == record
    record.write(tmp_path / f"{name}.json")
    assert (tmp_path / f"{name}.json").read_text() == text


def test_records_in_memory_equal_the_files(campaign_out):
    out, result = campaign_out
    assert result.constants == Constants.read(out / "constants.json")
    assert result.stability == StabilityReport.read(out / "stability.json")
    assert result.summary == Summary.read(out / "summary.json")
    assert result.summary.counts["failed"] == 1 and result.summary.counts["total"] == 56


def test_constants_reader_values_and_correlation(campaign_out):
    out, _ = campaign_out
    data = json.loads((out / "constants.json").read_text())
    c = Constants.from_json(data)
    for name in ("B0", "C0", "v0", "chi", "mu", "rho", "P"):
        assert c.value(name) == data[name]["value"] and c.stderr(name) == data[name]["stderr"]
    assert c.value("nonexistent") is None and "absent" in c.reason("nonexistent")
    frame = c.correlation.frame()
    assert list(frame.index) == data["correlation"]["names"]
    np.testing.assert_array_equal(np.diag(frame.to_numpy()), 1.0)
    np.testing.assert_allclose(frame.to_numpy(), frame.to_numpy().T, atol=1e-12)


def test_a_bare_number_is_a_value_and_a_null_entry_undetermined():
    c = Constants.from_json(
        {
            "B0": 560.0,
            "v0": None,
            "C0": {"value": None, "stderr": None, "unit": "m2 kg-1", "reason": "why"},
        }
    )
    assert (c.value("B0"), c.stderr("B0")) == (560.0, None)
    assert c.value("v0") is None and c.reason("v0") == "not determined"
    assert c.reason("C0") == "why" and c.reason("B0") == ""


@pytest.mark.parametrize(
    "data, match",
    [
        ([1, 2], "expected a JSON object"),
        ({"B0": "large"}, "B0"),
        ({"B0": {"value": "1.0", "stderr": None}}, "'value' must be a finite number"),
        ({"correlation": {"names": ["B0", "C0"], "matrix": [[1.0]]}}, "'matrix' must be 2 x 2"),
        ({"laws": [1]}, "'laws'"),
    ],
)
def test_malformed_constants_name_the_file_and_field(data, match):
    with pytest.raises(ResultsError, match=match) as info:
        Constants.from_json(data, source="lab/constants.json")
    assert "lab/constants.json" in str(info.value)


def test_malformed_summary_and_stability_name_the_field(tmp_path):
    p = tmp_path / "summary.json"
    p.write_text(json.dumps({"counts": {}, "runs": [], "stages": {}}))
    with pytest.raises(ResultsError, match=r"summary.json: missing field 'settings'"):
        Summary.read(p)
    p.write_text("{ not json")
    with pytest.raises(ResultsError, match="not valid JSON"):
        Summary.read(p)
    with pytest.raises(ResultsError, match="field 'critical_velocity' must be list"):
        StabilityReport.from_json({"status": "ok", "domain": {}, "critical_velocity": {}})


def test_run_rows_round_trip_through_the_table_and_the_file(campaign_out, tmp_path):
    out, _ = campaign_out
    table = read_runs(out / "runs.csv")
    rows = rows_from_frame(table)
    assert len(rows) == 56 and all(isinstance(r, RunRow) for r in rows)
    failed = [r for r in rows if r.status == "failed"]
    assert [r.file for r in failed] == ["ZZ-garbage.tdms"] and failed[0].reason
    again = runs_frame(rows)
    assert list(again.columns) == list(table.columns)
    (tmp_path / "runs.csv").write_text(again.to_csv(index=False, lineterminator="\n"))
    assert (tmp_path / "runs.csv").read_bytes() == (out / "runs.csv").read_bytes()
    pd.testing.assert_frame_equal(read_runs(tmp_path / "runs.csv"), table)
    assert RunRow.from_dict(rows[0].to_dict()) == rows[0]


def test_report_from_memory_equals_report_from_disk(campaign_out):
    out, result = campaign_out
    memory, disk = result.results(), load_results(out)
    assert memory.problems == disk.problems == {}
    assert key_results(memory) == key_results(disk)
    assert build_sections(memory) == build_sections(disk)
    # The whole page without figures (the figures come from the same tables).
    assert render_html(memory, figures=[]) == render_html(disk, figures=[])


def test_sigma_figure_never_guesses_mu():
    # No free_growth run and mu undetermined: Fig. 8 is left out with the reason (it used to
    # draw curves for a plow mass of 0.56 x 0.3 kg, from a mu of 0.56 it made up).
    from washfit.report import Results, figures

    consts = Constants.from_json(
        {"mu": {"value": None, "stderr": None, "unit": "1", "reason": "no run measured the lift"}}
    )
    r = figures.plot_sigma(Results(constants=consts))
    assert r.figure is None and "μ is undetermined (no run measured the lift)" in r.reason
