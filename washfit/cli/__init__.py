"""The ``washfit`` command line: one module per subcommand in this package.

Each subcommand module defines ``register(subparsers)``, which adds its parser and sets
``func`` (a callable taking the parsed arguments and returning an exit code).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from washfit import __version__
from washfit.cli._plugins import register_modules
from washfit.core.errors import WashfitError, printable

__all__ = ["main"]

# Pipeline order; a module that does not exist yet is skipped.
_COMMANDS = [
    "inspect_cmd",
    "convert_cmd",
    "validate_cmd",
    "simulate_cmd",
    "analyze_cmd",
    "profiles_cmd",
    "stability_cmd",
    "design_cmd",
    "report_cmd",
    "compare_cmd",
    "bench_cmd",
]


def build_parser(command=None):
    """Build the argument parser with every available subcommand.

    Parameters
    ----------
    command : str, optional
        The command about to run; a command with a heavy parser (``bench``) is registered in full
        only when it is this one, as a name and help line otherwise. [-]

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(
        prog="washfit",
        description="Analyse washboard-road plow experiments: raw rig runs in, the paper's physics "
        "out.",
    )
    parser.add_argument("--version", action="version", version=f"washfit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    register_modules(sub, "washfit.cli", _COMMANDS, command=command)
    return parser


def main(argv=None):
    """Entry point of the ``washfit`` console script.

    Returns
    -------
    int
        0 on success, 1 when the work found problems (failed runs, invalid files), 2 on a usage
        error.
    """
    native_threads_default()  # before any subcommand's parser imports numpy (bench's do)
    argv = sys.argv[1:] if argv is None else list(argv)
    # The top-level parser has no option taking a value: the first word is the command.
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    # Libraries (fontTools, distributed) log at INFO by the hundred: only washfit's own logger
    # follows --quiet/--verbose, every other one stays at WARNING.
    handler = logging.StreamHandler()
    handler.setFormatter(PrintableFormatter("%(levelname)s: %(message)s"))
    logging.basicConfig(level=logging.WARNING, handlers=[handler])
    logging.getLogger("washfit").setLevel(
        logging.WARNING
        if getattr(args, "quiet", False)
        else (logging.DEBUG if getattr(args, "verbose", False) else logging.INFO)
    )
    try:
        return int(args.func(args) or 0)
    except WashfitError as exc:
        print(f"washfit {args.command}: error: {printable(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


class PrintableFormatter(logging.Formatter):
    """Log records with control characters escaped, each continuation line indented.

    A run_id or file name holding terminal escape sequences reaches the terminal as text
    (``\\x1b[2J``), never as a command; a newline inside a message cannot start what looks
    like a record of its own (its next line starts with two spaces).
    """

    def format(self, record):
        return "\n  ".join(printable(super().format(record)).split("\n"))


def native_threads_default(environ=None):
    """One thread per native pool (OpenBLAS, OpenMP, MKL) unless the user set its variable.

    washfit's work is many small products per run, parallel across runs (``--executor
    processes`` / ``dask`` workers already run one thread each). With OpenBLAS's default pool a
    serial run's threads contend for the cores on a loaded machine, for the same outputs. Set
    before numpy is imported, which the command line defers to the subcommand.

    Parameters
    ----------
    environ : MutableMapping, optional
        Environment to set (default ``os.environ``). [-]
    """
    from washfit.campaign.executors import THREAD_ENV

    environ = os.environ if environ is None else environ
    for name in THREAD_ENV:
        environ.setdefault(name, "1")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
