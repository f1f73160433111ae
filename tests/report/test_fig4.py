"""Fig. 4b, c (issue 16 item 6): on the paper's ±0.05 scale of χ the runs' error bars (~1e-4)
are hidden by the markers, so each panel has an inset zoomed on the runs with their error bars;
the paper's band stays in view."""

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection

from washfit.report import figures
from washfit.report.load import load_results


def _bars(ax):
    # Each error bar of `ax` as (centre, half length), in the axes' data units.
    segs = [s for c in ax.collections if isinstance(c, LineCollection) for s in c.get_segments()]
    return np.array([((s[0, 1] + s[1, 1]) / 2, abs(s[1, 1] - s[0, 1]) / 2) for s in segs])


def _small_bars(out):
    # The fixture's imposed_flat runs (`out`: a copy of report_results) with the example
    # campaign's precision: χ within ~2e-4 of 0.9, error bars 4e-5 to 1.2e-4.
    runs = pd.read_csv(out / "runs.csv")
    sel = runs["scene"] == "imposed_flat"
    rng = np.random.default_rng(4)
    err = rng.uniform(4e-5, 1.2e-4, sel.sum())
    runs.loc[sel, "chi_stderr"] = err
    runs.loc[sel, "chi"] = 0.9 + err * rng.standard_normal(sel.sum())
    runs.to_csv(out / "runs.csv", index=False)
    return load_results(out)


def test_fig4_insets_show_every_runs_error_bar_and_hide_no_run(report_results_copy):
    res = _small_bars(report_results_copy())
    runs = res.runs[
        (res.runs["scene"] == "imposed_flat")
        & (res.runs["status"] != "failed")
        & np.isfinite(res.runs["chi"])
    ]
    chi, err = runs["chi"].to_numpy(float), runs["chi_stderr"].to_numpy(float)
    ref = res.constants.value("chi")
    r = figures.plot_chi(res)
    assert "The insets zoom on the runs" in r.caption
    reach = np.max(np.abs(chi - ref) + err)
    for ax in r.figure.axes:
        y0, y1 = ax.get_ylim()
        assert y0 <= 0.85 and y1 >= 0.95  # the paper's 0.9 ± 0.05 in view
        assert np.median(err) < 0.01 * (y1 - y0)  # the case the inset is for
        (ins,) = ax.child_axes
        scale = 1.15 * reach / ins.get_ylim()[1]  # the inset shows (χ − ref) / scale
        got = _bars(ins)
        # One bar per run, at its χ, as long as its error (unit of the inset's scale).
        np.testing.assert_allclose(
            np.sort(got[:, 0] * scale + ref), np.sort(chi), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(np.sort(got[:, 1] * scale), np.sort(err), rtol=1e-9)
        assert abs(ins.get_ylim()[0]) * scale >= reach  # every bar inside the zoom
        # The inset covers no run of the main panel: all runs lie in the other half.
        box = ins.get_position(original=True)  # figure fraction; the parent's box for comparison
        parent = ax.get_position(original=True)
        frac = (box.y0 - parent.y0) / parent.height, (box.y1 - parent.y0) / parent.height
        run_frac = (chi - y0) / (y1 - y0)
        assert np.all((run_frac < frac[0]) | (run_frac > frac[1]))


def test_no_inset_where_the_error_bars_show_on_the_paper_scale(report_results):
    res = load_results(report_results)  # error bars 0.02
    r = figures.plot_chi(res)
    assert all(not ax.child_axes for ax in r.figure.axes)
    assert "inset" not in r.caption and "hidden" not in r.caption
