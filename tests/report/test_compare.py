"""washfit compare: two simulated sands that differ in B0 by a known amount, and two draws of one
sand; profile series of two sands that differ in growth and wavelength, and of one that does not.

Each campaign is simulated and analysed once per module (14 imposed_flat runs, a few seconds).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from washfit.campaign.profiles import run_profiles
from washfit.cli import main
from washfit.records.results import schema_path
from washfit.report.compare import CompareInputError, compare_outputs
from washfit.report.compare_page import build_compare
from washfit.simulate import simulate_campaign
from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign

ROOT = Path(__file__).resolve().parents[2]
B0_A, B0_B = 560.0, 380.0  # the two sands' truth [kg m-1 s-1]

_GROUPS = """
[[group]]
scene = "imposed_flat"
velocity = 0.3
plowed_mass = 0.58
omega_over_omega_c = [0.333, 0.75, 1.4, 3.0]
snap = "laps"

[[group]]
scene = "imposed_flat"
velocity = 1.0
plowed_mass = 0.58
omega_over_omega_c = [0.333, 0.8, 1.8, 3.0]
snap = "laps"

[[group]]
scene = "imposed_flat"
velocity = 0.6
plowed_mass = 0.3
omega_over_omega_c = [0.333, 1.0, 3.0]
snap = "laps"

[[group]]
scene = "imposed_flat"
velocity = 0.6
plowed_mass = 1.0
omega_over_omega_c = [0.333, 1.0, 3.0]
snap = "laps"
"""


def _config(path, name, seed, b0):
    # The example campaign's truth, rig and sensors, with B0 set and a few imposed_flat groups.
    src = (ROOT / "synthetic_data" / "example_campaign.toml").read_text()
    head = src[: src.index("[[group]]")]
    head = head.replace('name = "example_campaign"', f'name = "{name}"')
    head = head.replace("seed = 20111", f"seed = {seed}").replace("B0 = 560.0", f"B0 = {b0}")
    assert f"B0 = {b0}" in head and f"seed = {seed}" in head
    path.write_text(head + _GROUPS)
    return path


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    outs = {}
    for name, seed, b0 in [("sandA", 1, B0_A), ("sandB", 2, B0_B), ("sandA_again", 3, B0_A)]:
        cfg = _config(root / f"{name}.toml", name, seed, b0)
        simulate_campaign(cfg, root / "raw" / name)
        out = root / name
        code = main(
            [
                "analyze",
                str(root / "raw" / name),
                "--out",
                str(out),
                "--quiet",
                "--no-report",
                "--fail-on",
                "never",
            ]
        )
        assert code == 0
        outs[name] = out
    return root, outs


@pytest.fixture(scope="module")
def differ(campaigns):
    root, outs = campaigns
    return build_compare([outs["sandA"], outs["sandB"]], root / "cmp_ab")


def _row(cmp, name):
    return next(r for r in cmp["constants"] if r["name"] == name)


def test_a_known_difference_in_b0_is_found_with_its_size(differ):
    b0 = _row(differ, "B0")
    c = b0["comparisons"][0]
    assert (c["a"], c["b"]) == ("sandA", "sandB")
    # The truth's difference lies within 3 errors of the measured one, and the test finds it.
    assert abs(c["difference"] - (B0_A - B0_B)) < 3 * c["stderr"]
    assert c["found"] and c["p_holm"] < 0.05 and c["z"] > 3
    assert c["stderr"] == pytest.approx(np.hypot(*[v["stderr"] for v in b0["values"]]))
    assert "B0: sandA − sandB" in differ["tests"]["found"]
    # Each (<M>, v) group's b = B0 v: the truth's difference (B0_A - B0_B) v within 3 errors.
    b = [g for g in differ["groups"] if g["name"] == "b"]
    assert len(b) == 4
    for g in b:
        c = g["comparisons"][0]
        assert abs(c["difference"] - (B0_A - B0_B) * g["velocity"]) < 3 * c["stderr"]
    # χ and μ do not differ between the sands: not found.
    assert not _row(differ, "chi")["comparisons"][0]["found"]
    assert not _row(differ, "mu")["comparisons"][0]["found"]


def test_two_draws_of_one_sand_differ_in_nothing(campaigns):
    root, outs = campaigns
    same = build_compare([outs["sandA"], outs["sandA_again"]], root / "cmp_aa")
    t = same["tests"]
    assert t["n"] >= len(same["constants"]) and t["n_found"] == 0 and t["found"] == []
    c = _row(same, "B0")["comparisons"][0]
    assert abs(c["z"]) < 3


def test_holm_counts_every_test_and_adjusts_upwards(differ):
    tests = [
        c
        for r in [*differ["constants"], *differ["critical_velocity"], *differ["groups"]]
        for c in r["comparisons"]
        if c["p_value"] is not None
    ]
    # Seven constants, and v_c at every plow mass both stability.json hold.
    n = 7 + len(differ["critical_velocity"]) + len(differ["groups"])
    assert differ["tests"]["n"] == len(tests) == n
    assert len(differ["critical_velocity"]) >= 5
    assert all(c["p_holm"] >= c["p_value"] for c in tests)
    smallest = min(tests, key=lambda c: c["p_value"])
    assert smallest["p_holm"] == pytest.approx(min(1.0, len(tests) * smallest["p_value"]))


def test_compare_json_html_and_pdf(differ, campaigns):
    root, _ = campaigns
    out = root / "cmp_ab"
    doc = json.loads((out / "compare.json").read_text())
    jsonschema.validate(doc, json.loads(schema_path("compare").read_text()))
    assert doc["constants"][0]["values"][0]["value"] == differ["constants"][0]["values"][0]["value"]
    html = (out / "compare.html").read_text(encoding="utf-8")
    HTMLParser().feed(html)
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) == 3
    assert "Holm" in html and "sandA" in html and "<script" not in html
    pdf = (out / "compare.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and b"/CreationDate" not in pdf
    # Built again from the same outputs: the same bytes, all three.
    build_compare([Path(i["path"]) for i in doc["inputs"]], root / "cmp_ab_again")
    for name in ("compare.json", "compare.html", "compare.pdf"):
        assert (root / "cmp_ab_again" / name).read_bytes() == (out / name).read_bytes(), name
    if shutil.which("pdftotext"):
        txt = subprocess.run(
            ["pdftotext", "-", "-"], input=pdf, capture_output=True, check=True
        ).stdout.decode()
        assert "washfit comparison" in txt and "tests were made" in txt


def test_cli_writes_the_three_files_and_refuses_mixed_kinds(campaigns, tmp_path, capsys):
    _, outs = campaigns
    code = main(
        [
            "compare",
            str(outs["sandA"]),
            str(outs["sandB"]),
            "--out",
            str(tmp_path / "c"),
            "--label",
            "1520",
            "1740",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "B0: 1520 − 1740" in printed
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == [
        "compare.html",
        "compare.json",
        "compare.pdf",
    ]
    with pytest.raises(CompareInputError, match="not a folder"):
        compare_outputs([outs["sandA"], tmp_path / "nowhere"])
    (tmp_path / "empty").mkdir()
    assert (
        main(["compare", str(outs["sandA"]), str(tmp_path / "empty"), "--out", str(tmp_path / "d")])
        == 1
    )
    assert "no constants.json" in capsys.readouterr().err


# ------------------------------------------------------------------------------------- profiles

SIGMA_STEP = 0.02  # sand 1740 grows this much faster per lap [1]
MODE_STEP = 3  # and its dominant mode is this many track modes higher [1]


def _sand_specs(sand, dsigma, dmode):
    return [
        ScanSeriesSpec(
            series=f"s{sand}_v{v}",
            velocity=v,
            plow_mass=0.25,
            mode=9 + round(4 * (v - 0.8)) + dmode,
            sigma=0.02 + 0.01 * v + dsigma,
            laps=(5, 12),
            n_points=3000,
            extra={"sand": sand},
        )
        for v in (0.8, 1.2, 1.6)
    ]


@pytest.fixture(scope="module")
def profile_outputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("pcmp")
    two = _sand_specs("1520", 0, 0) + _sand_specs("1740", SIGMA_STEP, MODE_STEP)
    write_scan_campaign(root / "in2", two, seed=3)
    run_profiles([root / "in2"], root / "two")
    one = _sand_specs("1520", 0, 0) + _sand_specs("1520b", 0, 0)
    write_scan_campaign(root / "in1", one, seed=5)
    run_profiles([root / "in1"], root / "one")
    return root


def test_profiles_of_two_sands_differ_in_growth_and_wavelength(profile_outputs):
    root = profile_outputs
    r = build_compare([root / "two"], root / "pc", by="sand")
    overall = {o["quantity"]: o["comparisons"][0] for o in r["profiles"]["overall"]}
    g, lam = overall["growth"], overall["wavelength"]
    assert g["k"] == 3 and abs(g["difference"] + SIGMA_STEP) < 3 * g["stderr"] and g["found"]
    # λ = L/j: the truth's wavelength difference at each velocity, averaged.
    L = 4.46
    truth = np.mean(
        [
            L / (9 + round(4 * (v - 0.8))) - L / (9 + round(4 * (v - 0.8)) + MODE_STEP)
            for v in (0.8, 1.2, 1.6)
        ]
    )
    assert lam["difference"] == pytest.approx(truth, rel=1e-4) and lam["test"] == "t"
    jsonschema.validate(
        json.loads((root / "pc" / "compare.json").read_text()),
        json.loads(schema_path("compare").read_text()),
    )
    html = (root / "pc" / "compare.html").read_text(encoding="utf-8")
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) == 2


def test_profiles_of_one_sand_under_two_names_do_not_differ(profile_outputs):
    root = profile_outputs
    r = compare_outputs([root / "one"], by="sand")
    assert r["tests"]["n_found"] == 0
    lam = next(o for o in r["profiles"]["overall"] if o["quantity"] == "wavelength")
    assert lam["comparisons"][0]["difference"] == 0
    with pytest.raises(CompareInputError, match="no column 'soil'"):
        compare_outputs([root / "one"], by="soil")
