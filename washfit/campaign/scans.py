"""The scans stage of ``washfit analyze``: a campaign folder's lab profile scans.

A campaign folder may hold, beside its rig runs, one or more scan manifests (CSV files whose
header has ``file`` and ``lap``; see :mod:`washfit.profiles.naming`). Their scans are analysed as
``washfit profiles`` would (:func:`washfit.campaign.profiles.run_profiles`) into the campaign's
output folder: ``scans.csv``, ``series.csv``, ``profiles.json``, ``profiles_spectra.json``,
``spectra.nc``; the campaign report then shows them (:mod:`washfit.report`).
"""

from __future__ import annotations

import time
from pathlib import Path

__all__ = ["SCAN_FILES", "scan_manifests", "scans_stage"]

#: What the scans stage writes into the output folder.
SCAN_FILES = ("scans.csv", "series.csv", "profiles.json", "profiles_spectra.json", "spectra.nc")


def scan_manifests(campaign_dir):
    """The scan manifests at the top of a campaign folder.

    Parameters
    ----------
    campaign_dir : path-like
        The campaign folder. [-]

    Returns
    -------
    list of pathlib.Path
        Its manifests, sorted by name.

    Raises
    ------
    OSError
        When the folder cannot be listed.
    """
    from washfit.profiles.naming import is_manifest

    return sorted(
        p for p in Path(campaign_dir).iterdir() if not p.name.startswith(".") and is_manifest(p)
    )


def scans_stage(campaign_dir, out_dir, named=None):
    """Analyse the scans a campaign folder's manifests list, into `out_dir`.

    Parameters
    ----------
    campaign_dir, out_dir : path-like
    named : path-like, optional
        The output folder profiles.json names (`out_dir` is a staging folder); default `out_dir`.

    Returns
    -------
    dict or None
        None when the folder holds no manifest; else the stage's record: ``status`` ("done"),
        ``elapsed`` [s], ``manifests``, ``counts`` (ok / warn / failed scans), ``n_series``,
        ``files`` (the scans and manifests read, relative to the campaign folder), ``failed``
        (file and reason of each failed scan).

    Raises
    ------
    washfit.core.errors.RunFormatError
        When a manifest cannot be read.
    OSError
        When the outputs cannot be written.
    """
    from washfit.campaign.profiles import run_profiles

    campaign_dir = Path(campaign_dir)
    manifests = scan_manifests(campaign_dir)
    if not manifests:
        return None
    t0 = time.perf_counter()
    run = run_profiles(manifests, out_dir, report=False, named=named)
    s = run.summary
    files = [m.relative_to(campaign_dir).as_posix() for m in manifests]
    files += [f["file"] for f in s.files]
    return {
        "status": "done",
        "elapsed": time.perf_counter() - t0,
        "manifests": files[: len(manifests)],
        "counts": s.counts,
        "n_series": len(run.series),
        "files": files,
        "failed": [
            {"file": f["file"], "reason": f["reason"]} for f in s.files if f["status"] == "failed"
        ],
    }
