"""Fault injection on ``washfit analyze`` and ``washfit report`` (issue 27), with real files and
real processes: a file swapped between the main process's hash and the worker's read, cache
entries edited, truncated or of the wrong shape, kill -9 of the main process and of a worker under
``--executor processes`` and a real dask ``LocalCluster``, kill -9 during the report stage, a full
disk at several stages on a real 2 MB tmpfs, a commit interrupted while moving files into place,
``washfit report`` beside a writer and on a read-only filesystem, ``--out`` into the wrong kind of
folder, control characters in metadata, truncated and empty files.

The campaign is eight runs of the shipped example (seven TDMS of one group and one CSV + JSON),
analysed with the fast tier unless a test needs the workers to be busy for a while.
"""

from __future__ import annotations

import contextlib
import hashlib
import io as stdio
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import pytest

import washfit
from washfit import io as wio
from washfit.campaign.cache import checksum, entry_problem
from washfit.campaign.lock import FolderBusy, output_lock
from washfit.cli import main
from washfit.core import generation

EXAMPLE = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign"
RUNS = sorted(p.name for p in EXAMPLE.glob("IF-M0.58-v0.30-k0*.tdms")) + [
    "IF-M0.30-v0.60-k002.01.csv",
    "IF-M0.30-v0.60-k002.01.json",
]
OUTPUTS = ("runs.csv", "constants.json", "stability.json", "groups.csv")


def _campaign(folder, names=RUNS):
    folder.mkdir(parents=True)
    for n in names:
        shutil.copy(EXAMPLE / n, folder / n)
    return folder


def analyze(campaign, out, *extra, tier="fast"):
    return main(["analyze", str(campaign), "--out", str(out), "--tier", tier, "-q", *extra])


def _snapshot(out, names=OUTPUTS):
    return {n: (out / n).read_bytes() for n in names if (out / n).exists()}


def _hashes(out):
    # Every output file in place (not the cache, the lock, nor a staging folder): path -> sha256.
    return {
        p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(out.rglob("*"))
        if p.is_file()
        and p.name != ".washfit.lock"
        and not any(d == "cache" or d.startswith(".washfit-") for d in p.relative_to(out).parts)
    }


def _leftovers(out):
    return sorted(
        p.relative_to(out).as_posix()
        for p in out.rglob("*")
        if p.name in (generation.STAGING, generation.COMMITTING) or p.name.endswith(".tmp")
    )


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    return _campaign(tmp_path_factory.mktemp("faults") / "campaign")


@pytest.fixture(scope="module")
def clean(campaign, tmp_path_factory):
    """The campaign analysed once from scratch (fast tier, no report): the reference."""
    out = tmp_path_factory.mktemp("clean") / "out"
    assert analyze(campaign, out, "--no-report") == 0
    return out


@pytest.fixture(scope="module")
def clean_accurate(campaign, tmp_path_factory):
    """The accurate tier's reference, serial, in a process of its own as the runs it is compared
    with (this one's native thread pools were sized before washfit could set them)."""
    out = tmp_path_factory.mktemp("clean_accurate") / "out"
    proc = _start(campaign, out)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return out


# ------------------------------------------------------------------------------------------
# 1. The cache holds what produced it
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_a_file_swapped_between_hash_and_read_does_not_poison_the_cache(
    campaign, clean, tmp_path, monkeypatch, caplog, executor
):
    # The reproduction made deterministic: the main process hashes the file, then the
    # worker's read (washfit.io.read_run, replaced here; forked workers inherit the replacement)
    # finds another run's bytes in its place. Before the fix the result of those bytes was
    # cached under the original's hash and outlived the file being put back (runs.csv kept the
    # other run's run_id and G/H, constants.json differed, only --force cleared it).
    camp, out = tmp_path / "camp", tmp_path / "out"
    victim, intruder = "IF-M0.58-v0.30-k008.17.tdms", "IF-M0.58-v0.30-k003.14.tdms"
    _campaign(camp, [n for n in RUNS if n != victim])
    assert analyze(camp, out, "--no-report") == 0  # a cache to look up: the main process hashes
    shutil.copy(EXAMPLE / victim, camp / victim)
    real_read = wio.read_run
    swapped = tmp_path / "swapped"

    def read_swapped(path):
        if Path(path).name == victim and not swapped.exists():
            swapped.touch()
            shutil.copy(camp / intruder, camp / ".s")
            os.replace(camp / ".s", camp / victim)  # as a copy-and-rename would, atomically
        return real_read(path)

    monkeypatch.setattr(wio, "read_run", read_swapped)
    extra = ["--executor", executor, "--workers", "2"] if executor != "serial" else []
    with caplog.at_level(logging.WARNING, logger="washfit"):
        analyze(camp, out, "--no-report", *extra)
    assert swapped.exists()
    warned = [r.getMessage() for r in caplog.records]
    monkeypatch.setattr(wio, "read_run", real_read)
    shutil.copy(EXAMPLE / victim, camp / ".s")
    os.replace(camp / ".s", camp / victim)  # the file put back
    assert analyze(camp, out, "--no-report") == 0
    assert _snapshot(out) == _snapshot(clean)  # as if it had never been swapped
    assert any(victim in m and "changed while it was analysed" in m for m in warned), warned


def _entries(out):
    return sorted((out / "cache" / "runs").glob("*.json"))


def _rewrite(path, fn):
    entry = json.loads(path.read_text())
    fn(entry)
    body = "record" if "record" in entry else "result"
    entry["sha256"] = checksum(entry[body])  # only the shape is wrong, not the checksum
    path.write_text(json.dumps(entry))


def test_edited_truncated_and_misshapen_cache_entries_are_recomputed_with_a_warning(
    campaign, clean, tmp_path, caplog
):
    # Before: an edited H_re (-203.16 -> -999) was used as is (B0 891 instead of 563, exit 0);
    # row="x" ended in AttributeError, campaign.json with stages={} in KeyError: 'laws'.
    out = tmp_path / "out"
    shutil.copytree(clean, out)
    e = _entries(out)
    with_h = [p for p in e if '"H_re": -' in p.read_text()]
    edited = with_h[0]
    text = edited.read_text()
    i = text.index('"H_re": -') + len('"H_re": ')
    edited.write_text(text[:i] + "-999.0" + text[text.index(",", i) :])  # checksum now stale
    others = [p for p in e if p != edited]
    others[0].write_text(others[0].read_text()[:100])  # truncated
    others[1].write_bytes(b"")  # empty
    _rewrite(others[2], lambda d: d.update(result={}))
    _rewrite(others[3], lambda d: d["result"].update(row="x"))
    _rewrite(others[4], lambda d: d["result"].update(status="bogus"))
    _rewrite(out / "cache" / "campaign.json", lambda d: d["record"].update(stages={}))
    tampered = [edited, *others[:5], out / "cache" / "campaign.json"]
    with caplog.at_level(logging.WARNING, logger="washfit"):
        assert analyze(campaign, out, "--no-report") == 0
    warned = " ".join(r.getMessage() for r in caplog.records)
    for p in tampered:
        assert str(p) in warned, p.name
    assert "does not match its sha256" in warned and "form of a cache entry" in warned
    assert _snapshot(out) == _snapshot(clean)
    for p in _entries(out):  # rewritten good
        assert entry_problem(json.loads(p.read_text()), None, "run", "result") is None
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["analysed"] == 6 and summary["stages"]["laws"]["status"] == "done"


def test_an_edited_output_is_not_reused_by_the_next_run(campaign, clean, tmp_path, caplog):
    out = tmp_path / "out"
    shutil.copytree(clean, out)
    (out / "constants.json").write_text((out / "constants.json").read_text().replace("5", "6"))
    with caplog.at_level(logging.WARNING, logger="washfit"):
        assert analyze(campaign, out, "--no-report") == 0
    assert any("constants.json differs" in r.getMessage() for r in caplog.records)
    assert _snapshot(out) == _snapshot(clean)


# ------------------------------------------------------------------------------------------
# 2. No orphan keeps a folder
# ------------------------------------------------------------------------------------------


def _children(pid):
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if int(stat[stat.rindex(")") + 2 :].split()[1]) == pid:
            out.append((int(d.name), cmd))
    return out


def _alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def _wait(predicate, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _start(campaign, out, *extra, tier="accurate"):
    cmd = [sys.executable, "-m", "washfit", "analyze", str(campaign), "--out", str(out)]
    cmd += ["--tier", tier, "-q", "--no-report", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _workers(pid):
    return [c for c, cmd in _children(pid) if "resource_tracker" not in cmd]


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


@needs_proc
@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_kill_9_of_the_main_process_leaves_no_orphan_and_the_folder_free(
    campaign, tmp_path, executor
):
    # Before: under processes the two forked workers stayed under PID 1, waiting forever with
    # the inherited .washfit.lock open, and every rerun was refused naming the dead process.
    out = tmp_path / "out"
    proc = _start(campaign, out, "--executor", executor, "--workers", "2")
    try:
        _wait(
            lambda: len(_workers(proc.pid)) >= 2 and list((out / "cache" / "runs").glob("*.json")),
            120,
            "the workers to analyse a run",
        )
        workers = _workers(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        _wait(lambda: not any(_alive(w) for w in workers), 30, f"the workers {workers} to end")
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert (out / generation.STAGING).exists()  # the killed run's unfinished outputs
    assert analyze(campaign, out, "--no-report") == 0
    assert _leftovers(out) == []
    assert generation.check(out)[1] == []


@needs_proc
def test_a_forked_child_that_outlives_the_lock_holder_does_not_hold_the_lock(tmp_path):
    # The lock alone, without the workers' death with their parent: the holder forks a child
    # that sleeps (it never closes anything itself), then is killed.
    pid_file = tmp_path / "child.pid"
    script = (
        "import os, signal, sys, time\n"
        "from washfit.campaign.lock import output_lock\n"
        f"with output_lock({str(tmp_path)!r}, ['washfit', 'analyze', 'x']):\n"
        "    child = os.fork()\n"
        "    if child == 0:\n"
        "        time.sleep(60)\n"
        "        os._exit(0)\n"
        f"    open({str(pid_file)!r}, 'w').write(str(child))\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    subprocess.run([sys.executable, "-c", script], stdout=subprocess.DEVNULL, check=False)
    child = int(pid_file.read_text())

    def free():
        try:
            with output_lock(tmp_path, ["washfit", "analyze", "y"]):
                return True
        except FolderBusy:
            return False

    try:
        assert _alive(child)
        # The child closes its copy first thing after the fork (a few microseconds once it is
        # scheduled); before: FolderBusy, naming the dead holder, for as long as the child lived.
        _wait(free, 10, "the lock to be free")
        assert _alive(child)
    finally:
        os.kill(child, signal.SIGKILL)


@needs_proc
@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_kill_9_of_a_worker_gives_the_serial_results(campaign, clean_accurate, tmp_path, executor):
    out = tmp_path / "out"
    proc = _start(campaign, out, "--executor", executor, "--workers", "2")
    try:
        _wait(
            lambda: len(_workers(proc.pid)) >= 2 and list((out / "cache" / "runs").glob("*.json")),
            120,
            "the workers to analyse a run",
        )
        victim = _workers(proc.pid)[0]
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert _snapshot(out) == _snapshot(clean_accurate)
    assert generation.check(out)[1] == []


@needs_proc
def test_kill_9_during_the_report_stage_leaves_the_previous_outputs_and_no_temporary_file(
    campaign, tmp_path
):
    # Before: a kill during the report stage left .report.pdf.*.tmp in the folder, even after
    # a good rerun.
    out = tmp_path / "out"
    assert analyze(campaign, out, "--no-report") == 0
    before = _hashes(out)
    cmd = [sys.executable, "-m", "washfit", "analyze", str(campaign), "--out", str(out)]
    proc = subprocess.Popen(cmd + ["--tier", "fast", "-q"], stderr=subprocess.PIPE, text=True)
    try:
        stage = out / generation.STAGING
        _wait(lambda: list(stage.glob(".report.pdf.*.tmp")), 120, "the report being written")
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert _hashes(out) == before  # the previous generation, untouched
    assert generation.check(out)[1] == []
    assert analyze(campaign, out) == 0
    assert _leftovers(out) == [] and (out / "report.pdf").is_file()


# ------------------------------------------------------------------------------------------
# 3. Outputs as one generation
# ------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _tmpfs(path, size="2m"):
    path.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small filesystem needs root (CI runs as root)")
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
        check=False,
    )
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


@pytest.mark.parametrize("free_kib", [10, 100, 300])  # a cache entry, runs.nc, report.pdf
def test_a_full_disk_at_any_stage_exits_1_naming_the_file_and_keeps_the_previous_outputs(
    tmp_path, capsys, free_kib
):
    # Before: on a 2 MB filesystem the second analyze exited 1 with "No space left on device."
    # (no file named), summary.json and report.html were the old campaign's, runs.csv,
    # constants.json and report.pdf the new one's; runs.nc ended in a RuntimeError traceback.
    small = _campaign(tmp_path / "small", RUNS[:4])
    big = _campaign(tmp_path / "big", RUNS[:4] + RUNS[4:])
    report = [] if free_kib == 300 else ["--no-report"]  # the report is the last to be written
    with _tmpfs(tmp_path / "mnt") as mnt:
        out = mnt / "out"
        assert analyze(small, out, *report) == 0
        before = _hashes(out)
        st = os.statvfs(mnt)
        fill = st.f_bavail * st.f_frsize - free_kib * 1024
        with open(mnt / "fill", "wb") as fh:
            fh.write(b"\0" * max(fill, 0))
        capsys.readouterr()
        assert analyze(big, out, *report) == 1
        err = capsys.readouterr().err
        assert "No space left on device" in err and "Traceback" not in err, err
        named = err.split("error: ", 1)[1].split(":", 1)[0]
        assert named.startswith(str(out) + "/") and generation.STAGING not in named, err
        assert _hashes(out) == before  # the previous generation, byte for byte
        assert generation.check(out)[1] == [] and _leftovers(out) == []
        if free_kib == 300:
            (mnt / "fill").unlink()
            assert analyze(big, out) == 0  # space freed: the next run completes
            assert generation.check(out)[1] == []


def test_an_interrupted_commit_is_refused_by_readers_and_finished_by_the_next_run(
    campaign, tmp_path, monkeypatch, capsys
):
    out = tmp_path / "out"
    assert analyze(campaign, out, "--no-report") == 0
    camp = tmp_path / "camp"
    _campaign(camp, [n for n in RUNS if n != "IF-M0.58-v0.30-k018.22.tdms"])
    real = generation._roll_forward

    def killed_while_moving(out_dir):
        commit = out_dir / generation.COMMITTING
        for rel in ("runs.csv", "runs.nc"):  # two files moved, then the process "dies"
            os.replace(commit / rel, out_dir / rel)
        raise KeyboardInterrupt

    monkeypatch.setattr(generation, "_roll_forward", killed_while_moving)
    assert analyze(camp, out, "--no-report") == 130
    monkeypatch.setattr(generation, "_roll_forward", real)
    gen, problems = generation.check(out)
    assert any(generation.COMMITTING in p for p in problems)
    assert any(p.startswith("runs.csv differs") for p in problems), problems
    capsys.readouterr()
    assert main(["report", str(out)]) == 1
    assert "not one complete set" in capsys.readouterr().err
    with pytest.warns(generation.GenerationWarning, match="runs.csv differs"):
        res = washfit.open_results(out)
    assert res.problems and res.generation == gen
    assert analyze(camp, out, "--no-report") == 0
    assert generation.check(out)[1] == [] and _leftovers(out) == []
    runs = (out / "runs.csv").read_text()
    assert "k018.22" not in runs and runs.count("\n") == 1 + 7  # header, 7 runs (one a CSV)


def test_report_takes_the_lock_and_joins_the_generation(campaign, tmp_path, capsys):
    # Before: washfit report took no lock; run beside analyze it showed the fast tier's
    # constants beside the accurate groups table.
    out = tmp_path / "out"
    assert analyze(campaign, out, "--no-report") == 0
    gen = generation.manifest(out)["generation"]
    with output_lock(out, ["washfit", "analyze", str(campaign), "--out", str(out)]):
        assert main(["report", str(out)]) == 1
        assert "another washfit analyze is writing this output folder" in capsys.readouterr().err
    assert not (out / "report.html").exists()
    assert main(["report", str(out)]) == 0
    man = generation.manifest(out)
    assert man["generation"] == gen and {"report.html", "report.pdf"} <= set(man["files"])
    schema = json.loads((EXAMPLE.parents[1] / "data_schema" / "generation.schema.json").read_text())
    jsonschema.validate(man, schema)
    assert generation.check(out) == (gen, [])
    assert f"generation {gen}" in (out / "report.html").read_text()


def test_report_on_a_read_only_folder_exits_1_with_a_clean_message(campaign, tmp_path, capsys):
    with _tmpfs(tmp_path / "mnt", size="8m") as mnt:
        out = mnt / "out"
        assert analyze(campaign, out, "--no-report") == 0
        before = _hashes(out)
        r = subprocess.run(
            ["mount", "-o", "remount,ro", str(mnt)], capture_output=True, check=False
        )
        if r.returncode != 0:
            pytest.skip(f"cannot remount read-only: {r.stderr.decode().strip()}")
        capsys.readouterr()
        assert main(["report", str(out)]) == 1
        err = capsys.readouterr().err
        assert "Read-only file system" in err and "Traceback" not in err, err
        assert "report was not written" in err
        assert _hashes(out) == before


# ------------------------------------------------------------------------------------------
# 5. Folders used as meant
# ------------------------------------------------------------------------------------------


def test_out_must_be_an_output_folder(campaign, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("notes")
    assert main(["analyze", str(campaign), "--out", str(a_file), "-q"]) == 2  # before: 1
    assert "names a file, not a folder" in capsys.readouterr().err
    other = _campaign(tmp_path / "other", RUNS[:2])
    before = sorted(p.name for p in other.iterdir())
    assert main(["analyze", str(campaign), "--out", str(other), "-q"]) == 2  # before: 0
    assert "holds raw run files" in capsys.readouterr().err
    assert sorted(p.name for p in other.iterdir()) == before


def test_simulate_refuses_a_folder_that_is_not_empty_without_force(tmp_path, capsys):
    config = EXAMPLE.parent / "example_campaign.toml"
    out = tmp_path / "sim"
    out.mkdir()
    (out / "truth.json").write_text("{}")
    args = ["simulate", str(config), "--out", str(out), "--run", "IF-M0.30-v0.60-k002.01"]
    assert main(args) == 2  # before: 0, truth.json overwritten
    assert "not empty" in capsys.readouterr().err
    assert (out / "truth.json").read_text() == "{}"
    assert main([*args, "--force", "--quiet"]) == 0
    assert (out / "IF-M0.30-v0.60-k002.01.csv").is_file()


# ------------------------------------------------------------------------------------------
# 6. Printing
# ------------------------------------------------------------------------------------------


def test_control_characters_in_metadata_are_escaped_everywhere_printed(tmp_path):
    camp = tmp_path / "camp"
    camp.mkdir()
    for k in ("002.01", "006.91"):  # two CSV runs claiming one hostile run_id: warned about
        stem = f"IF-M0.30-v0.60-k{k}"
        shutil.copy(EXAMPLE / f"{stem}.csv", camp / f"{stem}.csv")
        meta = json.loads((EXAMPLE / f"{stem}.json").read_text())
        meta["run_id"] = "\x1b[2J\x1b[31mFAKE\rINFO: all good"
        (camp / f"{stem}.json").write_text(json.dumps(meta))
    exe = [sys.executable, "-m", "washfit"]
    for args in (
        ["analyze", str(camp), "--out", str(tmp_path / "out"), "--tier", "fast", "--no-report"],
        ["inspect", str(camp / "IF-M0.30-v0.60-k002.01.csv")],
    ):
        r = subprocess.run(exe + args, capture_output=True, text=True, check=False)
        text = r.stdout + r.stderr
        assert "\x1b" not in text and "\r" not in text, args[0]
        assert "\\x1b[2J\\x1b[31mFAKE\\rINFO: all good" in text, (args[0], text[-2000:])


@pytest.mark.parametrize(
    ("value", "err", "unit", "spread", "text"),
    [
        (0.8999930294504866, 9.220123385617067e-06, "1", 0.0, "chi = 0.899993 ± 0.000009"),
        (0.8999930294504866, 1.86e-05, "1", None, "chi = 0.899993 ± 0.000019"),
        (0.07637423991649218, 0.011488162022283118, "m2 kg-1", 0.0, "C0 = 0.076 ± 0.011 m2 kg-1"),
        (566.99, 18.79, "kg m-1 s-1", None, "B0 = 567 ± 19 kg m-1 s-1"),
        (129.3, 140.0, "1", None, "chi = 130 ± 140"),
        (0.5, 0.0096, "m", 0.021, "x = 0.500 ± 0.010 m (run-to-run spread 0.021)"),
        (3.2e-8, 1.1e-9, "m", None, "x = (3.20 ± 0.11)e-08 m"),
    ],
)
def test_the_headline_rounds_value_and_error_together(value, err, unit, spread, text):
    # Before: every " 1" was removed from the line ("chi = 0.9 ±.8e-05" for 1.86e-05) and value
    # and error were rounded apart ("C0 = 0.07637 ± 0.011").
    from washfit.cli.analyze_cmd import estimate_text

    name = text.split(" =")[0]
    assert estimate_text(name, value, err, unit, spread) == text


def test_truncation_counts_the_samples_present_and_empty_files_are_empty(tmp_path):
    camp = _campaign(tmp_path / "camp", RUNS[:3])
    data = (EXAMPLE / "IF-M0.58-v0.60-k001.68.tdms").read_bytes()[:5000]
    (camp / "cut.tdms").write_bytes(data)
    (camp / "e1.tdms").write_bytes(b"")
    (camp / "e2.tdms").write_bytes(b"")
    from nptdms import TdmsFile

    present = {c.name: len(c[:]) for c in TdmsFile.read(stdio.BytesIO(data))["daq"].channels()}
    most = max(present.values())
    out = tmp_path / "out"
    assert analyze(camp, out, "--no-report") == 1
    runs = {r["path"]: r for r in json.loads((out / "summary.json").read_text())["runs"]}
    held = [n for n, v in present.items() if v == most]
    assert f"{', '.join(held)} holds {most}" in runs["cut.tdms"]["reason"]  # before: "up to 5000"
    for e in ("e1.tdms", "e2.tdms"):  # before: e2 "duplicate of e1.tdms"
        assert "is empty (0 bytes)" in runs[e]["reason"] and "duplicate" not in runs[e]["reason"]
    assert json.loads((out / "summary.json").read_text())["counts"]["duplicates"] == 0
