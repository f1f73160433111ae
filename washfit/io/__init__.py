"""Readers of the rig's runs: one per format behind one dispatcher, and the canonical dataset.

``read_run(path)`` reads a TDMS file (``washfit.io.tdms``), a CSV with its JSON sidecar
(``washfit.io.csvjson``), a MATLAB .mat file in the same layout (``washfit.io.mat``) or washfit's
own netCDF (``washfit.io.netcdf``) into the canonical run dataset (SI units, dim ``time``,
coords ``time``/``x``/``lap``, provenance and QC in the attrs; see ``data_schema/``). A lab's own
files are read with a layout file and a logbook (``read_run(path, layout=..., logbook=...)``;
``washfit.io.layout``). Raw files are opened read-only and nothing is written next to them.

QC flags (the JSON list in the ``qc_flags`` attr):

- ``truncated``: the TDMS file ends inside a segment (or inside a segment's lead-in);
  ``cropped``: channels were cut to their common length, ``qc_cropped_samples`` says by how many.
- ``masked_<channel>``: telemeter samples at the error level are NaN (``qc_masked_samples``).
- ``saturated_<channel>``: samples at the ADC's +-10 V rails (within 1 mV; ``washfit.core.qc``) in a
  channel the scene does not need, counted in ``qc_saturated_samples``. A channel the scene needs
  with any such sample fails the run (RunSchemaError naming the channel, the count and the rail):
  a clipped force or height has the wrong amplitude and phase, and masking the clipped samples
  would bias the demodulation towards the unclipped half-periods. Error-level samples are not
  counted (the telemeters' error level may sit at +10 V).
- ``nonfinite_<channel>``: NaN/inf samples in the file itself (empty CSV cells).
- ``constant_<channel>``, ``all_nan_<channel>``: a channel the scene does not need carries no
  signal (one the scene needs makes the run fail instead).
- ``no_lap_pulse``: no rising edge in ``lap_index``: ``lap`` is 0 and ``x`` counts from the
  first sample.
- ``sample_rate_mismatch``: the channels' timing disagrees with the ``sample_rate`` property
  (kept as ``sample_rate_property``; ``sample_rate`` is the timing's).
- ``unknown_unit_<channel>``, ``uncalibrated_<channel>`` (CSV column without sidecar entry),
  ``skipped_channel_<channel>`` (non-numeric TDMS channel), ``wf_increment_mismatch_<channel>``,
  ``no_column_<channel>``, ``renamed_property_<name>``: extras the reader carried as best it could.
"""

from __future__ import annotations

from pathlib import Path

from washfit.core.errors import RunFormatError, WashfitError
from washfit.io._files import is_manifest, read_bytes, recording_reads, sha256, sniff
from washfit.io.canonical import build_dataset
from washfit.io.csvjson import read_csv, sidecar_path
from washfit.io.header import ChannelHeader, RawRun, to_udunits
from washfit.io.mat import read_mat
from washfit.io.netcdf import read_netcdf, write_netcdf
from washfit.io.tdms import read_tdms

__all__ = [
    "READERS",
    "ChannelHeader",
    "RawRun",
    "build_dataset",
    "list_runs",
    "raw_runs",
    "read_campaign",
    "read_csv",
    "read_mat",
    "read_netcdf",
    "read_run",
    "read_tdms",
    "recording_reads",
    "run_files",
    "sha256",
    "to_udunits",
    "write_run",
]

#: Reader per file suffix.
READERS = {".tdms": read_tdms, ".csv": read_csv, ".nc": read_netcdf, ".mat": read_mat}


def list_runs(folder):
    """The run files of a campaign folder, sorted by name.

    Parameters
    ----------
    folder : str or path-like
        Campaign folder (not searched recursively).

    Returns
    -------
    list of pathlib.Path
        ``*.tdms``, ``*.csv`` (with or without their ``.json`` sidecar: read_run reports a missing
        one), ``*.mat`` and ``*.nc``. JSON files (sidecars, ``truth.json``), scan manifests (a
        ``*.csv`` without a sidecar whose header has ``file`` and ``lap``: ``washfit profiles``
        reads them), hidden and temporary files and anything else are not runs.

    Raises
    ------
    RunFormatError
        When `folder` is not a folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFormatError(folder, "is not a folder of runs")
    return sorted(
        (
            p
            for p in folder.iterdir()
            if p.is_file()
            and not p.name.startswith(".")
            and p.suffix.lower() in READERS
            and not _scan_manifest(p)
        ),
        key=lambda p: p.name,
    )


def raw_runs(folder):
    """The raw run files of `folder`: :func:`list_runs` less washfit's own outputs.

    A results folder of ``washfit analyze`` holds runs.csv, groups.csv, gcheck.csv and runs.nc,
    which :func:`list_runs` would take for runs; anything else it lists makes `folder` a
    campaign folder, which washfit never writes into.

    Parameters
    ----------
    folder : str or path-like
        A folder (not searched recursively). [-]

    Returns
    -------
    list of pathlib.Path
        Empty when `folder` is not a folder. [-]
    """
    from washfit.core.generation import OUTPUTS

    if not Path(folder).is_dir():
        return []
    return [p for p in list_runs(folder) if p.name not in OUTPUTS]


def _scan_manifest(path):
    # A lab scan manifest (washfit.profiles) beside the runs; a CSV with a sidecar is a run.
    if path.suffix.lower() != ".csv" or sidecar_path(path).exists():
        return False

    return is_manifest(path)


def run_files(path):
    """Every file a run consists of: the file itself, plus the JSON sidecar of a CSV run.

    Parameters
    ----------
    path : str or path-like
        A run file.

    Returns
    -------
    list of pathlib.Path
        Those that exist (a cache keyed on a run should hash all of them).
    """
    path = Path(path)
    out = [path]
    if path.suffix.lower() == ".csv" and sidecar_path(path).is_file():
        out.append(sidecar_path(path))
    return out


def read_run(path, layout=None, logbook=None):
    """Read one run into the canonical run dataset, whatever its format.

    Parameters
    ----------
    path : str or path-like
        A ``.tdms``, ``.csv`` (sidecar ``.json`` beside it; the sidecar's path works too),
        ``.mat`` or washfit ``.nc`` file. Other suffixes are recognised from the file's first
        bytes.
    layout : str or path-like or washfit.io.layout.Layout, optional
        A layout file: `path` is a lab's own TDMS, CSV or .mat file, read with it
        (:func:`washfit.io.layout.read_mapped`). [-]
    logbook : str or path-like or washfit.io.logbook.Logbook, optional
        The logbook holding the run's conditions (with `layout`). [-]

    Returns
    -------
    xarray.Dataset
        SI units, dim ``time``; see ``data_schema/run_dataset.schema.json``.

    Raises
    ------
    RunFormatError
        When the file cannot be read as a run (not the format it claims, truncated beyond repair,
        missing sidecar, bad time column...); the message names the file and the field.
    RunSchemaError
        (a RunFormatError and a SchemaError) listing every problem of the run's properties,
        channel headers and signals.
    SchemaError
        When a netCDF file is not a valid washfit run dataset.
    LayoutError
        When the layout file or the logbook is wrong (with `layout`).
    """
    path = Path(path)
    if layout is not None:
        from washfit.io.layout import read_mapped

        return read_mapped(path, layout, logbook)
    suffix = path.suffix.lower()
    if suffix == ".json" and path.with_suffix(".csv").is_file():
        return read_csv(path.with_suffix(".csv"))
    reader = READERS.get(suffix)
    if reader is None:
        head = read_bytes(path)[:32]
        kind = sniff(head)
        reader = {"tdms": read_tdms, "netcdf": read_netcdf, "mat": read_mat}.get(kind)
        if reader is None:
            raise RunFormatError(
                path,
                f"is not a run file washfit knows (expected .tdms, .csv + .json or .nc; "
                f"the content looks like: {kind})",
            )
    return reader(path)


def read_campaign(folder):
    """Read every run of a campaign folder; a bad run does not stop the others.

    Parameters
    ----------
    folder : str or path-like
        Campaign folder.

    Returns
    -------
    list of (pathlib.Path, xarray.Dataset or WashfitError)
        In :func:`list_runs` order; the exception in place of the dataset for a run that cannot
        be read.

    Raises
    ------
    RunFormatError
        When `folder` is not a folder.
    """
    out = []
    for path in list_runs(folder):
        try:
            out.append((path, read_run(path)))
        except WashfitError as exc:
            out.append((path, exc))
    return out


def write_run(ds, path):
    """Write a run dataset as canonical netCDF, atomically (:func:`washfit.io.netcdf.write_netcdf`).

    Parameters
    ----------
    ds : xarray.Dataset
        Canonical run dataset.
    path : str or path-like
        Destination ``.nc``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    SchemaError
        When `ds` breaks the schema; nothing is written.
    OSError
        When the write fails; a previous file is intact.
    """
    return write_netcdf(ds, path)
