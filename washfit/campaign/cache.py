"""Per-run result cache of ``washfit analyze``, kept under ``OUT_DIR/cache/runs/``.

A run's result is stored as one small JSON file whose name is a key made of everything the
result depends on: the sha256 of the run's file (and of its JSON sidecar for a CSV run) as the
worker read them (the readers hash the very bytes they parse: a file changed between the main
process's hash and the worker's read is stored under the hash of what was read), the analysis
settings (tier) and the washfit version. A rerun looks the key up and redoes only the runs whose
key has no entry; ``--force`` ignores the entries (and overwrites them). The raw files are only
read (hashed), never written.

Every entry carries the sha256 of its own content and is checked against
``data_schema/cache.schema.json`` when read: an entry that was edited, truncated or has the wrong
shape is recomputed, with a warning naming its file, never used (:class:`RunCache`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
from pathlib import Path

from washfit import __version__
from washfit.core.atomic import write_json

__all__ = ["CACHE_FORMAT", "RunCache", "cache_key", "checksum", "run_inputs"]

log = logging.getLogger("washfit.campaign")

#: Bumped when the layout of a cache entry changes, so old entries are ignored (2: each entry
#: carries the sha256 of its content and its format, and is validated when read).
CACHE_FORMAT = 2


def run_inputs(path, mapping=None):
    """Return the files a run consists of: the run file and, for a CSV, its JSON sidecar.

    Parameters
    ----------
    path : pathlib.Path
        Run file. [-]
    mapping : (str, str), optional
        (layout file, logbook) of a lab's own file: both are inputs of the run. [-]

    Returns
    -------
    list of pathlib.Path
        Existing input files, the run file first.
    """
    from washfit.io import run_files  # washfit.io knows which files make a run

    if mapping is not None:
        return [Path(path)] + [Path(p) for p in mapping]
    return [Path(p) for p in run_files(path)]


def cache_key(shas, settings):
    """Return the cache key of a run.

    Parameters
    ----------
    shas : list of str
        sha256 of each of the run's input files, run file first. [-]
    settings : dict
        Analysis settings the result depends on (JSON-serialisable). [-]

    Returns
    -------
    str
        Hex sha256 of the canonical JSON of inputs, settings, washfit version and cache format.
    """
    blob = json.dumps(
        {
            "inputs": list(shas),
            "settings": settings,
            "washfit": __version__,
            "format": CACHE_FORMAT,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def checksum(value):
    """Return the sha256 of the canonical JSON of `value` (sorted keys, no spaces, ASCII).

    Parameters
    ----------
    value : dict
        Plain JSON values (a normalized result, a campaign record). [-]

    Returns
    -------
    str
        64 hex digits.
    """
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


@functools.lru_cache(maxsize=2)
def _validator(kind):
    import jsonschema

    from washfit.records._paths import schema_file

    with open(schema_file("cache.schema.json"), encoding="utf-8") as fh:
        schema = json.load(fh)
    return jsonschema.Draft202012Validator({**schema, "$ref": f"#/$defs/{kind}"})


def entry_problem(entry, key, kind, body):
    """Why a parsed cache entry cannot be used, or None when it can.

    Parameters
    ----------
    entry : object
        The parsed JSON of the file. [-]
    key : str or None
        The key it must be stored under; None: any. [-]
    kind : {"run", "campaign"}
        Which entry (``data_schema/cache.schema.json``'s ``$defs``). [-]
    body : {"result", "record"}
        The member the checksum covers. [-]

    Returns
    -------
    str or None
    """
    error = next(iter(_validator(kind).iter_errors(entry)), None)
    if error is not None:
        where = "/".join(str(p) for p in error.absolute_path) or "the entry"
        return f"does not have the form of a cache entry ({where}: {error.message[:120]})"
    if key is not None and entry["key"] != key:
        return "is stored under another key than its name says"
    if checksum(entry[body]) != entry["sha256"]:
        return "was changed after it was written (its content does not match its sha256)"
    return None


def _entry(path, key, kind="run", body="result"):
    # The entry at `path` when it is readable, stored under `key`, of the schema's form and with
    # its checksum; anything else is recomputed with a warning (a missing file silently).
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return None
    except OSError as exc:
        log.warning("cache entry %s cannot be read (%s): recomputing it", path, exc.strerror or exc)
        return None
    try:
        entry = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        why = "is empty" if not data else f"is not JSON (truncated or damaged: {exc})"
        log.warning("cache entry %s %s: recomputing it", path, why)
        return None
    if isinstance(entry, dict) and entry.get("format", 1) != CACHE_FORMAT:
        # Written by another washfit (format 1 had no "format"): replaced, not a fault.
        log.debug("cache entry %s has format %r: recomputing it", path, entry.get("format", 1))
        return None
    problem = entry_problem(entry, key, kind, body)
    if problem is not None:
        log.warning("cache entry %s %s: not used, recomputing it", path, problem)
        return None
    return entry


class RunCache:
    """The folder of cached per-run results.

    Parameters
    ----------
    out_dir : str or path-like
        The campaign's output folder; entries live in ``out_dir/cache/runs``. [-]
    """

    def __init__(self, out_dir):
        self.folder = Path(out_dir) / "cache" / "runs"

    def _path(self, key):
        return self.folder / f"{key}.json"

    def get(self, key):
        """Return the cached result of `key`, or None (missing or unreadable entry).

        Parameters
        ----------
        key : str
            From :func:`cache_key`. [-]

        Returns
        -------
        dict or None
        """
        entry = _entry(self._path(key), key)
        return None if entry is None else entry["result"]

    def put(self, key, result):
        """Store `result` under `key` atomically.

        Parameters
        ----------
        key : str
            From :func:`cache_key`. [-]
        result : dict
            JSON-serialisable per-run result. [-]

        Raises
        ------
        OSError
            When the cache folder cannot be written (permission, disk full).
        """
        # Without fsync: an entry lost or torn in a power cut fails its checks, hence is
        # recomputed (`_entry`); two fsyncs per run would stall the main process.
        entry = {"format": CACHE_FORMAT, "key": key, "sha256": checksum(result), "result": result}
        write_json(self._path(key), entry, durable=False)

    def is_empty(self):
        """Return True when the cache holds no per-run entry (a first analysis into the folder).

        Returns
        -------
        bool
        """
        try:
            with os.scandir(self.folder) as it:
                return not any(e.name.endswith(".json") for e in it)
        except OSError:  # no cache folder yet
            return True

    def get_campaign(self, key):
        """Return the record of the campaign stages last computed under `key`, or None.

        Parameters
        ----------
        key : str
            Hash of runs.csv, the settings and the code. [-]

        Returns
        -------
        dict or None
            ``{"files": {name: sha256}, "stages": {...}, ...}``; None also for an entry that fails
            its checks (warned about).
        """
        entry = _entry(self.folder.parent / "campaign.json", key, "campaign", "record")
        return None if entry is None else entry["record"]

    def put_campaign(self, key, record):
        """Store the record of the campaign stages under `key` atomically.

        Raises
        ------
        OSError
            When the cache folder cannot be written.
        """
        record = json.loads(json.dumps(record, allow_nan=False))  # plain JSON, as read back
        entry = {"format": CACHE_FORMAT, "key": key, "sha256": checksum(record), "record": record}
        write_json(self.folder.parent / "campaign.json", entry)

    def last_campaign(self):
        """Return the key and record of the campaign stages last computed, whatever their key.

        Returns
        -------
        key : str or None
            None when there is no readable record. [-]
        record : dict
            ``{"files", "stages", "report_key", ...}``; empty when there is none, or when the
            entry fails its checks (warned about: the stages are then recomputed). [-]
        """
        entry = _entry(self.folder.parent / "campaign.json", None, "campaign", "record")
        if entry is None:
            return None, {}
        return entry["key"], entry["record"]
