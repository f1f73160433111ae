"""Campaign reports: one self-contained HTML page and one PDF, with the paper's figures.

``build_report(out_dir)`` reads the saved results of ``washfit analyze`` (runs.csv, groups.csv,
gcheck.csv, constants.json, stability.json, summary.json; any may be missing) and writes
``report.html`` and ``report.pdf`` beside them, atomically. Nothing is recomputed.

Modules::

    load      read a results folder into pandas / dicts, tolerant of missing files
    style     the plotting style and helpers of every figure (sizes, colours, FigureResult)
    figures   one plotting function per figure of the paper (4 to 9)
    tables    the report's tables (shared by HTML and PDF)
    html      the HTML page (Jinja2, autoescaped, figures as PNG data URIs)
    pdf       the PDF (matplotlib PdfPages, reproducible bytes)
    render    each figure laid out once, its PNG and PDF page from that layout; worker processes
"""

from __future__ import annotations

from pathlib import Path

from washfit.core.atomic import atomic_path, write_text
from washfit.report.load import ReportInputError, Results, load_results

__all__ = ["ReportInputError", "Results", "build_report", "load_results"]


def build_report(
    out_dir, html_name="report.html", pdf_name="report.pdf", results=None, workers=None
):
    """Build ``report.html`` and ``report.pdf`` in `out_dir` from the campaign's results.

    Each figure is laid out once; its PNG (in the HTML) and its PDF page come from that layout
    (:mod:`washfit.report.render`).

    Parameters
    ----------
    out_dir : str or path-like
        A results folder written by ``washfit analyze``. [-]
    html_name, pdf_name : str
        File names of the two reports inside `out_dir`. [-]
    results : Results, optional
        The results in memory (``washfit analyze`` passes its records); default: read from
        `out_dir` with :func:`load_results`. [-]
    workers : int, optional
        Worker processes drawing the figures' PNGs while this process writes the PDF; 0: none.
        Default :func:`washfit.report.render.default_workers` (one on two CPUs or more, however
        busy; more while CPUs are idle, at most 3). The reports are the same bytes for any
        value. [1]

    Returns
    -------
    pathlib.Path, pathlib.Path
        The HTML and PDF paths.

    Raises
    ------
    washfit.report.ReportInputError
        When `out_dir` is not a folder.
    OSError
        When a report cannot be written (the previous file is then intact).
    """
    # Imported here so that `import washfit.report` stays light. The figures draw on Agg
    # canvases of their own (no pyplot), so no GUI backend is ever touched.
    from washfit.report.figures import figure_builders
    from washfit.report.html import render_html
    from washfit.report.pdf import write_pdf
    from washfit.report.render import Drawing, default_workers
    from washfit.report.tables import build_sections

    out_dir = Path(out_dir)
    res = results if results is not None else load_results(out_dir)
    html_path, pdf_path = out_dir / html_name, out_dir / pdf_name
    builders = figure_builders()
    scans = getattr(res, "scans", None) is not None
    if scans:
        builders.append(_scan_figures)
    workers = default_workers() if workers is None else int(workers)
    with Drawing(res, builders, workers, text=build_sections) as drawing:
        figures = [f for g in drawing.groups[: len(figure_builders())] for f in g]
        scan_figures = drawing.groups[-1] if scans else []
        sections = drawing.text()
        # The PDF first: its text pages are written while the workers render the PNGs, and each
        # figure is frozen in its (one) layout before its page.
        with atomic_path(pdf_path) as tmp:
            write_pdf(
                res,
                tmp,
                figures=figures,
                scan_figures=scan_figures,
                sections=sections,
                prepare=drawing.freeze,
            )
        pngs = drawing.pngs()
    write_text(
        html_path,
        render_html(res, figures=figures, scan_figures=scan_figures, sections=sections, pngs=pngs),
    )
    return html_path, pdf_path


def _scan_figures(res):
    # The lab profile scans' figures (washfit.report.profile_figures), when the campaign has scans.
    if getattr(res, "scans", None) is None:
        return []
    from washfit.report.profile_figures import all_figures as scan_figures

    return scan_figures(res.scans.series, res.scans.spectra)
