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

__all__ = ["drift_test_of", "plot_drift", "plot_saturation"]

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
    if st is not None and isinstance(getattr(st, "drift_test", None), dict):
        return st.drift_test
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
        eff = test.get("effective_dof")
        full = test.get("chi2_full")
        stat = (
            f" Agreement: χ² = Σz² = {test['chi2']:.3g} over {test['dof']} runs"
            + (f", worth {eff:.3g} independent ones" if eff is not None else "")
            + f" (the predictions' errors share the constants), p = {test['p']:.2g}. Test "
            f"{test['status']} (fails below p = {test['p_fail']:g}): the drifts "
            + ("disagree with" if test["status"] == "failed" else "agree with")
            + " the model's within their errors."
            + (
                f" With the full covariance, r^T C^-1 r = {full:.3g} (p = {test['p_full']:.2g}; "
                "reported only: it also rejects the first-order −arg R/k when the measurements "
                "are far more precise than the constants)."
                if full is not None
                else ""
            )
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


SAT_KEY, SAT_TITLE = (
    "saturation",
    "Saturation and coarsening past the linear window, against v and m (washfit's description)",
)


@fill_doc
def plot_saturation(results):
    """The free runs' saturation amplitude and coarsening rate against velocity, by plow mass.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    from washfit.report.beyond_tables import saturation_rows

    res = as_results(results)
    rows = saturation_rows(res.runs)
    if not rows:
        return missing(SAT_KEY, SAT_TITLE, "no free run with a saturation or coarsening fit")

    def col(name):
        return np.array([np.nan if r.get(name) is None else float(r[name]) for r in rows])

    v, m = col("velocity"), col("plow_mass")
    kept = np.array([str(r["saturated"]) == "True" for r in rows])
    A, Ae = 1e3 * col("saturation_amplitude"), 1e3 * col("saturation_amplitude_stderr")
    c, ce = 1e3 * col("coarsening_rate"), 1e3 * col("coarsening_rate_stderr")
    with drawing((5.6, 6.4)) as fig:
        ax, axc = fig.subplots(2, 1, sharex=True)
        masses = groups_of(m, 8) or [None]
        for i, mm in enumerate(masses):
            sel = close_to(m, mm, 1e-2) if mm is not None else np.ones(m.size, bool)
            lab = f"m = {mm:.3g} kg" if mm is not None else "free runs"
            if np.any(sel & kept):
                errorbar(ax, v[sel & kept], A[sel & kept], Ae[sel & kept], i, lab)
            errorbar(axc, v[sel], c[sel], ce[sel], i, lab)
        ax.set_ylabel("saturation amplitude A_s [mm]")
        if kept.any():
            ax.legend(loc="best", framealpha=0.85)
        else:
            ax.text(
                0.5, 0.5, "no run saturates by the criterion", ha="center", transform=ax.transAxes
            )
        axc.axhline(0.0, color="k", lw=1)
        axc.set_xlabel("velocity v [m s-1]")
        axc.set_ylabel("coarsening dλ/dlap [mm per lap]")
        axc.legend(loc="best", framealpha=0.85)
    caption = (
        f"Top: the saturation amplitude of the {int(kept.sum())} of {len(rows)} free runs whose "
        "analysed mode levels off by the stated criterion (a Richards curve beats one exponential "
        "on ln |Z| from the linear window's start by ΔAIC ≥ 10). Bottom: the change per lap of the "
        "pattern's centroid wavelength after the linear window (> 0: coarsening). Error bars: "
        "the saturation's from its fit's residuals (a guide: the laps of an evolving bed are "
        "correlated), the coarsening's the reading's (both telemeters on the same beds; a lower "
        "bound, short of 1σ on simulated coarsening beds). "
        "washfit's empirical description; the paper leaves saturation and coarsening open."
    )
    return FigureResult(SAT_KEY, SAT_TITLE, fig, caption)
