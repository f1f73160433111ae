"""``washfit bench NAME``: run one of the benchmarks in :mod:`washfit.bench`."""

from __future__ import annotations

import importlib

from washfit.bench import BENCHES


def register(subparsers):
    parser = subparsers.add_parser(
        "bench", help="measure speed against accuracy (see washfit bench --help)",
        description="Benchmarks on synthetic data with known truth: time, memory, error, efficiency.",
    )
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    for name in BENCHES:
        try:
            module = importlib.import_module(f"washfit.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"washfit.bench.{name}":
                continue
            raise
        module.register(sub)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
