"""The ``washfit`` command line: one module per subcommand in this package.

Each subcommand module defines ``register(subparsers)``, which adds its parser and sets
``func`` (a callable taking the parsed arguments and returning an exit code).
"""

from __future__ import annotations

import argparse
import logging
import sys

from washfit import __version__
from washfit.cli._plugins import register_modules
from washfit.errors import WashfitError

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
        description="Analyse washboard-road plow experiments: raw rig runs in, the paper's physics out.",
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
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    logging.getLogger("washfit").setLevel(
        logging.WARNING if getattr(args, "quiet", False) else
        (logging.DEBUG if getattr(args, "verbose", False) else logging.INFO)
    )
    try:
        return int(args.func(args) or 0)
    except WashfitError as exc:
        print(f"washfit {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
