"""The reports' plotting style and the helpers every figure module draws with.

Figure sizes, colours, markers and matplotlib rc settings; :class:`FigureResult` (a figure or
the reason it is left out); the drawing context that makes a new figure under those settings;
error bars and the legend below the axes; and the small value helpers the figures and tables
share (a numeric column, distinct values, closeness, a value with its error). Both the campaign
report's figures (:mod:`washfit.report.figures`) and the profiles report's
(:mod:`washfit.report.profile_figures`) use them, so the two reports look alike.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "COLORS",
    "FIGSIZE",
    "MARKERS",
    "RC",
    "TALL",
    "FigureResult",
    "close_to",
    "column",
    "drawing",
    "errorbar",
    "format_value",
    "groups_of",
    "legend_below",
    "missing",
    "new_figure",
    "rc",
]

#: Default figure size. [inch]
FIGSIZE = (7.2, 4.6)
#: Size of a figure with two panels one above the other. [inch]
TALL = (7.2, 6.4)
#: Colour of the i-th series (``COLORS[i % len(COLORS)]``).
COLORS = [
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#8c564b",
    "#17becf",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
]
#: Marker of the i-th series (``MARKERS[i % len(MARKERS)]``).
MARKERS = ["o", "s", "^", "D", "v", "P", "X", "<", ">", "*"]
#: matplotlib rc settings every report figure is drawn under.
RC = {
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.markersize": 5,
    "errorbar.capsize": 2,
}


@dataclass
class FigureResult:
    """A figure of the report, or the reason it is left out.

    Attributes
    ----------
    key : str
        Short identifier (``"fig4_chi"``), also the HTML anchor.
    title : str
        Heading, with the paper's figure number.
    figure : matplotlib.figure.Figure or None
        The figure; None when the campaign lacks its data.
    caption : str
        What the figure shows (empty when `figure` is None).
    reason : str
        One line saying why the figure is left out (empty when `figure` is drawn).
    """

    key: str
    title: str
    figure: Figure | None = None
    caption: str = ""
    reason: str = ""

    @property
    def ok(self):
        """True when the figure was drawn."""
        return self.figure is not None


def new_figure(figsize=FIGSIZE):
    """A new figure with constrained layout on an Agg canvas (no pyplot state).

    Parameters
    ----------
    figsize : tuple of float, default FIGSIZE
        Width and height. [inch]

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def rc():
    """The report's rc settings (:data:`RC`) as a context manager.

    Returns
    -------
    contextlib.AbstractContextManager
        ``matplotlib.rc_context(RC)``.
    """
    import matplotlib

    return matplotlib.rc_context(RC)


@contextmanager
def drawing(figsize=FIGSIZE):
    """A new figure, drawn (inside the ``with``) under the report's rc settings.

    Parameters
    ----------
    figsize : tuple of float, default FIGSIZE
        Width and height. [inch]

    Yields
    ------
    matplotlib.figure.Figure
        From :func:`new_figure`.
    """
    with rc():
        yield new_figure(figsize)


def missing(key, title, reason):
    """The result of a figure that is left out.

    Parameters
    ----------
    key : str
        The figure's identifier. [-]
    title : str
        Its heading. [-]
    reason : str
        One line saying why it is left out. [-]

    Returns
    -------
    FigureResult
        With ``figure=None``.
    """
    return FigureResult(key=key, title=title, reason=reason)


def column(df, name):
    """Column `name` as float array (NaN where absent or not a number).

    Parameters
    ----------
    df : pandas.DataFrame or None
        The table. [-]
    name : str
        The column. [-]

    Returns
    -------
    numpy.ndarray
        One value a row (none when `df` is None). [unit of the column]
    """
    if df is None or name not in df.columns:
        return np.full(0 if df is None else len(df), np.nan)
    return pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)


def format_value(x, err=None, digits=2):
    """'1.23 ± 0.04' with the value rounded to the error's first significant digits.

    Parameters
    ----------
    x : float or None
        The value; None or not finite gives ``"n/a"``. [any unit]
    err : float, optional
        Its error; without a positive one, `x` alone to ``digits + 1`` significant digits.
        [unit of x]
    digits : int, default 2
        Significant digits of the error. [1]

    Returns
    -------
    str
    """
    if x is None or not np.isfinite(x):
        return "n/a"
    if err is None or not np.isfinite(err) or err <= 0:
        return f"{x:.{digits + 1}g}"
    exp = math.floor(math.log10(err)) - (digits - 1)
    dec = max(0, -exp)
    if abs(x) >= 1e5 or (abs(x) < 1e-3 and x != 0):
        return f"{x:.{digits + 1}e} ± {err:.{digits - 1}e}"
    return f"{round(x, -exp):.{dec}f} ± {round(err, -exp):.{dec}f}"


def groups_of(values, max_distinct=6, rel=1e-3):
    """Distinct values of `values` (merged within `rel`), or None when there are too many.

    Parameters
    ----------
    values : numpy.ndarray
        The values; NaN are ignored. [any unit]
    max_distinct : int, default 6
        At most this many distinct values, else None. [1]
    rel : float, default 1e-3
        Values closer than `rel` times their size are one. [1]

    Returns
    -------
    list of float or None
        Sorted, ascending. [unit of values]
    """
    vals = np.sort(np.unique(values[np.isfinite(values)]))
    out = []
    for v in vals:
        if not out or abs(v - out[-1]) > rel * max(abs(v), 1e-12):
            out.append(v)
    if len(out) > max_distinct:
        return None
    return out


def close_to(a, b, rel=1e-3):
    """Where `a` is within `rel` of `b` (relative to `b`).

    Parameters
    ----------
    a : numpy.ndarray
        The values. [any unit]
    b : float or numpy.ndarray
        The reference. [unit of a]
    rel : float, default 1e-3
        Relative tolerance. [1]

    Returns
    -------
    numpy.ndarray of bool
    """
    return np.abs(a - b) <= rel * np.maximum(np.abs(b), 1e-12)


def errorbar(ax, x, y, yerr, i, lab, filled=True, xerr=None):
    """Points with error bars in the i-th series' colour and marker.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw. [-]
    x, y : numpy.ndarray
        The points. [units of the axes]
    yerr, xerr : numpy.ndarray or None
        Their errors; NaN draws no bar, all NaN or None none at all. [units of the axes]
    i : int
        The series: its colour and marker. [1]
    lab : str or None
        Legend label. [-]
    filled : bool, default True
        Filled markers; open (white) when False.

    Returns
    -------
    str
        The colour drawn with.
    """
    yerr = (
        None
        if yerr is None or not np.any(np.isfinite(yerr))
        else np.where(np.isfinite(yerr), yerr, 0)
    )
    if xerr is not None and not np.any(np.isfinite(xerr)):
        xerr = None
    elif xerr is not None:
        xerr = np.where(np.isfinite(xerr), xerr, 0)
    color = COLORS[i % len(COLORS)]
    ax.errorbar(
        x,
        y,
        yerr=yerr,
        xerr=xerr,
        fmt=MARKERS[i % len(MARKERS)],
        color=color,
        mfc=color if filled else "white",
        ecolor=color,
        elinewidth=0.8,
        label=lab,
        linestyle="none",
    )
    return color


def legend_below(fig, axes, ncol=3):
    """One legend under the bottom axes of `axes` (never over the data).

    The legend hangs below the axes' x label at a fixed distance in points, inside the axes'
    layout box, so constrained layout makes room for it at any figure or page size.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure. [-]
    axes : matplotlib.axes.Axes or sequence of them
        Whose labelled artists the legend lists (each label once); it hangs below the last.
        [-]
    ncol : int, default 3
        At most this many columns. [1]
    """
    axes = list(np.atleast_1d(axes))
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        # ~3.4 font sizes clear the tick labels and the x label.
        axes[-1].legend(
            handles,
            labels,
            loc="upper center",
            bbox_to_anchor=(0.5, 0.0),
            borderaxespad=3.4,
            ncol=min(ncol, len(handles)),
            frameon=False,
        )
