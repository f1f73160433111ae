"""Exceptions raised by washfit.

Every error that a lab user can cause (a bad file, a missing property, a campaign that cannot
determine a constant) is a :class:`WashfitError`, whose message names the file and the field.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DemodulationError",
    "FitError",
    "RunFormatError",
    "RunSchemaError",
    "SchemaError",
    "WashfitError",
    "printable",
]


def printable(text, newlines=True):
    """`text` with every control character escaped, for printing to a terminal or a log.

    Metadata (a run_id, a file name, a sidecar's strings) may hold terminal escape sequences
    (ESC [2J clears the screen), carriage returns or bidirectional overrides; printed raw they
    rewrite what the user sees. Each such character is written as its Python escape
    (``\\x1b``, ``\\r``, ``\\u202e``); tabs are kept, and newlines unless `newlines` is False.

    Parameters
    ----------
    text : object
        Converted with ``str``. [-]
    newlines : bool
        Keep newlines (a multi-line message); False escapes them too. [-]

    Returns
    -------
    str
    """
    text = str(text)
    if text.isprintable():
        return text
    keep = "\t\n" if newlines else "\t"
    return "".join(
        c if c.isprintable() or c in keep else c.encode("unicode_escape").decode("ascii")
        for c in text
    )


class WashfitError(Exception):
    """Base class of every error washfit raises on purpose."""


class RunFormatError(WashfitError, ValueError):
    """A raw or canonical run file cannot be read.

    Parameters
    ----------
    path : str or path-like
        The file at fault.
    message : str
        What is wrong, in words a lab user understands.
    field : str, optional
        The property or channel at fault, when there is one.
    """

    def __init__(self, path, message, field=None):
        self.path = str(path)
        self.field = field
        self.message = message
        where = f"{self.path}" + (f" [{field}]" if field else "")
        super().__init__(f"{where}: {message}")

    def __reduce__(self):
        # Picklable, so that process pools and dask workers can return it.
        return (type(self), (self.path, self.message, self.field))


class SchemaError(WashfitError, ValueError):
    """A dataset or a set of run properties does not follow the schema.

    Parameters
    ----------
    problems : list of str
        Every problem found, each naming the variable or property, what was expected and what was
        found.
    source : str, optional
        The file or run the problems belong to.
    """

    def __init__(self, problems, source=None):
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{head}{len(self.problems)} schema problem(s):\n{lines}")

    def __reduce__(self):
        return (type(self), (self.problems, self.source))


class DemodulationError(WashfitError, ValueError):
    """A record cannot be demodulated (fewer than one period, no signal, bad frequency)."""


class FitError(WashfitError, ValueError):
    """A fit cannot be made from the data given (too few points, unidentifiable parameters)."""


class ConfigError(WashfitError, ValueError):
    """A configuration file (simulator campaign, analysis settings) is invalid."""


class StabilityError(WashfitError, ValueError):
    """Stability analysis inputs are invalid (a constant missing, negative or non-finite)."""


class RunSchemaError(SchemaError, RunFormatError):
    """A run file breaks the data schema: properties, channel headers or channel contents.

    Both a :class:`SchemaError` (it lists every problem at once) and a :class:`RunFormatError`
    (it names the file), so either ``except`` catches it.

    Parameters
    ----------
    path : str or path-like
        The file at fault.
    problems : list of str
        Every problem found, each naming the property or channel, what was expected and what was
        found.
    """

    def __init__(self, path, problems):
        self.path = str(path)
        self.problems = list(problems)
        self.source = self.path
        self.field = None
        lines = "\n".join(f"  - {p}" for p in self.problems)
        # Both parents' __init__ take other signatures: set the message directly.
        ValueError.__init__(self, f"{self.path}: {len(self.problems)} problem(s):\n{lines}")

    def __reduce__(self):
        # Picklable (process pools, dask) although args holds only the message.
        return (type(self), (self.path, self.problems))
