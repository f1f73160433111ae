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
