"""``washfit profiles``: lab profile scans (one closed lap per file) to ripple wavelength, growth.

Exit status: 0 when no scan failed, 1 when some did (each failed scan's reason is in scans.csv and
on the terminal) or the outputs could not be written, 2 for a usage error (bad option, no such
input, an invalid --lap-pattern, no scan found).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from washfit.core.errors import RunFormatError, printable

log = logging.getLogger("washfit.profiles")


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _unit(text):
    from washfit.profiles.units import LENGTH_UNITS, length_factor

    if length_factor(text) is None:
        raise argparse.ArgumentTypeError(
            f"unknown length unit {text!r} (one of {', '.join(LENGTH_UNITS)})"
        )
    return text


def register(subparsers):
    """Add the ``profiles`` subcommand."""
    parser = subparsers.add_parser(
        "profiles",
        help="lab profile scans: dominant wavelength per scan, growth rate per series",
        description=(
            "Read laser profile scans of the bed (one closed lap per file: position, height) from "
            "a manifest CSV (columns file, lap, optionally series, velocity [m s-1], plow_mass "
            "[kg], position_unit, height_unit, others), a folder (lap from the file name, series "
            "from the folder) or files, and write scans.csv, series.csv, profiles.json and "
            "report.html/.pdf."
        ),
    )
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        type=Path,
        help="a manifest CSV, a folder of scans, or scan files",
    )
    parser.add_argument("--out", required=True, metavar="OUT", type=Path, help="output folder")
    parser.add_argument(
        "--position-unit",
        type=_unit,
        metavar="U",
        help="unit of the position column (m, mm, ...): overrides manifest and header",
    )
    parser.add_argument(
        "--height-unit",
        type=_unit,
        metavar="U",
        help="unit of the height column (mm, um, ...): overrides manifest and header",
    )
    parser.add_argument(
        "--track-length",
        type=_positive,
        metavar="L",
        help="nominal track length [m] (default: each scan's span plus one spacing)",
    )
    parser.add_argument(
        "--band",
        type=_positive,
        nargs=2,
        metavar=("KMIN", "KMAX"),
        help="ripple band of wavenumbers [m-1] (default 10 125)",
    )
    parser.add_argument(
        "--lap-pattern",
        metavar="REGEX",
        help="regular expression for the lap in a file name without extension "
        "(group 'lap'); default: the name ends with its only number",
    )
    parser.add_argument(
        "--no-report", dest="report", action="store_false", help="skip report.html / report.pdf"
    )
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--quiet", "-q", action="store_true", help="only warnings and errors")
    noise.add_argument("--verbose", "-v", action="store_true", help="debug logging")
    parser.set_defaults(func=run)


def _usage(message):
    print(f"washfit profiles: error: {printable(message)}", file=sys.stderr)
    return 2


def run(args):
    """Run ``washfit profiles``; return the exit status."""
    from washfit.campaign.profiles import run_profiles
    from washfit.profiles.analysis import DEFAULT_BAND, Settings

    band = tuple(args.band) if args.band else DEFAULT_BAND
    if band[0] >= band[1]:
        return _usage(f"--band: KMIN must be below KMAX, got {band[0]:g} {band[1]:g}")
    out = args.out.expanduser().resolve()
    for p in args.inputs:
        if not p.exists():
            return _usage(f"{p}: no such file or folder")
        folder = p.resolve() if p.is_dir() else p.resolve().parent
        if out == folder or out.is_relative_to(folder):
            return _usage(
                f"{args.out}: the output folder lies inside the input folder {folder}; washfit "
                "never writes next to raw scans: choose --out elsewhere"
            )
    settings = Settings(
        band=band,
        position_unit=args.position_unit,
        height_unit=args.height_unit,
        track_length=args.track_length,
    )
    try:
        result = run_profiles(
            args.inputs,
            args.out,
            settings,
            lap_pattern=args.lap_pattern,
            report=args.report,
            dry_check=True,
        )
    except RunFormatError as exc:
        return _usage(str(exc))
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(
            f"washfit profiles: error: {where}{exc.strerror or exc}; no scan file was changed",
            file=sys.stderr,
        )
        return 1
    _print(result)
    return 1 if result.n_failed else 0


def _print(result):
    s = result.summary
    for f in s.files:
        if f["status"] == "failed":
            log.warning("failed: %s: %s", f["file"], f["reason"])
        elif f["status"] == "warn":
            log.info("warn: %s: %s", f["file"], f["reason"])
    for f in s.ignored:
        log.info("ignored: %s: %s", f["file"], f["reason"])
    for note in s.notes:
        log.info("%s", note)
    c = s.counts
    log.info(
        "%d scans: %d ok, %d warn, %d failed; %d series with a growth rate -> %s",
        sum(c.values()),
        c["ok"],
        c["warn"],
        c["failed"],
        len(result.series),
        s.out_dir,
    )
