"""``washfit convert RUN [RUN ...] --out DIR``: raw runs to canonical netCDF, written atomically."""

from __future__ import annotations

__all__ = ["register", "run"]


def register(subparsers):
    """Add the ``convert`` subcommand."""
    parser = subparsers.add_parser(
        "convert",
        help="convert runs to canonical netCDF",
        description="Read runs (TDMS, CSV + JSON, .mat; a lab's own files with --layout) and "
        "write each as DIR/<name>.nc, the canonical run dataset (SI units, QC "
        "flags, provenance). One bad run does not stop the others.",
    )
    parser.add_argument("runs", nargs="+", metavar="RUN", help="run files")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--quiet", action="store_true", help="only print errors")
    from washfit.cli._layout import add_layout_option

    add_layout_option(parser)
    parser.set_defaults(func=run)


def run(args):
    """Convert every run; exit 1 when any failed.

    Returns
    -------
    int
    """
    import sys
    from pathlib import Path

    from washfit.cli._layout import runs_to_read
    from washfit.core.errors import WashfitError, printable
    from washfit.io import write_run

    try:
        runs = runs_to_read(args.runs, args.layout, args.logbook)
    except WashfitError as exc:
        print(printable(f"not converted:\n{exc}"), file=sys.stderr)
        return 1
    out = Path(args.out)
    status = 0
    seen = {}
    for path, read in runs:
        target = out / f"{path.stem}.nc"
        if target in seen:
            print(
                f"{path}: skipped, {target} would overwrite the conversion of {seen[target]}",
                file=sys.stderr,
            )
            status = 1
            continue
        try:
            ds = read()
            if path.resolve() == target.resolve():
                raise WashfitError(
                    f"{path}: refusing to overwrite the input with its own conversion"
                )
            write_run(ds, target)
        except WashfitError as exc:
            print(printable(f"{path}: not converted:\n{exc}"), file=sys.stderr)
            status = 1
            continue
        seen[target] = path
        if not args.quiet:
            print(f"{path} -> {target}")
    return status
