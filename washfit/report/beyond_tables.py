"""The report's tables beyond the paper: the drift test, and saturation and coarsening per run.

Both are washfit's (docs/physics.md, "The one-passage factor R"; :mod:`washfit.free.saturation`):
the drift per lap measured against -arg R / k with the campaign's chi-square, and, past each free
run's linear window, its saturation amplitude and the change of its wavelength per lap, by
velocity and plow mass.
"""

from __future__ import annotations

import math

from washfit.report.drift_figures import drift_test_of
from washfit.report.load import to_float
from washfit.report.style import format_value

__all__ = ["beyond_tables", "saturation_rows"]


def _pm(v, e, scale=1.0):
    v, e = to_float(v), to_float(e)
    if not math.isfinite(v):
        return ""
    return format_value(v * scale, e * scale if math.isfinite(e) else float("nan"))


def _s(x, digits=4):
    x = to_float(x)
    return "" if not math.isfinite(x) else f"{x:.{digits}g}"


def _drift(res):
    test = drift_test_of(res)
    if test is None:
        return [], []
    from washfit.report.tables import Table  # the report's table record

    lines = []
    if test.get("chi2") is None:
        lines.append(f"Drift test undetermined: {test.get('reason', '')}.")
        return lines, []
    lines.append(
        f"Drift test (washfit's, beyond the paper's |R|): {test['status']}. {test['meaning']}. "
        "The prediction −arg R/k comes from the fitted constants at each run's v, m and k; the "
        "p of Σz² holds its errors' correlation through the shared constants."
    )
    rows = [
        [
            str(r.get("run_id", "")),
            _s(r.get("velocity")),
            _s(r.get("plow_mass")),
            _s(r.get("wavenumber")),
            _pm(r.get("drift"), r.get("drift_stderr"), 1e3),
            _pm(r.get("drift_predicted"), r.get("drift_predicted_stderr"), 1e3),
            _s(r.get("z"), 3),
        ]
        for r in test["runs"]
    ]
    cls = ["fail" if abs(to_float(r.get("z"))) > 3 else "" for r in test["runs"]]
    table = Table(
        "Drift per lap: measured against predicted",
        ["run_id", "v [m s-1]", "m [kg]", "k [m-1]", "drift [mm]", "predicted [mm]", "z"],
        rows,
        row_class=cls,
        note="Positive along the plow's travel. Highlighted: |z| > 3.",
    )
    return lines, [table]


def saturation_rows(runs):
    """The free runs' saturation and coarsening, sorted by plow mass and velocity.

    Parameters
    ----------
    runs : pandas.DataFrame or None
        runs.csv. [-]

    Returns
    -------
    list of dict
        One per free run with a coarsening rate or a saturation fit: runs.csv's run_id, scene,
        velocity [m s-1], plow_mass [kg], saturated, saturation_amplitude (+ _stderr) [m],
        saturation_lap (+ _stderr) [1], saturation_delta_aic [1], coarsening_rate (+ _stderr)
        [m per lap].
    """
    keys = (
        "run_id",
        "scene",
        "velocity",
        "plow_mass",
        "saturated",
        "saturation_amplitude",
        "saturation_amplitude_stderr",
        "saturation_lap",
        "saturation_lap_stderr",
        "saturation_delta_aic",
        "coarsening_rate",
        "coarsening_rate_stderr",
    )
    if runs is None or "coarsening_rate" not in runs or "scene" not in runs:
        return []
    r = runs[runs["scene"].isin(["free_growth", "free_flat"])]
    out = [{k: row.get(k) for k in keys} for row in r.to_dict(orient="records")]
    out = [
        e
        for e in out
        if math.isfinite(to_float(e["coarsening_rate"]))
        or math.isfinite(to_float(e["saturation_delta_aic"]))
    ]
    return sorted(out, key=lambda e: (to_float(e["plow_mass"]), to_float(e["velocity"])))


def _saturation(res):
    from washfit.report.tables import Table

    rows = saturation_rows(res.runs)
    if not rows:
        return [], []
    kept = sum(str(e["saturated"]) == "True" for e in rows)
    lines = [
        (
            f"Past the linear window ({len(rows)} free runs): {kept} saturate by the stated "
            "criterion (a Richards curve beats one exponential on ln |Z| by ΔAIC ≥ 10); the "
            "coarsening rate is the change per lap of the pattern's centroid wavelength after "
            "the window. In a bed that has not saturated the centroid moves too, as modes of "
            "different σ grow or decay at different rates (mode selection, linear, not "
            "coarsening). The rate's error is the reading's (the two telemeters' disagreement "
            "on the same beds, or the series' second differences), a lower bound: on simulated "
            "coarsening beds it covers the truth less often than 1σ should; it does not hold the "
            "spread of rates between runs, nor a new pattern taking over (flag pattern_jumps, "
            "then the residuals' error). Both are washfit's empirical description; the paper "
            "leaves them open."
        )
    ]
    table = Table(
        "Saturation and coarsening per free run",
        [
            "run_id",
            "v [m s-1]",
            "m [kg]",
            "saturates",
            "A_s [mm]",
            "lap at 0.9 A_s",
            "ΔAIC",
            "dλ/dlap [mm]",
        ],
        [
            [
                str(e["run_id"]),
                _s(e["velocity"]),
                _s(e["plow_mass"]),
                "yes" if str(e["saturated"]) == "True" else "no",
                _pm(e["saturation_amplitude"], e["saturation_amplitude_stderr"], 1e3),
                _pm(e["saturation_lap"], e["saturation_lap_stderr"]),
                _s(e["saturation_delta_aic"], 3),
                _pm(e["coarsening_rate"], e["coarsening_rate_stderr"], 1e3),
            ]
            for e in rows
        ],
        note="Errors from the fits' residuals; the laps of an evolving bed are correlated, so "
        "they are a guide, not calibrated.",
    )
    return lines, [table]


def beyond_tables(res):
    """Lines and tables of the drift test and of saturation and coarsening.

    Parameters
    ----------
    res : washfit.report.load.Results
        A loaded results folder. [-]

    Returns
    -------
    lines : list of str
    tables : list of washfit.report.tables.Table
    """
    l1, t1 = _drift(res)
    l2, t2 = _saturation(res)
    return l1 + l2, t1 + t2
