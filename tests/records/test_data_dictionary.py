"""The data dictionary (data_schema/columns.json and the JSON Schemas' descriptions) against real
outputs of the shipped example campaign and of simulated profile scans, and against the manual's
page (docs/data_dictionary.md); ``washfit.open_results`` and runs.nc built on it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import washfit
from washfit.cli import main
from washfit.records import datadict
from washfit.records.results import Constants, Summary, read_runs

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "synthetic_data" / "example_campaign"
UDUNITS = re.compile(r"^(|1|rad|[a-zA-Z]+(-?\d)?( [a-zA-Z]+(-?\d)?)*)$")


@pytest.fixture(scope="module")
def example_out(tmp_path_factory):
    """The shipped example campaign analysed (accurate tier: the fast tier writes the same
    columns, as measured when this test was written)."""
    out = tmp_path_factory.mktemp("accurate") / "out"
    assert main(["analyze", str(EXAMPLE), "--out", str(out), "-q", "--no-report"]) == 0
    return {"accurate": out}


def _written(outs, name):
    cols = []
    for out in outs:
        if (out / name).is_file():
            cols += [c for c in pd.read_csv(out / name, nrows=0).columns if c not in cols]
    return cols


@pytest.mark.parametrize("name", ["runs.csv", "groups.csv", "gcheck.csv"])
def test_every_column_written_is_documented_and_every_documented_one_written(example_out, name):
    written = _written(example_out.values(), name)
    documented = list(datadict.columns()[name])
    assert [c for c in written if c not in documented] == [], (
        f"{name}: written but not in data_schema/columns.json (add unit, kind, long_name)"
    )
    assert [c for c in documented if c not in written] == [], (
        f"{name}: in data_schema/columns.json but never written by the example campaign"
    )


def test_profile_tables_are_documented_with_their_code_units():
    from washfit.records.results import SCAN_UNITS, SERIES_UNITS

    for name, units in (("scans.csv", SCAN_UNITS), ("series.csv", SERIES_UNITS)):
        doc = datadict.columns()[name]
        assert list(doc) == list(units), name  # the fixed columns, in the written order
        assert {c: e["unit"] for c, e in doc.items()} == {
            c: ("" if doc[c]["kind"] == "text" else u) for c, u in units.items()
        }, name


def test_entries_have_a_unit_a_kind_and_a_meaning():
    for name, cols in datadict.columns().items():
        for col, e in cols.items():
            assert set(e) == {"unit", "kind", "long_name"}, (name, col)
            assert e["kind"] in ("number", "text", "list"), (name, col)
            assert len(e["long_name"]) >= 8, (name, col)
            assert UDUNITS.match(e["unit"]), (name, col, e["unit"])
            assert (e["unit"] == "") == (e["kind"] == "text"), (name, col)


@pytest.mark.parametrize("name", datadict.JSON_FILES)
def test_json_keys_are_described_and_written(example_out, name):
    keys = datadict.json_keys(name)
    assert all(keys.values()), [k for k, d in keys.items() if not d]
    data = json.loads((example_out["accurate"] / name).read_text())
    # The keys inside them too (counts.ok, runs[].path, (estimate).value, ...).
    nested = datadict.json_keys(name, nested=True)
    assert set(keys) <= set(nested) and len(nested) > len(keys)
    assert [k for k, d in nested.items() if not d] == [], (
        f"{name}: nested keys without a description"
    )
    # Every key the example writes, at any depth, is one of them (maps' keys are data).
    assert datadict.undocumented_keys(name, data) == [], (
        f"{name}: written but not described in data_schema/{name.replace('.json', '.schema.json')}"
    )
    # additionalProperties is false in each schema (tests/records/test_results.py validates the
    # files): every key written is one of these; the required ones are always written.
    assert set(data) <= set(keys)


def test_nested_keys_are_paths_of_the_schema():
    keys = datadict.json_keys("summary.json", nested=True)
    # An object's keys, a list item's keys, a shared definition's keys once under its name.
    assert {"counts.duplicates", "runs[].path", "runs[].elapsed.read", "(stage).status"} <= set(
        keys
    )
    assert "stages.*.status" not in keys
    assert keys["runs[].elapsed.read"] == "reading the file [s]"
    assert "(estimate).value" in datadict.json_keys("constants.json", nested=True)


def test_undocumented_keys_are_found_at_any_depth():
    data = {
        "counts": {"ok": 1, "extra": 2},
        "runs": [{"path": "a", "colour": "red"}],
        "stages": {"scan": {"status": "done", "mood": "good"}},
        "settings": {"tier": "fast", "colour": "red"},
        "whatever": 1,
    }
    # counts, a run and the top level are closed (additionalProperties false): validation
    # refuses their unknown keys; stages is a map, whose keys are data.
    assert datadict.undocumented_keys("summary.json", data) == ["(stage).mood", "settings.colour"]


def test_manual_page_is_the_rendered_dictionary():
    assert datadict.sync_page(ROOT / datadict.PAGE), (
        f"{datadict.PAGE} is out of date: python -m washfit.records.datadict --write"
    )
    # One copy only: the README links to the page instead of holding the tables.
    assert datadict.END not in (ROOT / "README.md").read_text(encoding="utf-8")


def test_open_results_runs_dataset_with_units(example_out):
    out = example_out["accurate"]
    res = washfit.open_results(out)
    runs = read_runs(out / "runs.csv")
    ds = res.runs
    assert list(ds["run_id"].values) == list(runs["run_id"])
    assert (
        ds.sizes["run_id"]
        == len(runs)
        == len(json.loads((out / "summary.json").read_text())["runs"])
    )
    for name, var in {**ds.data_vars, **ds.coords}.items():
        assert "units" in var.attrs and var.attrs.get("long_name"), name
    assert ds["velocity"].attrs["units"] == "m s-1" and ds["H_re"].attrs["units"] == "N m-1"
    rid = runs.loc[runs["scene"] == "imposed_flat", "run_id"].iloc[0]
    row = runs.set_index("run_id").loc[rid]
    sel = ds.sel(run_id=rid)
    assert float(sel["H_re"]) == row["H_re"] and float(sel["chi"]) == row["chi"]
    assert str(sel["scene"].values) == "imposed_flat"
    assert isinstance(res.constants, Constants) and isinstance(res.summary, Summary)
    assert (
        res.constants.estimates["B0"].value
        == json.loads((out / "constants.json").read_text())["B0"]["value"]
    )
    assert res.groups.sizes["group"] == len(pd.read_csv(out / "groups.csv"))


def test_runs_nc_beside_runs_csv_matches_it(example_out):
    out = example_out["accurate"]
    runs = read_runs(out / "runs.csv")
    with xr.open_dataset(out / "runs.nc") as nc:
        nc = nc.load()
    assert list(nc["run_id"].values) == list(runs["run_id"])
    for col in runs.columns:
        if col == "run_id":
            continue
        kind = datadict.column("runs.csv", col)["kind"]
        got = nc[col].values
        if kind == "number":
            np.testing.assert_array_equal(got, runs[col].to_numpy(dtype=float), err_msg=col)
        else:
            assert [str(x) for x in got] == [("" if pd.isna(x) else str(x)) for x in runs[col]], col
        assert (
            nc[col].attrs["units"] == datadict.column("runs.csv", col)["unit"] or kind != "number"
        )


def test_open_results_names_what_is_missing(tmp_path):
    with pytest.raises(
        washfit.records.results.ResultsError, match="no runs.csv \\(nor spectra.nc\\)"
    ):
        washfit.open_results(tmp_path)


def test_profile_outputs_written_are_the_documented_columns(tmp_path):
    from washfit.campaign.profiles import run_profiles
    from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign

    specs = [
        ScanSeriesSpec(
            series="a",
            velocity=0.8,
            plow_mass=0.25,
            mode=9,
            sigma=0.02,
            laps=(5, 12),
            n_points=3000,
        )
    ]
    write_scan_campaign(tmp_path / "in", specs, seed=2)
    run_profiles([tmp_path / "in"], tmp_path / "out", report=False)
    for name in ("scans.csv", "series.csv"):
        written = list(pd.read_csv(tmp_path / "out" / name, nrows=0).columns)
        documented = list(datadict.columns()[name])
        # The fixed columns first, in the documented order; manifest columns carried through follow.
        assert written[: len(documented)] == documented, name


def test_report_provenance_is_a_short_grouped_table_in_words(example_out):
    from washfit.report.tables import provenance_rows

    c = Constants.read(example_out["accurate"] / "constants.json")
    rows = provenance_rows(c)
    groups = [r[0] for r in rows if r[0]]
    assert groups == ["Route", "Data", "Fit", "Laws", "G check"]
    assert len(rows) <= 16 and all(len(r) == 3 and r[2] for r in rows)
    assert not any("." in r[1] and " " not in r[1] for r in rows)  # no dotted keys
    data = json.loads((example_out["accurate"] / "constants.json").read_text())
    fs = data["fit_statistics"]
    assert f"{fs['n_runs']} runs in {fs['n_groups']}" in {r[1]: r[2] for r in rows}["runs fitted"]
