"""python -m benchmarks.scale --quick: a real LocalCluster and process pool on 5 and 10 small runs.

The full sweep (1000 runs, several GB) is run by hand: reports/scale_sweep.md.
"""

import json
import math

import pytest

from benchmarks import scale


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("scale")
    assert scale.main(["--quick", "--out", str(out), "--tmp", str(out)]) == 0
    return out, json.loads((out / "scale_sweep.json").read_text())["results"]


def test_every_size_and_executor_analysed_every_run_alike(quick):
    _, res = quick
    assert [s["runs"] for s in res["sizes"]] == [5, 10]
    measured = [(s, m) for s in res["sizes"] for m in s["measurements"].values()]
    assert {m["executor"] for _, m in measured} == {"processes", "dask"}
    for s, m in measured:
        assert m["counts"]["analysed"] == s["runs"] and m["counts"]["failed"] == 0
    assert res["summary"]["runs_csv_identical"] is True
    # the same 5-run block twice: twice the bytes (durations are those of one design)
    assert res["sizes"][1]["bytes"] == pytest.approx(2 * res["sizes"][0]["bytes"], rel=0.05)


def test_times_add_up_and_fractions_are_fractions(quick):
    _, res = quick
    recs = [m for s in res["sizes"] for m in s["measurements"].values()]
    recs += list(res["one_worker"].values())
    for m in recs:
        assert 0 < m["runs_stage_s"] < m["wall_s"]
        assert m["serial_s"] == pytest.approx(m["wall_s"] - m["runs_stage_s"])
        assert 0 < m["serial_fraction"] < 1
        # stages are timed inside the command: they never add up to more than its wall time
        assert sum(m["stages_s"].values()) < m["wall_s"] and m["outside_stages_s"] > 0
        assert 30 < m["peak_rss_main_mb"] < 4000
    assert {m["workers"] for m in res["one_worker"].values()} == {1}
    for e in res["summary"]["executors"].values():
        assert math.isfinite(e["slope_wall"]) and e["speedup_wall"] > 0
        assert len(e["rss_main_mb"]) == 2


def test_markdown_page_and_disk_guard(quick, tmp_path):
    out, _ = quick
    md = (out / "scale_sweep.md").read_text()
    # a row per size, the 1-worker row and the summary row
    assert "| executor | log-log slope" in md and md.count("| dask |") == 4
    assert not any(p.name.startswith("washfit-benchmarks-scale-") for p in out.iterdir())
    assert sorted(p.name for p in out.iterdir()) == ["scale_sweep.json", "scale_sweep.md"]
    with pytest.raises(SystemExit, match="GB free"):
        scale._check_space(tmp_path, 10**9, 1.0)


def test_slope_of_a_power_law():
    assert scale.fit_slope([1, 2, 4, 8], [3 * x**1.5 for x in [1, 2, 4, 8]]) == pytest.approx(1.5)
    with pytest.raises(ValueError):
        scale.fit_slope([1, 1], [1, 2])


def test_pages_rewritten_from_the_json_are_the_study_own(quick, tmp_path):
    out, _ = quick
    args = ["--from-json", str(out / "scale_sweep.json"), "--out", str(tmp_path)]
    assert scale.main(args) == 0
    for name in ("scale_sweep.md", "scale_sweep.json"):
        assert (tmp_path / name).read_text() == (out / name).read_text()
