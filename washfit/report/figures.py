"""The paper's figures (4 to 9), redrawn from a campaign's own results.

One function per figure. Each takes a results folder (or the :class:`~washfit.report.load.Results`
already loaded) and returns a :class:`FigureResult`: the matplotlib ``Figure`` and its caption, or
``figure=None`` and a one-line ``reason`` when the campaign lacks the data. Nothing is recomputed
from raw files: curves come from the saved fits (``groups.csv``, ``constants.json``) and the
model's closed forms; the growth-rate curves come from :mod:`washfit.model.stability`.

Figures are plain :class:`matplotlib.figure.Figure` objects (no pyplot state, Agg canvas), so they
can be saved with ``result.figure.savefig("fig.png")`` from a script or a notebook::

    from washfit.report import figures
    r = figures.plot_omega_c("out/")
    if r.figure is not None:
        r.figure.savefig("omega_c.png")
    else:
        print(r.reason)
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.glossary import label, symbol
from washfit.free import growth
from washfit.model import stability
from washfit.model.models import G_law, H_model
from washfit.records.results_xarray import run_index
from washfit.records.schema import scenes_yielding
from washfit.report.drift_figures import plot_drift, plot_saturation
from washfit.report.load import (
    as_results,
    constant_spread,
    constant_stderr,
    constant_value,
    to_float,
)
from washfit.report.style import (
    COLORS,
    FIGSIZE,
    MARKERS,
    TALL,
    FigureResult,
    close_to,
    column,
    drawing,
    errorbar,
    format_value,
    groups_of,
    legend_below,
    missing,
)

__all__ = [
    "FIGSIZE",
    "FigureResult",
    "all_figures",
    "figure_builders",
    "plot_G",
    "plot_H",
    "plot_H_group",
    "plot_b_c",
    "plot_chi",
    "plot_critical_velocity",
    "plot_drift",
    "plot_k_comparison",
    "plot_omega_c",
    "plot_saturation",
    "plot_sigma",
]

#: At most this many (<M>, v) groups get their own Fig. 5a panel in a report.
MAX_GROUPS = 12


#: What each result file holds, for the line that says why a figure is left out.
_HOLDS = {
    "runs": "per-run results",
    "groups": "per-group fits",
    "gcheck": "G check",
    "constants": "constants",
    "stability": "stability predictions",
}


def _absent(res, attr, why=None):
    """'no per-group fits (groups.csv not found ...)': result `attr` is missing, and why."""
    return f"no {_HOLDS[attr]} ({why or res.why_missing(attr)})"


def _usable(runs, scenes):
    """Rows of `runs` of one of `scenes` (names, from the scene registry) that were not failed."""
    if runs is None or "scene" not in runs.columns:
        return None
    sel = runs["scene"].astype(str).isin(scenes)
    if "status" in runs.columns:
        sel &= runs["status"].astype(str) != "failed"
    return runs[sel]


def _unit(name):
    u = symbol(name).unit
    return "" if u == "1" else f" [{u}]"


def _errorbar_polar(ax_abs, ax_arg, omega, z, err, i, lab, arg=np.angle):
    """|z| on `ax_abs` and arg z on `ax_arg`; arg's error is err/|z| (circular errors)."""
    absz = np.abs(z)
    color = errorbar(ax_abs, omega, absz, err, i, lab)
    errorbar(ax_arg, omega, arg(z), err / np.maximum(absz, 1e-300), i, None)
    return color


def _plot_polar(ax_abs, ax_arg, omega, z, arg=np.angle, **kw):
    """A curve z(ω) as |z| on `ax_abs` and arg z on `ax_arg`."""
    ax_abs.plot(omega, np.abs(z), **kw)
    ax_arg.plot(omega, arg(z), **kw)


def _polar_axes(ax_abs, ax_arg, name, z, err, ticks, tick_labels, arg_lim, arg_ref):
    """Labels and limits of a transfer function `name` (``"H"``, ``"G"``) shown as |z|, arg z.

    |z| from 0 with room above the error bars; arg z with ticks at `ticks` π, a dotted line at
    `arg_ref`.
    """
    ax_arg.axhline(arg_ref, color="0.6", lw=0.8, ls=":")
    ax_abs.set_ylabel(f"$|{name}|${_unit(name)}")
    ax_arg.set_ylabel(f"arg ${name}$ [rad]")
    ax_arg.set_yticks(np.pi * np.array(ticks))
    ax_arg.set_yticklabels(tick_labels)
    ax_arg.set_ylim(*arg_lim)
    ax_arg.set_xlabel(label("omega"))
    ax_abs.set_ylim(0, 1.3 * float(np.nanmax(np.abs(z) + np.nan_to_num(err))))


# --------------------------------------------------------------------------- Fig. 4 b, c


@fill_doc
def plot_chi(results):
    """Fig. 4b, c: the imprint ratio χ against k and against v (``imposed_flat`` runs).

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = "fig4_chi", "Fig. 4b, c — imprint ratio χ against k and v"
    res = as_results(results)
    if res.runs is None:
        return missing(key, title, _absent(res, "runs"))
    rows = _usable(res.runs, scenes_yielding("chi"))
    chi = column(rows, "chi")
    if rows is None or not np.any(np.isfinite(chi)):
        return missing(key, title, "the campaign has no imposed_flat run with a measured χ")
    ok = np.isfinite(chi)
    chi, err = chi[ok], column(rows, "chi_stderr")[ok]
    k, v = column(rows, "wavenumber")[ok], column(rows, "velocity")[ok]
    chi_fit, chi_err = constant_value(res.constants, "chi"), constant_stderr(res.constants, "chi")
    spread = constant_spread(res.constants, "chi")
    # where one run is expected: its own sand (the spread) and the mean's error
    one_run = math.hypot(spread, chi_err or 0.0) if spread and chi_fit is not None else None
    zooms = []
    with drawing(TALL) as fig:
        axes = fig.subplots(2, 1, sharey=True)
        for ax, x, other, oname, panel in (
            (axes[0], k, v, "velocity", "b"),
            (axes[1], v, k, "k", "c"),
        ):
            levels = groups_of(other)
            if levels is None or len(levels) == 1:
                series = [(np.ones(len(x), bool), 0, f"{len(chi)} runs")]
            else:
                series = [
                    (
                        close_to(other, lev),
                        i,
                        f"{symbol(oname).tex} = {lev:.3g} {symbol(oname).unit}",
                    )
                    for i, lev in enumerate(levels)
                ]
            for sel, i, lab in series:
                errorbar(ax, x[sel], chi[sel], err[sel], i, lab)
            zooms.append((ax, x, series))
            if chi_fit is not None:
                ax.axhline(
                    chi_fit,
                    color="k",
                    lw=1.2,
                    label=f"campaign χ = {format_value(chi_fit, chi_err)}",
                )
                if chi_err:
                    ax.axhspan(chi_fit - chi_err, chi_fit + chi_err, color="k", alpha=0.08, lw=0)
                if one_run:
                    ax.axhspan(
                        chi_fit - one_run,
                        chi_fit + one_run,
                        color="tab:orange",
                        alpha=0.12,
                        lw=0,
                        label=f"one run: ± {one_run:.2g} (spread between runs)",
                    )
            ax.axhline(0.9, color="0.45", lw=1, ls="--", label="paper χ = 0.9")
            ax.set_xlabel(label("k") if panel == "b" else label("velocity"))
            ax.set_title(f"({panel})", loc="left")
        for ax in axes:
            ax.set_ylabel(label("chi") + r" $= h_n/y$")
        for ax in axes:  # the paper's 0.9 ± 0.05: the scale on which its χ is "constant"
            ax.axhspan(0.85, 0.95, color="0.45", alpha=0.10, lw=0, label="paper's ± 0.05")
        lo = np.nanmin(chi - np.nan_to_num(err))
        hi = np.nanmax(chi + np.nan_to_num(err))
        if one_run:
            lo, hi = min(lo, chi_fit - one_run), max(hi, chi_fit + one_run)
        lo, hi = min(lo, 0.85), max(hi, 0.95)
        axes[0].set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
        ref = chi_fit if chi_fit is not None else float(np.median(chi))
        zoomed = [_chi_zoom(ax, x, chi, err, series, ref, chi_err) for ax, x, series in zooms]
        for ax in axes:
            legend_below(fig, ax, ncol=3)
    fitted = " = " + format_value(chi_fit, chi_err) if chi_fit is not None else " (not determined)"
    caption = (
        f"Imprint ratio χ = h_n/y of {len(chi)} imposed_flat runs against the wavenumber k (b) and "
        f"the velocity v (c); error bars are 1σ. Solid line: the campaign's χ{fitted}; "
        "dashed and shaded: the paper's 0.9 ± 0.05. The paper finds χ independent of k and "
        f"v.{_bar_size(err, zoomed and all(zoomed))}"
        + (
            f" Shaded orange: where one run's χ is expected, ± {one_run:.2g} = √(spread² + "
            f"stderr²), with the sand's run-to-run spread {spread:.2g} (random effects, "
            f"REML)."
            if one_run
            else ""
        )
    )
    return FigureResult(key, title, fig, caption)


def _bar_size(err, zoomed=False):
    # On the paper's ±0.05 scale error bars of 1e-5 are smaller than the markers: say how small,
    # and where they are shown.
    e = err[np.isfinite(err)]
    if not e.size:
        return ""
    if zoomed:
        where = " The insets zoom on the runs: χ less the campaign's χ, with their error bars."
    elif np.median(e) < 1e-3:
        where = " Below about 10⁻³ they are hidden by the markers at this scale."
    else:
        where = ""
    return f" The runs' error bars: median {np.median(e):.2g}, largest {np.max(e):.2g}.{where}"


#: Unicode superscripts for the zoom's scale (no mathtext: it is slow to lay out).
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _chi_zoom(ax, x, chi, err, series, ref, ref_err):
    """An inset of `ax` zoomed on the runs: χ − `ref` with its error bars, when they are too small
    to see on the paper's scale. As wide as `ax` (each run above its point), in the half of the
    axes (top or bottom) with no run.

    Returns True when the inset is drawn.
    """
    e = np.nan_to_num(err)
    dev = chi - ref
    reach = float(np.max(np.abs(dev) + e)) if dev.size else 0.0
    y0, y1 = ax.get_ylim()
    if not reach > 0 or np.median(e) > 0.01 * (y1 - y0):
        return False  # nothing to zoom on, or the error bars show already
    frac = (chi - y0) / (y1 - y0)
    if not np.any(frac + e / (y1 - y0) > 0.55):
        box = [0.0, 0.58, 1.0, 0.38]
    elif not np.any(frac - e / (y1 - y0) < 0.45):
        box = [0.0, 0.04, 1.0, 0.38]
    else:
        return False  # runs in both halves: no room that hides none of them
    p = math.floor(math.log10(reach))
    scale = 10.0**p
    # The main axis' ticks beside the inset would read as the inset's values: keep the others.
    lo, hi = y0 + box[1] * (y1 - y0), y0 + (box[1] + box[3]) * (y1 - y0)
    ax.set_yticks([t for t in ax.get_yticks() if y0 <= t <= y1 and not lo <= t <= hi])
    ax.set_ylim(y0, y1)
    ins = ax.inset_axes(box)
    ins.patch.set_alpha(0.7)  # the paper's band shows through
    for sel, i, _ in series:
        color = COLORS[i % len(COLORS)]
        ins.errorbar(
            x[sel],
            dev[sel] / scale,
            yerr=e[sel] / scale,
            fmt=MARKERS[i % len(MARKERS)],
            color=color,
            mfc=color,
            ecolor=color,
            elinewidth=0.8,
            markersize=3,
            linestyle="none",
        )
    ins.axhline(0.0, color="k", lw=1.0)
    if ref_err:
        ins.axhspan(-ref_err / scale, ref_err / scale, color="k", alpha=0.08, lw=0)
    ins.set_xlim(ax.get_xlim())
    ins.set_ylim(-1.15 * reach / scale, 1.15 * reach / scale)
    # Across the whole axes (the runs stand above their points), its scale on the right.
    ins.tick_params(labelsize=7, labelbottom=False)
    ins.yaxis.tick_right()
    ins.yaxis.set_label_position("right")
    ins.set_ylabel(f"χ − {ref:.6g} [10{str(p).translate(_SUPERSCRIPT)}]", fontsize=7)
    ins.text(
        0.01,
        0.97,
        "zoom: 1σ error bars",
        transform=ins.transAxes,
        fontsize=7,
        va="top",
        ha="left",
        color="0.3",
    )
    return True


# --------------------------------------------------------------------------- Fig. 5a


def _arg_pi(z):
    """arg z in [0, 2π): H sits around π, so this keeps its branch continuous."""
    return np.mod(np.angle(z), 2 * np.pi)


def _H_groups(res):
    g = res.groups
    if g is None:
        return None
    need = {"plowed_mass", "velocity", "b", "c", "P"}
    if not need.issubset(g.columns):
        return None
    return g.sort_values(["plowed_mass", "velocity"]).reset_index(drop=True)


@fill_doc
def plot_H_group(results, plowed_mass, velocity):
    """Fig. 5a for one (⟨M⟩, v) group: |H| and arg H against ω with the group's fitted curve.

    The curve is H = −b + i(P v/ω − c ω) with the group's b, c and P from ``groups.csv``; the
    dashed line is ω_c = (P v / c)^{1/2}, where H is real and |H| minimal.

    Parameters
    ----------
    %(results)s
    plowed_mass : float
        The group's mean plowed mass ⟨M⟩. [kg]
    velocity : float
        The group's velocity v. [m s-1]

    %(figure_result)s
    """
    key = f"fig5a_H_M{plowed_mass:.3g}_v{velocity:.3g}".replace(".", "p")
    title = f"Fig. 5a — transfer function H, ⟨M⟩ = {plowed_mass:.3g} kg, v = {velocity:.3g} m/s"
    res = as_results(results)
    rows = _usable(res.runs, scenes_yielding("H"))
    if rows is None:
        return missing(key, title, _absent(res, "runs"))
    sel = close_to(column(rows, "plowed_mass"), plowed_mass) & close_to(
        column(rows, "velocity"), velocity
    )
    rows = rows[sel]
    H = column(rows, "H_re") + 1j * column(rows, "H_im")
    omega, err = column(rows, "omega"), column(rows, "H_stderr")
    ok = np.isfinite(H) & np.isfinite(omega) & (omega > 0)
    if not np.any(ok):
        return missing(key, title, "no imposed_flat run of this group has a measured H")
    H, omega, err = H[ok], omega[ok], err[ok]
    fit = None
    groups = _H_groups(res)
    if groups is not None:
        gsel = close_to(groups["plowed_mass"].to_numpy(float), plowed_mass) & close_to(
            groups["velocity"].to_numpy(float), velocity
        )
        if gsel.any():
            row = groups[gsel].iloc[0]
            b, c, P = (float(row[n]) for n in ("b", "c", "P"))
            if all(np.isfinite([b, c, P])):
                fit = (b, c, P, row)
    with drawing(TALL) as fig:
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        _errorbar_polar(ax1, ax2, omega, H, err, 0, f"measured ({len(H)} runs)", arg=_arg_pi)
        parts = []
        if fit is not None:
            b, c, P, row = fit
            w = np.linspace(0.6 * omega.min(), 1.15 * omega.max(), 400)
            _plot_polar(
                ax1,
                ax2,
                w,
                H_model(w, b, c, P, velocity),
                arg=_arg_pi,
                color="k",
                lw=1.3,
                label="fit, eq. (H)",
            )
            if c > 0 and P > 0:
                wc = math.sqrt(P * velocity / c)
                for ax in (ax1, ax2):
                    ax.axvline(wc, color="0.35", ls="--", lw=1)
                ax1.plot([], [], color="0.35", ls="--", label=f"$\\omega_c$ = {wc:.3g} rad s-1")
                parts.append(f"dashed: ω_c = (Pv/c)^1/2 = {wc:.3g} rad/s")
            parts.insert(
                0,
                (
                    f"solid: H = −b + i(Pv/ω − cω) with the group's fit "
                    f"b = {format_value(b, row.get('b_stderr'))} kg s-2, "
                    f"c = {format_value(c, row.get('c_stderr'))} kg s-1, "
                    f"P = {format_value(P, row.get('P_stderr'))} N m-2"
                ),
            )
        else:
            parts.append("no fitted curve: the group has no fit in groups.csv")
        argH = _arg_pi(H)
        lo, hi = float(np.nanmin(argH)), float(np.nanmax(argH))
        _polar_axes(
            ax1,
            ax2,
            "H",
            H,
            err,
            [0.5, 0.75, 1, 1.25, 1.5],
            ["π/2", "3π/4", "π", "5π/4", "3π/2"],
            (min(lo, np.pi / 2) - 0.1, max(hi, 3 * np.pi / 2) + 0.1),
            np.pi,
        )
        legend_below(fig, [ax1, ax2], ncol=3)
        ax1.set_title(f"⟨M⟩ = {plowed_mass:.3g} kg, v = {velocity:.3g} m/s", loc="left")
    caption = (
        f"Transfer function H = f_l/y of {len(H)} imposed_flat runs at ⟨M⟩ = "
        f"{plowed_mass:.3g} kg, v = {velocity:.3g} m/s: |H| (top) and arg H (bottom) against "
        f"ω, 1σ error bars. " + "; ".join(parts) + "."
    )
    return FigureResult(key, title, fig, caption)


@fill_doc
def plot_H(results, max_groups=MAX_GROUPS):
    """Fig. 5a for every (⟨M⟩, v) group of ``groups.csv`` (at most `max_groups`).

    Parameters
    ----------
    %(results)s
    max_groups : int, default 12
        Cap on the number of groups drawn (the rest are named in the last caption). [1]

    Returns
    -------
    list of FigureResult
        One per group, or a single one with the reason when there are none.

    %(results_raises)s
    """
    res = as_results(results)
    groups = _H_groups(res)
    if groups is None:
        why = None if res.groups is None else "groups.csv lacks plowed_mass, velocity, b, c or P"
        return [
            missing(
                "fig5a_H",
                "Fig. 5a — transfer function H per (⟨M⟩, v) group",
                _absent(res, "groups", why),
            )
        ]
    out = [
        plot_H_group(res, float(r.plowed_mass), float(r.velocity))
        for r in groups.head(max_groups).itertuples()
    ]
    if len(groups) > max_groups and out:
        out[
            -1
        ].caption += (
            f" ({len(groups) - max_groups} more groups are in groups.csv and not drawn here.)"
        )
    return out


# --------------------------------------------------------------------------- Fig. 5b


@fill_doc
def plot_omega_c(results):
    """Fig. 5b: the crossover ω_c against v per ⟨M⟩, with the line ω_c = (v + v0)/(C0⟨M⟩)^{1/2}.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = "fig5b_omega_c", "Fig. 5b — crossover frequency ω_c against v"
    res = as_results(results)
    g = res.groups
    if g is None:
        return missing(key, title, _absent(res, "groups"))
    wc, v, M = column(g, "omega_c"), column(g, "velocity"), column(g, "plowed_mass")
    ok = np.isfinite(wc) & np.isfinite(v) & np.isfinite(M)
    if not np.any(ok):
        return missing(key, title, "groups.csv has no finite ω_c")
    wc, v, M, err = wc[ok], v[ok], M[ok], column(g, "omega_c_stderr")[ok]
    wph, wph_err = column(g, "omega_c_phase")[ok], column(g, "omega_c_phase_stderr")[ok]
    C0, v0 = constant_value(res.constants, "C0"), constant_value(res.constants, "v0")
    v0_err = constant_stderr(res.constants, "v0")
    masses = groups_of(M, max_distinct=10) or sorted(set(np.round(M, 3)))
    with drawing() as fig:
        ax = fig.add_subplot()
        for i, m in enumerate(masses):
            sel = close_to(M, m, rel=1e-2)
            color = errorbar(
                ax, v[sel], wc[sel], err[sel], i, f"⟨M⟩ = {m:.3g} kg, from (Pv/c)$^{{1/2}}$"
            )
            if np.any(np.isfinite(wph[sel])):
                ax.errorbar(
                    v[sel] * 1.01,
                    wph[sel],
                    yerr=np.nan_to_num(wph_err[sel]),
                    fmt="x",
                    color=color,
                    elinewidth=0.6,
                    label=f"⟨M⟩ = {m:.3g} kg, arg H = π",
                )
            if C0 and v0 is not None and C0 > 0:
                vv = np.linspace(-v0 if v0 > 0 else 0, v.max() * 1.08, 100)
                ax.plot(vv, (vv + v0) / math.sqrt(C0 * m), color=color, lw=1.1)
        if C0 and v0 is not None:
            ax.plot(
                [-v0],
                [0],
                marker="o",
                ms=7,
                mfc="white",
                mec="k",
                mew=1.5,
                ls="none",
                clip_on=False,
                label=f"$-v_0$, $v_0$ = {format_value(v0, v0_err)} m s-1",
            )
            ax.axhline(0, color="0.5", lw=0.6)
            ax.axvline(0, color="0.5", lw=0.6)
        ax.set_xlabel(label("velocity"))
        ax.set_ylabel(label("omega_c"))
        ax.set_ylim(bottom=0)
        legend_below(fig, ax, ncol=2)
    line = (
        (
            "lines: ω_c = (v + v0)/(C0⟨M⟩)^1/2 with the campaign's v0 = "
            f"{format_value(v0, v0_err)} m s-1 and C0 = "
            f"{format_value(C0, constant_stderr(res.constants, 'C0'))} m2 kg-1; they cross ω_c = 0 "
            "at v = −v0 (paper: v0 = 0.10 ± 0.01 m s-1)"
        )
        if C0 and v0 is not None
        else "no line: v0 or C0 not determined by the campaign"
    )
    caption = (
        f"Crossover frequency ω_c, where H is real and |H| minimal, against v for "
        f"{len(masses)} plowed mass(es); dots: ω_c = (Pv/c)^1/2 from each group's fit, "
        f"crosses: where arg H crosses π (the paper's way); {line}."
    )
    return FigureResult(key, title, fig, caption)


# --------------------------------------------------------------------------- Fig. 6


@fill_doc
def plot_b_c(results):
    """Fig. 6: b and c against ⟨M⟩ (at one v) and against v (all groups), with the laws.

    Laws: b = B0 v (independent of ⟨M⟩) and c = C0⟨M⟩ P v/(v + v0)².

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = "fig6_b_c", "Fig. 6 — coefficients b and c against ⟨M⟩ and v"
    res = as_results(results)
    g = res.groups
    if g is None:
        return missing(key, title, _absent(res, "groups"))
    b, c = column(g, "b"), column(g, "c")
    M, v = column(g, "plowed_mass"), column(g, "velocity")
    ok = np.isfinite(b) & np.isfinite(c) & np.isfinite(M) & np.isfinite(v)
    if not np.any(ok):
        return missing(key, title, "groups.csv has no group with finite b and c")
    b, c, M, v = b[ok], c[ok], M[ok], v[ok]
    be, ce = column(g, "b_stderr")[ok], column(g, "c_stderr")[ok]
    B0, C0, v0, P = (constant_value(res.constants, n) for n in ("B0", "C0", "v0", "P"))
    # The velocity with the most distinct masses (the paper: v = 0.5) and vice versa (M = 1 kg).
    vs = groups_of(v, max_distinct=100) or []
    Ms = groups_of(M, max_distinct=100) or []
    v_ref = max(vs, key=lambda x: (np.sum(close_to(v, x)), x))
    M_ref = max(Ms, key=lambda x: (np.sum(close_to(M, x)), x))
    with drawing((7.2, 6.2)) as fig:
        (a, bb), (cc, d) = fig.subplots(2, 2)
        selv = close_to(v, v_ref)
        errorbar(a, M[selv], b[selv], be[selv], 0, f"v = {v_ref:.3g} m s-1")
        errorbar(cc, M[selv], c[selv], ce[selv], 0, f"v = {v_ref:.3g} m s-1")
        mgrid = np.linspace(0, max(M.max() * 1.1, 1e-3), 50)
        if B0 is not None:
            a.plot(mgrid, np.full_like(mgrid, B0 * v_ref), "k-", lw=1.1, label="$b = B_0 v$")
        if None not in (C0, v0, P):
            cc.plot(
                mgrid,
                C0 * mgrid * P * v_ref / (v_ref + v0) ** 2,
                "k-",
                lw=1.1,
                label=r"$c = C_0\langle M\rangle P v/(v+v_0)^2$",
            )
        for i, m in enumerate(Ms[:8]):
            selm = close_to(M, m)
            errorbar(bb, v[selm], b[selm], be[selm], i, f"⟨M⟩ = {m:.3g} kg")
            if m == M_ref or len(Ms) <= 4:
                errorbar(d, v[selm], c[selm], ce[selm], i, f"⟨M⟩ = {m:.3g} kg")
                if None not in (C0, v0, P):
                    vg = np.linspace(max(v.min() * 0.8, 1e-3), v.max() * 1.1, 100)
                    d.plot(vg, C0 * m * P * vg / (vg + v0) ** 2, color=COLORS[i % 10], lw=1.1)
        if B0 is not None:
            vg = np.linspace(0, v.max() * 1.1, 50)
            bb.plot(vg, B0 * vg, "k-", lw=1.1, label=f"$b = B_0 v$, $B_0$ = {B0:.4g}")
        for ax, xl, yl, t in (
            (a, "plowed_mass", "b", "a"),
            (bb, "velocity", "b", "b"),
            (cc, "plowed_mass", "c", "c"),
            (d, "velocity", "c", "d"),
        ):
            ax.set_xlabel(label(xl))
            ax.set_ylabel(label(yl))
            ax.set_title(f"({t})", loc="left")
            ax.set_xlim(left=0)
            ax.set_ylim(bottom=0)
            ax.legend(loc="best", framealpha=0.85)
        if len(groups_of(M[selv], 100) or []) < 2:
            for ax in (a, cc):
                ax.text(
                    0.5,
                    0.5,
                    f"one ⟨M⟩ only at v = {v_ref:.3g} m s-1:\nno test of the ⟨M⟩ dependence",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    fontsize=8.5,
                    color="0.3",
                )
    laws = []
    laws.append(
        f"b = B0 v with B0 = {format_value(B0, constant_stderr(res.constants, 'B0'))} kg m-1 s-1"
        if B0 is not None
        else "B0 not determined"
    )
    laws.append(
        f"c = C0⟨M⟩Pv/(v + v0)² with C0 = {format_value(C0, constant_stderr(res.constants, 'C0'))} "
        f"m2 kg-1, v0 = {format_value(v0, constant_stderr(res.constants, 'v0'))} m s-1, "
        f"P = {format_value(P, constant_stderr(res.constants, 'P'))} N m-2"
        if None not in (C0, v0, P)
        else "the c law is not drawn (C0, v0 or P not determined)"
    )
    caption = (
        f"Coefficients b (top) and c (bottom) of each (⟨M⟩, v) group's fit, against ⟨M⟩ at "
        f"v = {v_ref:.3g} m s-1 (a, c) and against v (b, d); 1σ error bars. Solid lines: "
        + "; ".join(laws)
        + ". The paper finds b ∝ v independent of ⟨M⟩ and c ∝ ⟨M⟩."
    )
    return FigureResult(key, title, fig, caption)


# --------------------------------------------------------------------------- Fig. 7


def _G_curve(omega, consts, M, v):
    # consts: B0, C0, v0, P, chi (as plot_G collects them); washfit.model.models' law, not a copy.
    B0, C0, v0, P, chi = consts
    return G_law(omega, v, M, chi, B0, C0, v0, P)


def _predicted_label(n_groups, m, v):
    # Each curve carries its own legend entry in its own colour (a black proxy line did not match
    # the coloured curves).
    if n_groups > 1 and np.isfinite(m):
        return f"predicted from b and c (⟨M⟩ = {m:.3g} kg, v = {v:.3g} m s-1)"
    return "predicted from b and c"


@fill_doc
def plot_G(results):
    """Fig. 7: G = f_l/h_{n−1} against ω with the prediction from b and c alone.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = "fig7_G", "Fig. 7 — transfer function G against ω, measured and predicted"
    res = as_results(results)
    gc = res.gcheck
    if gc is None:
        why = None if res.constants is None else res.constants.g_check.get("reason")
        return missing(key, title, _absent(res, "gcheck", why))
    G = column(gc, "G_re") + 1j * column(gc, "G_im")
    Gp = column(gc, "G_pred_re") + 1j * column(gc, "G_pred_im")
    omega, err, z = column(gc, "omega"), column(gc, "G_stderr"), column(gc, "z")
    ok = np.isfinite(G) & np.isfinite(omega) & (omega > 0)
    if not np.any(ok):
        return missing(key, title, "gcheck.csv has no run with a measured G")
    gc = gc[ok].reset_index(drop=True)
    G, Gp, omega, err, z = G[ok], Gp[ok], omega[ok], err[ok], z[ok]
    # Group by (<M>, v): from gcheck itself when it has the columns, else from runs.csv.
    M, v = column(gc, "plowed_mass"), column(gc, "velocity")
    if not np.any(np.isfinite(M)) and res.runs is not None and "run_id" in gc.columns:
        lut = res.runs.set_index("run_id")
        ids = gc["run_id"].astype(str)
        M = np.array(
            [
                float(lut["plowed_mass"].get(i, np.nan)) if "plowed_mass" in lut else np.nan
                for i in ids
            ]
        )
        v = np.array(
            [float(lut["velocity"].get(i, np.nan)) if "velocity" in lut else np.nan for i in ids]
        )
    consts = [constant_value(res.constants, n) for n in ("B0", "C0", "v0", "P", "chi")]
    have_law = None not in consts
    keys = sorted(
        {(round(a, 6), round(b, 6)) for a, b in zip(M, v) if np.isfinite(a) and np.isfinite(b)}
    )
    if not keys:
        keys = [(np.nan, np.nan)]
    with drawing(TALL) as fig:
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        for i, (m, vv) in enumerate(keys[:8]):
            sel = (close_to(M, m) & close_to(v, vv)) if np.isfinite(m) else np.ones(len(G), bool)
            lab = f"⟨M⟩ = {m:.3g} kg, v = {vv:.3g} m s-1" if np.isfinite(m) else "measured"
            color = _errorbar_polar(ax1, ax2, omega[sel], G[sel], err[sel], i, lab)
            if have_law and np.isfinite(m):
                w = np.linspace(0.6 * omega[sel].min(), 1.15 * omega[sel].max(), 300)
                _plot_polar(
                    ax1,
                    ax2,
                    w,
                    _G_curve(w, consts, m, vv),
                    color=color,
                    lw=1.2,
                    label=_predicted_label(len(keys), m, vv),
                )
            elif np.any(np.isfinite(Gp[sel])):
                o = np.argsort(omega[sel])
                _plot_polar(
                    ax1,
                    ax2,
                    omega[sel][o],
                    Gp[sel][o],
                    color=color,
                    lw=1.2,
                    label=_predicted_label(len(keys), m, vv),
                )
        _polar_axes(
            ax1,
            ax2,
            "G",
            G,
            err,
            [-0.5, -0.25, 0, 0.25, 0.5],
            ["−π/2", "−π/4", "0", "π/4", "π/2"],
            (-np.pi / 2 - 0.15, np.pi / 2 + 0.15),
            0,
        )
        legend_below(fig, [ax1, ax2], ncol=2)
    zf = z[np.isfinite(z)]
    stat = (
        f" Normalised residuals z of the {len(zf)} runs: RMS {math.sqrt(np.mean(zf**2)):.2f}, "
        f"max |z| {np.max(np.abs(zf)):.2f} (≈ 1 when the prediction agrees within the errors)."
        if len(zf)
        else ""
    )
    curve = (
        "Lines: G = b + i(cω − Pv/(χω)) with b = B0 v and c = C0⟨M⟩Pv/(v + v0)² from the "
        "campaign's constants (no fit to G)"
        if have_law
        else "Lines: the predicted G from gcheck.csv (the constants needed for a smooth curve are "
        "not all determined)"
    )
    caption = (
        f"Transfer function G = f_l/h_(n−1) of {len(G)} rippled_horizontal runs: |G| (top) "
        f"and arg G (bottom) against ω, 1σ error bars. {curve}.{stat}"
    )
    return FigureResult(key, title, fig, caption)


# --------------------------------------------------------------------------- Fig. 8


def _growth_of(growth, run_id):
    """One run's windows in growth.nc: rotation n and amplitude [m] where it has a window."""
    if growth is None or run_id not in growth.indexes["run_id"]:
        return np.zeros(0), np.zeros(0)
    g = growth.sel(run_id=run_id)
    have = np.isfinite(g["amplitude_bed"].values)
    return g["amplitude_bed"].values[have], g["amplitude"].values[have]


@fill_doc
def plot_growth_series(results, max_runs=8):
    """Fig. 8 (the paper's Fig. 8): ripple amplitude h_n against rotations, with the fitted
    exponential over each run's linear window.

    Parameters
    ----------
    %(results)s
    max_runs : int, optional
        At most this many free_growth runs (the fastest growing first). [1]

    %(figure_result)s
    """
    key, title = (
        "fig8_growth",
        "Fig. 8 — ripple amplitude against rotations, with the fitted window",
    )
    res = as_results(results)
    rows = _usable(res.runs, ("free_growth",))
    if rows is None or rows.empty or res.growth is None:
        return missing(key, title, "no free_growth run with per-rotation amplitudes (growth.nc)")
    index = dict(zip(res.runs.index, run_index(res.runs), strict=True))  # growth.nc's run_id
    rows = rows.assign(_index=[index[i] for i in rows.index])
    rows = (
        rows[np.isfinite(column(rows, "sigma"))]
        .sort_values("sigma", ascending=False)
        .head(max_runs)
    )
    if rows.empty:
        return missing(key, title, "no free_growth run with a measured σ")
    with drawing() as fig:
        ax = fig.add_subplot()
        for i, (_, r) in enumerate(rows.iterrows()):
            n, a = _growth_of(res.growth, r["_index"])
            if n.size == 0 or n.size != a.size:
                continue
            color = COLORS[i % 10]
            lab = (
                f"{r['run_id']}: σ = "
                f"{format_value(to_float(r['sigma']), to_float(r['sigma_stderr']))}"
            )
            ax.plot(n, a * 1e3, "o", ms=3, mfc="none", color=color)
            lo, hi = to_float(r.get("growth_window_first")), to_float(r.get("growth_window_last"))
            w = (n >= lo - 1e-9) & (n <= hi + 1e-9) & np.isfinite(a) & (a > 0)
            if w.any():
                sig = to_float(r["sigma"])
                c0 = float(np.mean(np.log(a[w]) - sig * n[w]))
                nn = np.linspace(lo, hi, 50)
                ax.plot(nn, np.exp(c0 + sig * nn) * 1e3, "-", color=color, lw=1.4, label=lab)
        ax.set_yscale("log")
        ax.set_xlabel("rotation n (two-lap window centre)")
        ax.set_ylabel("ripple amplitude |h_n| [mm]")
        legend_below(fig, ax, ncol=2)
    caption = (
        f"Reproduces the paper's Fig. 8. The shaped mode's amplitude per rotation for {len(rows)} "
        "free_growth runs (symbols: every two-lap window; lines: the exponential e^(σ n) over the "
        "run's linear window, found from the data by washfit.free.growth's test of departure from "
        f"one exponential, |z| <= {growth.WINDOW_Z:g}; the paper fits the first ten rotations "
        "because growth saturates later)."
    )
    return FigureResult(key, title, fig, caption)


def _stability_values(constants):
    """washfit.model.stability and the six constants σ needs (from constants.json through it).

    Returns (module, values, "") or (None, None, reason).
    """
    mod = stability
    try:
        pc = mod.parse_constants(constants)
    except Exception as exc:  # noqa: BLE001 - the curve is optional; its failure is reported
        return None, None, f"the constants cannot be used for σ: {exc}"
    if pc["missing"]:
        return None, None, "σ needs " + ", ".join(f"{n} ({r})" for n, r in pc["missing"].items())
    return mod, pc["values"], ""


@fill_doc
def sigma_curve(constants, k, m, v):
    """σ(k) from :func:`washfit.model.stability.growth_rate` (never re-implemented here).

    Parameters
    ----------
    %(sigma_args)s

    Returns
    -------
    sigma : numpy.ndarray or None
        σ per passage, or None when it cannot be computed. [1]
    reason : str
        Why it is None ("" when it is not). [-]
    """
    mod, vals, why = _stability_values(constants)
    if mod is None:
        return None, why
    try:
        s = np.asarray(mod.growth_rate(k, m, v, **vals), float)
    except Exception as exc:  # noqa: BLE001 - reported as the reason
        return None, f"washfit.model.stability.growth_rate failed: {type(exc).__name__}: {exc}"
    return s, ""


@fill_doc
def sigma_band(constants, k, m, v):
    """1-sigma of σ(k) from the constants' covariance (linear propagation, washfit.model.stability).

    Parameters
    ----------
    %(sigma_args)s

    Returns
    -------
    std : numpy.ndarray or None
        The standard deviation of σ at each k, None when the constants carry no covariance. [1]
    """
    mod, _, _ = _stability_values(constants)
    if mod is None:
        return None
    pc = mod.parse_constants(constants)
    if pc["covariance"] is None or not np.any(pc["covariance"]):
        return None
    k = np.asarray(k, float)

    def fun(**c):
        return mod.growth_rate(
            k[None, :], m, v, **{n: np.asarray(x, float)[:, None] for n, x in c.items()}
        )

    try:
        return np.asarray(
            mod.propagate(fun, pc["basis"], pc["basis_values"], pc["covariance"], n_samples=2)[
                "linear"
            ],
            float,
        )
    except Exception:  # noqa: BLE001 - the band is optional; the curve stays
        return None


def _first(a):
    return float(np.ravel(a)[0]) if a is not None else np.nan


@fill_doc
def plot_sigma(results, plow_mass=None, velocities=None):
    """Fig. 9 (the paper's Fig. 9): growth rate σ against λ for several v, predicted (lines with
    their 1σ band from the constants' covariance) and measured (points).

    The curves come from :mod:`washfit.model.stability` with the campaign's constants; the points
    are the ``free_growth`` runs' σ at their shaped wavelength.

    Parameters
    ----------
    %(results)s
    plow_mass : float, optional
        Plow mass m of the curves; default the most common one of the free_growth runs, else
        μ times the paper's ⟨M⟩ = 0.3 kg. [kg]
    velocities : sequence of float, optional
        Velocities of the curves; default those of the measured runs, else 0.4 to 1.2. [m s-1]

    %(figure_result)s
    """
    key, title = "fig9_sigma", "Fig. 9 — growth rate σ against λ (the paper's Fig. 9)"
    res = as_results(results)
    pts = _sigma_points(res)
    if plow_mass is None:
        plow_mass = _sigma_plow_mass(res, pts)
        if plow_mass is None:  # no measured mass and no mu: no mass to draw the curves for
            return missing(
                key,
                title,
                "no free_growth run with a measured σ and a plow mass, and "
                "μ is undetermined ("
                + (
                    res.constants.reason("mu")
                    if res.constants is not None
                    else _absent(res, "constants")
                )
                + "): no plow mass to draw σ(λ) for",
            )
    if velocities is None:
        velocities = (
            groups_of(pts["v"][close_to(pts["m"], plow_mass, 1e-2)], 8) if pts else None
        ) or [0.4, 0.6, 0.8, 1.0, 1.2]
    velocities = sorted(float(x) for x in velocities)
    curves, why_no_curve = _sigma_curves(res, plow_mass, velocities)
    if not pts and not curves:
        return missing(
            key,
            title,
            "no free_growth run with a measured σ, and no predicted curve: "
            + (why_no_curve or "no constants"),
        )
    with drawing() as fig:
        _draw_sigma(fig, res, pts, curves, plow_mass, velocities)
    caption = _sigma_caption(res, pts, curves, plow_mass, why_no_curve)
    return FigureResult(key, title, fig, caption)


def _sigma_points(res):
    # The measured free-growth points of Fig. 9 as arrays (s, se, k, v, m), or {} when none.
    rows = _usable(res.runs, scenes_yielding("sigma"))
    s = column(rows, "sigma")
    kk = column(rows, "wavenumber")
    if rows is not None and not np.any(np.isfinite(kk)):
        kk = column(rows, "k_dominant")
    ok = np.isfinite(s) & np.isfinite(kk) & (kk > 0)
    if not np.any(ok):
        return {}
    return {
        "s": s[ok],
        "k": kk[ok],
        "se": column(rows, "sigma_stderr")[ok],
        "v": column(rows, "velocity")[ok],
        "m": column(rows, "plow_mass")[ok],
    }


def _sigma_plow_mass(res, pts):
    # The most common measured plow mass, else μ times the paper's <M> = 0.3 kg, else None.
    if pts and np.any(np.isfinite(pts["m"])):
        vals, counts = np.unique(pts["m"][np.isfinite(pts["m"])], return_counts=True)
        return float(vals[np.argmax(counts)])
    mu = constant_value(res.constants, "mu")
    return None if mu is None else mu * 0.3


def _sigma_curves(res, plow_mass, velocities):
    # {v: (λ, σ, band)} from the constants, and the reason when a curve cannot be drawn.
    if res.constants is None:
        return {}, _absent(res, "constants")
    curves, lam = {}, np.linspace(0.03, 0.9, 400)
    for vv in velocities:
        sc, why = sigma_curve(res.constants, 2 * np.pi / lam, plow_mass, vv)
        if sc is None:
            return curves, why
        curves[vv] = (lam, sc, sigma_band(res.constants, 2 * np.pi / lam, plow_mass, vv))
    return curves, ""


def _draw_sigma(fig, res, pts, curves, plow_mass, velocities):
    ax = fig.add_subplot()
    for i, vv in enumerate(velocities):
        color = COLORS[i % 10]
        if vv in curves:
            lam, sc, band = curves[vv]
            fin = np.isfinite(sc)
            fitted = _fitted_wavelengths(res, plow_mass, vv, lam)
            lab = f"v = {vv:.3g} m s-1, eq. (growth)"
            if fitted is None or fitted.all():
                ax.plot(lam[fin], sc[fin], color=color, lw=1.2, label=lab)
            else:
                # dashed where ω = k v or ⟨M⟩ lie beyond the runs the laws were fitted on
                ax.plot(lam, np.where(fin & fitted, sc, np.nan), color=color, lw=1.2, label=lab)
                ax.plot(lam, np.where(fin & ~fitted, sc, np.nan), color=color, lw=1.0, ls="--")
            if band is not None:
                fb = fin & np.isfinite(band)
                ax.fill_between(
                    lam[fb], (sc - band)[fb], (sc + band)[fb], color=color, alpha=0.18, lw=0
                )
        if pts:
            sel = close_to(pts["v"], vv, 1e-2) & close_to(pts["m"], plow_mass, 1e-2)
            if sel.any():
                errorbar(
                    ax,
                    2 * np.pi / pts["k"][sel],
                    pts["s"][sel],
                    pts["se"][sel],
                    i,
                    f"v = {vv:.3g} m s-1, measured",
                    filled=False,
                )
    if pts:
        other = ~close_to(pts["m"], plow_mass, 1e-2)
        if other.any():
            errorbar(
                ax,
                2 * np.pi / pts["k"][other],
                pts["s"][other],
                pts["se"][other],
                9,
                f"other plow masses ({int(other.sum())} runs)",
                filled=False,
            )
    ax.axhline(0, color="k", lw=0.8)
    _sigma_domain(ax, res, pts, curves)
    ax.set_xlabel(label("wavelength"))
    ax.set_ylabel(label("sigma") + " per passage")
    ax.set_ylim(*_sigma_ylim(pts, curves))
    legend_below(fig, ax, ncol=2)


def _sigma_domain(ax, res, pts, curves):
    # Grey where λ lies outside the k range the laws were measured in; sets the x range.
    kr = _k_range(res.stability)
    lam_lo, lam_hi = 2 * np.pi / float(kr[1]), 2 * np.pi / float(kr[0])
    xmax = 0.9 if curves else 1.1 * float(np.max(2 * np.pi / pts["k"]))
    xmin = 0.03 if curves else 0.9 * float(np.min(2 * np.pi / pts["k"]))
    if xmin < lam_lo:
        ax.axvspan(xmin, lam_lo, color="0.88", lw=0, zorder=0)
    if xmax > lam_hi:
        ax.axvspan(
            lam_hi,
            xmax,
            color="0.88",
            lw=0,
            zorder=0,
            label=f"outside the laws' domain k = {float(kr[0]):.3g}–{float(kr[1]):.3g} m-1",
        )
    ax.set_xlim(xmin, xmax)


def _sigma_ylim(pts, curves):
    ys = [pts["s"]] if pts else []
    ys += [c[1][np.isfinite(c[1])] for c in curves.values()]
    ally = np.concatenate(ys) if ys else np.array([0.0])
    hi = max(float(np.max(ally)), 0.0)
    # The curves dive at short λ; scale to the measured points (or the curves' bulk).
    base = (
        float(np.min(pts["s"] - np.nan_to_num(pts["se"])))
        if pts
        else float(np.percentile(ally, 20))
    )
    base = min(base, 0.0)
    span = max(hi - base, 0.02)
    return base - 0.35 * span, hi + 0.2 * span


def _sigma_caption(res, pts, curves, plow_mass, why_no_curve):
    npts = len(pts["s"]) if pts else 0
    cmp_text = ""
    if curves and npts:
        pred = np.array(
            [
                _first(sigma_curve(res.constants, np.array([k_]), m_, v_)[0])
                for k_, m_, v_ in zip(pts["k"], pts["m"], pts["v"])
            ]
        )
        d = (pts["s"] - pred)[np.isfinite(pred)]
        if len(d):
            cmp_text = (
                f" Measured minus predicted at the runs' k: mean {np.mean(d):+.3f}, RMS "
                f"{math.sqrt(np.mean(d**2)):.3f} (the curves carry the uncertainty of the "
                f"fitted constants, the points only their own)."
            )
    return (
        f"Growth rate per passage σ = ln|h_n/h_(n−1)| against the wavelength λ = 2π/k for the "
        f"plow mass m = {plow_mass:.3g} kg. "
        + (
            "Lines: the model's σ(k) (washfit.model.stability, eq. growth) with the campaign's "
            "constants; shaded: their 1σ band from the constants' covariance. "
            if curves
            else f"No predicted curves: {why_no_curve}. "
        )
        + (
            f"Open symbols: {npts} free_growth runs (1σ)."
            if npts
            else "No measured points: the campaign has no free_growth run with a measured σ."
        )
        + cmp_text
        + " Above v_c a band of λ grows (σ > 0). Solid where (v, ω = k v, ⟨M⟩ = m/μ) lies "
        "inside the runs the laws were fitted on ("
        + _fitted_words(res.stability)
        + "), dashed beyond them, where the laws are extrapolated."
    )


# --------------------------------------------------------------------------- Fig. 9


@fill_doc
def plot_critical_velocity(results):
    """Fig. 10 top (the paper's): v_c against m, measured on the free runs' velocity ladders
    (circles, 1σ intervals) against the predicted curve and its 1σ band.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = (
        "fig10_v_c",
        "Fig. 10 (top) — critical velocity v_c against plow mass m, measured and predicted",
    )
    res = as_results(results)
    st = res.stability
    if st is None:
        return missing(key, title, _absent(res, "stability"))
    entries = [e for e in st.critical_velocity if isinstance(e, dict)]
    m = np.array([to_float(e.get("plow_mass")) for e in entries])
    vc = np.array([to_float(e.get("v_c")) for e in entries])
    ve = np.array([to_float(e.get("v_c_stderr")) for e in entries])
    ex = np.array([bool(e.get("extrapolated")) for e in entries])
    ok = np.isfinite(m) & np.isfinite(vc) & (m > 0) & (vc > 0)
    meas = [e for e in (st.measured_critical_velocity or []) if isinstance(e, dict)]
    mm = np.array([to_float(e.get(k)) for e in meas for k in ("v_c", "v_c_low", "v_c_high")])
    if not np.any(ok) and not np.any(np.isfinite(mm)):
        return missing(
            key,
            title,
            "stability.json has no finite v_c, predicted or measured (no "
            "instability in the domain, and no free run ladder that crosses)",
        )
    pl = st.power_law or {}
    expo, expo_err = to_float(pl.get("exponent")), to_float(pl.get("exponent_stderr"))
    fitted = np.array([_inside_fitted(e) for e in entries], dtype=object)
    with drawing() as fig:
        ax = fig.add_subplot()
        inside = ok & ~ex
        order = np.argsort(m)
        o = order[ok[order]]
        # Solid between masses whose prediction lies inside the runs the laws were fitted on,
        # dashed beyond them, where the laws are extrapolated.
        fin = np.array([fitted[i] is True for i in o])
        both = fin[:-1] & fin[1:]
        if both.any():
            solid = np.where(np.r_[both, False] | np.r_[False, both], vc[o], np.nan)
            label_in = "predicted $v_c$, inside the fitted runs"
            ax.plot(m[o], solid, color=COLORS[0], lw=1.0, label=label_in)
        if not fin.all():
            ax.plot(
                m[o],
                vc[o],
                color=COLORS[0],
                lw=1.0,
                ls="--",
                label="predicted $v_c$, beyond the fitted runs",
            )
            out = np.array([fitted[i] is False for i in o])
            ax.plot(m[o][out], vc[o][out], "o", ms=4, mfc="none", color=COLORS[0])
        band = np.isfinite(ve[o])
        if band.any():
            ax.fill_between(
                m[o][band],
                (vc - ve)[o][band],
                (vc + ve)[o][band],
                color=COLORS[0],
                alpha=0.18,
                lw=0,
                label="predicted, 1σ",
            )
        if (ok & ex).any():
            ax.plot(
                m[ok & ex],
                vc[ok & ex],
                "s",
                mfc="none",
                color=COLORS[1],
                label="predicted, extrapolated",
            )
        n_meas = _plot_measured_v_c(ax, meas)
        law = ""
        if np.isfinite(expo):
            rng = pl.get("mass_range") or [np.nanmin(m[ok]), np.nanmax(m[ok])]
            lo, hi = float(rng[0]), float(rng[-1])
            pre = to_float(pl.get("prefactor", pl.get("amplitude")))
            fitsel = ok & (m >= lo * (1 - 1e-9)) & (m <= hi * (1 + 1e-9))
            if not np.isfinite(pre) and fitsel.any():
                # The prefactor through the points (log-space mean) at the stored exponent.
                pre = float(np.exp(np.mean(np.log(vc[fitsel]) - expo * np.log(m[fitsel]))))
            if np.isfinite(pre):
                mg = np.geomspace(lo, hi, 50)
                ax.plot(
                    mg,
                    pre * mg**expo,
                    "k-",
                    lw=1.2,
                    label=f"$v_c \\propto m^{{{expo:.3g}}}$ (± {expo_err:.2g})",
                )
                law = (
                    f"Line: the power law v_c = {pre:.3g}·m^{format_value(expo, expo_err)} fitted "
                    f"over m from {lo:.3g} to {hi:.3g} kg (the paper: exponent 0.35). "
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        mx = np.array([to_float(e.get("plow_mass")) for e in meas for _ in range(3)])
        fin = np.isfinite(mm) & np.isfinite(mx)
        _plain_log_ticks(ax, np.concatenate([m[ok], mx[fin]]), np.concatenate([vc[ok], mm[fin]]))
        ax.set_xlabel(label("plow_mass"))
        ax.set_ylabel(label("v_c"))
        legend_below(fig, ax, ncol=3)
    dom = st.domain or {}
    n_fit = int(sum(1 for f in fitted[ok] if f is True))
    caption = (
        f"After the paper's Fig. 10 (top), whose v_c is inferred from its model; here a test "
        f"beyond the paper's. Circles: v_c measured on the free runs' "
        f"velocity ladders ({n_meas} plow masses; bars: the 1σ interval of washfit.free.ladder; "
        f"triangles: bounds of ladders that never cross). Line and band: the predicted v_c, "
        f"the lowest v at which σ > 0 for some k of the domain, with its 1σ from the "
        f"constants' covariance. Solid where the prediction's (v_c, ω* = k* v_c, ⟨M⟩ = m/μ) "
        f"lies inside the runs the laws were fitted on ({n_fit} of {int(ok.sum())} masses; "
        f"{_fitted_words(st)}), dashed with open circles beyond them, where the laws are "
        f"extrapolated. {law}The paper's domain: v in {_rng(dom.get('velocity'))} m s-1, k in "
        f"{_rng(dom.get('wavenumber'))} m-1 ({int(inside.sum())} masses inside it); open "
        f"squares lie above it."
    )
    return FigureResult(key, title, fig, caption)


def _inside_fitted(entry):
    """True, False or None: a stability.json entry's verdict against the fitted runs."""
    return (entry.get("campaign_validity") or {}).get("inside_campaign")


def _fitted_words(st):
    """The runs the laws were fitted on, in words (stability.json's fitted_region)."""
    fr = getattr(st, "fitted_region", None) or {}
    if not fr:
        return "no fitted laws"
    return (
        f"the {fr.get('n_runs')} fitted runs span v {_rng(fr.get('velocity'))} m s-1, ω "
        f"{_rng(fr.get('omega'))} rad s-1, ⟨M⟩ {_rng(fr.get('plowed_mass'))} kg"
    )


def _fitted_wavelengths(res, plow_mass, velocity, lam):
    """Where σ(λ) at (m, v) uses the laws inside the runs they were fitted on (bool per λ)."""
    from washfit.laws.region import from_dict

    st = res.stability
    region = from_dict(getattr(st, "fitted_region", None)) if st is not None else None
    mu = _constant(res, "mu")
    if region is None or not np.isfinite(mu) or mu <= 0:
        return None
    inside = np.zeros(lam.size, dtype=bool)
    for i, lv in enumerate(lam):
        inside[i] = region.locate(velocity, 2 * np.pi / lv * velocity, plow_mass / mu)["inside"]
    return inside


def _constant(res, name):
    c = res.constants
    try:
        return float(c.value(name)) if c is not None else float("nan")
    except (KeyError, TypeError, ValueError, AttributeError):
        return float("nan")


def _plot_measured_v_c(ax, meas):
    """Measured v_c (circles with their interval) and the bounds of ladders that never cross."""
    n = 0
    for e in meas:
        m, v = to_float(e.get("plow_mass")), to_float(e.get("v_c"))
        lo, hi = to_float(e.get("v_c_low")), to_float(e.get("v_c_high"))
        lab = "measured $v_c$ (free runs)" if n == 0 else None
        if np.isfinite(v):
            yerr = [[v - lo if np.isfinite(lo) else 0.0], [hi - v if np.isfinite(hi) else 0.0]]
            ax.errorbar(
                [m],
                [v],
                yerr=yerr,
                fmt="o",
                color="k",
                mfc="k",
                ms=6,
                capsize=3,
                label=lab,
                zorder=5,
            )
            n += 1
        elif np.isfinite(lo):
            ax.plot([m], [lo], "^", color="k", mfc="none", label="measured: $v_c$ above", zorder=5)
        elif np.isfinite(hi):
            ax.plot([m], [hi], "v", color="k", mfc="none", label="measured: $v_c$ below", zorder=5)
    return n


def _plain_log_ticks(ax, x, y):
    """Log axes labelled 0.1, 0.2, 0.5, 1 ... instead of powers of ten."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, StrMethodFormatter

    sets = [(1, 2, 5), (1, 1.5, 2, 3, 5, 7), tuple(range(1, 10))]
    for axis, vals in ((ax.xaxis, x), (ax.yaxis, y)):
        lo, hi = float(np.min(vals)) / 1.1, float(np.max(vals)) * 1.1
        for mant in sets:
            nice = np.array([a * 10.0**e for e in range(-4, 5) for a in mant])
            ticks = nice[(nice >= lo) & (nice <= hi)]
            if len(ticks) >= 4:
                break
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(StrMethodFormatter("{x:g}"))
        axis.set_minor_locator(NullLocator())
        axis.set_minor_formatter(NullFormatter())


def _track_length(stability):
    """Track length L of stability.json, else the rig's 5 m. [m]"""
    L = to_float(None if stability is None else stability.track_length)
    return L if np.isfinite(L) and L > 0 else 5.0


def _k_range(stability):
    """The wavenumber domain of stability.json, else washfit.model.stability's default. [m-1]"""
    dom = {} if stability is None else (stability.domain or {})
    return dom.get("wavenumber") or [10.0, 125.0]


def _rng(r):
    if not r or len(r) < 2:
        return "(not given)"
    return f"[{to_float(r[0]):.3g}, {to_float(r[1]):.3g}]"


def _k_theory(res, m, v):
    """k_th per free_flat run: a column of runs.csv, else the best track mode of model.stability."""
    rows = res.runs
    for col in ("k_th", "k_star_track", "k_star"):
        if col in rows.columns and np.any(np.isfinite(column(rows, col))):
            return col, None
    if res.constants is None:
        return None, _absent(res, "constants") + " to predict k_th"
    mod, vals, why = _stability_values(res.constants)
    if mod is None:
        return None, why
    krange = _k_range(res.stability)
    L = _track_length(res.stability)
    try:
        fm = mod.fastest_mode(
            np.asarray(m, float),
            np.asarray(v, float),
            **vals,
            k_range=tuple(float(x) for x in krange),
            track_length=L,
        )
    except Exception as exc:  # noqa: BLE001 - reported as the reason
        return None, f"washfit.model.stability.fastest_mode failed: {type(exc).__name__}: {exc}"
    return np.asarray(fm["k_star_track"], float), None


@fill_doc
def plot_k_comparison(results):
    """Fig. 10 bottom (the paper's): measured dominant wavenumber k_exp against the predicted k_th.

    k_exp is the ``free_flat`` runs' dominant wavenumber; k_th the fastest-growing track mode
    from a ``k_th``/``k_star`` column of runs.csv, else from :mod:`washfit.model.stability`.

    Parameters
    ----------
    %(results)s

    %(figure_result)s
    """
    key, title = (
        "fig10_k",
        "Fig. 10 (bottom) — measured against predicted wavenumber (the paper's Fig. 10)",
    )
    res = as_results(results)
    rows = _usable(res.runs, scenes_yielding("k_dominant"))
    if rows is None:
        return missing(key, title, _absent(res, "runs"))
    kexp = column(rows, "k_dominant")
    if "growth" in rows.columns:
        grew = np.isin(
            rows["growth"].astype(str).to_numpy(), ["grew", ""]
        )  # not decayed or undetermined
    else:
        grew = np.ones(len(rows), bool)
    ok = np.isfinite(kexp) & grew
    if not np.any(ok):
        return missing(
            key, title, "no free_flat run whose bed grew with a measured dominant wavenumber"
        )
    rows, kexp = rows[ok], kexp[ok]
    m, v = column(rows, "plow_mass"), column(rows, "velocity")
    kth, why = _k_theory(res, m, v)
    if kth is None:
        return missing(key, title, f"k_th not available: {why}")
    if isinstance(kth, str):
        kth = column(rows, kth)
    fin = np.isfinite(kth)
    if not fin.any():
        return missing(key, title, "k_th is not finite for any free_flat run (stable everywhere)")
    with drawing((5.6, 4.8)) as fig:
        ax = fig.add_subplot()
        masses = groups_of(m[fin], 8) or [None]
        for i, mm in enumerate(masses):
            sel = fin & (close_to(m, mm, 1e-2) if mm is not None else True)
            errorbar(
                ax,
                kth[sel],
                kexp[sel],
                None,
                i,
                f"m = {mm:.3g} kg" if mm is not None else "free_flat runs",
            )
        lim = [0, 1.1 * max(np.nanmax(kth[fin]), np.nanmax(kexp[fin]))]
        ax.plot(lim, lim, "k-", lw=1, label="$k_{exp} = k_{th}$")
        ax.set_xlim(lim)
        ax.set_ylim(lim)
        ax.set_aspect("equal")
        ax.set_xlabel(r"$k_{th}$ [m-1]")
        ax.set_ylabel(r"$k_{exp}$ [m-1]")
        ax.legend(loc="upper left", framealpha=0.85)
    L = _track_length(res.stability)
    dk = (kexp[fin] - kth[fin]) / (2 * np.pi / L)
    nrun = int(fin.sum())
    caption = (
        f"Dominant wavenumber k_exp of {nrun} free_flat run{'s' if nrun != 1 else ''} whose bed "
        f"grew, against the predicted fastest-growing track mode k_th (k = 2πj/L, L = {L:.3g} m) "
        f"at the run's m and v. Line: k_exp = k_th. Measured minus predicted: {np.mean(dk):+.1f} "
        f"track modes on average (RMS {math.sqrt(np.mean(dk**2)):.1f}; one mode is 2π/L = "
        f"{2 * np.pi / L:.3g} m-1)."
    )
    return FigureResult(key, title, fig, caption)


# --------------------------------------------------------------------------- all


@fill_doc
def all_figures(results):
    """Every figure of the report, in the paper's order.

    Parameters
    ----------
    %(results)s

    Returns
    -------
    list of FigureResult

    %(results_raises)s
    """
    res = as_results(results)
    return [f for build in figure_builders() for f in build(res)]


def figure_builders():
    """The report's figure functions in the paper's order, each ``f(results) -> [FigureResult]``.

    Returns
    -------
    list of callable
        Each takes loaded :class:`~washfit.report.load.Results` and returns a list of figures
        (Fig. 5a one per group, the others one each).
    """

    def one(plot):
        return lambda res: [plot(res)]

    return [
        one(plot_chi),
        plot_H,
        one(plot_omega_c),
        one(plot_b_c),
        one(plot_G),
        one(plot_growth_series),
        one(plot_sigma),
        one(plot_critical_velocity),
        one(plot_k_comparison),
        one(plot_drift),
        one(plot_saturation),
    ]
