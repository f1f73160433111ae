"""The campaign pipeline behind ``washfit analyze``.

Per run (in a worker, one run at a time): read the raw file with :func:`washfit.io.read_run`,
analyse it with :func:`washfit.demod.transfer.analyze_run`, return one ``runs.csv`` row with its
status. A bad run is a row with ``status = "failed"`` and a reason, never an exception, so one bad
run never stops a campaign. In the main process: hash every input (sha256), look the run up in the
cache (:mod:`washfit.campaign.cache`), send the misses to the executor (with ``--force`` or an empty
cache nothing can be looked up: the workers hash, and copies are found afterwards), then the
campaign stages: :func:`washfit.laws.fit.fit_campaign` (constants.json, groups.csv, gcheck.csv,
fits/), :func:`washfit.model.stability.stability_report` (stability.json) and
:func:`washfit.report.build_report` (report.html, report.pdf), with runs.csv and summary.json from
:mod:`washfit.campaign.outputs`. A stage whose data cannot give its result is recorded as skipped,
with the reason, in summary.json. Every output is written atomically; the campaign folder is
only read.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import math
import os
import shlex
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# io and transfer as modules, not their functions: the tests replace io.read_run and
# transfer.analyze_run to inject faults.
from washfit import __version__, io
from washfit.campaign import outputs
from washfit.campaign.cache import RunCache, cache_key, run_inputs
from washfit.campaign.choices import FAIL_ON
from washfit.campaign.executors import InfrastructureFailure, Task, run_tasks
from washfit.campaign.lock import output_lock
from washfit.campaign.progress import Progress
from washfit.core.errors import WashfitError
from washfit.core.generation import Generation
from washfit.core.tiers import TIERS, resolve_tier
from washfit.demod import transfer
from washfit.io import sha256
from washfit.records import plausibility
from washfit.records.growth import growth_dataset, write_growth_nc
from washfit.records.results import Constants, StabilityReport, Summary
from washfit.records.results_xarray import write_runs_nc
from washfit.records.schema import scene as scene_entry
from washfit.records.schema import scenes_feeding, scenes_routed
from washfit.report.load import Results, load_results, load_scans

__all__ = [
    "FAIL_ON",
    "TIERS",
    "CampaignError",
    "CampaignResult",
    "analyze_campaign",
    "analyze_one",
    "default_campaign_dir",
    "exit_status",
]

log = logging.getLogger("washfit.campaign")

#: Plow masses for stability.json when the campaign has no free-plow runs. [kg]
DEFAULT_PLOW_MASSES = (0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0)


# Test-only hook: the analysis of the run file named $WASHFIT_TEST_KILL_RUN kills its worker
# process (os._exit) the first time, tracked by the marker file $WASHFIT_TEST_KILL_MARKER. It lets
# the tests check that a campaign survives a worker dying; it does nothing unless both are set.
# A marker of "always" kills the worker at every attempt.
_KILL_RUN = "WASHFIT_TEST_KILL_RUN"
_KILL_MARKER = "WASHFIT_TEST_KILL_MARKER"


class CampaignError(WashfitError):
    """A campaign cannot be analysed as asked (no such folder, no runs, output inside the input)."""


def default_campaign_dir():
    """Return the shipped example campaign, ``synthetic_data/example_campaign`` in the repository.

    Returns
    -------
    pathlib.Path
    """
    import washfit

    return Path(washfit.__file__).resolve().parents[1] / "synthetic_data" / "example_campaign"


# --------------------------------------------------------------------------------------------
# Per run (runs in a worker)
# --------------------------------------------------------------------------------------------


def analyze_one(path, campaign_dir, tier, hash_inputs=False, mapping=None):
    """Read and analyse one run; never raises for a problem of the run.

    Parameters
    ----------
    path : str
        Absolute path of the run file. [-]
    campaign_dir : str
        The campaign folder (to shorten paths in reasons). [-]
    tier : {"fast", "accurate"}
        Analysis tier. [-]
    hash_inputs : bool
        A first analysis or ``--force``: the main process did not hash the run's files (there is
        no cache entry to look up), so a file the reader did not read is hashed here, and the
        time it took is ``elapsed["hash"]``. [-]
    mapping : (str, str), optional
        (layout file, logbook) for a lab's own files (:mod:`washfit.io.layout`); their bytes are
        inputs of the run. [-]

    Returns
    -------
    dict
        ``row`` (the runs.csv row), ``status``, ``reason``, ``run_id``, ``scene``, ``elapsed``
        ({"read", "analyze"} and, with `hash_inputs`, "hash" [s]), ``cacheable`` (False when the
        outcome may change without the input changing: an unexpected error, or a file of the run
        the reader did not read) and ``inputs`` ({path relative to the campaign folder: sha256}
        of the bytes the reader parsed: the result is of those bytes, whatever the file holds
        by the time the main process sees it).
    """
    _test_kill_hook(path)
    prefix = str(campaign_dir).rstrip(os.sep) + os.sep
    elapsed = {"read": 0.0, "analyze": 0.0}
    inputs = None

    def finish(row, status, reason, cacheable=True, trace=None):
        row = dict(row)
        row["status"] = status
        row["reason"] = reason.replace(prefix, "")
        out = {
            "row": row,
            "status": status,
            "reason": row["reason"],
            "run_id": row.get("run_id") or None,
            "scene": row.get("scene") or None,
            "elapsed": elapsed,
            "cacheable": cacheable and read_all,
        }
        if trace:  # an unexpected error (a bug): the traceback, for summary.json and --verbose
            out["traceback"] = trace
        if inputs is not None:
            out["inputs"] = inputs
        return out

    t0 = time.perf_counter()
    files = run_inputs(path, mapping)
    with io.recording_reads() as reads:
        ds, failed = _read(path, mapping)
    elapsed["read"] = time.perf_counter() - t0
    # The sha256 of the bytes the reader parsed (io.recording_reads), not of the file as it is
    # now: a file replaced since the main process hashed it, or since this read, is keyed by
    # what gave this result. A file of the run the reader did not read (the CSV of a run whose
    # sidecar is broken) did not shape the result and is hashed now; when the run's files
    # themselves changed during the read (a sidecar appeared), the result is not cached.
    t0 = time.perf_counter()
    try:
        inputs, read_all = _inputs_read(Path(path), Path(campaign_dir), reads, files, mapping)
    except OSError as exc:
        inputs, read_all = {}, False
        return finish(
            {},
            "failed",
            f"{_rel(Path(path), Path(campaign_dir))}: cannot read the file: {exc.strerror or exc}",
        )
    finally:
        if hash_inputs:
            elapsed["hash"] = time.perf_counter() - t0
    if failed is not None:
        return finish({}, *failed)
    base = _row_from_attrs(ds.attrs)
    attrs = dict(ds.attrs)  # for the plausibility check, after the dataset is gone

    t0 = time.perf_counter()
    try:
        row = transfer.analyze_run(ds, tier=tier)
    except WashfitError as exc:
        elapsed["analyze"] = time.perf_counter() - t0
        return finish(base, "failed", f"{base.get('run_id') or path}: {exc}")
    except Exception as exc:  # noqa: BLE001  as for the reader: a failed row with the traceback
        elapsed["analyze"] = time.perf_counter() - t0
        return finish(
            base,
            "failed",
            f"{base.get('run_id') or path}: unexpected error in the "
            f"analysis ({type(exc).__name__}: {exc})",
            cacheable=False,
            trace=traceback.format_exc(),
        )
    finally:
        del ds  # one run in memory at a time
    elapsed["analyze"] = time.perf_counter() - t0
    row = {**base, **dict(row)}
    status = row.get("status") or "ok"
    if status not in ("ok", "warn", "failed"):
        status = "warn"
    reason = str(row.get("reason") or "")
    if status != "failed":
        # A unit that converts but is not the data's (mm on metres: chi = 900) passes every
        # schema check: the results' physical ranges (data_schema/plausibility.json) catch it.
        problems = plausibility.check_run(row, attrs)
        if problems:
            status = "failed"
            flags = set(filter(None, str(row.get("flags") or "").split(";")))
            row["flags"] = ";".join(sorted(flags | {p.flag for p in problems}))
            found = "; ".join(p.message for p in problems)
            why = (
                f"{base.get('run_id') or path}: implausible results ({found}); the run is kept "
                "out of the constants"
            )
            reason = f"{reason}; {why}" if reason else why
    return finish(row, status, reason)


def _read(path, mapping=None):
    """(dataset, None), or (None, (status, reason[, cacheable, trace])) when the read failed."""
    try:
        if mapping is not None:
            return io.read_run(path, layout=mapping[0], logbook=mapping[1]), None
        return io.read_run(path), None
    except WashfitError as exc:
        return None, ("failed", str(exc))
    except OSError as exc:
        # Permissions and the like can be fixed without changing the file: do not cache.
        return None, ("failed", f"{path}: cannot read the file: {exc.strerror or exc}", False)
    except Exception as exc:  # noqa: BLE001  a reader bug must not stop the campaign; traceback kept
        reason = f"{path}: unexpected error while reading ({type(exc).__name__}: {exc})"
        return None, ("failed", reason, False, traceback.format_exc())


def _inputs_read(path, campaign_dir, reads, before, mapping=None):
    """({path relative to the campaign folder: sha256}, whether the result may be cached).

    `reads` holds the sha256 of the bytes the reader parsed (:func:`washfit.io.recording_reads`);
    a file of the run it did not read is hashed now. `before` are the run's files before the
    read: when they are not the same files now, the result is not cached.
    """
    files = run_inputs(path, mapping)
    inputs = {}
    for f in files:
        digest = reads.get(os.path.abspath(f))
        inputs[_rel(f, campaign_dir)] = digest if digest is not None else sha256(f)
    return inputs, files == before


def _row_from_attrs(attrs):
    # What the file says about the run, so that even a run the analysis rejects has its
    # identity and conditions in runs.csv.
    row = {"run_id": str(attrs.get("run_id", "")), "scene": str(attrs.get("scene", ""))}
    for key, name in (
        ("velocity", "velocity"),
        ("plowed_mass", "plowed_mass"),
        ("plow_mass", "plow_mass"),
        ("excitation_wavenumber", "wavenumber"),
    ):
        value = attrs.get(key)
        if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
            row[name] = float(value)
    return row


def _test_kill_hook(path):
    name, marker = os.environ.get(_KILL_RUN), os.environ.get(_KILL_MARKER)
    if not name or not marker or Path(path).name != name:
        return
    if marker == "always":
        os._exit(70)
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os._exit(70)


# --------------------------------------------------------------------------------------------
# Campaign (main process)
# --------------------------------------------------------------------------------------------


@dataclass
class CampaignResult:
    """What :func:`analyze_campaign` did.

    Attributes
    ----------
    out_dir : pathlib.Path
        Output folder. [-]
    summary : washfit.records.results.Summary
        What summary.json holds. [-]
    constants : washfit.records.results.Constants or None
        constants.json, when the laws stage ran now (None when skipped or reused). [-]
    stability : washfit.records.results.StabilityReport or None
        stability.json, when the stability stage ran now. [-]
    tables : dict
        The tables written now: ``runs`` (runs.csv) and, when the laws stage ran, ``groups``
        and ``gcheck``. [-]
    generation : str or None
        The id of the generation of outputs written (``generation.json``). [-]
    """

    out_dir: Path
    summary: Summary = field(default_factory=Summary)
    constants: Constants | None = None
    stability: StabilityReport | None = None
    tables: dict = field(default_factory=dict)
    generation: str | None = None

    def results(self):
        """The campaign's results for the report, from memory (from disk when the campaign
        stages were reused from the last run).

        Returns
        -------
        washfit.report.Results
        """
        if (
            self.constants is None
            and "groups" not in self.tables
            and self.summary.stages.get("laws", {}).get("cached")
        ):
            return load_results(self.out_dir)
        return Results(
            out_dir=self.out_dir,
            summary=self.summary,
            constants=self.constants,
            stability=self.stability,
            scans=load_scans(self.out_dir),
            generation=self.generation,
            **self.tables,
        )

    def exit_status(self, fail_on="failed"):
        """Return the command's exit code for a ``--fail-on`` policy (see :func:`exit_status`)."""
        return exit_status(self.summary, fail_on)


def exit_status(summary, fail_on="failed"):
    """Return 0 or 1 from a summary and a ``--fail-on`` policy.

    Parameters
    ----------
    summary : washfit.records.results.Summary or dict
        summary.json content. [-]
    fail_on : {"failed", "warn", "never"}
        1 when some run failed (``failed``), failed or warned (``warn``); never 1 (``never``).
        A campaign stage that failed with an unexpected error counts as a failed run, and a lab
        profile scan of the scans stage as a run. [-]

    Returns
    -------
    int

    Raises
    ------
    ValueError
        For an unknown policy.
    """
    if fail_on not in FAIL_ON:
        raise ValueError(f"unknown --fail-on {fail_on!r}; choose one of {', '.join(FAIL_ON)}")
    if fail_on == "never":
        return 0
    if isinstance(summary, dict):
        summary = Summary.from_json(summary)
    counts = summary.counts
    scans = summary.stages.get("scans", {}).get("counts", {})  # the lab profile scans, if any
    failed = counts["failed"] + scans.get("failed", 0)
    failed += sum(1 for s in summary.stages.values() if s["status"] == "failed")
    if failed or (fail_on == "warn" and counts["warn"] + scans.get("warn", 0)):
        return 1
    return 0


def analyze_campaign(
    campaign_dir,
    out_dir,
    tier="accurate",
    executor="serial",
    workers=None,
    scheduler=None,
    force=False,
    progress=None,
    command=None,
    report=True,
    layout=None,
):
    """Analyse a campaign folder into `out_dir` (runs.csv, constants.json, stability.json, ...).

    Parameters
    ----------
    campaign_dir : str or path-like
        Folder of raw runs (TDMS, CSV + JSON sidecar, washfit netCDF); only read. [-]
    out_dir : str or path-like
        Output folder (created); must not lie inside `campaign_dir`. [-]
    tier : {"fast", "accurate"}
        Analysis tier of the demodulation and of the fits. [-]
    executor : {"serial", "processes", "dask"}
        Where the per-run work runs (see :mod:`washfit.campaign.executors`). [-]
    workers : int, optional
        Worker processes for ``processes`` / ``dask``. [-]
    scheduler : str, optional
        Address of a running dask scheduler. [-]
    force : bool
        Redo every run, ignoring the cache. [-]
    progress : bool, optional
        Draw a progress bar (default: when stderr is a terminal). [-]
    command : list of str, optional
        The command line, recorded in summary.json. [-]
    report : bool
        Build report.html and report.pdf (``washfit report OUT_DIR`` can build them later). [-]
    layout : str or path-like, optional
        A layout file (:mod:`washfit.io.layout`): `campaign_dir` is then the logbook (CSV) that
        lists the runs, files relative to it, and the campaign folder is the logbook's. [-]

    Returns
    -------
    CampaignResult

    Raises
    ------
    CampaignError
        When the folder does not exist, holds no runs, or `out_dir` lies inside it; with a
        layout, when the layout or the logbook is wrong, or a logbook row and the folder's files
        disagree (every problem listed).
    washfit.campaign.lock.FolderBusy
        When another ``washfit analyze`` holds `out_dir` (the message names it).
    OSError
        When `out_dir` cannot be written (permission denied, disk full): an error of the
        environment, which stops the campaign.
    ValueError
        For an unknown tier or executor.
    """
    tier = resolve_tier(tier).name  # validated once here; the stages resolve the name again
    t_start = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    mapping, paths = None, None
    if layout is not None:
        mapping, paths = _mapped_campaign(campaign_dir, layout)
        campaign_dir = Path(mapping[1]).parent
    campaign_dir, out_dir = _check_folders(campaign_dir, out_dir)
    with output_lock(out_dir, command):
        return _analyze_locked(
            campaign_dir,
            out_dir,
            tier,
            executor,
            workers,
            scheduler,
            force,
            progress,
            command,
            report,
            t_start,
            started,
            mapping=(mapping, paths),
        )


def _mapped_campaign(logbook, layout):
    """((layout, logbook) as absolute paths, the logbook's run files); CampaignError if wrong."""
    from washfit.io.layout import LayoutError
    from washfit.io.logbook import campaign_files

    logbook = Path(logbook).expanduser().resolve()
    layout = Path(layout).expanduser().resolve()
    if not logbook.is_file():
        raise CampaignError(
            f"{logbook}: with --layout, give the logbook (a CSV listing the run files), "
            "not a folder"
            if logbook.is_dir()
            else f"{logbook}: no such logbook"
        )
    try:
        _book, files = campaign_files(logbook, layout)
    except (LayoutError, io.RunFormatError) as exc:
        raise CampaignError(str(exc)) from None
    if not files:
        raise CampaignError(f"{logbook}: the logbook lists no runs")
    return (str(layout), str(logbook)), files


def _analyze_locked(
    campaign_dir,
    out_dir,
    tier,
    executor,
    workers,
    scheduler,
    force,
    progress,
    command,
    report,
    t_start,
    started,
    mapping=(None, None),
):
    # analyze_campaign's work, with the output folder's lock held: the outputs are built as a
    # new generation aside (OUT_DIR/.washfit-staging) and moved into place together at the end,
    # so that a failure anywhere (a full disk, an exception, a kill) leaves the previous set.
    gen = Generation(out_dir)
    for line in gen.begin():
        log.info("%s: %s", out_dir, line)
    try:
        return _analyze_into(
            gen,
            campaign_dir,
            out_dir,
            tier,
            executor,
            workers,
            scheduler,
            force,
            progress,
            command,
            report,
            t_start,
            started,
            mapping=mapping,
        )
    except OSError as exc:
        gen.abort()
        raise _named_in_place(exc, gen.dir, out_dir) from None
    except BaseException:
        gen.abort()
        raise


def _named_in_place(exc, stage, out_dir):
    # An error writing the staging folder names the output file it was to become.
    name = exc.filename
    if name is None or exc.errno is None or not str(name).startswith(str(stage) + os.sep):
        return exc
    return OSError(exc.errno, exc.strerror, str(out_dir / Path(name).relative_to(stage)))


def _analyze_into(
    gen,
    campaign_dir,
    out_dir,
    tier,
    executor,
    workers,
    scheduler,
    force,
    progress,
    command,
    report,
    t_start,
    started,
    mapping=(None, None),
):
    stage = gen.dir  # where this generation's outputs are written
    stages = {}
    mapping, paths = mapping
    paths = _scan(campaign_dir, stages, paths)
    cache = RunCache(out_dir)
    entries, tasks, task_index, run_settings = _look_up(
        paths, campaign_dir, cache, tier, force, stages, mapping
    )
    _analyze_runs(
        entries,
        tasks,
        task_index,
        cache,
        stages,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        settings=run_settings,
    )
    if stages["hash"]["in_workers"] or any(e.get("changed") for e in entries):
        _after_runs(entries, campaign_dir, mapping)
    table, growth = _write_runs_csv(entries, stage, stages)
    scan_files = _scans_stage(campaign_dir, stage, stages, named=out_dir)
    settings = {
        "tier": tier,
        "executor": executor,
        "workers": workers,
        "scheduler": scheduler,
        "force": bool(force),
        "report": bool(report),
    }

    def summary():
        return outputs.build_summary(
            campaign_dir=campaign_dir,
            out_dir=out_dir,
            entries=entries,
            stages=stages,
            settings=settings,
            command=command,
            started=started,
            elapsed=time.perf_counter() - t_start,
            ignored=_ignored_files(campaign_dir, entries, scan_files),
        )

    def scans():
        return load_scans(stage)

    # Campaign stages; skipped when runs.csv, the scans' results, the tier and the code are those
    # of the last run and its outputs are there as that run wrote them (a rerun redoes only what
    # changed). Executor, worker count and --no-report change no result, so they are not part
    # of the key.
    stage_key = _campaign_key(
        stage / "runs.csv", {"tier": tier, "scans": _scans_digest(stage, stages)}
    )
    last_key, last = (None, {}) if force else cache.last_campaign()
    records = {}
    if last_key == stage_key and _adopt_all(gen, last["files"]):
        for name in ("laws", "stability"):
            stages[name] = {**last["stages"][name], "cached": True}

        def results():
            return dataclasses.replace(
                load_results(stage),
                out_dir=out_dir,
                runs=table,
                summary=summary(),
                scans=scans(),
                generation=gen.id,
            )
    else:
        good = table[table["status"].isin(["ok", "warn"])].reset_index(drop=True)
        records = _campaign_stages(stages, good, tier, stage)

        def results():
            return Results(
                out_dir=out_dir,
                runs=table,
                growth=growth,
                summary=summary(),
                scans=scans(),
                generation=gen.id,
                **records,
            )

    report_key = _report_stage(stages, gen, report, results, stage_key, last)
    files = {
        f: sha256(stage / f)
        for name in ("laws", "stability")
        if stages[name]["status"] == "done"
        for f in _stage_files(stage, name)
    }
    final = summary()
    final.write(stage / "summary.json")
    cache.put_campaign(
        stage_key,
        {
            "files": files,
            "report_key": report_key,
            "report_stage": stages["report"] if report_key else None,
            "stages": {n: stages[n] for n in ("laws", "stability")},
        },
    )
    gen.commit(command=shlex.join(command) if command else None)
    return CampaignResult(
        out_dir=out_dir,
        summary=final,
        constants=records.pop("constants", None),
        stability=records.pop("stability", None),
        tables={"runs": table, **records},
        generation=gen.id,
    )


def _stage_files(stage, name):
    # The outputs a campaign stage wrote into the generation (the laws' fits/ included).
    names = [f for f in _STAGE_FILES[name] if (stage / f).is_file()]
    if name == "laws" and (stage / "fits").is_dir():
        names += [f"fits/{p.name}" for p in sorted((stage / "fits").glob("*.json"))]
    return names


def _adopt_all(gen, files):
    # The last run's stage outputs into the new generation when every one is as it wrote it;
    # else none (the stages are recomputed), with a warning for a file changed since.
    adopted = []
    for rel, digest in sorted(files.items()):
        if not gen.adopt(rel, digest):
            if (gen.out_dir / rel).is_file():
                log.warning(
                    "%s: %s differs from the one washfit analyze wrote (changed since): "
                    "recomputing the campaign stages",
                    gen.out_dir,
                    rel,
                )
            for a in adopted:
                (gen.dir / a).unlink()
            return False
        adopted.append(rel)
    return True


def _scan(campaign_dir, stages, paths=None):
    # The run files of the folder, in list_runs' order (or the logbook's runs, in its order).
    t0 = time.perf_counter()
    paths = [Path(p) for p in (io.list_runs(campaign_dir) if paths is None else paths)]
    if not paths:
        from washfit.campaign.scans import scan_manifests

        hint = (
            "; it holds scan manifests only: use washfit profiles"
            if scan_manifests(campaign_dir)
            else ""
        )
        if not hint and any(Path(campaign_dir).glob("*.toml")):
            hint = (
                "; a lab's own files are analysed from their logbook: washfit analyze "
                "LOGBOOK.csv --layout LAYOUT.toml"
            )
        raise CampaignError(
            f"{campaign_dir}: no run files (*.tdms, *.csv with a *.json sidecar, *.mat, *.nc) in "
            f"this folder{hint}"
        )
    stages["scan"] = {"status": "done", "elapsed": time.perf_counter() - t0, "n_files": len(paths)}
    return paths


def _rel(path, campaign_dir):
    return (
        path.relative_to(campaign_dir).as_posix()
        if path.is_relative_to(campaign_dir)
        else str(path)
    )


def _hash_inputs(path, campaign_dir, mapping=None):
    # {path relative to the campaign folder: sha256} of the files a run consists of.
    return {_rel(f, campaign_dir): sha256(f) for f in run_inputs(path, mapping)}


def _look_up(paths, campaign_dir, cache, tier, force, stages, mapping=None):
    # Hash every run's inputs; a cached result fills its entry, a miss becomes a task. With
    # nothing to look up (--force, or no cache entry yet: a first analysis) the workers hash
    # instead, in parallel (hashing here would read the whole campaign on one core before any
    # worker started), and copies are found when the hashes come back (_after_runs).
    t0 = time.perf_counter()
    settings = {"tier": tier, "code": _code_fingerprint()}
    in_workers = bool(force) or cache.is_empty()
    entries, tasks, task_index, seen = [], [], [], {}
    for i, path in enumerate(paths):
        rel = _rel(path, campaign_dir)
        entry = {"path": rel, "inputs": {}, "cached": False}
        entries.append(entry)
        if in_workers:
            args = (str(path), str(campaign_dir), tier, True)
            tasks.append(Task(_task_key(settings, rel, path), args + (mapping,) * bool(mapping)))
            task_index.append(i)
            continue
        try:
            entry["inputs"] = _hash_inputs(path, campaign_dir, mapping)
        except OSError as exc:
            entry["result"] = _failed_result(f"{rel}: cannot read the file: {exc.strerror or exc}")
            continue
        same = _original(seen, entry["inputs"], rel)
        if same != rel:  # a copy of a run under another name: analysed once, never weighed twice
            _make_duplicate(entry, same)
            continue
        entry["key"] = key = cache_key(list(entry["inputs"].values()), settings)
        cached = None if force else cache.get(key)
        if cached is not None:
            entry["result"], entry["cached"] = outputs.interned(cached), True
        else:
            task_key = "washfit-run-" + hashlib.sha256((key + rel).encode()).hexdigest()[:24]
            args = (str(path), str(campaign_dir), tier)
            tasks.append(Task(task_key, args + (False, mapping) if mapping else args))
            task_index.append(i)
    stages["hash"] = {
        "status": "done",
        "elapsed": time.perf_counter() - t0,
        "in_workers": in_workers,
    }
    return entries, tasks, task_index, settings


def _task_key(settings, rel, path):
    # A task key before the run's sha256 is known: its path, size and modification time, and
    # the settings (unique within a campaign, stable while the file is unchanged).
    try:
        st = os.stat(path)
        stamp = [st.st_size, st.st_mtime_ns]
    except OSError:
        stamp = None
    blob = json.dumps([rel, stamp, settings], sort_keys=True).encode()
    return "washfit-run-" + hashlib.sha256(blob).hexdigest()[:24]


#: sha256 of no bytes: empty files are each analysed (and reported empty), not copies of each other.
_EMPTY_SHA256 = hashlib.sha256(b"").hexdigest()


def _original(seen, inputs, rel):
    # The first run file seen with these inputs (`rel` itself when it is the first, or empty).
    digests = tuple(inputs.values())
    if not digests or digests[0] == _EMPTY_SHA256:
        return rel
    return seen.setdefault(digests, rel)


def _digests(inputs):
    return ", ".join(f"{d[:12]}..." for d in inputs.values())


def _make_duplicate(entry, same):
    entry["duplicate_of"] = same
    entry["result"] = _failed_result(
        f"{entry['path']}: duplicate of {same} (same content, sha256 "
        f"{next(iter(entry['inputs'].values()))[:12]}...): analysed once, as {same}"
    )
    entry.pop("key", None)


def _after_runs(entries, campaign_dir, mapping=None):
    # With the hashing in the workers: hash here what no worker did (its worker died), then mark
    # the copies of a run as _look_up would have (the first in list_runs order is the original).
    seen = {}
    for e in entries:
        if not e["inputs"]:
            try:
                e["inputs"] = _hash_inputs(campaign_dir / e["path"], campaign_dir, mapping)
            except OSError:
                continue
        same = _original(seen, e["inputs"], e["path"])
        if same != e["path"] and "duplicate_of" not in e:
            _make_duplicate(e, same)


def _analyze_runs(
    entries, tasks, task_index, cache, stages, executor, workers, scheduler, progress, settings
):
    # The per-run work on the executor; each result is normalized, cached and put in its entry.
    t0 = time.perf_counter()
    bar = Progress(len(tasks), label=f"analyse ({executor})", enabled=progress)

    def on_result(j, result):
        entry = entries[task_index[j]]
        if isinstance(result, InfrastructureFailure):
            result = _failed_result(f"{entry['path']}: {result.reason}")
        inputs = result.pop("inputs", None)
        if inputs:  # the sha256 of the bytes the worker read: the result's own key
            if entry["inputs"] and inputs != entry["inputs"]:
                entry["changed"] = True
                log.warning(
                    "%s: the file changed while it was analysed (sha256 %s when hashed, %s when "
                    "read): the result is that of the bytes read, cached under their sha256; "
                    "analyse again once the file is final",
                    entry["path"],
                    _digests(entry["inputs"]),
                    _digests(inputs),
                )
            entry["inputs"] = inputs
            entry["key"] = cache_key(list(inputs.values()), settings)
        result = outputs.normalize(result)
        entry["result"] = result
        if result.get("cacheable") and entry.get("key"):
            cache.put(entry["key"], result)
        bar.update(1, note=result.get("run_id") or entry["path"])

    try:
        run_tasks(
            analyze_one,
            tasks,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            on_result=on_result,
            background=functools.partial(_import_campaign_stages, settings.get("tier")),
            keep=False,
        )
    finally:
        bar.close()
    fresh = [e["result"]["elapsed"] for e in entries if not e["cached"]]
    stages["runs"] = {
        "status": "done",
        "elapsed": time.perf_counter() - t0,
        "executor": executor,
        "workers": workers,
        "scheduler": scheduler,
        "analysed": len(tasks),
        "from_cache": len(entries) - len(tasks),
        "worker_time": {
            k: sum(el.get(k, 0.0) for el in fresh) for k in ("hash", "read", "analyze")
        },
    }


def _write_runs_csv(entries, out_dir, stages):
    t0 = time.perf_counter()
    _mark_duplicates(entries)
    for entry in entries:
        entry["result"]["row"]["file"] = entry["path"]
    table = outputs.write_runs_csv(out_dir / "runs.csv", [e["result"]["row"] for e in entries])
    ds = write_runs_nc(out_dir / "runs.nc", table)  # the same table as xarray, units on each
    # the free runs' per-window lists (not in runs.csv), on the same run_id
    rows = [e["result"]["row"] for e in entries]
    growth = write_growth_nc(out_dir / "growth.nc", growth_dataset(rows, list(ds["run_id"].values)))
    stages["runs_csv"] = {"status": "done", "elapsed": time.perf_counter() - t0}
    return table, growth


def _mark_duplicates(entries):
    # Copies take their original's identity (failed, flag "duplicate_file"); two different files
    # claiming one run_id are both flagged "run_id_not_unique" and warned about, never dropped.
    by_path = {e["path"]: e for e in entries}
    for e in entries:
        if "duplicate_of" in e:
            orig = by_path[e["duplicate_of"]]["result"]["row"]
            e["result"]["row"].update(
                run_id=orig.get("run_id", ""),
                scene=orig.get("scene", ""),
                status="failed",
                reason=e["result"]["reason"],
                flags="duplicate_file",
            )
            e["result"].update(run_id=orig.get("run_id") or None, scene=orig.get("scene") or None)
    ids = {}
    for e in entries:
        rid = e["result"]["row"].get("run_id")
        if rid and "duplicate_of" not in e:
            ids.setdefault(rid, []).append(e)
    for rid, group in ids.items():
        if len(group) < 2:
            continue
        names = ", ".join(g["path"] for g in group)
        for g in group:
            res, row = g["result"], g["result"]["row"]
            row["flags"] = ";".join(
                sorted(
                    set(filter(None, str(row.get("flags") or "").split(";")))
                    | {"run_id_not_unique"}
                )
            )
            why = f"run_id {rid} is claimed by {len(group)} files of different content ({names})"
            if res.get("status") == "ok":
                res["status"] = row["status"] = "warn"
            res["reason"] = row["reason"] = "; ".join(filter(None, [row.get("reason"), why]))


def _report_stage(stages, gen, report, results, stage_key, last):
    # The report from the records (`results()`, called once the report stage is pending, which
    # the report shows). Returns the stage key of the results report.html now shows (None: none).
    # A report kept (up to date, or stale with --no-report) is taken into the new generation as
    # the last run wrote it.
    out_dir, stage = gen.out_dir, gen.dir
    built_from = last.get("report_key")

    def keep():
        kept = [f for f in _STAGE_FILES["report"] if gen.adopt(f)]
        if len(kept) == len(_STAGE_FILES["report"]):
            return True
        for f in kept:
            (stage / f).unlink()
        return False

    if report and built_from == stage_key and keep():
        stages["report"] = {**(last.get("report_stage") or {"status": "done"}), "cached": True}
        return stage_key
    if report:
        stages["report"] = {"status": "pending"}  # what the report itself shows for its stage
        done = _stage(
            stages,
            "report",
            stage,
            lambda: _report(stage, results()),
            stale=("report.html", "report.pdf"),
        )
        return stage_key if done else None
    # --no-report leaves a previous report in place; when it shows other results it is stale.
    reason = "not asked for (--no-report); build it with washfit report OUT_DIR"
    stages["report"] = {"status": "skipped", "elapsed": 0.0, "reason": reason}
    present = keep()
    if present and built_from != stage_key:
        stages["report"]["stale"] = True
        stages["report"]["reason"] = (
            "not asked for (--no-report): the report.html and report.pdf there show earlier "
            "results (stale); rebuild them with washfit report OUT_DIR"
        )
        log.warning(
            "%s: report.html is stale (built from earlier results); rebuild it with "
            "washfit report %s",
            out_dir,
            out_dir,
        )
    return built_from if present else None


_STAGE_WORDS = {
    "laws": "fitting the lift-force laws",
    "stability": "v_c and k* per plow mass",
    "report": "drawing the figures, writing report.html and report.pdf",
}
_STAGE_FILES = {
    "laws": ("constants.json", "groups.csv", "gcheck.csv"),
    "stability": ("stability.json",),
    "report": ("report.html", "report.pdf"),
}


def _campaign_stages(stages, good, tier, out_dir):
    # The laws and stability stages; returns the records they produced (for the report), with
    # the groups and G-check tables.
    fit = _stage(
        stages,
        "laws",
        out_dir,
        lambda: _laws(good, tier, out_dir),
        stale=("constants.json", "groups.csv", "gcheck.csv"),
    )
    if fit is None:
        free = (
            good[good["scene"].isin(scenes_feeding("stability"))]
            if "scene" in good
            else good.iloc[:0]
        )
        if free.empty:
            _skip(
                stages,
                "stability",
                "no constants (the laws stage did not run)",
                out_dir,
                ("stability.json",),
            )
            return {}
        # free runs without stage runs: the measured v_c(m), no prediction
        rep = _stage(
            stages,
            "stability",
            out_dir,
            lambda: _stability(None, good, out_dir),
            stale=("stability.json",),
        )
        return {"stability": rep} if isinstance(rep, StabilityReport) else {}
    records = {
        "constants": fit.record,
        "groups": _table_or_none(fit.groups),
        "gcheck": _table_or_none(fit.g_check),
    }
    rep = _stage(
        stages,
        "stability",
        out_dir,
        lambda: _stability(fit.record, good, out_dir),
        stale=("stability.json",),
    )
    if isinstance(rep, StabilityReport):
        records["stability"] = rep
    inputs = stability_inputs(good)
    stages["stability"].update(
        plow_masses=inputs["plow_masses"],
        velocities=inputs["velocities"],
        campaign_ranges=inputs["domain"],
        # The campaign's own ranges reach k ~ 1.6 m-1 on the shipped example, where the long-wave
        # branch is unstable and would decide v_c; the paper's domain gives v_c(m) its power law.
        domain="washfit.model.stability's default (the paper's: v 0.2-2 m/s, k 10-125 m-1)",
    )
    return records


def _table_or_none(df):
    return None if df is None or df.empty else df


def _import_campaign_stages(tier=None):
    # Run by the executor in a thread while the workers analyse the runs: importing lmfit (and
    # scipy.stats with it) for an lmfit tier's laws stage costs CPU time that would otherwise be
    # spent after the workers are done, alone on one core. The fast tier's laws need neither.
    import washfit.laws.fit
    import washfit.model.stability

    t = resolve_tier(tier) if tier is not None else None
    if t is None or t.group_engine == "lmfit" or t.laws_route == "global":
        import washfit.laws.fitmodels  # noqa: F401


def _campaign_key(runs_csv, settings):
    # Everything the campaign stages depend on: the runs table, the settings (the report shows
    # them), all of washfit's code.
    h = hashlib.sha256(Path(runs_csv).read_bytes())
    h.update(
        json.dumps(
            {**settings, "version": __version__, "code": _all_code_fingerprint()}, sort_keys=True
        ).encode()
    )
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _all_code_fingerprint():
    # Once per process, like _code_fingerprint.
    import washfit

    root = Path(washfit.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")) + sorted(root.rglob("templates/*")):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _check_folders(campaign_dir, out_dir):
    campaign_dir = Path(campaign_dir).expanduser().resolve()
    if not campaign_dir.exists():
        raise CampaignError(f"{campaign_dir}: no such campaign folder")
    if not campaign_dir.is_dir():
        raise CampaignError(f"{campaign_dir}: not a folder (give the folder that holds the runs)")
    out_dir = Path(out_dir).expanduser().resolve()
    if out_dir == campaign_dir or out_dir.is_relative_to(campaign_dir):
        raise CampaignError(
            f"{out_dir}: the output folder lies inside the campaign folder {campaign_dir}; "
            "washfit never writes next to raw runs: choose --out elsewhere"
        )
    if out_dir.exists() and not out_dir.is_dir():
        raise CampaignError(
            f"{out_dir}: --out names a file, not a folder; give the output folder (created "
            "when missing)"
        )
    raw = io.raw_runs(out_dir)
    if raw:
        raise CampaignError(
            f"{out_dir}: the output folder holds raw run files ({len(raw)}, e.g. {raw[0].name}): "
            "it is a campaign folder, and washfit never writes into one; choose --out elsewhere"
        )
    out_dir.mkdir(parents=True, exist_ok=True)  # OSError: the environment's, raised as is
    return campaign_dir, out_dir


def _scans_stage(campaign_dir, out_dir, stages, named=None):
    """The lab profile scans of the folder's scan manifests (none: nothing, stale outputs gone)."""
    from washfit.campaign.scans import SCAN_FILES, scans_stage

    t0 = time.perf_counter()
    try:
        record = scans_stage(campaign_dir, out_dir, named=named)
    except WashfitError as exc:  # a manifest that cannot be read: the scans fail, not the runs
        log.warning("scans: failed: %s", exc)
        _remove(out_dir, SCAN_FILES)
        stages["scans"] = {
            "status": "failed",
            "reason": str(exc),
            "elapsed": time.perf_counter() - t0,
        }
        return []
    if record is None:
        _remove(out_dir, SCAN_FILES)  # a previous run's scans would show other results
        return []
    for f in record["failed"]:
        log.warning("failed: %s: %s", f["file"], f["reason"])
    stages["scans"] = record
    return record["files"]


def _scans_digest(out_dir, stages):
    # What the report shows of the scans: their tables' bytes (None when there are none).
    if stages.get("scans", {}).get("status") != "done":
        return None
    h = hashlib.sha256()
    for name in ("scans.csv", "series.csv"):
        h.update((out_dir / name).read_bytes())
    return h.hexdigest()


def _ignored_files(campaign_dir, entries, scan_files=()):
    # Files of the folder that are not part of any run (notes, truth.json, a misnamed run): listed
    # so that a user sees what was left out. Scan manifests and the folders of their scans are used.
    used = {f for e in entries for f in e["inputs"]} | {e["path"] for e in entries}
    used |= {Path(f).parts[0] for f in scan_files}
    return sorted(
        p.name for p in campaign_dir.iterdir() if not p.name.startswith(".") and p.name not in used
    )


def _failed_result(reason):
    return {
        "row": {"run_id": "", "scene": ""},
        "status": "failed",
        "reason": reason,
        "run_id": None,
        "scene": None,
        "elapsed": {"read": 0.0, "analyze": 0.0},
        "cacheable": False,
    }


# Modules that cannot change a per-run result (campaign-level stages, the command line, tools).
_NOT_PER_RUN = (
    "cli/",
    "bench/",
    "report/",
    "simulate/",
    "laws.py",
    "stability.py",
    "fisher.py",
    "campaign/progress.py",
    "campaign/executors.py",
    "campaign/cache.py",
    "profiles/",
    "campaign/scans.py",
)


@functools.lru_cache(maxsize=1)
def _code_fingerprint():
    # The washfit version only changes on release; during development the code changes under it,
    # so cached results are also keyed by the code a per-run result depends on (and the data
    # schema). Computed once per process: a campaign's runs all share one key.
    import washfit

    root = Path(washfit.__file__).resolve().parent
    h = hashlib.sha256(__version__.encode())
    files = [(f"washfit/{f.relative_to(root).as_posix()}", f) for f in root.rglob("*.py")]
    for schema in (root / "data_schema", root.parent / "data_schema"):  # wheel, source tree
        if schema.is_dir():
            files += [
                (f"data_schema/{f.relative_to(schema).as_posix()}", f)
                for f in schema.rglob("*")
                if f.is_file() and f.suffix != ".py"
            ]
    for rel, f in sorted(files):
        if rel.startswith("washfit/") and rel[len("washfit/") :].startswith(_NOT_PER_RUN):
            continue
        h.update(rel.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _stage(stages, name, out_dir, fn, stale=()):
    """Run a campaign stage; record done / skipped (the data cannot give it) / failed (a bug)."""
    log.info("%s: %s ...", name, _STAGE_WORDS.get(name, "running"))  # no silent seconds
    t0 = time.perf_counter()
    try:
        value = fn()
    except WashfitError as exc:
        # The campaign's data cannot give this result (e.g. no imposed_flat runs): not a fault.
        _skip(stages, name, str(exc), out_dir, stale)
        stages[name]["elapsed"] = time.perf_counter() - t0
        return None
    except OSError:
        raise  # the environment's: stop
    except Exception as exc:  # noqa: BLE001  a bug in one stage: recorded failed, later stages run
        log.error("stage %s failed: %s: %s", name, type(exc).__name__, exc)
        log.debug("%s", traceback.format_exc())
        _remove(out_dir, stale)
        stages[name] = {
            "status": "failed",
            "reason": f"unexpected error ({type(exc).__name__}: {exc})",
            "elapsed": time.perf_counter() - t0,
        }
        return None
    stages[name] = {"status": "done", "elapsed": time.perf_counter() - t0}
    return value if value is not None else True


def _skip(stages, name, reason, out_dir, stale):
    log.warning("%s: skipped: %s", name, reason)
    _remove(out_dir, stale)
    stages[name] = {"status": "skipped", "reason": reason, "elapsed": 0.0}


def _remove(out_dir, names):
    # A previous run's result of a stage that did not run now would contradict the new runs.csv.
    for n in names:
        try:
            (out_dir / n).unlink()
        except FileNotFoundError:
            pass


def _laws(good, tier, out_dir):
    from washfit.laws.fit import fit_campaign

    fit = fit_campaign(good, tier=tier)
    fit.save(out_dir)
    return fit


def stability_inputs(table):
    """Return what stability.json is computed for, from the campaign's runs.

    Parameters
    ----------
    table : pandas.DataFrame
        runs.csv rows (ok / warn). [-]

    Returns
    -------
    dict
        ``plow_masses`` (the free runs' masses and a default log-spaced set 0.1-2 kg, so that the
        power law v_c(m) has a range) [kg], ``velocities`` (the free_flat runs' velocities, for k*)
        [m s-1], ``domain`` (the velocity and wavenumber ranges of the stage runs the laws were
        fitted on, or None for the stability module's default when they span no range).
    """

    def finite(col, rows):
        if col not in rows:
            return []
        return sorted(
            {
                float(x)
                for x in rows[col]
                if isinstance(x, (int, float)) and math.isfinite(x) and x > 0
            }
        )

    scene = table.get("scene", None)
    # Plow masses and k* velocities from the scenes feeding stability (the free plow's), the
    # domain from those the transfer functions (hence the laws) come from (scenes.json).
    free = table[scene.isin(scenes_feeding("stability"))] if scene is not None else table.iloc[:0]
    stage = table[scene.isin(scenes_routed("transfer"))] if scene is not None else table.iloc[:0]
    masses = sorted(set(DEFAULT_PLOW_MASSES) | set(finite("plow_mass", free)))
    v, k = finite("velocity", stage), finite("wavenumber", stage)
    domain = None
    if len(v) > 1 and len(k) > 1:
        domain = {"velocity": [v[0], v[-1]], "wavenumber": [k[0], k[-1]]}
    # k*(m, v) at the velocities of the free runs whose pattern emerges by itself (free_flat,
    # the scenes without an excitation): those k_exp are compared with k_th. A velocity ladder of
    # shaped runs would multiply the table (and the time and memory of its Monte-Carlo errors)
    # without a measured k to compare with.
    emerging = free[[not scene_entry(s).excited for s in free["scene"]]] if len(free) else free
    return {
        "plow_masses": masses,
        "velocities": finite("velocity", emerging) or None,
        "domain": domain,
    }


def _stability(constants, good, out_dir):
    from washfit.model.stability import stability_report

    inputs = stability_inputs(good)
    # domain=None: the paper's (see the note at the stability stage in _campaign_stages).
    # Without constants (no stage runs) every prediction is null with its reason, and the free
    # runs' measurement stands alone.
    data = stability_report(
        constants if constants is not None else {},
        inputs["plow_masses"],
        velocities=inputs["velocities"],
        domain=None,
    )
    report = StabilityReport.from_json(_with_measurements(data, good, constants))
    report.write(out_dir / "stability.json")
    return report


def _with_measurements(data, good, constants=None):
    """stability.json's prediction with the free runs' measurement, each prediction marked inside
    or outside the runs the laws were fitted on."""
    from washfit.free import drift, freeruns
    from washfit.laws import region
    from washfit.model.stability import fastest_mode, parse_constants

    mu = ((data.get("constants_used") or {}).get("mu") or {}).get("value")
    region.annotate(data, region.region_of_fit(good, constants), mu)
    data["measured_critical_velocity"] = freeruns.measured_critical_velocity(
        good, tuple(scenes_feeding("stability"))
    )
    k_th = None
    if data.get("status") == "ok":
        values = parse_constants(data["constants_used"])["values"]

        def k_th(m, v):
            return float(
                fastest_mode(m, v, **values, track_length=data["track_length"])["k_star_track"]
            )

    data["measured_wavenumbers"] = freeruns.measured_wavenumbers(good, k_th)
    # the constants with their correlations (stability.json's constants_used has none)
    data["drift_test"] = drift.drift_test(
        good, constants if constants is not None else data.get("constants_used") or {}
    )
    return data


def _report(out_dir, results):
    from washfit.report import build_report

    return build_report(out_dir, results=results)
