"""Register the subcommands of a package of plugin modules (``washfit`` commands, ``washfit bench``)."""

from __future__ import annotations

import importlib

__all__ = ["register_modules"]


def register_modules(subparsers, package, names):
    """Call ``register(subparsers)`` of each module ``package.name`` that exists.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        Where the modules add their parsers.
    package : str
        Dotted package name, e.g. ``"washfit.cli"``.
    names : iterable of str
        Module names in the package, in the order their commands are listed.

    Raises
    ------
    ModuleNotFoundError
        When a module exists but something it imports does not (only a missing module itself is
        skipped: a broken install must not hide its command silently).
    """
    for name in names:
        try:
            module = importlib.import_module(f"{package}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{package}.{name}":
                continue
            raise
        module.register(subparsers)
