"""The figures of ``washfit compare``: the outputs' constants, v_c(m), σ(λ), overlaid.

Each output keeps its colour and marker (the i-th input: ``COLORS[i]``, ``MARKERS[i]``) in every
figure. Drawn with the report's style (:mod:`washfit.report.style`); σ(λ) and its band come from
:func:`washfit.report.figures.sigma_curve` / ``sigma_band`` (washfit.model.stability), never
re-implemented. Nothing is refitted: the numbers are compare.json's and the outputs' saved files.
"""

from __future__ import annotations

import numpy as np

from washfit.report.figures import _plain_log_ticks, sigma_band, sigma_curve
from washfit.report.style import (
    COLORS,
    TALL,
    FigureResult,
    drawing,
    errorbar,
    legend_below,
    missing,
)

__all__ = ["campaign_figures", "plot_constants", "plot_sigma", "plot_v_c", "profile_figures"]

_SYMBOL = {"B0": "B₀", "C0": "C₀", "v0": "v₀", "chi": "χ", "mu": "μ", "rho": "ρ", "P": "P"}


def plot_constants(cmp):
    """Each constant of each output relative to the first output's, with 1σ bars.

    Parameters
    ----------
    cmp : dict
        compare.json's content of campaigns (:func:`washfit.report.compare.compare_campaigns`).

    Returns
    -------
    FigureResult
    """
    key, title = "cmp_constants", "The constants, relative to the first output's"
    rows = [r for r in cmp["constants"] if r["values"][0]["value"] and r["values"][0]["value"] != 0]
    if not rows:
        return missing(
            key, title, f"the first output ({cmp['inputs'][0]['label']}) has no constant"
        )
    n = len(cmp["inputs"])
    with drawing() as fig:
        ax = fig.add_subplot()
        y = np.arange(len(rows))[::-1].astype(float)
        for i, inp in enumerate(cmp["inputs"]):
            ref = np.array([r["values"][0]["value"] for r in rows])
            v = np.array([_f(r["values"][i]["value"]) for r in rows]) / ref
            e = np.array([_f(r["values"][i]["stderr"]) for r in rows]) / np.abs(ref)
            off = (i - (n - 1) / 2) * 0.8 / max(n, 2)
            errorbar(ax, v, y + off, None, i, inp["label"], xerr=e)
        ax.axvline(1.0, color="0.5", lw=0.8, zorder=0)
        ax.set_yticks(y, [f"{_SYMBOL.get(r['name'], r['name'])} [{r['unit']}]" for r in rows])
        ax.set_xlabel(f"value / {cmp['inputs'][0]['label']}'s value [1]")
        ax.grid(axis="y", visible=False)
        legend_below(fig, ax)
    caption = (
        "Each constant with its 1σ standard error (the error of the sand's mean, the run-to-run "
        "random effect in it where the laws pooled one), divided by the first output's value; "
        "the tests of the differences are in the table."
    )
    return FigureResult(key, title, fig, caption)


def _f(x):
    return np.nan if x is None else float(x)


def plot_v_c(cmp, stabilities):
    """v_c against m of every output, predicted (lines, 1σ band) and measured (points).

    Parameters
    ----------
    cmp : dict
        compare.json's content of campaigns.
    stabilities : list of dict or None
        Each output's stability.json (None where absent).

    Returns
    -------
    FigureResult
    """
    key, title = "cmp_v_c", "Critical velocity v_c against plow mass m, overlaid"
    xs, ys = [], []
    with drawing() as fig:
        ax = fig.add_subplot()
        for i, (inp, st) in enumerate(zip(cmp["inputs"], stabilities)):
            entries = [e for e in (st or {}).get("critical_velocity") or [] if isinstance(e, dict)]
            m = np.array([_f(e.get("plow_mass")) for e in entries])
            vc = np.array([_f(e.get("v_c")) for e in entries])
            ve = np.array([_f(e.get("v_c_stderr")) for e in entries])
            ok = np.isfinite(m) & np.isfinite(vc) & (m > 0) & (vc > 0)
            color = COLORS[i % len(COLORS)]
            if ok.any():
                o = np.argsort(m[ok])
                mm, vv, ee = m[ok][o], vc[ok][o], ve[ok][o]
                ax.plot(mm, vv, color=color, lw=1.2, label=f"{inp['label']}, predicted")
                band = np.isfinite(ee)
                ax.fill_between(
                    mm[band], (vv - ee)[band], (vv + ee)[band], color=color, alpha=0.18, lw=0
                )
                xs.append(mm)
                ys.append(vv)
            meas = [
                e
                for e in (st or {}).get("measured_critical_velocity") or []
                if isinstance(e, dict) and _f(e.get("v_c")) > 0
            ]
            if meas:
                mx = np.array([_f(e.get("plow_mass")) for e in meas])
                my = np.array([_f(e.get("v_c")) for e in meas])
                lo = np.array([_f(e.get("v_c_low")) for e in meas])
                hi = np.array([_f(e.get("v_c_high")) for e in meas])
                err = np.vstack([np.nan_to_num(my - lo), np.nan_to_num(hi - my)])
                ax.errorbar(
                    mx,
                    my,
                    yerr=err,
                    fmt="o",
                    color=color,
                    mfc="white",
                    linestyle="none",
                    label=f"{inp['label']}, measured (ladder)",
                )
                xs.append(mx)
                ys.append(my)
        if not xs:
            return missing(key, title, "no output has a finite v_c in stability.json")
        ax.set_xscale("log")
        ax.set_yscale("log")
        x, y = np.concatenate(xs), np.concatenate(ys)
        fin = np.isfinite(x) & np.isfinite(y)
        _plain_log_ticks(ax, x[fin], y[fin])
        ax.set_xlabel("plow mass m [kg]")
        ax.set_ylabel("critical velocity v_c [m s-1]")
        legend_below(fig, ax, ncol=2)
    caption = (
        "Predicted v_c(m) of each output from its constants (stability.json) with its 1σ band, "
        "and v_c measured on its free-run ladders (open circles, their bracketing interval) "
        "where it has them."
    )
    return FigureResult(key, title, fig, caption)


def plot_sigma(cmp, results, velocities=None, plow_mass=None):
    """σ against λ of every output at common velocities and plow mass, with 1σ bands.

    Parameters
    ----------
    cmp : dict
        compare.json's content of campaigns.
    results : list of washfit.report.Results
        Each output, loaded (its constants give the curve).
    velocities : sequence of float, optional
        Velocities, one panel each (default 0.8 and 1.2). [m s-1]
    plow_mass : float, optional
        Plow mass of the curves (default μ of the first output times ⟨M⟩ = 0.3 kg, else 0.25).
        [kg]

    Returns
    -------
    FigureResult
    """
    key, title = "cmp_sigma", "Growth rate σ against wavelength λ, overlaid"
    velocities = list(velocities or (0.8, 1.2))
    if plow_mass is None:
        mu = results[0].constants.value("mu") if results[0].constants is not None else None
        plow_mass = 0.3 * mu if mu else 0.25
    lam = np.linspace(0.03, 0.9, 300)
    k = 2 * np.pi / lam
    curves, why = {}, []
    for i, (inp, res) in enumerate(zip(cmp["inputs"], results)):
        for v in velocities:
            if res.constants is None:
                why.append(f"{inp['label']}: no constants")
                break
            s, reason = sigma_curve(res.constants, k, plow_mass, v)
            if s is None:
                why.append(f"{inp['label']}: {reason}")
                break
            curves[i, v] = (s, sigma_band(res.constants, k, plow_mass, v))
    if not curves:
        return missing(key, title, "; ".join(why) or "no σ curve")
    with drawing(TALL) as fig:
        axes = fig.subplots(len(velocities), 1, sharex=True, squeeze=False)[:, 0]
        for ax, v in zip(axes, velocities):
            for i, inp in enumerate(cmp["inputs"]):
                if (i, v) not in curves:
                    continue
                s, band = curves[i, v]
                color = COLORS[i % len(COLORS)]
                ax.plot(lam, s, color=color, lw=1.2, label=inp["label"])
                if band is not None:
                    ax.fill_between(lam, s - band, s + band, color=color, alpha=0.18, lw=0)
            ax.axhline(0, color="0.4", lw=0.7)
            ax.set_ylim(*_sigma_ylim([c[0] for (_, vv), c in curves.items() if vv == v]))
            ax.set_ylabel("σ per passage [1]")
            ax.set_title(f"v = {v:.3g} m s-1, m = {plow_mass:.3g} kg", fontsize=9.5)
        axes[-1].set_xlabel("wavelength λ [m]")
        legend_below(fig, axes)
    caption = (
        "σ(λ) predicted by washfit.model.stability from each output's constants, with the 1σ band "
        "of their covariance, at the same velocities and plow mass for every output."
        + (" Left out: " + "; ".join(why) + "." if why else "")
    )
    return FigureResult(key, title, fig, caption)


def _sigma_ylim(curves):
    # The curves from their top to the long-wave side in full; their steep fall at short λ
    # (left of each maximum) is cut, as the comparison is at the top, where σ changes sign.
    top, low = 0.0, 0.0
    for c in curves:
        c = np.asarray(c, float)
        if not np.any(np.isfinite(c)):
            continue
        i = int(np.nanargmax(c))
        top, low = max(top, float(np.nanmax(c))), min(low, float(np.nanmin(c[i:])))
    pad = 0.08 * max(top - low, 1e-3)
    return low - pad, top + pad


def campaign_figures(cmp, results, stabilities):
    """The figures of a comparison of campaigns, in page order.

    Parameters
    ----------
    cmp : dict
        compare.json's content.
    results : list of washfit.report.Results
        The outputs, loaded.
    stabilities : list of dict or None
        Their stability.json.

    Returns
    -------
    list of FigureResult
    """
    return [plot_constants(cmp), plot_v_c(cmp, stabilities), plot_sigma(cmp, results)]


def _profile_axes(cmp, key, title, quantity, ylabel, caption):
    prof = cmp["profiles"]
    with drawing() as fig:
        ax = fig.add_subplot()
        masses = sorted({r["plow_mass"] for r in prof["conditions"]})
        for i, g in enumerate(prof["groups"]):
            for j, m in enumerate(masses):
                at = [r for r in prof["conditions"] if r["plow_mass"] == m and g in r["groups"]]
                if not at:
                    continue
                v = np.array([r["velocity"] for r in at])
                y = np.array([_f(r["groups"][g][quantity]) for r in at])
                e = (
                    np.array([_f(r["groups"][g]["sigma_stderr"]) for r in at])
                    if quantity == "sigma"
                    else None
                )
                lab = f"{prof['by'] or 'output'} {g}" + (
                    f", m = {m:.3g} kg" if len(masses) > 1 else ""
                )
                errorbar(ax, v, y, e, i, lab, filled=j == 0)
        ax.set_xlabel("velocity v [m s-1]")
        ax.set_ylabel(ylabel)
        legend_below(fig, ax)
    return FigureResult(key, title, fig, caption)


def profile_figures(cmp):
    """The figures of a comparison of profile series: growth and wavelength against velocity.

    Parameters
    ----------
    cmp : dict
        compare.json's content of profiles.

    Returns
    -------
    list of FigureResult
    """
    by = cmp["profiles"]["by"] or "output"
    return [
        _profile_axes(
            cmp,
            "cmp_growth",
            f"Growth rate σ against velocity, per {by}",
            "sigma",
            "σ per lap [1]",
            "The series' growth rate of the dominant mode (series.csv's sigma_mode, ±1σ) at each "
            f"condition shared by two {by}s; several series at one condition are pooled.",
        ),
        _profile_axes(
            cmp,
            "cmp_wavelength",
            f"Wavelength λ against velocity, per {by}",
            "wavelength",
            "λ of the last scan [m]",
            "The wavelength L/j of the dominant mode in each series' last scan (its mean over "
            "the series at one condition).",
        ),
    ]
