"""The results' records in a terminal (``repr``) and in Jupyter (``_repr_html_``): the values and
units they hold appear, the HTML parses as well-formed XML, text is escaped."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from washfit.records.display import html_table, text_table, value_pm
from washfit.records.results import Constants, StabilityReport
from washfit.records.results_xarray import CampaignResults

CONSTANTS = {
    "B0": {"value": 566.99, "stderr": 18.79, "unit": "kg m-1 s-1"},
    "v0": {"value": 0.0842, "stderr": 0.0371, "unit": "m s-1"},
    "chi": {"value": None, "stderr": None, "unit": "1", "reason": "no imposed_flat run <here>"},
    "tier": "accurate",
    "fit_statistics": {"n_runs": 29, "n_groups": 5},
}
STABILITY = {
    "status": "ok",
    "domain": {"velocity": [0.2, 2.0], "wavenumber": [10.0, 125.0]},
    "critical_velocity": [
        {
            "plow_mass": 0.15,
            "v_c": 0.7521,
            "v_c_stderr": 0.0448,
            "k_star": 45.93,
            "k_star_stderr": 1.71,
            "status": "inside",
        },
        {
            "plow_mass": 0.5,
            "v_c": 1.1741,
            "v_c_stderr": 0.0861,
            "k_star": 19.9,
            "k_star_stderr": 0.85,
            "status": "inside",
        },
    ],
    "measured_critical_velocity": [
        {
            "plow_mass": 0.15,
            "v_c": 0.8066,
            "v_c_low": 0.8060,
            "v_c_high": 0.8071,
            "status": "measured",
        },
    ],
    "power_law": {"exponent": 0.3704, "exponent_stderr": 0.0142, "n_masses": 2},
}


def _parse(html):
    # Well-formed: one root element once wrapped (the records' tables are siblings).
    return ET.fromstring(f"<root>{html}</root>")


def _cells(root):
    return [["".join(td.itertext()) for td in tr] for tr in root.iter("tr")]


def test_value_pm_rounds_to_the_error():
    assert value_pm(566.99, 18.79) == "567 ± 19"
    assert value_pm(0.0842, 0.0371) == "0.084 ± 0.037"
    assert value_pm(1.5, None) == "1.5"
    assert value_pm(None, 1.0) == value_pm(float("nan")) == "—"
    assert value_pm(1.23456e7, 4.1e5) == "1.23e+07 ± 4.1e+05"


def test_constants_show_values_errors_units_and_why_undetermined():
    c = Constants.from_json(CONSTANTS)
    text = repr(c)
    assert text.splitlines()[0] == "washfit Constants (accurate tier, 29 runs in 5 groups)"
    row = {line.split()[0]: line for line in text.splitlines()[2:]}
    assert "567 ± 19" in row["B0"] and "kg m-1 s-1" in row["B0"]
    assert "0.084 ± 0.037" in row["v0"] and "m s-1" in row["v0"]
    assert "—" in row["chi"] and "no imposed_flat run <here>" in row["chi"]
    root = _parse(c._repr_html_())
    assert root.find(".//caption").text == text.splitlines()[0]
    cells = _cells(root)
    assert cells[0] == ["constant", "value ± 1σ", "unit", "undetermined because"]
    assert [th.text for th in root.iter("th")] == cells[0]  # the header row is of th cells
    assert ["B0", "567 ± 19", "kg m-1 s-1", ""] in cells
    assert ["chi", "—", "1", "no imposed_flat run <here>"] in cells  # escaped, parsed back


def test_stability_shows_predicted_and_measured_v_c_per_mass():
    s = StabilityReport.from_json(STABILITY)
    text = repr(s)
    lines = text.splitlines()
    assert lines[0] == "washfit StabilityReport (status ok)"
    assert "v_c [m s-1]" in lines[1] and "k* [m-1]" in lines[1]
    assert lines[2].split()[:5] == ["0.15", "0.752", "±", "0.045", "45.9"]
    assert "0.8066 [0.806, 0.8071]" in lines[2]
    assert lines[-1].strip() == "v_c ∝ m^0.370 ± 0.014 over 2 masses"
    cells = _cells(_parse(s._repr_html_()))
    assert ["0.5", "1.174 ± 0.086", "19.90 ± 0.85", "inside", ""] in cells


def test_campaign_results_list_their_datasets_and_embed_the_records(tmp_path):
    import numpy as np
    import xarray as xr

    growth = xr.Dataset(
        {"amplitude": (("run_id", "window"), np.ones((3, 4)))},
        coords={"run_id": ["a", "b", "c"], "window": [1.5, 2.5, 3.5, 4.5]},
    )
    runs = xr.Dataset(
        {"status": ("run_id", np.array(["ok", "warn", "ok"], dtype=object))},
        coords={"run_id": ["a", "b", "c"]},
    )
    res = CampaignResults(
        out_dir=tmp_path,
        runs=runs,
        growth=growth,
        constants=Constants.from_json(CONSTANTS),
        stability=StabilityReport.from_json(STABILITY),
        generation="G1",
        problems=["runs.csv differs"],
    )
    text = repr(res)
    assert text.splitlines()[0] == f"washfit CampaignResults: {tmp_path} (generation G1)"
    assert "3 runs: 2 ok, 1 warn, 0 failed" in text
    assert "run_id: 3 × window: 4" in text and "growth.nc" in text
    assert "not one complete generation: runs.csv differs" in text
    assert "567 ± 19" in text and "0.752 ± 0.045" in text  # the records follow
    root = _parse(res._repr_html_())
    assert len(root.findall("div")) == 3  # results, constants, stability
    assert ["growth", "growth.nc", "run_id: 3 × window: 4"] in _cells(root)


@pytest.mark.parametrize("text", ["a<b", "x & y", '"q"'])
def test_tables_escape_their_cells(text):
    root = _parse(html_table("t", ["h"], [[text]], notes=[text]))
    assert _cells(root)[1] == [text] and root.find(".//p").text == text
    assert text_table("t", ["h"], [[text]]).splitlines()[-1].strip() == text
