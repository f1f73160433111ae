"""Per-run result cache of ``washfit analyze``, kept under ``OUT_DIR/cache/runs/``.

A run's result is stored as one small JSON file whose name is a key made of everything the
result depends on: the sha256 of the run's file (and of its JSON sidecar for a CSV run), the
analysis settings (tier) and the washfit version. A rerun looks the key up and redoes only the
runs whose key has no entry; ``--force`` ignores the entries (and overwrites them). The raw files
are only read (hashed), never written.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from washfit import __version__
from washfit.core.atomic import write_json

__all__ = ["CACHE_FORMAT", "RunCache", "cache_key", "run_inputs"]

#: Bumped when the layout of a cache entry changes, so old entries are ignored.
CACHE_FORMAT = 1


def run_inputs(path):
    """Return the files a run consists of: the run file and, for a CSV, its JSON sidecar.

    Parameters
    ----------
    path : pathlib.Path
        Run file. [-]

    Returns
    -------
    list of pathlib.Path
        Existing input files, the run file first.
    """
    from washfit.io import run_files  # washfit.io knows which files make a run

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


def _entry(path, key):
    # The JSON entry at `path` when it is readable and stored under `key`: a damaged or stale
    # entry is recomputed, not trusted.
    try:
        with open(path, encoding="utf-8") as fh:
            entry = json.load(fh)
    except (OSError, ValueError):
        return None
    return entry if entry.get("key") == key else None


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
        if entry is None or "result" not in entry:
            return None
        return entry["result"]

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
        # Without fsync: an entry lost or torn in a power cut is unreadable or keyed otherwise,
        # hence recomputed (`_entry`); two fsyncs per run would stall the main process.
        write_json(self._path(key), {"key": key, "result": result}, durable=False)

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
            ``{"files": [...], "stages": {...}}``.
        """
        entry = _entry(self.folder.parent / "campaign.json", key)
        return None if entry is None else entry.get("record")

    def put_campaign(self, key, record):
        """Store the record of the campaign stages under `key` atomically.

        Raises
        ------
        OSError
            When the cache folder cannot be written.
        """
        write_json(self.folder.parent / "campaign.json", {"key": key, "record": record})

    def last_campaign(self):
        """Return the key and record of the campaign stages last computed, whatever their key.

        Returns
        -------
        key : str or None
            None when there is no readable record. [-]
        record : dict
            ``{"files", "stages", "report_key", ...}``; empty when there is none. [-]
        """
        try:
            entry = json.loads((self.folder.parent / "campaign.json").read_text())
        except (OSError, ValueError):
            return None, {}
        if not isinstance(entry, dict) or not isinstance(entry.get("record"), dict):
            return None, {}
        return entry.get("key"), entry["record"]
