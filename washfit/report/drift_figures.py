"""The drift test's figure: each free run's measured drift per lap against the model's -arg R / k.

washfit's test, not the paper's (docs/physics.md, "The one-passage factor R"): drawn like the
paper's Fig. 10 (bottom), measured against predicted with error bars both ways, the campaign's
chi-square (stability.json's ``drift_test``, :mod:`washfit.free.drift`) in the caption.
"""

from __future__ import annotations

import numpy as np

from washfit.core.docs import fill_doc
from washfit.report.load import as_results
from washfit.report.style import FigureResult, close_to, drawing, errorbar, groups_of, missing

__all__ = ["drift_test_of", "plot_drift"]

KEY, TITLE = "drift", "Drift per lap — measured against predicted (washfit's test of arg R)"


def drift_test_of(res):
    """stability.json's ``drift_test``, or the same computed from runs.csv and constants.json.

    Parameters
    ----------
    res : washfit.report.load.Results
        A loaded results folder. [-]

    Returns
    -------
    dict or None
        :func:`washfit.free.drift.drift_test`'s dict; None without free runs or constants.
    """
    st = res.stability
    if st is not None and isinstance(st.extra.get("drift_test"), dict):
        return st.extra["drift_test"]
    if res.runs is None or res.constants is None or "drift" not in res.runs:
        return None
    from washfit.free.drift import drift_test

    return drift_test(res.runs, res.constants)


@fill_doc
def plot_drift(results):
    """Measured drift per lap of the free runs against the predicted -arg R / k.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    res = as_results(results)
    test = drift_test_of(res)
    if test is None or not test.get("runs"):
        why = (test or {}).get("reason") or "no free run with a measured drift, or no constants"
        return missing(KEY, TITLE, why)
    rows = test["runs"]

    def col(name):
        return np.array([np.nan if r.get(name) is None else float(r[name]) for r in rows])

    d, de = 1e3 * col("drift"), 1e3 * col("drift_stderr")
    p, pe = 1e3 * col("drift_predicted"), 1e3 * col("drift_predicted_stderr")
    m = col("plow_mass")
    with drawing((5.6, 6.6)) as fig:
        ax, axr = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
        masses = groups_of(m, 8) or [None]
        for i, mm in enumerate(masses):
            sel = close_to(m, mm, 1e-2) if mm is not None else np.ones(m.size, bool)
            lab = f"m = {mm:.3g} kg" if mm is not None else "free runs"
            errorbar(ax, p[sel], d[sel], de[sel], i, lab, xerr=pe[sel])
            # residuals with both errors combined: the error bars the agreement is judged on
            errorbar(axr, p[sel], d[sel] - p[sel], np.hypot(de[sel], pe[sel]), i, None)
        hi = 1.1 * float(np.nanmax(np.abs(np.concatenate([d + de, p + pe, [1e-3]]))))
        lo = min(0.0, 1.1 * float(np.nanmin(np.concatenate([d - de, p - pe]))))
        ax.plot([lo, hi], [lo, hi], "k-", lw=1, label="measured = predicted")
        ax.axhline(0.0, color="0.6", lw=0.8, ls=":")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.set_ylabel("measured drift [mm per lap]")
        ax.legend(loc="upper left", framealpha=0.85)
        axr.axhline(0.0, color="k", lw=1)
        axr.set_xlabel("predicted drift −arg R / k [mm per lap]")
        axr.set_ylabel("measured − predicted [mm]")
    return FigureResult(KEY, TITLE, fig, _caption(test, len(rows)))


def _caption(test, n):
    stat = ""
    if test.get("chi2") is not None:
        stat = (
            f" Agreement: χ² = {test['chi2']:.3g} on {test['dof']} degrees of freedom "
            f"(p = {test['p']:.2g}; sum of z² = {test['chi2_diagonal']:.3g}), the predictions' "
            f"errors correlated through the shared constants. Test {test['status']} "
            f"(fails below p = {test['p_fail']:g}): {test.get('meaning', '')}."
        )
    return (
        f"Drift of the analysed mode per lap, positive along the plow's travel, of {n} free "
        f"run{'s' if n != 1 else ''} (runs.csv's drift: the phase advance of its complex amplitude "
        "over the linear window, −φ/k) against the model's −arg R/k at the run's v, m and k from "
        "the fitted constants (R the complex one-passage factor whose modulus gives the paper's "
        "σ; washfit's test, the paper tests |R| only). Error bars: measured (vertical) and "
        "propagated from the constants' covariance (horizontal); below, measured minus predicted "
        "with both errors combined. Line: measured = predicted; dotted: no drift." + stat
    )
