"""Reports: self-contained HTML, reproducible PDF, figures from the saved results (issue 8).

The results folder is written by hand from the paper's model (tests/report/conftest.py), in the
formats of issue 7 / docs/contract.md, with a run named ``<script>alert(1)</script>``.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest

from washfit.cli import main
from washfit.core.errors import WashfitError
from washfit.model import stability
from washfit.records.results import Constants, Summary
from washfit.report import build_report, figures, load_results
from washfit.report.html import MAX_WIDTH_PX
from washfit.report.tables import _H_residuals, paper_comparison

# Figures the fixture has data for: 4b/c, six Fig. 5a groups, 5b, 6, 7, 8, 9 top, 9 bottom.
N_FIGURES = 1 + 6 + 6


class _Page(HTMLParser):
    """Collects tags, attributes, ids and the <figure>/<figcaption> structure."""

    def __init__(self):
        super().__init__()
        self.tags, self.ids, self.figures = [], set(), []
        self._in_figure = None
        self._in_caption = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append((tag, attrs))
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "figure":
            self._in_figure = {"id": attrs.get("id"), "imgs": 0, "caption": ""}
        elif tag == "img" and self._in_figure is not None:
            self._in_figure["imgs"] += 1
        elif tag == "figcaption" and self._in_figure is not None:
            self._in_caption = True

    def handle_endtag(self, tag):
        if tag == "figcaption":
            self._in_caption = False
        elif tag == "figure" and self._in_figure is not None:
            self.figures.append(self._in_figure)
            self._in_figure = None

    def handle_data(self, data):
        if self._in_caption:
            self._in_figure["caption"] += data


def _parse(text):
    p = _Page()
    p.feed(text)
    return p


def _png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def _pdf_pages(data):
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", data))


@pytest.fixture(scope="module")
def built(report_data, tmp_path_factory):
    out = report_data.make_results(tmp_path_factory.mktemp("results") / "out")
    html_path, pdf_path = build_report(out)
    return out, html_path.read_text(encoding="utf-8"), pdf_path.read_bytes()


def test_html_is_self_contained_and_every_figure_has_a_caption(built):
    _, text, _ = built
    page = _parse(text)
    tags = [t for t, _ in page.tags]
    assert "link" not in tags and "script" not in tags and "iframe" not in tags
    imgs = [a for t, a in page.tags if t == "img"]
    assert len(imgs) == N_FIGURES
    for a in imgs:
        src = a["src"]
        assert src.startswith("data:image/png;base64,")
        w, h = _png_size(base64.b64decode(src.split(",", 1)[1]))
        assert w <= MAX_WIDTH_PX and (w, h) == (int(a["width"]), int(a["height"]))
    for t, a in page.tags:
        for attr in ("src", "href", "action", "srcset"):
            val = a.get(attr) or ""
            assert not re.match(r"\s*(https?:|//|file:|ftp:)", val, re.IGNORECASE), (t, attr, val)
    # Links are in-page anchors that resolve.
    hrefs = [a["href"] for t, a in page.tags if t == "a"]
    assert hrefs and all(h.startswith("#") and h[1:] in page.ids for h in hrefs)
    assert "url(" not in text  # no CSS fetches either
    assert len(page.figures) == N_FIGURES
    for f in page.figures:
        assert f["imgs"] == 1 and len(f["caption"].strip()) > 40, f


def test_lab_text_is_escaped(report_data, built):
    _, text, _ = built
    assert report_data.INJECTION not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text


def test_html_shows_campaign_constants_and_provenance(built):
    out, text, _ = built
    # The failed run's reason, the orphan file's reason, the settings and the stage times.
    assert "telemeter_rear: all samples at the error level" in text
    assert "CSV without its JSON sidecar" in text
    assert "Time per stage" in text and "accurate" in text
    # Constants beside the paper's values; rho null with its reason; correlations shown.
    assert "no run weighed the plowed mass" in text
    assert "+0.93" in text
    # Input hashes and the command line from summary.json.
    summary = json.loads((out / "summary.json").read_text())
    assert all(r["sha256"] in text for r in summary["runs"] if r.get("sha256"))
    assert "washfit analyze synthetic_data/example --out out" in text


def test_paper_comparison_numbers():
    consts = {
        "v0": {"value": 0.104, "stderr": 0.006, "unit": "m s-1"},
        "B0": {"value": 565.0, "stderr": 6.0, "unit": "kg m-1 s-1"},
        "chi": {"value": 0.75, "stderr": 0.01, "unit": "1"},
    }
    rows, cls = paper_comparison(Constants.from_json(consts))
    by = {r[0]: (r, c) for r, c in zip(rows, cls)}
    # v0: (0.104 - 0.10) / hypot(0.006, 0.01) = 0.34 sigma; B0: 5/6 = 0.83 sigma (paper: no error).
    assert by["v0"][0][5] == "+0.3σ" and by["v0"][0][2] == "0.1040 ± 0.0060"
    assert by["B0"][0][5] == "+0.8σ"
    # chi: (0.75 - 0.9) / hypot(0.01, 0.05) = -2.9 sigma: not flagged; C0 absent: a dash and why.
    assert by["chi"][0][5] == "-2.9σ" and by["chi"][1] == ""
    assert by["C0"][0][2] == "—" and "not in constants.json" in by["C0"][0][6]
    rows, cls = paper_comparison(Constants.from_json({"chi": {"value": 0.6, "stderr": 0.01}}))
    assert cls[[r[0] for r in rows].index("chi")] == "warn"  # 5.9 sigma off


def test_pdf_pages_and_reproducible_bytes(built):
    out, text, pdf = built
    assert pdf.startswith(b"%PDF-")
    assert b"/CreationDate" not in pdf and b"/ModDate" not in pdf
    n = _pdf_pages(pdf)
    # Title page + at least one page per text section (5) + one page per figure.
    assert n >= 1 + 5 + N_FIGURES
    # The page count is the title page, each section's pages and one page per figure.
    from washfit.report.pdf import _paginate, _section_lines
    from washfit.report.tables import build_sections

    secs = build_sections(load_results(out))
    assert n == 1 + N_FIGURES + sum(len(_paginate(_section_lines(sec))) for sec in secs.values())
    if shutil.which("pdftotext"):
        # Text is real text (Type 42 fonts): the footers number the pages 1..n.
        txt = subprocess.run(
            ["pdftotext", "-", "-"], input=pdf, capture_output=True, check=True
        ).stdout.decode()
        assert f"page 1 of {n}" in txt and f"page {n} of {n}" in txt
        assert "Constants of the lift-force laws" in txt
    # Rebuild in another process (another hash seed) through the CLI: identical bytes.
    env = dict(os.environ, PYTHONHASHSEED="12345")
    html1, pdf1 = text.encode("utf-8"), pdf
    r = subprocess.run(
        [sys.executable, "-m", "washfit", "report", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert (out / "report.html").read_bytes() == html1
    assert (out / "report.pdf").read_bytes() == pdf1
    assert str(out / "report.pdf") in r.stdout


def test_missing_data_is_replaced_by_its_reason(built, tmp_path):
    full_out, _full_text, full_pdf = built
    out = tmp_path / "partial"
    shutil.copytree(full_out, out)
    (out / "gcheck.csv").unlink()
    (out / "stability.json").unlink()
    (out / "constants.json").write_text("{ not json")
    res = load_results(out)
    # the fixture writes no per-window data (growth.nc): named as missing too
    assert set(res.problems) == {"gcheck.csv", "stability.json", "constants.json", "growth.nc"}
    g = figures.plot_G(res)
    assert g.figure is None and "\n" not in g.reason
    assert g.reason == "no G check (gcheck.csv not found in the results folder)"
    html_path, pdf_path = build_report(out)
    text = html_path.read_text()
    page = _parse(text)
    assert "Left out: no G check (gcheck.csv not found in the results folder)" in text
    assert (
        "Left out: no stability predictions (stability.json not found in the results folder)"
        in text
    )
    # Fig. 8 keeps its measured points but says why its curves are missing.
    sig = [f for f in page.figures if f["id"] == "fig9_sigma"]
    assert (
        sig
        and "No predicted curves: no constants (constants.json could not be read"
        in sig[0]["caption"]
    )
    # 5b, 6 lose their law lines, not their points; 7, 9 top are gone.
    ids = {f["id"] for f in page.figures}
    assert "fig7_G" not in ids and "fig10_v_c" not in ids and "fig5b_omega_c" in ids
    assert len(page.figures) == N_FIGURES - 2
    assert "constants.json could not be read" in text
    # Two figure pages fewer, and the stability section shrinks to a line.
    assert _pdf_pages(pdf_path.read_bytes()) < _pdf_pages(full_pdf) - 1


def test_fitted_curves_follow_the_model(built):
    out, _, _ = built
    res = load_results(out)
    g = res.groups.set_index(["plowed_mass", "velocity"]).loc[(0.58, 0.3)]
    r = figures.plot_H_group(res, 0.58, 0.3)
    ax1, ax2 = r.figure.axes
    fit1, fit2 = (
        next(ln for ln in ax.lines if ln.get_label() == "fit, eq. (H)") for ax in (ax1, ax2)
    )
    w, absH = fit1.get_data()
    # |H| is minimal (= b) at omega_c = (P v / c)^1/2, where arg H crosses pi.
    i = int(np.argmin(absH))
    wc = math.sqrt(g.P * 0.3 / g.c)
    assert absH[i] == pytest.approx(g.b, rel=1e-3)
    assert w[i] == pytest.approx(wc, rel=0.01)
    _, arg = fit2.get_data()
    assert np.interp(wc, w, arg) == pytest.approx(np.pi, abs=1e-3)
    # Fig. 5b: each line crosses omega_c = 0 at v = -v0 with slope 1/sqrt(C0 <M>).
    c = json.loads((out / "constants.json").read_text())
    C0, v0 = c["C0"]["value"], c["v0"]["value"]
    ax = figures.plot_omega_c(res).figure.axes[0]
    slopes = []
    for line in ax.lines:
        x, y = (np.asarray(a, float) for a in line.get_data())
        if len(x) > 10:
            assert np.interp(-v0, x, y) == pytest.approx(0, abs=1e-9)
            slopes.append((y[-1] - y[0]) / (x[-1] - x[0]))
    assert sorted(slopes) == pytest.approx(sorted(1 / np.sqrt(C0 * np.array([0.3, 0.58, 1.0]))))
    # Fig. 6 (b): b = B0 v.
    ax_b = figures.plot_b_c(res).figure.axes[1]
    x, y = ax_b.lines[-1].get_data()
    assert (y[-1] - y[0]) / (x[-1] - x[0]) == pytest.approx(c["B0"]["value"])


def test_sigma_curves_come_from_the_stability_module(built):
    out, _, _ = built
    res = load_results(out)
    r = figures.plot_sigma(res)
    assert "Lines: the model's σ(k)" in r.caption
    c = json.loads((out / "constants.json").read_text())
    # The fixture's rho is null: stability derives it from P, mu and chi.
    mu, chi, P, B0, C0, v0 = (c[n]["value"] for n in ("mu", "chi", "P", "B0", "C0", "v0"))
    rho = P / (mu * 9.81 * chi)
    m, v = 0.25, 1.1
    lines = [ln for ln in r.figure.axes[0].lines if "1.1 m s-1, eq." in ln.get_label()]
    lam, sig = (np.asarray(a) for a in lines[0].get_data())
    k = 2 * np.pi / lam
    # Eq. growth as printed in the paper (fine away from k -> 0).
    a, b, g = mu * 9.81 * rho / (m * v**2), B0 / (m * v), C0 * 9.81 * rho * chi / (v + v0) ** 2
    ref = 0.5 * np.log(
        ((a - g * k**2) ** 2 + (b * k) ** 2) / ((a * chi - g * k**2) ** 2 + (b * k - k**3) ** 2)
    ) + np.log(chi)
    np.testing.assert_allclose(sig, ref, rtol=1e-8, atol=1e-12)
    assert stability.growth_rate is not None


def test_quality_residuals_are_z_scores(built):
    out, _, _ = built
    z = np.array(list(_H_residuals(load_results(out)).values()))
    # 48 H runs, each drawn with per-component noise = its stderr around the truth: RMS z ~ 1.
    assert len(z) == 48
    assert 0.7 < math.sqrt(np.mean(z**2)) < 1.5


def test_bad_folder_is_a_clear_error(tmp_path):
    with pytest.raises(WashfitError, match="not a results folder"):
        load_results(tmp_path / "nope")
    assert main(["report", str(tmp_path / "nope")]) == 1


def test_figures_from_a_folder_with_runs_only(built, tmp_path):
    full_out, _, _ = built
    out = tmp_path / "runs_only"
    out.mkdir()
    shutil.copy(full_out / "runs.csv", out / "runs.csv")
    # Usable from Python on a results folder (a path, not loaded tables).
    results = figures.all_figures(out)
    by = {r.key: r for r in results}
    # Per-run data alone: chi, the sigma points (no curves: no constants) and k_exp vs k_th.
    assert {k for k, r in by.items() if r.ok} == {"fig4_chi", "fig9_sigma", "fig10_k"}
    assert by["fig5a_H"].reason == "no per-group fits (groups.csv not found in the results folder)"
    assert by["fig10_v_c"].reason.startswith("no stability predictions")
    for r in results:
        assert r.ok or (r.reason and "\n" not in r.reason and r.figure is None)
    assert "the campaign's χ (not determined)" in by["fig4_chi"].caption
    assert "No predicted curves: no constants (constants.json not found" in by["fig9_sigma"].caption


def test_empty_results_folder_still_gives_a_report(tmp_path):
    html_path, pdf_path = build_report(tmp_path)
    text = html_path.read_text()
    page = _parse(text)
    assert page.figures == []
    # 4b/c, 5a, 5b, 6, 7, 8, 9, 10 top, 10 bottom, drift, saturation
    assert text.count("Left out:") == 11
    assert "runs.csv not found in the results folder" in text
    assert _pdf_pages(pdf_path.read_bytes()) >= 6


def test_report_stage_pending_is_this_report():
    # `washfit analyze` writes summary.json with the report stage "pending" just before it
    # builds the report; the report names itself instead of showing "pending".
    from washfit.report.load import Results
    from washfit.report.tables import campaign_section

    def stage_table(report_stage):
        summary = Summary(
            stages={"laws": {"status": "done", "elapsed": 1.25}, "report": report_stage},
            elapsed_total=4.5,
        )
        sec = campaign_section(Results(summary=summary))
        (tab,) = [t for t in sec.tables if t.title == "Time per stage"]
        return {r[0]: r for r in tab.rows}, tab.note

    rows, note = stage_table({"status": "pending"})
    assert rows["report"][1:3] == ["built by this run", ""]
    assert rows["laws"][1:3] == ["done", "1.25"]
    assert note == "Total wall time 4.5 s before the report."
    # Rebuilt later by `washfit report`: summary.json holds the finished stage as it is.
    rows, note = stage_table({"status": "done", "elapsed": 12.5})
    assert rows["report"][1:3] == ["done", "12.5"]
    assert note == "Total wall time 4.5 s."
