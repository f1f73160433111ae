"""``washfit inspect RUN...``: a run's properties, channels, duration and QC flags.

A lab profile scan (a position-height table, see :mod:`washfit.profiles`) is described as a scan:
its layout, units, lap and dominant mode.
"""

from __future__ import annotations

import json

from washfit.cli._layout import add_layout_option, runs_to_read
from washfit.core.docs import fill_doc

__all__ = ["register", "run", "summary_lines"]


def register(subparsers):
    """Add the ``inspect`` subcommand."""
    parser = subparsers.add_parser(
        "inspect",
        help="show a run's properties, channels, duration and QC flags",
        description="Read raw runs (TDMS, CSV + JSON, .mat; a lab's own files with --layout) or "
        "washfit netCDF and print what they hold; --suggest-layout proposes a layout file for a "
        "lab's file.",
    )
    parser.add_argument("runs", nargs="+", metavar="RUN", help="run files")
    parser.add_argument("--json", action="store_true", help="print one JSON object per run instead")
    parser.add_argument(
        "--suggest-layout",
        action="store_true",
        help="print a proposal of a layout file for a lab's own file (TDMS, CSV, .mat)",
    )
    add_layout_option(parser)
    parser.set_defaults(func=run)


@fill_doc
def summary_lines(ds):
    """Human-readable lines describing a run dataset.

    Parameters
    ----------
    %(ds)s

    Returns
    -------
    lines : list of str
        Its properties, channels, duration and QC flags, one line each. [-]
    """
    import numpy as np

    from washfit.core.qc import qc_flags

    a = ds.attrs
    t = ds["time"].values
    n = t.size
    dt = (t[-1] - t[0]) / (n - 1) if n > 1 else float("nan")
    laps = int(ds["lap"].values.max()) if n else 0
    lines = [
        f"run {a.get('run_id')!s}  scene {a.get('scene')!s}  campaign {a.get('campaign')!s}",
        (
            f"  source   {a.get('source_file')} ({a.get('reader')}), sha256 "
            f"{str(a.get('source_sha256'))[:16]}..."
        ),
        (
            f"  samples  {n} at {1 / dt:.6g} Hz = {n * dt:.6g} s, t from {t[0]:.6g} s; {laps} lap "
            "pulse(s)"
        ),
        "  properties:",
    ]
    skip = {
        "calibrations",
        "qc_flags",
        "qc_masked_samples",
        "qc_cropped_samples",
        "source_file",
        "source_sha256",
        "reader",
        "washfit_version",
        "created",
    }
    for k, v in a.items():
        if k not in skip:
            lines.append(f"    {k:24s} {v}")
    lines.append("  variables:")
    missing = {}
    for name in ds.data_vars:
        values = ds[name].values
        ok = np.isfinite(values)
        if ok.any():
            rng = f"[{values[ok].min():.4g}, {values[ok].max():.4g}]"
        else:
            rng = "all missing"
        missing[name] = int((~ok).sum())
        lines.append(
            f"    {name:16s} [{ds[name].attrs.get('units', '?')}] {rng}, {missing[name]} missing"
        )
    flags = qc_flags(ds)
    lines.append(
        f"  QC flags: {', '.join(flags) if flags else 'none'}; cropped samples "
        f"{a.get('qc_cropped_samples')}"
    )
    lines.append(_missing_line(a.get("qc_masked_samples"), missing))
    return lines


def _missing_line(masked, missing):
    # The raw count and the variables' counts differ for a reason a user must be told: a
    # telemeter moved into the plow tip's frame (16-tap fractional delay) loses the samples at the
    # record's ends and the taps around each masked one.
    shifted = [f"{n} {missing[n]}" for n in ("bed_ahead", "bed_behind") if missing.get(n)]
    text = f"  missing samples: {masked} at the telemeters' error level in the raw file"
    if shifted:
        text += (
            f"; after the move into the plow tip's frame {', '.join(shifted)} (the record's "
            "ends and the filter's taps around each masked sample)"
        )
    return text


def run(args):
    """Print each run; exit 1 when any cannot be read.

    Returns
    -------
    int
    """
    import sys

    from washfit.core.errors import WashfitError, printable
    from washfit.profiles.inspect import is_scan_file, scan_lines

    if getattr(args, "suggest_layout", False):
        return _suggest(args)
    try:
        runs = runs_to_read(args.runs, args.layout, args.logbook)
    except WashfitError as exc:
        print(printable(f"cannot read the runs:\n{exc}"), file=sys.stderr)
        return 1
    status = 0
    for path, read in runs:
        if args.layout is None and is_scan_file(path) and not args.json:
            try:
                print(printable("\n".join(scan_lines(path))))
            except WashfitError as exc:
                print(
                    printable(f"{path}: cannot be read as a lab profile scan:\n{exc}"),
                    file=sys.stderr,
                )
                status = 1
            continue
        try:
            ds = read()
        except WashfitError as exc:
            print(printable(f"{path}: cannot be read:\n{exc}"), file=sys.stderr)
            status = 1
            continue
        if args.json:
            doc = {
                "path": str(path),
                "attrs": {k: v for k, v in ds.attrs.items()},
                "n_samples": int(ds.sizes["time"]),
                "variables": list(ds.data_vars),
            }
            print(json.dumps(doc, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
        else:
            print(printable("\n".join(summary_lines(ds))))
    return status


def _suggest(args):
    """Print a layout proposal per file; exit 1 when a file cannot be read."""
    import sys

    from washfit.core.errors import WashfitError, printable
    from washfit.io.suggest import suggest_layout

    book = None
    if args.logbook:
        from washfit.io.logbook import load_logbook

        try:
            book = load_logbook(args.logbook, _bare_layout())
        except WashfitError as exc:
            print(printable(f"{args.logbook}: cannot be read:\n{exc}"), file=sys.stderr)
            return 1
    status = 0
    for path in args.runs:
        try:
            print(printable(suggest_layout(path, book)))
        except WashfitError as exc:
            print(printable(f"{path}: cannot be read:\n{exc}"), file=sys.stderr)
            status = 1
    return status


def _bare_layout():
    # A logbook is read before any layout exists: its file column is "file".
    from pathlib import Path

    from washfit.io.layout import Layout

    return Layout(Path("(no layout yet)"), "", "", {}, {}, {})
