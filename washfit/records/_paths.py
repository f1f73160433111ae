"""Where the data schema's files are: one locator for the schema, the records and the dictionary."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]  # washfit/

#: The folders searched, in order: the source tree keeps the schema at the repository root
#: (data_schema/); a wheel installs the same folder as the package data ``washfit.data_schema``
#: (see pyproject.toml).
SCHEMA_DIRS = (_PACKAGE.parent / "data_schema", _PACKAGE / "data_schema")


def schema_dir():
    """The folder that holds the data schema's files.

    Returns
    -------
    pathlib.Path
        The source tree's ``data_schema/`` when it exists, else the installed package data.
    """
    source, installed = SCHEMA_DIRS
    return source if source.is_dir() or not installed.is_dir() else installed


def schema_file(name):
    """The path of one file of the data schema.

    Parameters
    ----------
    name : str
        File name inside ``data_schema/``, e.g. ``"columns.json"``. [-]

    Returns
    -------
    pathlib.Path
        The source tree's copy when there is one, else the installed package's.

    Raises
    ------
    FileNotFoundError
        When the file is in neither the source tree nor the installed package.
    """
    for folder in SCHEMA_DIRS:
        if (folder / name).is_file():
            return folder / name
    raise FileNotFoundError(f"{name}: not found in data_schema/ nor in washfit/data_schema")
