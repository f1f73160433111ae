"""The washfit profiles report: HTML and PDF built from a profiles output folder, like the
campaign's."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import jsonschema
import numpy as np
import pytest

from washfit.campaign.profiles import run_profiles
from washfit.records.results import ProfileSpectra, ProfilesSummary, read_profile_table, schema_path
from washfit.report import profile_figures as figures
from washfit.report.profiles import build_profiles_report, load_profiles
from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("prof")
    specs = [
        ScanSeriesSpec(
            series=name, velocity=v, plow_mass=m, mode=j, sigma=s, laps=laps, n_points=3000
        )
        for name, v, m, j, s, laps in [
            ("a<b>", 0.8, 0.25, 9, 0.02, (5, 12)),
            ("fast", 1.6, 0.25, 12, 0.05, (5, 80)),
            ("heavy", 1.6, 0.5, 11, 0.03, (5, 12)),
        ]
    ]
    write_scan_campaign(root / "in", specs, seed=2)
    run = run_profiles([root / "in"], root / "out")
    return root / "out", run


def _pages(pdf):
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", pdf))


def test_html_is_self_contained_escaped_and_captions_every_figure(built):
    out, _ = built
    text = (out / "report.html").read_text(encoding="utf-8")
    parser = HTMLParser()
    parser.feed(text)
    imgs = re.findall(r'<img src="data:image/png;base64,', text)
    assert len(imgs) == 3 + 3  # one per series, σ(v), σ(m), λ(v)
    assert text.count("<figcaption>") == len(imgs)
    assert "<b>" not in text and "a&lt;b&gt;" in text  # a lab's folder name is text, not markup
    assert 'href="http' not in text and "<script" not in text
    for col in (
        "Series (series.csv)",
        "Scans (scans.csv)",
        "Definitions and criteria",
        "Provenance",
    ):
        assert col in text
    assert "likely saturated: σ is a lower bound" in text  # the series 'fast', laps 5-80


def test_pdf_pages_text_and_reproducible_bytes(built):
    out, _ = built
    pdf = (out / "report.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and b"/CreationDate" not in pdf
    n = _pages(pdf)
    assert n >= 1 + 6 + 2
    if shutil.which("pdftotext"):
        txt = subprocess.run(
            ["pdftotext", "-", "-"], input=pdf, capture_output=True, check=True
        ).stdout.decode()
        assert f"profiles report — page 1 of {n}" in txt and f"page {n} of {n}" in txt
        assert "Growth rate σ against velocity" in txt
    html = (out / "report.html").read_bytes()
    build_profiles_report(out)
    assert (out / "report.pdf").read_bytes() == pdf and (out / "report.html").read_bytes() == html


def test_figures_draw_the_saved_numbers(built):
    out, _ = built
    res = load_profiles(out)
    ser = res.series.set_index("series")
    f = figures.plot_sigma_against(res.series, "velocity")
    ax = f.figure.axes[0]
    drawn = np.concatenate([c.lines[0].get_ydata() for c in ax.containers[::2]])
    np.testing.assert_allclose(np.sort(drawn), np.sort(ser["sigma_mode"].to_numpy()))
    g = figures.plot_series("fast", res.spectra.series["fast"], res.spectra.band, ser.loc["fast"])
    ax_s = g.figure.axes[1]
    L = res.spectra.series["fast"]["first"]["track_length"]
    vlines = sorted(
        round(line.get_xdata()[0] * L / (2 * np.pi))
        for line in ax_s.lines
        if len(line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]
    )
    assert vlines == [int(j) for j in ser.loc["fast", "fixed_modes"].split(";")] == [1, 3]
    assert "0.05" in g.caption or "σ per lap" in g.caption


def test_a_figure_without_its_data_says_why(built):
    out, _ = built
    res = load_profiles(out)
    one = res.series[res.series["plow_mass"] == 0.25]
    r = figures.plot_sigma_against(one, "plow_mass")
    assert not r.ok and "same plow mass (0.25)" in r.reason
    r = figures.plot_wavelength(res.series.assign(velocity=np.nan))
    assert not r.ok and "velocity [m s-1]" in r.reason


@pytest.mark.parametrize(
    "name, record", [("profiles", ProfilesSummary), ("profiles_spectra", ProfileSpectra)]
)
def test_outputs_validate_against_their_schema_and_round_trip(built, name, record, tmp_path):
    out, _ = built
    schema = json.loads(schema_path(name).read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    data = json.loads((out / f"{name}.json").read_text())
    v = jsonschema.Draft202012Validator(schema)
    assert [f"{list(e.path)}: {e.message}" for e in v.iter_errors(data)] == []
    required = schema["required"][0]
    assert not v.is_valid({k: x for k, x in data.items() if k != required})
    assert not v.is_valid({**data, required: 12345})
    rec = record.read(out / f"{name}.json")
    assert rec.extra == {}
    rec.write(tmp_path / f"{name}.json")
    assert (tmp_path / f"{name}.json").read_text() == (out / f"{name}.json").read_text()


def test_tables_read_back_as_written(built):
    out, run = built
    scans = read_profile_table(out / "scans.csv")
    assert list(scans.columns) == list(run.scans.columns)
    assert scans["flags"].map(type).eq(str).all() and scans["reason"].map(type).eq(str).all()
    np.testing.assert_allclose(scans["band_rms"], run.scans["band_rms"], rtol=1e-7)
    series = read_profile_table(out / "series.csv")
    assert list(series["series"]) == list(run.series["series"])


def test_washfit_report_rebuilds_a_profiles_folder(built, capsys):
    from washfit.cli import main

    out, _ = built
    pdf = (out / "report.pdf").read_bytes()
    (out / "report.pdf").unlink()
    assert main(["report", str(out)]) == 0
    assert str(out / "report.pdf") in capsys.readouterr().out
    assert (out / "report.pdf").read_bytes() == pdf
