"""``washfit analyze``: good and broken runs, resumption, executors giving identical results.

The raw runs are small TDMS files written with npTDMS by the ``imposed_runs`` fixture
(tests/campaign/conftest.py), following data_schema/ACQUISITION.md, with lift forces from the
paper's model (H = -b + i(Pv/w - c w)).
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from washfit.cli import main

GOOD_K = (3.0, 6.0, 10.0, 15.0)


@pytest.fixture(scope="module")
def campaign(imposed_runs, tmp_path_factory):
    """A campaign folder: five good imposed_flat runs (one group; four TDMS, one CSV + JSON) and
    three broken files."""
    folder = tmp_path_factory.mktemp("campaign") / "lab_campaign"
    folder.mkdir()
    for i, k in enumerate(GOOD_K):
        imposed_runs.write_tdms(folder / f"run_{i:02d}.tdms", f"R{i:02d}", k, seed=i)
    imposed_runs.write_csv(folder / "run_04.csv", "R04", 8.0, seed=4)
    (folder / "run_90_garbage.tdms").write_bytes(np.random.default_rng(9).bytes(5000))
    imposed_runs.write_tdms(
        folder / "run_91_novelocity.tdms", "R91", 6.0, seed=91, drop=("velocity",)
    )
    (folder / "run_92_nosidecar.csv").write_text("time,force_a\n0.0,1.0\n0.005,1.1\n")
    (folder / "notes.txt").write_text("not a run\n")
    return folder


BROKEN = {"run_90_garbage.tdms", "run_91_novelocity.tdms", "run_92_nosidecar.csv"}


def snapshot(folder):
    """Every file below `folder` with its bytes and modification time."""
    return {
        p.relative_to(folder).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
    }


def analyze(campaign_dir, out, *extra, report=False):
    more = [] if report else ["--no-report"]
    return main(
        [
            "analyze",
            str(campaign_dir),
            "--out",
            str(out),
            "--tier",
            "fast",
            "--quiet",
            *more,
            *extra,
        ]
    )


def load(out):
    return json.loads((out / "summary.json").read_text()), pd.read_csv(out / "runs.csv")


@pytest.fixture(scope="module")
def serial_out(campaign, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    before = snapshot(campaign)
    code = analyze(campaign, out, report=True)
    assert snapshot(campaign) == before, "the campaign folder was modified"
    return out, code


def test_good_and_broken_runs_reported_rest_analysed(imposed_runs, campaign, serial_out):
    out, code = serial_out
    assert code == 1  # some runs failed, --fail-on failed by default
    summary, runs = load(out)
    assert summary["counts"]["total"] == 8
    assert summary["counts"]["failed"] == 3
    assert summary["counts"]["ok"] + summary["counts"]["warn"] == 5
    by_path = {r["path"]: r for r in summary["runs"]}
    assert set(by_path) == {f"run_{i:02d}.tdms" for i in range(4)} | {"run_04.csv"} | BROKEN
    for name in BROKEN:
        entry = by_path[name]
        assert entry["status"] == "failed" and entry["reason"], entry
        assert str(campaign) not in entry["reason"]  # paths shortened to the campaign folder
    assert "velocity" in by_path["run_91_novelocity.tdms"]["reason"]
    assert (
        "sidecar" in by_path["run_92_nosidecar.csv"]["reason"].lower()
        or "json" in by_path["run_92_nosidecar.csv"]["reason"].lower()
    )
    assert by_path["run_91_novelocity.tdms"]["run_id"] in (None, "R91")
    assert by_path["run_00.tdms"]["run_id"] == "R00"
    # every input hashed, sha256 as in the file
    import hashlib

    for name, entry in by_path.items():
        assert entry["sha256"] == hashlib.sha256((campaign / name).read_bytes()).hexdigest()
        for f, sha in entry["inputs"].items():
            assert sha == hashlib.sha256((campaign / f).read_bytes()).hexdigest()
    assert set(by_path["run_04.csv"]["inputs"]) == {"run_04.csv", "run_04.json"}  # the sidecar too
    assert set(summary["inputs"]) == {p.name for p in campaign.iterdir()} - {"notes.txt"}
    assert summary["ignored_files"] == ["notes.txt"]
    for stage in ("scan", "hash", "runs", "runs_csv", "laws", "stability", "report"):
        assert summary["stages"][stage]["status"] in ("done", "skipped", "failed")
        assert summary["stages"][stage]["status"] == "done" or summary["stages"][stage]["reason"]
    assert summary["versions"]["washfit"]
    report = summary["stages"]["report"]
    assert (report["status"] == "done") == (
        (out / "report.html").exists() and (out / "report.pdf").exists()
    )
    # runs.csv: one row per file, the issue's columns, values from the files
    from washfit.campaign.outputs import RUNS_COLUMNS

    assert list(runs.columns[: len(RUNS_COLUMNS)]) == RUNS_COLUMNS
    assert len(runs) == 8
    assert list(runs["file"]) == sorted(by_path)  # list_runs order
    good = runs[runs["status"] != "failed"].set_index("run_id")
    ids = ["R00", "R01", "R02", "R03", "R04"]
    ks = list(GOOD_K) + [8.0]
    assert sorted(good.index) == ids
    np.testing.assert_allclose(good["velocity"], imposed_runs.VELOCITY)
    np.testing.assert_allclose(good["plowed_mass"], imposed_runs.M_PLOWED)
    np.testing.assert_allclose(good.loc[ids, "wavenumber"], ks)
    # the analysis recovered the model's H and chi (noise is small: a few per mille)
    H = (good["H_re"] + 1j * good["H_im"]).loc[ids].to_numpy()
    np.testing.assert_allclose(
        H, imposed_runs.h_true(imposed_runs.VELOCITY * np.asarray(ks)), rtol=0.02, atol=1.0
    )
    np.testing.assert_allclose(good["chi"], imposed_runs.CHI, rtol=0.01)


def test_fail_on_policies(campaign, serial_out, tmp_path):
    out, _ = serial_out
    assert analyze(campaign, out, "--fail-on", "never") == 0
    assert analyze(campaign, out, "--fail-on", "warn") == 1


def test_second_run_does_no_per_run_work(campaign, serial_out, monkeypatch):
    out, _ = serial_out
    first = (out / "runs.csv").read_bytes()

    def must_not_run(*args, **kwargs):
        raise AssertionError(f"per-run work redone for {args[0]}")

    # Other tests rerun serial_out's folder with other settings (--no-report): a run with
    # serial_out's settings first makes this test independent of their order.
    analyze(campaign, out, report=True)
    from washfit.campaign import runner

    monkeypatch.setattr(runner, "analyze_one", must_not_run)
    assert analyze(campaign, out, report=True) == 1
    summary, _ = load(out)
    assert summary["counts"]["analysed"] == 0
    assert summary["counts"]["from_cache"] == 8
    assert all(r["cached"] for r in summary["runs"])
    assert (out / "runs.csv").read_bytes() == first
    # nor campaign-level work: laws, stability and report are those of the last run
    assert all(summary["stages"][s].get("cached") for s in ("laws", "stability", "report"))


def test_rerun_redoes_only_what_changed(imposed_runs, campaign, tmp_path):
    folder = tmp_path / "small"
    folder.mkdir()
    for i, k in enumerate(GOOD_K[:2]):
        imposed_runs.write_tdms(folder / f"run_{i:02d}.tdms", f"R{i:02d}", k, seed=i)
    out = tmp_path / "out"
    analyze(folder, out)
    imposed_runs.write_tdms(folder / "run_01.tdms", "R01", 8.0, seed=1)  # the lab re-took run 1
    analyze(folder, out)
    summary, runs = load(out)
    assert [r["cached"] for r in summary["runs"]] == [True, False]
    assert runs.set_index("run_id").loc["R01", "wavenumber"] == 8.0
    assert not summary["stages"]["laws"].get("cached")  # the campaign stages redone too
    sidecar_run = folder / "run_02.csv"
    imposed_runs.write_csv(sidecar_run, "R02", 6.0, seed=2)
    analyze(folder, out)
    side = json.loads(sidecar_run.with_suffix(".json").read_text())
    side["plowed_mass"] = 0.7  # the lab corrects the weighed mass in the sidecar only
    sidecar_run.with_suffix(".json").write_text(json.dumps(side))
    analyze(folder, out)
    summary, runs = load(out)
    assert [r["cached"] for r in summary["runs"]] == [True, True, False]
    assert runs.set_index("run_id").loc["R02", "plowed_mass"] == 0.7
    analyze(folder, out, "--tier", "accurate")  # other settings: all redone
    assert load(out)[0]["counts"]["analysed"] == 3
    analyze(folder, out, "--force")
    assert load(out)[0]["counts"]["analysed"] == 3


def _identical_with_a_dying_worker(campaign, serial_out, tmp_path, monkeypatch, executor, killed):
    # One worker dies once while analysing `killed`; the campaign is left untouched and every
    # output matches the serial run's. Returns the summary.
    out, code = serial_out
    marker = tmp_path / "killed"
    monkeypatch.setenv("WASHFIT_TEST_KILL_RUN", killed)
    monkeypatch.setenv("WASHFIT_TEST_KILL_MARKER", str(marker))
    eout = tmp_path / executor
    before = snapshot(campaign)
    assert analyze(campaign, eout, "--executor", executor, "--workers", "2") == code
    assert snapshot(campaign) == before
    assert marker.exists(), f"the worker analysing {killed} should have died once"
    assert (eout / "runs.csv").read_bytes() == (out / "runs.csv").read_bytes()
    summary, _ = load(eout)
    assert _comparable(summary) == _comparable(load(out)[0])
    _same_campaign_results(out, eout)
    return summary


def test_processes_identical_to_serial_and_survive_a_dying_worker(
    campaign, serial_out, tmp_path, monkeypatch
):
    summary = _identical_with_a_dying_worker(
        campaign, serial_out, tmp_path, monkeypatch, "processes", "run_02.tdms"
    )
    assert summary["counts"]["analysed"] == 8


def test_dask_localcluster_identical_to_serial_with_a_worker_dying(
    campaign, serial_out, tmp_path, monkeypatch
):
    pytest.importorskip("distributed")
    _identical_with_a_dying_worker(
        campaign, serial_out, tmp_path, monkeypatch, "dask", "run_01.tdms"
    )


def test_dask_on_a_running_scheduler_identical_to_serial(campaign, serial_out, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, code = serial_out
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
    ) as cluster:
        dout = tmp_path / "dask"
        assert (
            analyze(campaign, dout, "--executor", "dask", "--scheduler", cluster.scheduler_address)
            == code
        )
        with distributed.Client(
            cluster
        ) as client:  # still up: washfit closes only its own clusters
            assert client.submit(sum, [1, 2]).result() == 3
    assert (dout / "runs.csv").read_bytes() == (out / "runs.csv").read_bytes()


def _comparable(summary):
    return [
        (r["path"], r["run_id"], r["status"], r["reason"], r["sha256"]) for r in summary["runs"]
    ]


def _same_campaign_results(a, b):
    for name in ("constants.json", "stability.json", "groups.csv"):
        assert (a / name).exists() == (b / name).exists(), name
        if (a / name).exists():
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_output_inside_campaign_is_a_usage_error(campaign, capsys):
    before = snapshot(campaign)
    assert analyze(campaign, campaign / "out") == 2
    assert "inside the campaign folder" in capsys.readouterr().err
    assert snapshot(campaign) == before


def test_missing_campaign_is_a_usage_error(tmp_path, capsys):
    assert analyze(tmp_path / "nowhere", tmp_path / "out") == 2
    assert "no such campaign folder" in capsys.readouterr().err


def test_unwritable_output_stops_with_a_clear_message(campaign, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert analyze(campaign, blocker / "out") == 1  # cannot create a folder below a file
    err = capsys.readouterr().err
    assert str(blocker) in err and "campaign stopped" in err and "Traceback" not in err


def test_disk_full_stops_with_a_clear_message_and_keeps_previous_results(
    campaign, serial_out, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "out"
    assert analyze(campaign, out) == 1
    previous = (out / "runs.csv").read_bytes()
    real_replace = os.replace

    def full_disk(src, dst, *a, **k):
        if Path(dst).name == "runs.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(dst))
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", full_disk)
    assert analyze(campaign, out, "--force") == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "Traceback" not in err
    assert (out / "runs.csv").read_bytes() == previous
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_run_that_always_kills_its_worker_is_reported_and_the_rest_analysed(
    campaign, serial_out, tmp_path, monkeypatch
):
    out, _ = serial_out
    monkeypatch.setenv("WASHFIT_TEST_KILL_RUN", "run_02.tdms")
    monkeypatch.setenv("WASHFIT_TEST_KILL_MARKER", "always")
    pout = tmp_path / "processes"
    assert analyze(campaign, pout, "--executor", "processes", "--workers", "2") == 1
    summary, _runs = load(pout)
    serial = {r["path"]: r for r in load(out)[0]["runs"]}
    for r in summary["runs"]:
        if r["path"] == "run_02.tdms":
            assert r["status"] == "failed" and "worker process died" in r["reason"]
        else:  # innocent neighbours of the dying run were not charged
            assert (r["status"], r["reason"]) == (
                serial[r["path"]]["status"],
                serial[r["path"]]["reason"],
            )
    # an infrastructure failure is not cached: the next run tries again
    monkeypatch.delenv("WASHFIT_TEST_KILL_RUN")
    assert analyze(campaign, pout, "--executor", "processes", "--workers", "2") == 1
    summary, _ = load(pout)
    assert summary["counts"]["analysed"] == 1
    assert (pout / "runs.csv").read_bytes() == (out / "runs.csv").read_bytes()


def test_progress_bar_only_on_a_terminal():
    import io

    from washfit.campaign.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    plain, tty = io.StringIO(), Tty()
    for stream in (plain, tty):
        bar = Progress(3, stream=stream)
        for i in range(3):
            bar.update(1, note=f"R{i}")
        bar.close()
    assert plain.getvalue() == ""
    assert tty.getvalue().endswith("\n") and "3/3" in tty.getvalue() and "\r" in tty.getvalue()


def test_analyze_with_no_arguments_runs_the_shipped_example(tmp_path, monkeypatch):
    """``washfit analyze`` alone: the example campaign into out/example_campaign, truth
    recovered."""
    from washfit.campaign import default_campaign_dir

    example = default_campaign_dir()
    if not (example / "truth.json").exists():
        pytest.skip("the example campaign is not in this checkout")
    monkeypatch.chdir(tmp_path)
    before = snapshot(example)
    code = main(["analyze", "--tier", "fast", "--no-report", "--quiet", "--fail-on", "never"])
    assert code == 0
    assert snapshot(example) == before
    out = tmp_path / "out" / "example_campaign"
    summary, runs = load(out)
    assert (
        summary["counts"]["total"]
        == len(runs)
        == len([p for p in example.iterdir() if p.suffix in (".tdms", ".csv", ".nc")])
    )
    truth = json.loads((example / "truth.json").read_text())["constants"]
    constants = json.loads((out / "constants.json").read_text())
    for name in ("B0", "chi", "mu", "rho"):
        c = constants[name]
        assert c is not None and c.get("value") is not None, name
        # within 4 standard errors of the simulator's truth (fixed seed: deterministic)
        assert abs(c["value"] - truth[name]) < 4 * c["stderr"], (name, c, truth[name])
    stability = json.loads((out / "stability.json").read_text())
    assert {"domain", "critical_velocity", "power_law"} <= set(stability)


def test_bench_campaign_config_is_the_issues_size():
    """``washfit bench campaign`` simulates ~60 runs / 80 MB (6 float32 channels per sample)."""
    from washfit.bench.campaign import _bench_config
    from washfit.simulate.config import load_config

    config = load_config(_bench_config(60, 80.0))
    assert len(config.runs) == 60
    megabytes = sum(r.duration * r.sample_rate for r in config.runs) * 6 * 4 / 1e6
    assert 75 < megabytes < 85
    assert {r.scene for r in config.runs} == {"imposed_flat", "rippled_horizontal"}


def test_bench_campaigns_bare_read_reads_every_sample_and_reports_its_imports(example_campaign):
    """The baseline of ``washfit bench campaign``: what it read and which packages it imported."""
    import subprocess
    import sys

    from nptdms import TdmsFile

    from washfit.bench.campaign import BARE_READ, imported

    files = sorted(example_campaign.glob("IF-*.tdms"))[:2]
    proc = subprocess.run(
        [sys.executable, "-c", BARE_READ, *map(str, files)],
        capture_output=True,
        text=True,
        check=True,
    )
    samples = sum(
        ch[:].size for f in files for g in TdmsFile.read(f).groups() for ch in g.channels()
    )
    assert int(proc.stdout.split()[0]) == samples
    got = imported(proc)
    # Unset, every library washfit may load (lmfit brings scipy.stats), and not scipy.signal,
    # which the analysis never imports.
    assert {
        "jsonschema",
        "lmfit",
        "netCDF4",
        "nptdms",
        "numpy",
        "pandas",
        "scipy.stats",
        "xarray",
    } <= set(got)
    assert "scipy.signal" not in got and "washfit" not in got
    # With a tier's imports (as its run reported them): those, and what reading needs
    from washfit.bench.campaign import IMPORTS_ENV

    env = {**os.environ, IMPORTS_ENV: "numpy xarray scipy.special no_such_package"}
    proc = subprocess.run(
        [sys.executable, "-c", BARE_READ, *map(str, files)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    )
    assert int(proc.stdout.split()[0]) == samples
    got = set(imported(proc))
    assert {"numpy", "xarray", "scipy.special", "nptdms"} <= got
    assert not got & {"lmfit", "scipy.stats", "matplotlib", "netCDF4"}


def test_a_bug_in_the_analysis_fails_one_run_with_its_traceback_and_is_not_cached(
    imposed_runs, tmp_path, monkeypatch
):
    import washfit.demod.transfer

    folder = tmp_path / "c"
    folder.mkdir()
    for i, k in enumerate(GOOD_K[:2]):
        imposed_runs.write_tdms(folder / f"run_{i:02d}.tdms", f"R{i:02d}", k, seed=i)
    real = washfit.demod.transfer.analyze_run

    def buggy(ds, tier="accurate"):
        if ds.attrs["run_id"] == "R01":
            raise TypeError("unsupported operand")
        return real(ds, tier=tier)

    monkeypatch.setattr(washfit.demod.transfer, "analyze_run", buggy)
    out = tmp_path / "out"
    assert analyze(folder, out) == 1
    summary, _ = load(out)
    r0, r1 = summary["runs"]
    assert r0["status"] in ("ok", "warn") and "traceback" not in r0
    assert (
        r1["status"] == "failed"
        and "unexpected error" in r1["reason"]
        and "TypeError" in r1["reason"]
    )
    assert "buggy" in r1["traceback"]
    monkeypatch.setattr(washfit.demod.transfer, "analyze_run", real)  # the bug is fixed
    assert analyze(folder, out) == 0
    summary, _ = load(out)
    assert [r["cached"] for r in summary["runs"]] == [True, False]


def test_results_held_by_the_main_process_share_their_strings():
    # The main process holds every run's result until runs.csv and summary.json are written:
    # column names and repeated values are one object each, whatever the result's origin (a
    # worker's result through normalize, a cached one through interned).
    import json

    from washfit.campaign.outputs import interned, normalize

    def result(i):
        return {
            "status": "ok",
            "scene": "imposed_" + "flat",
            "reason": "",
            "row": {
                "run_id": f"R{i}",
                "H_" + "re": 0.5 + i,
                "flags": "masked_" + "samples",
                "per_lap": [1.0, 2.0],
            },
        }

    fresh = [normalize(result(i)) for i in range(2)]
    cached = [interned(json.loads(json.dumps(r))) for r in fresh]
    for a, b in (fresh, cached, (fresh[0], cached[1])):
        assert a["scene"] is b["scene"] and a["row"]["flags"] is b["row"]["flags"]
        ka = {k: k for k in a["row"]}
        assert all(k is ka[k] for k in b["row"])
    assert cached == fresh
    assert fresh[1]["row"]["per_lap"] == "[1.0, 2.0]" and fresh[1]["row"]["H_re"] == 1.5
