"""The report's drift figure: measured against predicted drift per lap, the chi-square caption."""

import numpy as np
import pandas as pd

from washfit.model.drift import drift_per_lap
from washfit.report import figures
from washfit.report.drift_figures import plot_drift


def _with_drift(folder, scale, seed=0):
    """Give the fixture's free runs a measured drift: `scale` times the model's (at the fixture's
    constants, rho = P / (mu g chi)) plus noise of its stderr."""
    runs = pd.read_csv(folder / "runs.csv")
    free = runs["scene"].isin(["free_growth", "free_flat"])
    k = np.where(runs["scene"] == "free_flat", runs["k_dominant"], runs["wavenumber"])
    runs.loc[free, "wavenumber"] = k[free]
    P = 0.56 * 9.81 * 180.0 * 0.9 * 1.004
    c = dict(B0=565.0, C0=0.0884, v0=0.104, chi=0.902, mu=0.559, rho=P / (0.559 * 9.81 * 0.902))
    d = drift_per_lap(k[free], runs.loc[free, "plow_mass"], runs.loc[free, "velocity"], **c)
    se = 1e-4
    rng = np.random.default_rng(seed)
    runs.loc[free, "drift"] = scale * d + se * rng.standard_normal(int(free.sum()))
    runs.loc[free, "drift_stderr"] = se
    runs.to_csv(folder / "runs.csv", index=False)


def test_drift_figure_passes_the_model_and_fails_no_drift(report_results_copy, tmp_path):
    good = report_results_copy("good")
    _with_drift(good, 1.0)
    r = plot_drift(good)
    assert r.figure is not None, r.reason
    assert "Test passed" in r.caption and "χ² =" in r.caption
    r.figure.savefig(tmp_path / "drift.png")
    assert (tmp_path / "drift.png").stat().st_size > 10_000
    assert "drift" in [f.key for f in figures.all_figures(good)]
    bad = report_results_copy("bad")
    _with_drift(bad, 0.0)
    rb = plot_drift(bad)
    assert "Test failed" in rb.caption and "disagree" in rb.caption


def test_drift_figure_left_out_with_its_reason(report_results):
    r = plot_drift(report_results)
    assert r.figure is None and "drift" in r.reason


def test_saturation_figure_and_tables(report_results_copy, tmp_path):
    from washfit.report.drift_figures import plot_saturation
    from washfit.report.load import as_results
    from washfit.report.tables import build_sections

    out = report_results_copy("sat")
    _with_drift(out, 1.0)
    runs = pd.read_csv(out / "runs.csv")
    free = runs["scene"].isin(["free_growth", "free_flat"])
    v = runs["velocity"]
    runs.loc[free, "saturated"] = np.where(v[free] > 0.9, "True", "False")
    runs.loc[free, "saturation_amplitude"] = np.where(v[free] > 0.9, 3e-3, np.nan)
    runs.loc[free, "saturation_amplitude_stderr"] = 1e-4
    runs.loc[free, "saturation_delta_aic"] = np.where(v[free] > 0.9, 40.0, 1.0)
    runs.loc[free, "coarsening_rate"] = 1e-3 * (v[free] - 0.8)
    runs.loc[free, "coarsening_rate_stderr"] = 2e-4
    runs.to_csv(out / "runs.csv", index=False)
    r = plot_saturation(out)
    assert r.figure is not None, r.reason
    n_sat = int((free & (v > 0.9)).sum())
    assert f"the {n_sat} of {int(free.sum())} free runs" in r.caption
    r.figure.savefig(tmp_path / "sat.png")
    sec = build_sections(as_results(out))["stability"]
    titles = [t.title for t in sec.tables]
    assert "Drift per lap: measured against predicted" in titles
    tab = sec.tables[titles.index("Saturation and coarsening per free run")]
    assert len(tab.rows) == int(free.sum())
    assert sum(row[3] == "yes" for row in tab.rows) == n_sat
    assert any("Drift test" in line and "passed" in line for line in sec.lines)
