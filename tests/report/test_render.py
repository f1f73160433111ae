"""Each report figure laid out once (washfit.report.render, issue 16 item 2).

Its PNG lays it out; that layout is frozen and the PDF page shows the same figure, moved onto
A4, not laid out again. Worker processes change no byte of the reports.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties

from washfit.report import build_report, figures, load_results
from washfit.report.pdf import A4, _place_figure
from washfit.report.render import Drawing, apply_layout, layout_of, render_png
from washfit.report.tables import build_sections


def _inches(fig):
    # Every axes' box in inches: (x0, y0, width, height).
    w, h = fig.get_size_inches()
    return np.array(
        [
            [b.x0 * w, b.y0 * h, b.width * w, b.height * h]
            for b in (ax.get_position(original=True) for ax in fig.axes)
        ]
    )


def test_frozen_layout_renders_the_same_png(report_results):
    fig = figures.plot_b_c(load_results(report_results)).figure
    first = render_png(fig)
    # No engine at all (a placeholder would make savefig draw the figure twice).
    assert fig.get_layout_engine() is None
    # Drawn again without a layout engine run, the figure is the same image.
    assert render_png(fig).png == first.png


def test_pdf_page_moves_the_figure_without_laying_it_out_again(report_results):
    res = load_results(report_results)
    for plot in (figures.plot_chi, figures.plot_omega_c, figures.plot_k_comparison):
        result = plot(res)
        render_png(result.figure)
        before, size = _inches(result.figure), result.figure.get_size_inches()
        _place_figure(result)
        after = _inches(result.figure)
        assert tuple(result.figure.get_size_inches()) == pytest.approx(A4)
        # Same sizes, one common shift: centred across the page, its top at 93 % of the page.
        np.testing.assert_allclose(after[:, 2:], before[:, 2:], rtol=0, atol=1e-9)
        shift = after[:, :2] - before[:, :2]
        np.testing.assert_allclose(shift, shift[:1].repeat(len(shift), 0), rtol=0, atol=1e-9)
        assert shift[0, 0] == pytest.approx((A4[0] - size[0]) / 2)
        assert shift[0, 1] == pytest.approx(0.93 * A4[1] - size[1])


def test_a_figure_too_large_for_the_page_is_laid_out_into_it():
    fig = Figure(figsize=(12, 5), layout="constrained")
    fig.add_subplot().plot([0, 1], [0, 1])
    result = figures.FigureResult("big", "a big figure", fig, "caption")
    render_png(fig)
    _place_figure(result)
    engine = fig.get_layout_engine()
    assert tuple(fig.get_size_inches()) == pytest.approx(A4)
    assert engine is not None and engine.get()["rect"][2] == pytest.approx(0.88)


def test_a_layout_for_other_axes_is_refused(report_results):
    res = load_results(report_results)
    done = figures.plot_b_c(res).figure
    render_png(done)
    fresh = figures.plot_omega_c(res).figure
    assert len(fresh.axes) != len(done.axes)
    assert not apply_layout(fresh, layout_of(done))
    assert fresh.get_layout_engine() is not None  # untouched: still laid out when drawn


def test_workers_change_no_byte_of_the_reports(report_results_copy):
    out = report_results_copy()  # report_results is read only
    build_report(out, workers=0)
    serial = [(out / f).read_bytes() for f in ("report.html", "report.pdf")]
    build_report(out, workers=2)
    assert [(out / f).read_bytes() for f in ("report.html", "report.pdf")] == serial


def test_workers_send_the_pngs_and_layouts_this_process_would_make(report_results):
    res = load_results(report_results)
    builders = figures.figure_builders()[:3]  # Fig. 4, the Fig. 5a groups, Fig. 5b
    with Drawing(res, builders, 0, text=build_sections) as here:
        assert here.workers == 0
        pngs = here.pngs()
        local = {f.key: pngs[id(f)].png for f in here.figures if f.ok}
        text = here.text()
    with Drawing(res, builders, 2, text=build_sections) as there:
        assert there.workers == 2  # forked: this is the path under test
        pngs = there.pngs()
        remote = {f.key: pngs[id(f)].png for f in there.figures if f.ok}
        assert there.text() == text
        boxes = [layout_of(f.figure) for f in there.figures if f.ok]
    assert remote == local and len(local) >= 3
    assert boxes == [layout_of(f.figure) for f in here.figures if f.ok]


def _pdf_bytes(fig):
    import io

    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages

    from washfit.report.pdf import pdf_metadata

    buf = io.BytesIO()
    with matplotlib.rc_context({"pdf.fonttype": 42}), PdfPages(buf, metadata=pdf_metadata()) as pdf:
        pdf.savefig(fig)
    return buf.getvalue()


_LINES = [
    ("Constants", "h2"),
    ("A paragraph with χ² ≈ 1.02 ± 0.03 and σ [s-1].", "p"),
    ("", ""),
    ("Table 1", "h3"),
    ("name    value  [unit]", "th"),
    ("-" * 20, "rule"),
    ("chi     0.912  [-]", "warn"),
    ("v_c     0.451  [m s-1]", "fail"),
    ("cost $5 and $6$ here", "p"),
    ("a note in italics", "note"),
    ("toc line   3", "toc"),
]


def test_text_page_is_the_page_text_artists_draw(monkeypatch):
    # The text lines are drawn without Text artists' layout: the PDF must be the same bytes as
    # one Text per line gives (the way the pages were drawn before), and hold every line once.
    from matplotlib.backends.backend_pdf import RendererPdf

    from washfit.report import pdf as P

    ref = P._page()
    y = P._TOP
    for text, style in _LINES:
        st = dict(P._STYLE.get(style, {"fontsize": P._FONT, "family": P._MONO, "adv": 1.0}))
        y -= st.pop("adv") * P._LINE
        color = st.pop("color", P._COLOR.get(style, "black"))
        if text:
            ref.text(P._LEFT, y, text, va="baseline", ha="left", color=color, **st)
    drawn = []
    original = RendererPdf.draw_text

    def spy(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        drawn.append(s)
        return original(self, gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    monkeypatch.setattr(RendererPdf, "draw_text", spy)
    page = P._draw_text_page(_LINES)
    assert _pdf_bytes(page) == _pdf_bytes(ref)
    # "$6$" is mathtext: drawn by a Text (one draw_text call for the whole line)
    assert sorted(drawn[: len(drawn) // 2]) == sorted(t for t, _ in _LINES if t)


def test_lean_font_subsets_keep_the_glyphs_and_drop_layout_tables():
    from matplotlib.backends import _backend_pdf_ps
    from matplotlib.font_manager import FontProperties, findfont, get_font

    from washfit.report.pdf import _lean_font_subsets

    path = findfont(FontProperties(family="DejaVu Sans"))
    font = get_font(path)
    gids = {font.get_char_index(ord(c)) for c in "Washboard χσ±≤ 0.123"}
    fontpath = _backend_pdf_ps.font_manager.FontPath(path, 0)

    def glyphs(sub):
        order, gs = sub.font.getGlyphOrder(), sub.font.getGlyphSet()
        out = {}
        for g in gids:
            name = order[sub.glyph_index_map[g]]
            pen = _RecordingPen()
            gs[name].draw(pen)
            out[g] = (gs[name].width, pen.value)
        return out, set(sub.font.keys())

    with _backend_pdf_ps.get_glyphs_subset(fontpath, gids) as sub:
        full, full_tables = glyphs(sub)
    with _lean_font_subsets(), _backend_pdf_ps.get_glyphs_subset(fontpath, gids) as sub:
        lean, lean_tables = glyphs(sub)
    assert lean == full and len(full) == len(gids)  # same outlines and advance widths
    assert {"GSUB", "GPOS"} <= full_tables and not {"GSUB", "GPOS", "GDEF", "MATH"} & lean_tables
    assert "glyf" in lean_tables and "hmtx" in lean_tables
    with _backend_pdf_ps.get_glyphs_subset(fontpath, gids) as sub:  # restored on leaving
        assert "GPOS" in sub.font


class _RecordingPen:
    # The drawing commands of a glyph (fontTools pen protocol).
    def __init__(self):
        self.value = []

    def __getattr__(self, name):
        return lambda *args: self.value.append((name, args))


def _items(glyphs):
    return [(id(g.ft_object), g.char, g.glyph_index, g.x, g.y, g.prev_kern) for g in glyphs]


def test_lean_layout_is_matplotlibs_layout_on_every_line(report_results):
    # The PDF's text laid out without loading outlines, and a monospaced line from its first
    # two glyphs: the same glyphs, places and kerning as matplotlib's own layout, line by line.
    from matplotlib import _text_helpers
    from matplotlib.font_manager import fontManager, get_font

    from washfit.report import pdf as P

    secs = build_sections(load_results(report_results))
    lines = [(t, st) for s in secs.values() for t, st in P._section_lines(s) if t]
    tricky = [
        "e\u0301t\u00e9 \u03c7\u00b2",
        "a\u200db\u00adc",
        "x",
        "ab",
        "0.1 \u4e00 2",
        "\u2264 \u00b1 \u2014",
    ]
    lines += [(t, st) for t in tricky for st in ("th", "p", "note")]
    styles, mono = set(), 0
    for text, style in lines:
        st = P._STYLE.get(style, {"fontsize": P._FONT, "family": P._MONO})
        prop = FontProperties(
            family=st["family"],
            weight=st.get("weight", "normal"),
            style=st.get("style", "normal"),
            size=st["fontsize"],
        )
        font = get_font(fontManager._find_fonts_by_props(prop))
        font.clear()
        font.set_size(prop.get_size_in_points(), 72)
        mono += P._monospaced_layout(text, font) is not None
        assert _items(P._layout_unloaded(text, font)) == _items(_text_helpers.layout(text, font)), (
            text
        )
        styles.add(style)
    assert mono > len(lines) / 2 and {"th", "p", "h2", "h3"} <= styles  # both paths were taken


def test_lean_layout_changes_no_byte_of_the_pdf(report_results):
    from washfit.report import pdf as P

    res = load_results(report_results)
    lines = P._paginate(P._section_lines(build_sections(res)["quality"]))[0]

    def pages():
        fig = figures.plot_b_c(res)
        render_png(fig.figure)
        return [P._draw_text_page(lines), P._place_figure(fig)]

    plain = [_pdf_bytes(p) for p in pages()]
    with P._lean_text_layout():
        lean = [_pdf_bytes(p) for p in pages()]
    assert lean == plain
