"""The report with the sand's run-to-run spread: χ ± spread in the key results with its one-line
explanation, and Fig. 4's band where one run is expected."""

import json

import numpy as np

from washfit.report import figures
from washfit.report.load import constant_spread, load_results
from washfit.report.tables import key_results


def _with_spread(out, chi_spread):
    # `out`: a copy of report_results
    c = json.loads((out / "constants.json").read_text())
    c["chi"]["spread"] = {"value": chi_spread, "stderr": 0.003, "unit": "1"}
    (out / "constants.json").write_text(json.dumps(c))
    return load_results(out)


def test_key_results_write_chi_plus_minus_spread(report_results_copy):
    res = _with_spread(report_results_copy(), 0.05)
    assert constant_spread(res.constants, "chi") == 0.05
    lines = key_results(res)
    chi = next(p for p in lines[0].split("; ") if p.startswith("χ"))
    # the spread after ±, as the paper writes 0.9 ± 0.05; the mean's error in brackets
    assert chi.startswith("χ = 0.9") and "± 0.050 (mean ± 0.00" in chi, chi
    assert any("run-to-run spread" in ln and "standard error" in ln for ln in lines)


def test_no_spread_line_without_spread(report_results):
    res = load_results(report_results)
    assert constant_spread(res.constants, "chi") is None
    assert not any("run-to-run spread" in ln for ln in key_results(res))
    assert "one run" not in figures.plot_chi(res).caption


def test_fig4_shades_where_one_run_is_expected(report_results_copy):
    res = _with_spread(report_results_copy(), 0.05)
    r = figures.plot_chi(res)
    chi, se = res.constants.value("chi"), res.constants.stderr("chi")
    half = np.hypot(0.05, se)
    assert f"± {half:.2g}" in r.caption
    bands = [p for p in r.figure.axes[0].patches if "one run" in str(p.get_label())]
    assert len(bands) == 1
    y0, y1 = r.figure.axes[0].get_ylim()
    ext = bands[0].get_extents().transformed(r.figure.axes[0].transData.inverted())
    assert abs(ext.y0 - (chi - half)) < 1e-6 and abs(ext.y1 - (chi + half)) < 1e-6
    assert y0 <= chi - half and y1 >= chi + half  # the band is in view


def test_constants_table_notes_the_spread(report_results_copy):
    from washfit.report.tables import paper_comparison

    res = _with_spread(report_results_copy(), 0.05)
    rows, _ = paper_comparison(res.constants)
    chi = next(r for r in rows if r[0] == "chi")
    assert "run-to-run spread ± 0.05" in chi[-1]
    assert all("spread" not in r[-1] for r in rows if r[0] != "chi")


def _spreads(out, **values):
    # `out`: a copy of report_results
    c = json.loads((out / "constants.json").read_text())
    for name, v in values.items():
        c[name]["spread"] = {"value": v, "stderr": None, "unit": c[name].get("unit", "1")}
    (out / "constants.json").write_text(json.dumps(c))
    return load_results(out)


def test_spreads_estimated_at_zero_say_the_errors_are_the_means(report_results_copy):
    # A sand-free campaign (the example): every spread estimated and 0. Its χ ± 0.0000092 must
    # not be read as the paper's ± 0.05, which is a run-to-run scatter.
    lines = key_results(_spreads(report_results_copy("a"), B0=0.0, chi=0.0, mu=0.0))
    note = [ln for ln in lines if ln.startswith("No run-to-run spread")]
    assert len(note) == 1 and "(τ = 0 for B₀, χ, μ)" in note[0] and "standard error" in note[0]
    assert not any(ln.startswith("x ± s") for ln in lines)
    # one spread above 0: the x ± s explanation instead, and no claim that none was found
    lines = key_results(_spreads(report_results_copy("b"), B0=0.0, chi=0.05))
    assert any(ln.startswith("x ± s") for ln in lines)
    assert not any(ln.startswith("No run-to-run spread") for ln in lines)
