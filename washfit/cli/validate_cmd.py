"""``washfit validate PATH...``: schema check of runs; every problem listed, exit 1 if any."""

from __future__ import annotations

__all__ = ["register", "run"]


def register(subparsers):
    """Add the ``validate`` subcommand."""
    parser = subparsers.add_parser(
        "validate",
        help="check runs against the data schema",
        description="Read each run (TDMS, CSV + JSON, .mat, netCDF; a folder means every run in "
        "it; a logbook with --layout its runs) and check it against "
        "data_schema/. Lists every problem, not only the first.",
    )
    parser.add_argument("paths", nargs="+", metavar="PATH", help="run files or campaign folders")
    parser.add_argument("--quiet", action="store_true", help="only print problems")
    from washfit.cli._layout import add_layout_option

    add_layout_option(parser)
    parser.set_defaults(func=run)


def _validate_scan(path):
    # A lab profile scan: readable, units and geometry plausible (see washfit.profiles).
    from washfit.core.errors import RunFormatError
    from washfit.profiles.analysis import analyze_scan
    from washfit.profiles.naming import discover

    disc = discover([path])
    if not disc.entries:
        raise RunFormatError(
            path, f"not read as a scan: {disc.ignored[0][1] if disc.ignored else 'no lap'}"
        )
    row = analyze_scan(disc.entries[0]).row
    if row["status"] == "failed":
        raise RunFormatError(path, f"lab profile scan: {row['reason']}")


def run(args):
    """Validate; exit 0 when every run is valid, 1 otherwise.

    Returns
    -------
    int
    """
    from pathlib import Path

    from washfit.cli._layout import runs_to_read
    from washfit.core.errors import WashfitError, printable
    from washfit.io import list_runs, read_run

    layout = getattr(args, "layout", None)
    readers = {}
    if layout is not None:
        try:
            runs = runs_to_read(args.paths, layout, args.logbook)
        except WashfitError as exc:
            print(printable(f"INVALID:\n{exc}"))
            return 1
        readers = dict(runs)
        files = [p for p, _ in runs]
    else:
        files = []
        for p in args.paths:
            p = Path(p)
            files.extend(list_runs(p) if p.is_dir() else [p])
    bad = 0
    if not files:
        print("no run files found in " + ", ".join(map(str, args.paths)))
    from washfit.profiles.inspect import is_scan_file

    for path in files:
        try:
            if path in readers:
                readers[path]()
            elif is_scan_file(path):
                _validate_scan(path)
            else:
                read_run(path)
        except WashfitError as exc:
            bad += 1
            problems = getattr(exc, "problems", None)
            if problems:
                print(printable(f"{path}: INVALID, {len(problems)} problem(s):"))
                for line in problems:
                    print(printable(f"  - {line}"))
            else:
                print(printable(f"{path}: INVALID:\n  - {exc}"))
            continue
        if not args.quiet:
            print(printable(f"{path}: ok"))
    if len(files) > 1 and not args.quiet:
        print(f"{len(files) - bad} of {len(files)} run(s) valid")
    return 1 if bad or not files else 0
