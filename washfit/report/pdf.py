"""The PDF report: the HTML report's content as A4 pages (matplotlib ``PdfPages``).

Text pages carry the tables (monospaced, wrapped to the page), figure pages one figure each with
its caption. Metadata are fixed (no creation or modification date), so the same results give the
same bytes.
"""

from __future__ import annotations

import textwrap
import types
import unicodedata
from contextlib import contextmanager
from typing import NamedTuple

import matplotlib
from fontTools import subset as _ft_subset
from matplotlib import _text_helpers
from matplotlib import colors as mcolors
from matplotlib.artist import Artist
from matplotlib.backends import _backend_pdf_ps, backend_pdf
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.ft2font import FaceFlags, FT2Font, LoadFlags
from matplotlib.text import Text

import washfit
from washfit.core.docs import fill_doc
from washfit.report.figures import all_figures
from washfit.report.load import as_results
from washfit.report.tables import Section, build_sections, campaign_name, key_results, status_counts

__all__ = ["A4", "pdf_metadata", "write_parts", "write_pdf"]

#: Page size, portrait. [inch]
A4 = (8.27, 11.69)
_MONO = "DejaVu Sans Mono"
_FONT = 7.6  # table font size [pt]
_LINE = 1.32 * _FONT / 72 / A4[1]  # line height as a fraction of the page
_CHARS = 112  # characters per line of monospaced text at _FONT on A4 with margins
_TOP, _BOTTOM, _LEFT = 0.95, 0.05, 0.07
_COLOR = {"warn": "#8a5a00", "fail": "#b00020", "extrap": "#5b2a9a", "": "black"}


def pdf_metadata(title="washfit campaign report"):
    """PDF document info without dates, so that output is reproducible.

    Parameters
    ----------
    title : str, optional
        The document's title.

    Returns
    -------
    dict
    """
    return {
        "Title": title,
        "Creator": f"washfit {washfit.__version__}",
        "CreationDate": None,
        "ModDate": None,
    }


# ----------------------------------------------------------------------------- layout


def _wrap(text, width):
    return textwrap.wrap(str(text), width=width, break_long_words=True, break_on_hyphens=False) or [
        ""
    ]


def _table_lines(table):
    """A Table as lines of (text, style): title, header, rule, rows (wrapped to the page)."""
    cols = [str(c) for c in table.columns]
    rows = [[str(x) for x in r] for r in table.rows]
    n = len(cols)
    # Headers may wrap at spaces: a column is as wide as its cells and its longest header word.
    widths = [
        max(
            [max((len(w) for w in cols[j].split()), default=1)]
            + [len(r[j]) for r in rows if j < len(r)]
        )
        for j in range(n)
    ]
    budget = _CHARS - 2 * (n - 1)
    # Shrink the widest columns until the table fits; cells then wrap onto several lines.
    while sum(widths) > budget and max(widths) > 6:
        j = widths.index(max(widths))
        widths[j] -= 1
    out = [(table.title, "h3")]

    def emit(cells, style):
        parts = [_wrap(cells[j] if j < len(cells) else "", widths[j]) for j in range(n)]
        for k in range(max(len(p) for p in parts)):
            line = "  ".join(
                (p[k] if k < len(p) else "").ljust(widths[j]) for j, p in enumerate(parts)
            )
            out.append((line.rstrip(), style))

    emit(cols, "th")
    out.append(("-" * min(_CHARS, sum(widths) + 2 * (n - 1)), "rule"))
    for r, cls in zip(rows, table.row_class):
        emit(r, cls or "")
    if table.note:
        for line in _wrap(table.note, _CHARS):
            out.append((line, "note"))
    out.append(("", ""))
    return out


def _section_lines(section):
    out = [(section.title, "h2")]
    for line in section.lines:
        out += [(x, "p") for x in _wrap(line, int(_CHARS * 0.9))] + [("", "")]
    for t in section.tables:
        out += _table_lines(t)
    return out


_STYLE = {
    "h1": dict(fontsize=17, weight="bold", family="DejaVu Sans", adv=2.6),
    "h2": dict(fontsize=12.5, weight="bold", family="DejaVu Sans", adv=2.1),
    "h3": dict(fontsize=9.5, weight="bold", family="DejaVu Sans", adv=1.6),
    "p": dict(fontsize=8.6, family="DejaVu Sans", adv=1.3),
    "th": dict(fontsize=_FONT, weight="bold", family=_MONO, adv=1.0),
    "rule": dict(fontsize=_FONT, family=_MONO, adv=1.0),
    "note": dict(fontsize=_FONT, family=_MONO, adv=1.0, style="italic", color="#555555"),
    "toc": dict(fontsize=8.6, family=_MONO, adv=1.35),
}


def _paginate(lines):
    """Split (text, style) lines into pages by their vertical advance."""
    pages, page, used = [], [], 0.0
    room = (_TOP - _BOTTOM) / _LINE
    for text, style in lines:
        adv = _STYLE.get(style, {"adv": 1.0})["adv"]
        # Keep headings with at least a few following lines.
        need = adv + (4 if style in ("h2", "h3") else 0)
        if page and used + need > room:
            pages.append(page)
            page, used = [], 0.0
        if not page and text == "" and style == "":
            continue
        page.append((text, style))
        used += adv
    if page:
        pages.append(page)
    return pages


def _page():
    fig = Figure(figsize=A4)
    FigureCanvasAgg(fig)
    return fig


def _footer(fig, number, total, name="campaign report"):
    fig.text(
        0.5,
        0.022,
        f"washfit {washfit.__version__} {name} — page {number} of {total}",
        ha="center",
        va="bottom",
        fontsize=7,
        color="#777777",
        family="DejaVu Sans",
    )


class _TextLines(Artist):
    """Lines of text, each left-aligned on its baseline at a place given on the page.

    Drawn as one ``fig.text`` per line would draw them (the same renderer calls in the same
    order, so the same PDF bytes), but a line of plain text is not laid out first: a Text
    measures its string (every glyph loaded by FreeType) only to align it, and a line
    left-aligned on its baseline needs no measure, which the text pages save. A line that may
    be mathtext (it holds a ``$``) is a Text.
    """

    def __init__(self):
        super().__init__()
        self.set_zorder(Text.zorder)  # drawn where the Text artists were: before the footer
        self.lines = []

    def add(self, x, y, text, color, **font):
        """Add line `text` at (`x`, `y`) [figure fraction]; `font`: FontProperties' keywords."""
        if "$" in text:
            t = Text(
                x,
                y,
                text,
                va="baseline",
                ha="left",
                color=color,
                fontproperties=FontProperties(**font),
            )
            t.set_figure(self.get_figure())
            t.set_transform(self.get_transform())
            self.lines.append(t)
        else:
            self.lines.append((x, y, text, mcolors.to_rgba(color), FontProperties(**font)))

    def draw(self, renderer):
        trans = self.get_transform()
        for line in self.lines:
            if isinstance(line, Text):
                line.draw(renderer)
                continue
            x, y, text, rgba, prop = line
            gc = renderer.new_gc()
            gc.set_foreground(rgba, isRGBA=True)
            px, py = trans.transform((x, y))
            renderer.draw_text(gc, px, py, text, prop, 0.0)
            gc.restore()


def _draw_text_page(lines):
    fig = _page()
    page = fig.add_artist(_TextLines())
    y = _TOP
    for text, style in lines:
        st = dict(_STYLE.get(style, {"fontsize": _FONT, "family": _MONO, "adv": 1.0}))
        adv = st.pop("adv")
        color = st.pop("color", _COLOR.get(style, "black"))
        y -= adv * _LINE
        if text:
            page.add(_LEFT, y, text, color, size=st.pop("fontsize"), **st)
    return fig


def _place_figure(result):
    """Put `result.figure` onto an A4 page: title, the figure, its caption.

    The figure keeps the layout it was rendered with (the HTML's PNG; laid out here once when it
    was not rendered), at its own size. Only a figure too large for the page is laid out again
    into the page's figure box.
    """
    from washfit.report.render import freeze_layout, place_on_page, was_frozen

    fig = result.figure
    top, width_frac, max_h = 0.93, 0.88, 0.70
    hfrac = (
        place_on_page(freeze_layout(fig), A4, top, max_h) if _fits(fig, width_frac, max_h) else None
    )
    if hfrac is None:
        w, h = fig.get_size_inches()
        hfrac = min(max_h, h * (A4[0] * width_frac / w) / A4[1])
        fig.set_size_inches(*A4)
        if fig.get_layout_engine() is not None or was_frozen(fig):  # constrained layout, anew
            fig.set_layout_engine("constrained", rect=(0.06, top - hfrac, width_frac, hfrac))
    fig.text(
        0.06, 0.955, result.title, fontsize=12, weight="bold", family="DejaVu Sans", va="baseline"
    )
    y = top - hfrac - 0.025
    for line in _wrap(result.caption, 105):
        fig.text(0.07, y, line, fontsize=9, family="DejaVu Sans", va="top")
        y -= 1.35 * 9 / 72 / A4[1]
    return fig


def _fits(fig, width_frac, max_h):
    # Whether the figure at its own size fits the page's figure box (else it is laid out anew).
    w, h = fig.get_size_inches()
    return w <= width_frac * A4[0] and h <= max_h * A4[1]


# ----------------------------------------------------------------------------- fonts

#: OpenType tables a PDF viewer never reads from an embedded TrueType font: glyph substitution
#: and positioning (the text is laid out when the PDF is written), kerning and math layout.
_LAYOUT_TABLES = ("GSUB", "GPOS", "GDEF", "kern", "MATH")


class _LeanOptions(_ft_subset.Options):
    # fontTools' subsetting options as matplotlib sets them, the layout tables dropped.
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.drop_tables = [*self.drop_tables, *_LAYOUT_TABLES]


@contextmanager
def _module_seen_as(user, name, **overrides):
    # While inside, `user`'s module attribute `name` is a copy of that module with `overrides`
    # (the module itself is untouched, so nothing else sees the change); restored on leaving.
    original = getattr(user, name)
    setattr(user, name, types.SimpleNamespace(**{**vars(original), **overrides}))
    try:
        yield
    finally:
        setattr(user, name, original)


@contextmanager
def _lean_font_subsets():
    """While inside, the PDF's Type 42 fonts are subset without their layout tables.

    matplotlib subsets each embedded font with fontTools when the PDF is closed, keeping the
    GSUB/GPOS tables and the glyphs they reach, which is most of what the fonts cost. Without
    them the glyphs' outlines and widths are the same. Where
    matplotlib's PDF backend does not subset through ``fontTools.subset.Options`` (other
    versions), nothing changes.
    """
    if getattr(_backend_pdf_ps, "subset", None) is not _ft_subset:
        yield
        return
    with _module_seen_as(_backend_pdf_ps, "subset", Options=_LeanOptions):
        yield


class _Glyph(NamedTuple):
    # One glyph of a line, as matplotlib's text layout gives it (ft2font.LayoutItem's fields).
    ft_object: object
    char: str
    glyph_index: int
    x: float
    y: float
    prev_kern: float


def _monospaced_layout(string, font):
    # The layout of `string` in a monospaced `font`, from the layout of its first two
    # characters: every glyph has the same advance and the same (sub-unit rounding) kerning to
    # the one before. None when that may not hold: a glyph missing from the font (another font
    # would draw it), a combining or format character (placed against its neighbour).
    if len(string) < 3 or not font.face_flags & FaceFlags.FIXED_WIDTH:
        return None
    first = font._layout(string[:2], LoadFlags.NO_HINTING)
    if (
        len(first) != 2
        or first[0].x
        or first[0].y
        or first[1].y
        or first[0].ft_object is not first[1].ft_object
    ):
        return None
    ft, step, kern = first[0].ft_object, first[1].x, first[1].prev_kern
    glyphs = []
    for i, c in enumerate(string):
        gid = ft.get_char_index(ord(c))
        if not gid or unicodedata.combining(c) or unicodedata.category(c) in ("Mn", "Me", "Cf"):
            return None
        glyphs.append(_Glyph(ft, c, gid, i * step, 0.0, kern if i else 0.0))
    return glyphs


def _layout_unloaded(string, font, *, features=None, language=None):
    # matplotlib's text layout (glyphs, positions, kerning), without loading each glyph's
    # outline into the font as ``_text_helpers.layout`` does for its raster users; a line in a
    # monospaced font from the layout of its first two characters.
    if features is None and language is None:
        glyphs = _monospaced_layout(string, font)
        if glyphs is not None:
            return glyphs
    return font._layout(string, LoadFlags.NO_HINTING, features=features, language=language)


@contextmanager
def _lean_text_layout():
    """While inside, the PDF backend lays text out without loading every glyph's outline.

    Its ``draw_text`` takes from each glyph of the layout only its index, place and kerning
    (the outline goes into the font file, from fontTools), so loading it into FreeType, a good
    part of the text's cost, is skipped. A line in a monospaced font (the tables) is laid out
    from its first two characters (every glyph has the same advance): the other glyphs need no
    shaping. The PDF bytes are the same (tested on every line of a report). Where the backend or
    the font has no such layout (other matplotlib versions),
    nothing changes.
    """
    if (
        getattr(backend_pdf, "_text_helpers", None) is not _text_helpers
        or not hasattr(_text_helpers, "layout")
        or not hasattr(FT2Font, "_layout")
    ):
        yield
        return
    with _module_seen_as(backend_pdf, "_text_helpers", layout=_layout_unloaded):
        yield


# ----------------------------------------------------------------------------- document


def _title_lines(res, sections, figures, page_of):
    out = [("washfit campaign report", "h1")]
    camp = campaign_name(res)
    if camp:
        out.append((f"Campaign: {camp}", "p"))
    counts = status_counts(res)
    if counts:
        out.append(
            (
                (
                    f"Runs: {counts['ok']} ok, {counts['warn']} with warnings, {counts['failed']} "
                    "failed"
                ),
                "p",
            )
        )
    for line in key_results(res):
        out += [(x, "p") for x in _wrap(line, int(_CHARS * 0.95))]
    out.append(("", ""))
    out.append(("Contents", "h2"))
    for key, title in page_of["order"]:
        out.append((f"{title[:90]:<92}{page_of[key]:>4}", "toc"))
    missing = [f for f in figures if not f.ok]
    if missing:
        out.append(("", ""))
        out.append(("Figures left out", "h3"))
        for f in missing:
            for i, line in enumerate(_wrap(f"{f.title}: {f.reason}", _CHARS - 2)):
                out.append((("  " if i else "- ") + line, "p"))
    return out


@fill_doc
def write_parts(
    path, parts, title_lines, title="washfit campaign report", name="campaign report", prepare=None
):
    """Write a report's pages: a title page, then each part (a section's text pages, a figure).

    Parameters
    ----------
    path : str or path-like
        Destination file (written directly: wrap in ``washfit.core.atomic.atomic_path``).
    parts : list of Section or FigureResult
        In page order; figures that were not drawn are left out.
    title_lines : callable
        ``title_lines(page_of)`` -> (text, style) lines of the title page, given ``page_of``: part
        key -> page number, and ``page_of["order"]``: (key, title) of every part.
    title : str, optional
        The PDF's title (metadata).
    name : str, optional
        The document's name in the page footers.
    prepare : callable, optional
        Called with each figure (FigureResult) just before its page, e.g. to give it its layout
        (:meth:`washfit.report.render.Drawing.freeze`).

    %(pages_written)s

    Raises
    ------
    OSError
        When `path` cannot be written.
    """
    parts = [p for p in parts if isinstance(p, Section) or p.ok]
    pages = [_paginate(_section_lines(p)) if isinstance(p, Section) else [p] for p in parts]
    # Page numbers (the title page is page 1; the contents fit on it).
    page_of, order, n = {}, [], 2
    for p, pg in zip(parts, pages):
        page_of[p.key] = n
        order.append((p.key, p.title))
        n += len(pg)
    total = n - 1
    page_of["order"] = order
    # A report with very many figures left out: keep the title page to one page.
    title_page = _paginate(title_lines(page_of))[0]
    number = 0
    # TrueType (Type 42) fonts keep the PDF's text selectable and searchable.
    with (
        matplotlib.rc_context({"pdf.fonttype": 42}),
        _lean_font_subsets(),
        _lean_text_layout(),
        PdfPages(path, metadata=pdf_metadata(title)) as pdf,
    ):

        def emit(fig):
            nonlocal number
            number += 1
            _footer(fig, number, total, name)
            pdf.savefig(fig)

        emit(_draw_text_page(title_page))
        for p, pg in zip(parts, pages):
            for page in pg:
                if isinstance(p, Section):
                    emit(_draw_text_page(page))
                else:
                    emit(_place_figure(prepare(page) if prepare else page))
    return number


@fill_doc
def write_pdf(results, path, figures=None, scan_figures=(), sections=None, prepare=None):
    """Write the PDF report to `path` (directly: wrap in ``washfit.core.atomic.atomic_path``).

    Parameters
    ----------
    %(results)s
    path : str or path-like
        Destination file.
    figures : list of FigureResult, optional
        Default :func:`washfit.report.figures.all_figures`. Each is moved onto an A4 page with
        the layout it has (:mod:`washfit.report.render`), which changes the figure: render it
        elsewhere (e.g. the HTML) before this, not after.
    scan_figures : list of FigureResult, optional
        The lab profile scans' figures (:mod:`washfit.report.profile_figures`), after their section.
    sections : dict of Section, optional
        The report's text (:func:`washfit.report.tables.build_sections`), when already built.
    prepare : callable, optional
        Called with each figure before its page (see :func:`write_parts`).

    %(pages_written)s

    Raises
    ------
    washfit.core.errors.WashfitError
        When a path is given that is not a results folder.
    OSError
        When `path` cannot be written.
    """
    res = as_results(results)
    figures = all_figures(res) if figures is None else figures
    sections = build_sections(res) if sections is None else sections
    parts = [
        sections["campaign"],
        sections["constants"],
        *figures,
        sections["stability"],
        sections["design"],
    ]
    if "scans" in sections:
        parts += [sections["scans"], *scan_figures]
    parts += [sections["quality"], sections["provenance"]]
    return write_parts(
        path, parts, lambda page_of: _title_lines(res, sections, figures, page_of), prepare=prepare
    )
