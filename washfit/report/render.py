"""Each figure of a report laid out once: its PNG and its PDF page come from that one layout.

A report figure uses constrained layout: on every ``savefig`` of a figure with a layout engine
(any, even matplotlib's placeholder) matplotlib first draws the whole figure with rendering off
to lay it out, then draws it again. :func:`render_png` runs the layout engine itself, at the
PNG's resolution with the canvas' renderer (as that first draw would, without the draw: the
same PNG bytes), freezes that layout (the axes keep their positions, the engine is removed)
and renders the PNG in one draw; the PDF then places the same figure, at the same size, onto
its A4 page (:func:`place_on_page`) by moving its axes, and draws it once. The PDF page
therefore shows the figure exactly as the HTML does: one layout and two draws per figure
instead of four draws.

:class:`Drawing` does this for a whole report, optionally with worker processes: the workers
(forked, so nothing is imported again) draw the figures, render their PNGs and send back each
PNG and the axes' positions of its layout; this process draws the same figures (cheap next to a
layout), writes the PDF's text pages meanwhile, and gives each figure its worker's layout before
its PDF page. A figure is laid out once either way, and the outputs are the same bytes.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
import threading
import weakref
from concurrent.futures import ProcessPoolExecutor
from typing import NamedTuple

from matplotlib.layout_engine import PlaceHolderLayoutEngine
from matplotlib.transforms import Bbox

from washfit.core.workers import die_with_parent
from washfit.report.html import figure_png, png_dpi

__all__ = [
    "Drawing",
    "Rendered",
    "apply_layout",
    "default_workers",
    "freeze_layout",
    "layout_of",
    "place_on_page",
    "render_png",
    "was_frozen",
]

log = logging.getLogger(__name__)


class Rendered(NamedTuple):
    """A figure's PNG as the HTML embeds it.

    Attributes
    ----------
    png : bytes
        The image, without timestamp metadata.
    width, height : int
        Its size. [px]
    """

    png: bytes
    width: int
    height: int


def freeze_layout(fig):
    """Keep `fig`'s current axes positions: no layout engine runs on later draws (it is removed).

    When the figure's layout engine has not run since the figure was made (it was never drawn),
    it runs once here, at the figure's own resolution.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, changed in place.

    Returns
    -------
    matplotlib.figure.Figure
        `fig`.
    """
    if _has_layout(fig):
        fig.draw_without_rendering()
        _freeze(fig)
    return fig


def _has_layout(fig):
    engine = fig.get_layout_engine()
    return engine is not None and not isinstance(engine, PlaceHolderLayoutEngine)


#: Figures whose layout engine was removed by a freeze (they were laid out by one).
_FROZEN = weakref.WeakSet()


def _freeze(fig):
    # No layout engine at all, not even matplotlib's placeholder: with any engine set, savefig
    # draws the whole figure once more (renderer disabled) before drawing it.
    fig.set_layout_engine(None)
    _FROZEN.add(fig)


def was_frozen(fig):
    """Whether `fig`'s layout engine was removed by :func:`freeze_layout` or a PNG render.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    bool
    """
    return fig in _FROZEN


def render_png(fig):
    """`fig` as PNG (:func:`washfit.report.html.figure_png`), its layout frozen afterwards.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (laid out by this draw, then frozen).

    Returns
    -------
    Rendered

    Raises
    ------
    ValueError
        When matplotlib cannot render the figure.
    """
    if _has_layout(fig):
        _lay_out(fig, png_dpi(fig))
    png, width, height = figure_png(fig)
    return Rendered(png, width, height)


def _lay_out(fig, dpi):
    # The layout savefig would make at `dpi`, made without savefig: savefig runs the engine
    # inside a whole draw with rendering disabled, then draws the figure; without that first
    # draw the PNGs are the same bytes, for less work. The same renderer (the canvas', at
    # `dpi`) measures the text.
    dpi0 = fig.dpi
    fig.dpi = dpi
    try:
        fig.get_layout_engine().execute(fig)
    except ValueError:  # as Figure.draw does: the figure is then drawn as it is
        pass
    finally:
        fig.dpi = dpi0
    _freeze(fig)


def place_on_page(fig, page, top, max_height):
    """Move `fig`, laid out at its own size, onto a page `page` inches large, centred across.

    Only the figure's size and its axes' positions change (each axes keeps its size and place
    in inches), so the page shows the figure's frozen layout unchanged.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure whose layout is frozen (or has no layout engine).
    page : (float, float)
        Page width and height. [inch]
    top : float
        Top of the figure on the page, as a fraction of the page's height. [1]
    max_height : float
        Largest height the figure may take, as a fraction of the page's height. [1]

    Returns
    -------
    float or None
        The height the figure takes, as a fraction of the page's height [1]; None (and `fig`
        unchanged) when it does not fit, or holds figure-level artists this cannot move.
    """
    w, h = fig.get_size_inches()
    movable = not (
        fig.texts or fig.legends or fig.lines or fig.patches or fig.images or fig.subfigs
    )
    if not movable or _has_layout(fig) or w > page[0] or h > max_height * page[1]:
        return None
    left, bottom = (page[0] - w) / 2, top * page[1] - h
    # Read every position first: twinned axes share theirs, and setting one moves the others.
    boxes = [(ax, ax.get_position(original=True)) for ax in fig.axes]
    for ax, b in boxes:
        inches = [left + b.x0 * w, bottom + b.y0 * h, left + b.x1 * w, bottom + b.y1 * h]
        ax._set_position(
            Bbox.from_extents(
                inches[0] / page[0], inches[1] / page[1], inches[2] / page[0], inches[3] / page[1]
            )
        )
    fig.set_size_inches(*page)
    return h / page[1]


def layout_of(fig):
    """The positions of `fig`'s axes, as :func:`apply_layout` takes them.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A laid-out figure.

    Returns
    -------
    list of (list of float, list of float)
        Per axes of ``fig.axes``: original and active position (x0, y0, x1, y1). [1]
    """
    return [
        (list(ax.get_position(original=True).extents), list(ax.get_position().extents))
        for ax in fig.axes
    ]


def apply_layout(fig, boxes):
    """Give `fig`'s axes the positions `boxes` (from :func:`layout_of`) and freeze the layout.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The same figure as the one `boxes` were read from, drawn anew (not yet laid out).
    boxes : list
        From :func:`layout_of`.

    Returns
    -------
    bool
        False (and `fig` unchanged) when `fig` has another number of axes than `boxes`.
    """
    if len(boxes) != len(fig.axes):
        return False
    for ax, (original, active) in zip(fig.axes, boxes):
        ax._set_position(Bbox.from_extents(*original), which="original")
        ax._set_position(Bbox.from_extents(*active), which="active")
    if _has_layout(fig):
        _freeze(fig)
    return True


def default_workers():
    """Worker processes worth starting for a report: one, and more while CPUs are idle.

    One worker whenever there are two CPUs, however busy: the work is split between it and
    this process, not repeated (a worker's layout is given to this process's figure), so the
    CPU time is the same and the report takes less wall time. On a machine loaded by other
    processes the worker gets its share of the CPUs as any process does (``washfit bench
    report`` measures it under load). More workers only while the load average leaves CPUs
    idle: this process keeps one CPU for the PDF; at most 3 workers. None (0) on one CPU,
    off Linux (the workers are forked, which only Linux does safely with these libraries), in a
    daemon process (which may not have children) and while other threads run in this process
    (a fork copies none of them, nor what locks they hold).

    Returns
    -------
    int
        Workers. [1]
    """
    if not _can_fork() or threading.active_count() > 1:
        return 0
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    idle = int(cpus - os.getloadavg()[0])
    return max(0, min(cpus - 1, 3, max(idle, 1)))


def _can_fork():
    return (
        sys.platform.startswith("linux")
        and "fork" in multiprocessing.get_all_start_methods()
        and not multiprocessing.current_process().daemon
    )


# What the forked workers draw: (results, builders), set before the pool forks them.
_JOB = None


def _text_task():
    # In a worker: the report's text (tables), while this process draws the figures.
    res, _, text = _JOB
    return text(res)


def _render_task(k):
    # In a worker: draw the figures of builder `k`, render their PNGs; send PNGs and layouts.
    res, builders, _ = _JOB
    out = []
    for f in builders[k](res):
        out.append((render_png(f.figure), layout_of(f.figure)) if f.ok else None)
    return out


class Drawing:
    """A report's figures, each laid out once; their PNGs and layouts from workers, or here.

    Use as a context manager (the workers stop on leaving it).

    Parameters
    ----------
    res : Results
        The loaded results the figures are drawn from.
    builders : list of callable
        ``builder(res) -> list of FigureResult`` in report order
        (:func:`washfit.report.figures.figure_builders`).
    workers : int, default 0
        Worker processes (forked); 0 draws and renders everything in this process. [1]
    text : callable, optional
        ``text(res)``: the report's text (e.g. :func:`washfit.report.tables.build_sections`),
        built by a worker first when there are workers (see :meth:`text`).

    Attributes
    ----------
    workers : int
        Worker processes started (0 where they cannot be: see :func:`default_workers`). [1]
    groups : list of list of FigureResult
        Each builder's figures (drawn in this process).
    figures : list of FigureResult
        Every figure, in report order.
    """

    def __init__(self, res, builders, workers=0, text=None):
        global _JOB
        self._pool, self._futures, self._text, self.workers = None, [], None, 0
        self._res, self._text_fn = res, text
        if workers > 0 and len(builders) > 1 and _can_fork():
            _JOB = (res, builders, text)
            try:
                self._pool = ProcessPoolExecutor(
                    workers,
                    mp_context=multiprocessing.get_context("fork"),
                    initializer=die_with_parent,
                    initargs=(os.getpid(),),
                )
                if text is not None:
                    self._text = self._pool.submit(_text_task)
                self._futures = [self._pool.submit(_render_task, k) for k in range(len(builders))]
                self.workers = workers
            except (OSError, RuntimeError) as exc:  # no processes to be had: all of it here
                log.debug("report workers not started (%s); drawing here", exc)
                self.__exit__(None, None, None)
                self._futures, self._text, self.workers = [], None, 0
        self.groups = [build(res) for build in builders]
        self.figures = [f for g in self.groups for f in g]
        self._where = {id(f): (k, j) for k, g in enumerate(self.groups) for j, f in enumerate(g)}
        self._pngs = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        global _JOB
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool, _JOB = None, None
        return False

    def text(self):
        """The report's text: ``text(res)``, from the worker that built it, or built here.

        Returns
        -------
        object
            What `text` returns.
        """
        if self._text is not None:
            try:
                return self._text.result()
            except Exception as exc:  # noqa: BLE001 - a failed worker: this process builds it
                log.debug("report text worker failed (%s); building it here", exc)
        return self._text_fn(self._res)

    def _from_worker(self, f):
        # The worker's (Rendered, layout) of figure f, or None (no worker, or it failed).
        if self._pool is None or id(f) not in self._where:
            return None
        k, j = self._where[id(f)]
        try:
            part = self._futures[k].result()
        except Exception as exc:  # noqa: BLE001 - a failed worker: this process draws instead
            log.debug("report figure worker failed (%s); rendering here", exc)
            return None
        return part[j] if j < len(part) else None

    def freeze(self, f):
        """Lay figure `f` out once (its worker's layout, or its PNG rendered here) and freeze it.

        Parameters
        ----------
        f : FigureResult
            A figure of :attr:`figures` (others are laid out and frozen as they are).

        Returns
        -------
        FigureResult
            `f`.
        """
        if f.ok and id(f) not in self._pngs:
            done = self._from_worker(f)
            if done is not None and apply_layout(f.figure, done[1]):
                self._pngs[id(f)] = done[0]
            else:
                self._pngs[id(f)] = render_png(f.figure)
        return f

    def pngs(self):
        """Every drawn figure's PNG, laid out once (see :meth:`freeze`).

        Returns
        -------
        dict
            ``id(FigureResult) -> Rendered``.
        """
        for f in self.figures:
            self.freeze(f)
        return dict(self._pngs)
