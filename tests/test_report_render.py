"""Each report figure laid out once (washfit.report.render, issue 16 item 2).

Its PNG lays it out; that layout is frozen and the PDF page shows the same figure, moved onto
A4, not laid out again. Worker processes change no byte of the reports.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from report_data import make_results

from washfit.report import build_report, figures, load_results
from washfit.report.pdf import A4, _place_figure
from washfit.report.render import Drawing, apply_layout, layout_of, render_png
from washfit.report.tables import build_sections


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return make_results(tmp_path_factory.mktemp("render") / "out", injection=False)


def _inches(fig):
    # Every axes' box in inches: (x0, y0, width, height).
    w, h = fig.get_size_inches()
    return np.array([[b.x0 * w, b.y0 * h, b.width * w, b.height * h]
                     for b in (ax.get_position(original=True) for ax in fig.axes)])


def test_frozen_layout_renders_the_same_png(results):
    fig = figures.plot_b_c(load_results(results)).figure
    first = render_png(fig)
    # No engine at all (a placeholder would make savefig draw the figure twice).
    assert fig.get_layout_engine() is None
    # Drawn again without a layout engine run, the figure is the same image.
    assert render_png(fig).png == first.png


def test_pdf_page_moves_the_figure_without_laying_it_out_again(results):
    res = load_results(results)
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


def test_a_layout_for_other_axes_is_refused(results):
    res = load_results(results)
    done = figures.plot_b_c(res).figure
    render_png(done)
    fresh = figures.plot_omega_c(res).figure
    assert len(fresh.axes) != len(done.axes)
    assert not apply_layout(fresh, layout_of(done))
    assert fresh.get_layout_engine() is not None  # untouched: still laid out when drawn


def test_workers_change_no_byte_of_the_reports(results, tmp_path):
    build_report(results, workers=0)
    serial = [(results / f).read_bytes() for f in ("report.html", "report.pdf")]
    build_report(results, workers=2)
    assert [(results / f).read_bytes() for f in ("report.html", "report.pdf")] == serial


def test_workers_send_the_pngs_and_layouts_this_process_would_make(results):
    res = load_results(results)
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
