"""The HTML report: one self-contained page (figures as PNG data URIs, CSS inline).

Rendered with Jinja2 and autoescaping on: run names, reasons and properties come from lab files
and are shown as text, never interpreted as markup.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import jinja2

import washfit
from washfit.core.docs import fill_doc
from washfit.report.figures import all_figures
from washfit.report.load import as_results
from washfit.report.tables import build_sections, campaign_name, key_results, status_counts

__all__ = ["MAX_WIDTH_PX", "figure_entries", "figure_png", "png_dpi", "render_html"]

#: Figures are rendered at most this wide (the page is ~1000 px wide), which caps their size. [px]
MAX_WIDTH_PX = 900
_DPI = 125
_TEMPLATES = Path(__file__).with_name("templates")


def figure_png(fig, max_width_px=MAX_WIDTH_PX, dpi=_DPI):
    """Render `fig` to PNG bytes at a resolution capped to `max_width_px`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    max_width_px : int, default 900
        Largest width of the image. [px]
    dpi : float, default 125
        Resolution when the width allows it. [px inch-1]

    Returns
    -------
    bytes
        PNG, without timestamp metadata (the same figure gives the same bytes).
    int, int
        Width and height. [px]

    Raises
    ------
    ValueError
        When matplotlib cannot render the figure.
    """
    w_in, h_in = fig.get_size_inches()
    dpi = png_dpi(fig, max_width_px, dpi)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    width, height = round(w_in * dpi), round(h_in * dpi)
    return buf.getvalue(), width, height


def png_dpi(fig, max_width_px=MAX_WIDTH_PX, dpi=_DPI):
    """The resolution :func:`figure_png` renders `fig` at.

    Parameters
    ----------
    fig, max_width_px, dpi
        As :func:`figure_png`. [-, px, px inch-1]

    Returns
    -------
    float
        Resolution. [px inch-1]
    """
    return min(dpi, max_width_px / fig.get_size_inches()[0])


def _environment():
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_TEMPLATES)),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def figure_entries(figures, pngs=None):
    """The template's entry of each figure: its key, title, caption or reason, and its PNG.

    Parameters
    ----------
    figures : list of FigureResult
        The figures, in page order. [-]
    pngs : dict, optional
        ``id(FigureResult) -> (png, width, height)`` of figures already rendered; the others
        are rendered here (:func:`figure_png`). [-]

    Returns
    -------
    list of dict
        One a figure: ``key``, ``title``, ``ok``, ``caption``, ``reason``, and for a drawn
        figure ``src`` (a PNG data URI), ``width`` and ``height`` [px].
    """
    figs = []
    for f in figures:
        entry = {
            "key": f.key,
            "title": f.title,
            "ok": f.ok,
            "caption": f.caption,
            "reason": f.reason,
        }
        if f.ok:
            png, w, h = pngs[id(f)] if pngs and id(f) in pngs else figure_png(f.figure)
            entry.update(
                src="data:image/png;base64," + base64.b64encode(png).decode("ascii"),
                width=w,
                height=h,
            )
        figs.append(entry)
    return figs


@fill_doc
def render_html(results, figures=None, scan_figures=(), sections=None, pngs=None):
    """The report as one HTML string.

    Parameters
    ----------
    %(results)s
    figures : list of FigureResult, optional
        Figures to embed; default :func:`washfit.report.figures.all_figures`.
    scan_figures : list of FigureResult, optional
        The lab profile scans' figures, shown with their section.
    sections : dict of Section, optional
        The report's text (:func:`washfit.report.tables.build_sections`), when already built.
    pngs : dict, optional
        ``id(FigureResult) -> (png, width, height)`` of figures already rendered
        (:func:`washfit.report.render.render_pngs`); the others are rendered here.

    Returns
    -------
    str

    Raises
    ------
    washfit.core.errors.WashfitError
        When a path is given that is not a results folder.
    jinja2.TemplateError
        When the template is broken (a packaging error, not a user error).
    """
    res = as_results(results)
    figures = all_figures(res) if figures is None else figures
    figs = figure_entries(figures, pngs)
    scan_figs = figure_entries(scan_figures, pngs)
    sections = build_sections(res) if sections is None else sections
    toc = [
        {"key": "campaign", "title": sections["campaign"].title, "children": []},
        {"key": "constants", "title": sections["constants"].title, "children": []},
        {"key": "figures", "title": "Figures", "children": figs},
        {"key": "stability", "title": sections["stability"].title, "children": []},
        {"key": "design", "title": sections["design"].title, "children": []},
        *(
            [{"key": "scans", "title": sections["scans"].title, "children": scan_figs}]
            if "scans" in sections
            else []
        ),
        {"key": "quality", "title": sections["quality"].title, "children": []},
        {"key": "provenance", "title": sections["provenance"].title, "children": []},
    ]
    template = _environment().get_template("report.html.j2")
    return template.render(
        title="washfit campaign report",
        version=washfit.__version__,
        campaign=str(campaign_name(res)),
        counts=status_counts(res),
        key_lines=key_results(res),
        toc=toc,
        sections=sections,
        figures=figs,
        scans=sections.get("scans"),
        scan_figures=scan_figs,
    )
