"""The files ``washfit analyze`` writes about its runs: ``runs.csv`` and ``summary.json``.

``runs.csv``
    One row per run file of the campaign (failed ones included, with their reason), in the order of
    :func:`washfit.io.list_runs`. Columns: :data:`RUNS_COLUMNS` first (empty where a scene has no
    such value), then the other per-run results of :func:`washfit.demod.transfer.analyze_run` in
    alphabetical order, then ``file`` (path relative to the campaign folder). Numbers are written
    with full precision (they round-trip), missing values as empty cells. Open it with
    ``pandas.read_csv(out / "runs.csv")``.

``summary.json``
    ``counts`` ({ok, warn, failed, total, analysed, from_cache, duplicates}); ``runs``: one entry
    per run file with ``path`` (relative to the campaign folder), ``run_id`` (null when the file is
    unreadable), ``scene``, ``status``, ``reason``, ``sha256`` (of the run file), ``inputs`` ({path:
    sha256} of the run file and, for a CSV, its JSON sidecar), ``cached``, ``elapsed`` ({read,
    analyze} [s], of the analysis that produced the result) and, after an unexpected error (a bug),
    its ``traceback``; ``stages``: per stage (scan, hash, runs, runs_csv, laws, stability, report)
    its ``status`` (done / skipped / failed), ``elapsed`` [s] and a ``reason`` when not done;
    ``settings``, ``command``, ``versions`` (washfit, Python, libraries, platform), ``inputs``
    ({path: sha256} of every input file), ``ignored_files`` (files of the folder that are not part
    of a run, e.g. notes or truth.json), ``campaign``, ``campaign_dir``, ``out_dir``, ``started``,
    ``elapsed_total`` [s].
"""

from __future__ import annotations

import json
import platform
import sys

from washfit import __version__
from washfit.core.atomic import jsonable
from washfit.core.docs import fill_doc
from washfit.records.results import (
    RUNS_COLUMNS,
    Summary,
    library_versions,
    runs_frame,
    write_runs,
)

__all__ = [
    "RUNS_COLUMNS",
    "build_summary",
    "interned",
    "normalize",
    "runs_table",
    "versions",
    "write_runs_csv",
]


def normalize(result):
    """Return `result` as plain JSON values, as the cache stores it.

    Fresh and cached results go through the same conversion, so a rerun from the cache writes a
    byte-identical runs.csv. NaN and inf become None; values that are not scalars (per-lap
    arrays, dicts) become JSON strings in the row.

    Parameters
    ----------
    result : dict
        Per-run result of :func:`washfit.campaign.runner.analyze_one`. [-]

    Returns
    -------
    dict
    """
    result = dict(result)
    row = {}
    for k, v in dict(result.get("row") or {}).items():
        v = jsonable(v)
        if isinstance(v, (list, dict)):
            v = json.dumps(v, sort_keys=True, allow_nan=False)
        elif isinstance(v, complex):
            v = str(v)
        row[str(k)] = v
    result["row"] = row
    return interned(json.loads(json.dumps(jsonable(result), allow_nan=False)))


def interned(value):
    """Parsed JSON `value` with every dict key and string value interned (one copy of each).

    The main process holds every run's result until runs.csv and summary.json are written; parsed
    one by one, each result carries its own copies of the ~50 column names and of the repeated
    values (status, scene, flags, reasons); interned, every result shares one copy of each.

    Parameters
    ----------
    value : dict, list or scalar
        As :func:`json.loads` returns it. [-]

    Returns
    -------
    dict, list or scalar
        Equal to `value`; dicts and lists are new containers.
    """
    if isinstance(value, dict):
        return {sys.intern(k): interned(v) for k, v in value.items()}
    if isinstance(value, list):
        return [interned(v) for v in value]
    return sys.intern(value) if isinstance(value, str) else value


def runs_table(rows):
    """Build the runs table from normalized rows (see :func:`washfit.records.results.runs_frame`).

    Parameters
    ----------
    rows : list of dict
        Normalized rows (see :func:`normalize`). [-]

    Returns
    -------
    pandas.DataFrame
    """
    return runs_frame(rows)


@fill_doc
def write_runs_csv(path, rows):
    """Write runs.csv atomically and return the table.

    Parameters
    ----------
    path : pathlib.Path
        Destination. [-]
    rows : list of dict
        Normalized rows. [-]

    %(runs_csv_written)s
    """
    return write_runs(path, rows)


def versions():
    """Return the versions of washfit, Python, the libraries it uses and the platform.

    Returns
    -------
    dict
    """
    return {
        "washfit": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        **library_versions(),
    }


def build_summary(
    campaign_dir, out_dir, entries, stages, settings, command, started, elapsed, ignored=()
):
    """Assemble the summary.json content (see the module docstring).

    Parameters
    ----------
    campaign_dir, out_dir : pathlib.Path
        The folders. [-]
    entries : list of dict
        Per run file: path, inputs, cached, result. [-]
    stages : dict
        Per stage: status, elapsed, reason. [s]
    settings : dict
        tier, executor, workers, scheduler, force. [-]
    command : list of str or None
        The command line. [-]
    started : str
        ISO time of the start. [-]
    elapsed : float
        Wall time so far. [s]
    ignored : list of str
        Files of the campaign folder that are not part of a run. [-]

    Returns
    -------
    washfit.records.results.Summary
        Its ``stages`` is `stages` itself (not a copy): stages recorded later show in it.
    """
    runs, inputs = [], {}
    counts = {"ok": 0, "warn": 0, "failed": 0}
    for e in entries:
        r = e["result"]
        counts[r["status"]] += 1
        inputs.update(e["inputs"])
        runs.append(
            {
                "path": e["path"],
                "run_id": r.get("run_id"),
                "scene": r.get("scene"),
                "status": r["status"],
                "reason": r.get("reason") or "",
                "sha256": next(iter(e["inputs"].values()), None),
                "inputs": dict(e["inputs"]),
                "cached": bool(e["cached"]),
                "elapsed": r.get("elapsed"),
            }
        )
        if r.get("traceback"):
            runs[-1]["traceback"] = r["traceback"]
    counts["total"] = len(entries)
    counts["from_cache"] = sum(1 for e in entries if e["cached"])
    # A copy of another run file (same sha256) is analysed once, as that file: not again.
    counts["duplicates"] = sum(1 for e in entries if "duplicate_of" in e)
    counts["analysed"] = counts["total"] - counts["from_cache"] - counts["duplicates"]
    return Summary(
        campaign=campaign_dir.name,
        campaign_dir=str(campaign_dir),
        out_dir=str(out_dir),
        counts=counts,
        runs=runs,
        stages=stages,
        settings=settings,
        command=list(command) if command else None,
        versions=versions(),
        inputs=inputs,
        ignored_files=list(ignored),
        started=started,
        elapsed_total=elapsed,
    )
