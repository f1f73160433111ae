"""``washfit bench NAME``: run one of the benchmarks in :mod:`washfit.bench`.

``washfit bench --quick`` is the short look of the tier bench (``washfit bench tiers --quick``:
a few campaigns, under two minutes, written to ``reports/bench_tiers_quick.*``).
"""

from __future__ import annotations

from washfit.bench import BENCHES
from washfit.cli._plugins import register_modules

_HELP = "measure speed against accuracy (see washfit bench --help)"


def register_stub(subparsers):
    """Add ``bench`` as a name and help line only: its benchmarks import numpy and pandas."""
    subparsers.add_parser("bench", help=_HELP)


def register(subparsers):
    """Add the ``bench`` subcommand and one subcommand per benchmark module."""
    parser = subparsers.add_parser(
        "bench",
        help=_HELP,
        description="Benchmarks on synthetic data with known truth: time, memory, error, "
        "efficiency.",
    )
    # dest differs from `tiers --quick`, so the two flags never shadow each other.
    parser.add_argument(
        "--quick",
        action="store_true",
        dest="bench_quick",
        help="a quick look (< 2 min): washfit bench tiers --quick",
    )
    parser.add_argument(
        "--out",
        dest="bench_out",
        default=None,
        metavar="DIR",
        help="with --quick: folder of the results (default reports/)",
    )
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    register_modules(sub, "washfit.bench", BENCHES)

    def _default(args):
        if args.bench_quick:
            import argparse

            from washfit.bench.tiers import run_quick

            return run_quick(argparse.Namespace(out=args.bench_out))
        parser.print_help()
        return 2

    parser.set_defaults(func=_default)
