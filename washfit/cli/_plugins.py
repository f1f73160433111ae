"""Register the subcommands of a package of plugin modules (``washfit``'s, ``washfit bench``'s)."""

from __future__ import annotations

import importlib

__all__ = ["register_modules"]


def register_modules(subparsers, package, names, command=None):
    """Call ``register(subparsers)`` of each module ``package.name`` that exists.

    A module that also defines ``register_stub(subparsers)`` (a command whose own parser imports
    heavy modules, such as ``bench``) registers only that stub, a name and a help line, unless its
    command is the one about to run: ``washfit --help`` then imports none of them.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        Where the modules add their parsers.
    package : str
        Dotted package name, e.g. ``"washfit.cli"``.
    names : iterable of str
        Module names in the package, in the order their commands are listed.
    command : str, optional
        The command about to run (the first word after ``washfit``), if any. [-]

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
        stub = getattr(module, "register_stub", None)
        if stub is not None and name.removesuffix("_cmd") != command:
            stub(subparsers)
        else:
            module.register(subparsers)
