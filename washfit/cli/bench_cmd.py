"""``washfit bench NAME``: run one of the benchmarks in :mod:`washfit.bench`."""

from __future__ import annotations

from washfit.bench import BENCHES
from washfit.cli._plugins import register_modules


def register(subparsers):
    parser = subparsers.add_parser(
        "bench", help="measure speed against accuracy (see washfit bench --help)",
        description="Benchmarks on synthetic data with known truth: time, memory, error, efficiency.",
    )
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    register_modules(sub, "washfit.bench", BENCHES)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
