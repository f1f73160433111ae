"""The profiles report's figures, drawn like the campaign report's (:mod:`washfit.report.figures`).

Per series: its first and last profile and their mode spectra, with the band, the dominant mode
and the fixed modes marked. Across series: σ against velocity, σ against plow mass, and the
dominant wavelength against velocity. Each function returns a
:class:`washfit.report.style.FigureResult` (the figure, or the reason it is left out). Nothing
is recomputed from the scan files: the figures read scans.csv, series.csv and
profiles_spectra.json.
"""

from __future__ import annotations

import re

import numpy as np

from washfit.report.style import (
    COLORS,
    FigureResult,
    drawing,
    errorbar,
    groups_of,
    legend_below,
    missing,
)

__all__ = ["all_figures", "plot_series", "plot_sigma_against", "plot_wavelength"]

_MM = 1e3


def _key(name):
    return "series_" + re.sub(r"[^A-Za-z0-9_-]+", "_", str(name))


def plot_series(name, record, band, row=None):
    """First and last profile of a series and their mode spectra.

    Parameters
    ----------
    name : str
        The series.
    record : dict
        Its entry in profiles_spectra.json (first, last, fixed_modes).
    band : sequence of float
        (KMIN, KMAX). [m-1]
    row : pandas.Series, optional
        Its series.csv row (for the caption).

    Returns
    -------
    FigureResult
        The series' profiles (top) and mode spectra (bottom).

    Raises
    ------
    KeyError
        When `record` lacks ``first`` or ``last``.
    """
    title = f"Series {name}: first and last scan"
    first, last = record["first"], record["last"]
    with drawing((7.2, 6.0)) as fig:
        ax_p, ax_s = fig.subplots(2, 1)
        for i, (scan, lab) in enumerate(((first, "first"), (last, "last"))):
            color = COLORS[i]
            ax_p.plot(
                scan["x"],
                np.asarray(scan["height"]) * _MM,
                color=color,
                lw=0.8,
                label=f"lap {scan['lap']} ({lab})",
            )
            k, a = np.asarray(scan["k"]), np.asarray(scan["amplitude"]) * _MM
            ax_s.semilogy(k, np.where(a > 0, a, np.nan), ".-", color=color, lw=0.6, ms=3)
            j = scan["dominant_mode"]
            if j is not None and 0 < j <= k.size:
                ax_s.plot(k[j - 1], a[j - 1], "o", mfc="none", mec=color, ms=9)
        ax_s.axvspan(band[0], band[1], color="#2ca02c", alpha=0.08, label="band")
        k_step = 2 * np.pi / first["track_length"]
        for n, j in enumerate(record.get("fixed_modes", [])):
            ax_s.axvline(
                j * k_step, color="0.45", lw=0.8, ls=":", label="fixed mode" if n == 0 else None
            )
        ax_p.set_xlabel("track position x [m]")
        ax_p.set_ylabel("height h [mm]")
        ax_s.set_xlabel("wavenumber k = 2πj/L [m$^{-1}$]")
        ax_s.set_ylabel("mode amplitude |A$_j$| [mm]")
        ax_s.set_xlim(0, k[-1] if k.size else band[1])
        # Above the axes: a profile fills its panel, a legend inside would hide some of it.
        ax_p.legend(
            loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, frameon=False, borderaxespad=0.2
        )
        legend_below(fig, [ax_s], ncol=3)
    cap = (
        f"Top: the bed after lap {first['lap']} and after lap {last['lap']} ({first['file']}, "
        f"{last['file']}). Bottom: their track modes (open circles: each scan's dominant mode; "
        f"shaded: the band {band[0]:g}–{band[1]:g} m⁻¹; dotted: fixed modes, i.e. track "
        "unevenness)."
    )
    if row is not None and np.isfinite(row.get("sigma_mode", np.nan)):
        cap += (
            f" σ per lap: {row['sigma_mode']:.4g} ± {row['sigma_mode_stderr']:.2g} (dominant "
            f"mode), {row['sigma_band']:.4g} ± {row['sigma_band_stderr']:.2g} (band rms)."
        )
    return FigureResult(key=_key(name), title=title, figure=fig, caption=cap)


def _finite(series, col):
    return np.asarray(series[col], dtype=float) if col in series else np.full(len(series), np.nan)


def plot_sigma_against(series, x="velocity"):
    """σ per lap (band rms and dominant mode) against velocity or plow mass.

    Parameters
    ----------
    series : pandas.DataFrame
        series.csv.
    x : str
        "velocity" or "plow_mass".

    Returns
    -------
    FigureResult
        The figure, or ``figure=None`` and the reason it is left out.

    Raises
    ------
    KeyError
        When `x` is neither column.
    """
    other = "plow_mass" if x == "velocity" else "velocity"
    xl = {"velocity": "velocity v [m s$^{-1}$]", "plow_mass": "plow mass m [kg]"}
    key, title = f"sigma_{x}", f"Growth rate σ against {x.replace('_', ' ')}"
    if series is None or len(series) == 0:
        return missing(key, title, "no series with two usable scans (series.csv is empty)")
    xv = _finite(series, x)
    if not np.isfinite(xv).any():
        return missing(
            key,
            title,
            f"no {x.replace('_', ' ')} given (manifest column "
            f"'{'velocity [m s-1]' if x == 'velocity' else 'plow_mass [kg]'}')",
        )
    distinct = groups_of(xv, max_distinct=2)
    if distinct is not None and len(distinct) == 1:
        return missing(
            key, title, f"every series has the same {x.replace('_', ' ')} ({distinct[0]:g})"
        )
    ov = _finite(series, other)
    groups = groups_of(ov) or [np.nan]
    span = float(np.nanmax(xv) - np.nanmin(xv))
    with drawing() as fig:
        ax = fig.subplots()
        for i, g in enumerate(groups):
            sel = np.isfinite(xv) & ((np.abs(ov - g) <= 1e-3 * abs(g)) if np.isfinite(g) else True)
            unit = "kg" if other == "plow_mass" else "m/s"
            lab = f"{other.replace('_', ' ')} {g:g} {unit}" if np.isfinite(g) else "all series"
            errorbar(
                ax,
                xv[sel],
                _finite(series, "sigma_mode")[sel],
                _finite(series, "sigma_mode_stderr")[sel],
                i,
                lab,
            )
            errorbar(
                ax,
                xv[sel] + 0.012 * span,
                _finite(series, "sigma_band")[sel],
                _finite(series, "sigma_band_stderr")[sel],
                i,
                None,
                filled=False,
            )
        ax.axhline(0, color="0.5", lw=0.8)
        sat = (
            series["flags"]
            .fillna("")
            .astype(str)
            .str.contains("growth_likely_saturated")
            .to_numpy()
        )
        if sat.any():
            ax.plot(
                xv[sat],
                _finite(series, "sigma_mode")[sat],
                "^",
                mfc="none",
                mec="0.3",
                ms=11,
                label="likely saturated: lower bound",
            )
        ax.set_xlabel(xl[x])
        ax.set_ylabel("σ per lap")
        legend_below(fig, [ax], ncol=3)
    cap = (
        "Growth rate per lap of each series, from its first to its last scan: filled, from the "
        "dominant mode's amplitude; open, from the band rms (drawn slightly to the right). Error "
        "bars: one standard error from the scans' noise floors. Triangles: scans far enough apart "
        "that growth has likely saturated, so σ is a lower bound of the linear growth rate."
    )
    return FigureResult(key=key, title=title, figure=fig, caption=cap)


def plot_wavelength(series):
    """Dominant wavelength of the first and last scans against velocity.

    Parameters
    ----------
    series : pandas.DataFrame
        series.csv.

    Returns
    -------
    FigureResult

    Raises
    ------
    None
        Missing data give a figure left out with its reason.
    """
    key, title = "wavelength_velocity", "Dominant wavelength against velocity"
    if series is None or len(series) == 0:
        return missing(key, title, "no series with two usable scans (series.csv is empty)")
    v = _finite(series, "velocity")
    if not np.isfinite(v).any():
        return missing(key, title, "no velocity given (manifest column 'velocity [m s-1]')")
    m = _finite(series, "plow_mass")
    groups = groups_of(m) or [np.nan]
    with drawing() as fig:
        ax = fig.subplots()
        for i, g in enumerate(groups):
            sel = np.isfinite(v) & ((np.abs(m - g) <= 1e-3 * abs(g)) if np.isfinite(g) else True)
            lab = f"m = {g:g} kg" if np.isfinite(g) else "all"
            errorbar(
                ax, v[sel], _finite(series, "wavelength_last")[sel], None, i, f"{lab}: last scan"
            )
            errorbar(
                ax,
                v[sel],
                _finite(series, "wavelength_first")[sel],
                None,
                i,
                f"{lab}: first scan",
                filled=False,
            )
        ax.set_xlabel("velocity v [m s$^{-1}$]")
        ax.set_ylabel("dominant wavelength λ = L/j [m]")
        legend_below(fig, [ax], ncol=2)
    cap = (
        "Wavelength L/j of the strongest mode in the band, in each series' first (open) and "
        "last (filled) scan. On a closed track only λ = L/j exist, so neighbouring values are "
        "steps of the track's modes."
    )
    return FigureResult(key=key, title=title, figure=fig, caption=cap)


def all_figures(series, spectra):
    """Every figure of the profiles report, in order.

    Parameters
    ----------
    series : pandas.DataFrame
        series.csv.
    spectra : washfit.records.results.ProfileSpectra
        profiles_spectra.json.

    Returns
    -------
    list of FigureResult

    Raises
    ------
    None
        Missing data give figures left out with their reasons.
    """
    band = spectra.band or (10.0, 125.0)
    rows = (
        {str(r["series"]): r for _, r in series.iterrows()}
        if series is not None and len(series)
        else {}
    )
    out = [
        plot_series(name, rec, band, rows.get(str(name))) for name, rec in spectra.series.items()
    ]
    return out + [
        plot_sigma_against(series, "velocity"),
        plot_sigma_against(series, "plow_mass"),
        plot_wavelength(series),
    ]
