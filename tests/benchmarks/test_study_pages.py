"""The studies' pages: provenance header, one page per study, redrawn from its JSON alike.

Each study runs at a smoke size here; their full runs are made by hand (benchmarks/README.md).
"""

import ast
import json
import os
from pathlib import Path

import pytest

from benchmarks import _page, design, growth, ladder

ROOT = Path(__file__).resolve().parents[2]


def test_the_header_records_commit_machine_load_and_date():
    prov = _page.finish(_page.start("benchmarks.growth", ["--quick"]))
    assert prov["command"] == "python -m benchmarks.growth --quick"
    assert len(prov["commit"]) == 40 and isinstance(prov["dirty"], bool)
    assert prov["machine"]["cpu_count"] == os.cpu_count() and prov["machine"]["numpy"]
    assert len(prov["load_start"]) == len(prov["load_end"]) == 3 and prov["seconds"] >= 0
    head = _page.header("T", "benchmarks.growth", "free_growth_coverage", prov)
    for piece in ("# T", "| commit | `" + prov["commit"], "| machine |", "| date | 20", " UTC |"):
        assert piece in head, piece
    assert "[`free_growth_coverage.json`](free_growth_coverage.json)" in head


def test_a_header_without_provenance_says_what_was_not_recorded():
    head = _page.header("T", "benchmarks.ladder", "x", {"note": "stored in abc", "seconds": 3})
    assert head.count("not recorded") == 6 and "| note | stored in abc |" in head
    assert "| duration | 3 s |" in head


def test_outside_a_git_work_tree_the_commit_is_none(tmp_path):
    assert _page.git_state(tmp_path) == {"commit": None, "dirty": None, "changed_files": None}


def test_a_quick_run_never_writes_into_reports():
    args = type("A", (), {"out": None, "quick": True})()
    assert _page.out_folder(args) != _page.REPORTS
    args.quick = False
    assert _page.out_folder(args) == ROOT / "reports"


def _redrawn_alike(module, out, tmp_path, name, extra=()):
    # --from-json draws the same page (and the same JSON) again without measuring
    assert module.main(["--from-json", str(out / f"{name}.json"), "--out", str(tmp_path)]) == 0
    for suffix in (".md", ".json", *extra):
        assert (tmp_path / f"{name}{suffix}").read_bytes() == (out / f"{name}{suffix}").read_bytes()


def test_growth_page(tmp_path_factory, tmp_path):
    out = tmp_path_factory.mktemp("growth")
    assert growth.main(["--quick", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "free_growth_coverage.json",
        "free_growth_coverage.md",
    ]
    rec = json.loads((out / "free_growth_coverage.json").read_text())
    assert rec["page"] == "free_growth_coverage" and rec["provenance"]["commit"]
    r = rec["results"]
    n_cases = sum(len(c["cases"]) for c in growth.CELLS)
    assert r["n_runs"] == n_cases and r["runs_per_case"] == 1
    assert [c["name"] for c in r["cells"]] == [c["name"] for c in growth.CELLS]
    assert sum(c["score"]["runs"] for c in r["cells"]) == n_cases
    for c in r["cells"]:
        assert c["met"] is None if c["target"] is None else isinstance(c["met"], bool)
    md = (out / "free_growth_coverage.md").read_text()
    for c in growth.CELLS:
        assert md.count(f"\n| {c['name']} | ") == 1 + len(c["cases"]), c["name"]
    _redrawn_alike(growth, out, tmp_path, "free_growth_coverage")


def test_drift_page(tmp_path_factory, tmp_path):
    from benchmarks import drift

    out = tmp_path_factory.mktemp("drift")
    assert drift.main(["--runs", "1", "--out", str(out)]) == 0
    rec = json.loads((out / "drift_coverage.json").read_text())
    r = rec["results"]
    assert rec["page"] == "drift_coverage" and r["n_runs"] == len(drift.CELLS) * 4
    assert [c["name"] for c in r["cells"]] == [c["name"] for c in drift.CELLS]
    assert r["cells"][2]["met"] is None and r["cells"][2]["cases"][0]["truth_drift"] == 0.0
    md = (out / "drift_coverage.md").read_text()
    for c in drift.CELLS:
        assert md.count(f"\n| {c['name']} | ") == 1 + len(drift._CASES)
    _redrawn_alike(drift, out, tmp_path, "drift_coverage")


def test_ladder_page(tmp_path_factory, tmp_path):
    out = tmp_path_factory.mktemp("ladder")
    assert ladder.main(["--ladders", "1", "--out", str(out)]) == 0
    r = json.loads((out / "ladder_vc_coverage.json").read_text())["results"]
    assert r["n_ladders"] == 1 and len(r["ladders"]) == 1
    assert set(r["truth"]) == {str(m) for m in ladder.LADDER_MASSES}
    md = (out / "ladder_vc_coverage.md").read_text()
    assert "| all | | |" in md and "Measured ladders:" in md
    _redrawn_alike(ladder, out, tmp_path, "ladder_vc_coverage")


def test_design_page_with_its_figure_and_campaigns_table(tmp_path_factory, tmp_path):
    out = tmp_path_factory.mktemp("design")
    assert design.main(["--campaigns", "2", "--end-to-end", "0", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "data",
        "designed_runs_gain.json",
        "designed_runs_gain.md",
        "designed_runs_gain.png",
    ]
    assert [p.name for p in (out / "data").iterdir()] == ["designed_runs_gain_campaigns.csv"]
    assert (out / "designed_runs_gain.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "designed_runs_gain.md").read_text()
    assert "## Table level" in md and "## End to end" not in md
    assert "![" in md and "(designed_runs_gain.png)" in md
    r = json.loads((out / "designed_runs_gain.json").read_text())["results"]
    assert set(r["table_level"]["targets"]) == set(design.TARGETS) and r["end_to_end"] is None
    _redrawn_alike(design, out, tmp_path, "designed_runs_gain", extra=(".png",))


def test_washfit_never_imports_the_studies():
    for path in sorted((ROOT / "washfit").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            assert not [n for n in names if n.split(".")[0] == "benchmarks"], path


@pytest.mark.parametrize("name", ["growth", "drift", "ladder", "design", "randeff", "scale"])
def test_every_study_names_its_page_and_command(name):
    import importlib

    module = importlib.import_module(f"benchmarks.{name}")
    assert module.MODULE == f"benchmarks.{name}" and module.main
    assert f"python -m benchmarks.{name}" in module.__doc__
    assert f"reports/{module.NAME}." in module.__doc__
