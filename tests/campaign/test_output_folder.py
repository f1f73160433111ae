"""The output folder as a user meets it: caching across executors, --no-report, the lock,
duplicate runs, ``washfit report`` on the wrong folder, the closing lines and the command line.

The campaign is seven imposed_flat runs of the shipped example (real TDMS files) plus, where a
test needs them, a byte copy under another name and a different file claiming an existing run_id.
"""

from __future__ import annotations

import json
import logging
import shlex
import shutil

import pytest

from washfit.campaign.lock import LOCK_NAME, output_lock
from washfit.cli import main


@pytest.fixture(scope="module")
def campaign(example_campaign, tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    for f in sorted(example_campaign.glob("IF-M0.58-v0.30-k0*.tdms")):
        shutil.copy(f, folder / f.name)
    return folder


@pytest.fixture(scope="module")
def built(campaign, tmp_path_factory):
    """The campaign analysed once (fast tier) with its report; tests work on copies."""
    out = tmp_path_factory.mktemp("built") / "out"
    assert main(["analyze", str(campaign), "--out", str(out), "--tier", "fast", "-q"]) == 0
    return out


def _copy(built, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(built, out)
    return out


def _stages(out):
    return json.loads((out / "summary.json").read_text())["stages"]


def _snapshot(out):
    return {
        n: (out / n).read_bytes()
        for n in ("runs.csv", "constants.json", "stability.json", "groups.csv")
    }


def test_executor_change_reuses_every_stage_with_identical_results(campaign, built, tmp_path):
    out = _copy(built, tmp_path)
    first, report = _snapshot(out), (out / "report.html").stat().st_mtime_ns
    assert (
        main(
            [
                "analyze",
                str(campaign),
                "--out",
                str(out),
                "--tier",
                "fast",
                "-q",
                "--executor",
                "processes",
                "--workers",
                "2",
            ]
        )
        == 0
    )
    stages = _stages(out)
    assert stages["runs"]["analysed"] == 0 and stages["runs"]["from_cache"] == 7
    assert all(stages[s].get("cached") for s in ("laws", "stability", "report")), stages
    assert _snapshot(out) == first and (out / "report.html").stat().st_mtime_ns == report
    # The recorded command reruns this very analysis from anywhere.
    cmd = json.loads((out / "summary.json").read_text())["command"]
    assert cmd[:5] == ["washfit", "analyze", str(campaign), "--out", str(out)]
    assert main(shlex.split(shlex.join(cmd))[1:] + ["-q"]) == 0 and _snapshot(out) == first


def test_no_report_keeps_the_report_and_marks_it_stale_when_inputs_change(
    campaign, built, tmp_path
):
    camp = tmp_path / "camp"
    shutil.copytree(campaign, camp)
    out = _copy(built, tmp_path)
    html = (out / "report.html").read_bytes()
    assert (
        main(["analyze", str(camp), "--out", str(out), "--tier", "fast", "-q", "--no-report"]) == 0
    )
    assert (out / "report.html").read_bytes() == html and (out / "report.pdf").exists()
    assert not _stages(out)["report"].get("stale")  # same inputs: the report still shows them
    (camp / "IF-M0.58-v0.30-k018.22.tdms").unlink()
    assert (
        main(["analyze", str(camp), "--out", str(out), "--tier", "fast", "-q", "--no-report"]) == 0
    )
    stage = _stages(out)["report"]
    assert (out / "report.html").read_bytes() == html
    assert stage["status"] == "skipped" and stage["stale"] and "stale" in stage["reason"]
    # A run with the report rebuilds it (it is not taken for up to date).
    assert main(["analyze", str(camp), "--out", str(out), "--tier", "fast", "-q"]) == 0
    assert _stages(out)["report"]["status"] == "done" and not _stages(out)["report"].get("cached")
    assert (out / "report.html").read_bytes() != html


def test_second_analyze_on_one_folder_is_refused_naming_the_first(campaign, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    with output_lock(out, ["washfit", "analyze", "elsewhere", "--out", str(out)]):
        assert main(["analyze", str(campaign), "--out", str(out), "-q"]) == 1
        err = capsys.readouterr().err
    assert "another washfit analyze is writing this output folder" in err
    assert "washfit analyze elsewhere" in err and "process" in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written
    assert (
        main(["analyze", str(campaign), "--out", str(out), "-q", "--no-report", "--tier", "fast"])
        == 0
    )


def test_duplicate_files_analysed_once_and_run_id_clashes_flagged(imposed_runs, campaign, tmp_path):
    camp = tmp_path / "camp"
    shutil.copytree(campaign, camp)
    shutil.copy(camp / "IF-M0.58-v0.30-k003.14.tdms", camp / "copy.tdms")
    imposed_runs.write_tdms(camp / "other.tdms", "IF-M0.58-v0.30-k005.65", 5.0, seed=3)
    out = tmp_path / "out"
    assert (
        main(["analyze", str(camp), "--out", str(out), "-q", "--no-report", "--tier", "fast"]) == 1
    )
    import pandas as pd

    runs = pd.read_csv(out / "runs.csv", keep_default_na=False).set_index("file")
    dup = runs.loc["copy.tdms"]
    assert dup["status"] == "failed" and dup["flags"] == "duplicate_file"
    assert "duplicate of IF-M0.58-v0.30-k003.14.tdms" in dup["reason"]
    assert runs.loc["IF-M0.58-v0.30-k003.14.tdms", "status"] == "ok"
    clash = runs.loc[["IF-M0.58-v0.30-k005.65.tdms", "other.tdms"]]
    assert clash["flags"].str.contains("run_id_not_unique").all()
    assert (clash["status"] == "warn").all() and clash["reason"].str.contains("other.tdms").all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["failed"] == 1
    # The copy is counted as a duplicate, not as analysed: 9 files, 8 analysed.
    assert summary["counts"]["duplicates"] == 1
    assert summary["counts"]["analysed"] == summary["counts"]["total"] - 1 == 8
    # The copy never weighs in the fits: one group of 7 distinct files, plus other.tdms.
    groups = pd.read_csv(out / "groups.csv")
    assert groups["n_runs"].sum() == 8


def test_report_refuses_a_folder_without_results(campaign, tmp_path, capsys):
    before = sorted(p.name for p in campaign.iterdir())
    assert main(["report", str(campaign)]) == 2
    err = capsys.readouterr().err
    assert "is a campaign folder" in err and "never writes" in err
    assert sorted(p.name for p in campaign.iterdir()) == before
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty)]) == 2
    assert "runs.csv and summary.json are missing" in capsys.readouterr().err
    assert list(empty.iterdir()) == []


def test_closing_lines_name_the_constants_and_the_report(campaign, built, tmp_path, caplog):
    out = _copy(built, tmp_path)
    with caplog.at_level(logging.INFO, logger="washfit"):
        assert main(["analyze", str(campaign), "--out", str(out), "--tier", "fast"]) == 0
    lines = [r.getMessage() for r in caplog.records]
    assert lines[-1] == f"report: {out / 'report.html'}"
    assert lines[-2].startswith("constants: B0 = ") and "kg m-1 s-1" in lines[-2]
    caplog.clear()
    fresh = tmp_path / "fresh"
    with caplog.at_level(logging.INFO, logger="washfit"):
        assert (
            main(["analyze", str(campaign), "--out", str(fresh), "--tier", "fast", "--no-report"])
            == 0
        )
    lines = [r.getMessage() for r in caplog.records]
    for words in ("laws: fitting", "stability: v_c"):  # every campaign stage says it started
        assert any(m.startswith(words) for m in lines), words
    assert lines[-1] == f"no report (build it with: washfit report {fresh})"
