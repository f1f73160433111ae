"""A campaign's logbook: one CSV row per run file, the conditions in columns with units.

The headers carry their units as the profile scans' tables do (``velocity [km h-1]``,
``sand [g]``, ``frequency (Hz)``; :func:`washfit.core.units.header_parts`); the file column
(``file`` unless the layout's ``[logbook] file`` says otherwise) names each run's file relative to
the logbook. :func:`campaign_files` lists a logbook's runs and refuses, all at once, every
mismatch between the logbook and the folder: a row without its file, two rows for one file, a
run file of the folder without its row.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

from washfit.core.units import header_parts
from washfit.io._files import read_bytes
from washfit.io.layout import Layout, LayoutError, load_layout
from washfit.io.sources import FORMATS
from washfit.io.units import parse_unit

__all__ = ["Logbook", "campaign_files", "is_logbook", "load_logbook"]


@dataclass
class Logbook:
    """A logbook as read.

    Attributes
    ----------
    path : pathlib.Path
    sha256 : str
    columns : dict
        {column name (header without its unit): header as written}. [-]
    units : dict
        {column name: unit text} of the headers that name a unit. [-]
    rows : list of dict
        ``line`` (1-based, header = 1), ``file`` (pathlib.Path, absolute), ``cells``
        ({column name: text}). [-]
    """

    path: Path
    sha256: str
    columns: dict
    units: dict
    rows: list = field(default_factory=list)

    def row_for(self, path, problems):
        """The row of run file `path`; None (and a problem appended) when it has none.

        Parameters
        ----------
        path : path-like
            The run file. [-]
        problems : list of str
            Problems so far (appended to). [-]

        Returns
        -------
        dict or None
        """
        key = os.path.normcase(os.path.abspath(path))
        hits = [r for r in self.rows if os.path.normcase(str(r["file"])) == key]
        if len(hits) == 1:
            return hits[0]
        if not hits:
            problems.append(f"logbook {self.path.name}: no row for {Path(path).name}")
        else:
            lines = ", ".join(str(r["line"]) for r in hits)
            problems.append(
                f"logbook {self.path.name}: lines {lines} are all rows of {Path(path).name}: "
                "one row per run file"
            )
        return None


def load_logbook(path, layout):
    """Read a logbook with its layout.

    Parameters
    ----------
    path : str or path-like
        The logbook (CSV; comma, semicolon or tab separated). [-]
    layout : Layout or str or path-like
        The layout, for the file column and the columns it takes properties from. [-]

    Returns
    -------
    Logbook

    Raises
    ------
    LayoutError
        Listing every problem: no file column, a column the layout names missing, a header unit
        unknown, an empty file cell.
    RunFormatError
        When the file cannot be read.
    """
    import pandas as pd

    path = Path(path)
    if not isinstance(layout, Layout):
        layout = load_layout(layout)
    data, digest = read_bytes(path, digest=True)
    try:
        frame = pd.read_csv(
            io.BytesIO(data),
            sep=None,
            engine="python",
            dtype=str,
            keep_default_na=False,
            encoding="utf-8-sig",
        )
    except (ValueError, pd.errors.ParserError) as exc:
        raise LayoutError(path, [f"not a readable CSV table: {exc}"]) from None
    problems, columns, units = [], {}, {}
    for header in frame.columns:
        name, unit = header_parts(str(header))
        if unit is not None and parse_unit(unit) is None:
            problems.append(f"logbook {path.name} column {header!r}: unknown unit {unit!r}")
        columns[name] = str(header)
        if unit is not None:
            units[name] = unit
    file_col = layout.logbook_file_column
    if file_col not in columns:
        problems.append(
            f"logbook {path.name}: expected a column {file_col!r} naming each run's file "
            f"({layout.where('logbook', 'file')}), found columns {list(columns)}"
        )
    for column, prop in layout.logbook_columns().items():
        if column not in columns:
            problems.append(
                f"logbook {path.name}: expected a column {column!r} (property {prop}, "
                f"{layout.where('properties', prop)}), found columns {list(columns)}"
            )
    if problems:
        raise LayoutError(path, problems)
    book = Logbook(path=path, sha256=digest, columns=columns, units=units)
    for i, rec in enumerate(frame.to_dict("records")):
        cells = {name: rec[header] for name, header in columns.items()}
        rel = str(cells[file_col]).strip()
        if not rel:
            problems.append(f"logbook {path.name} line {i + 2}: column {file_col!r} is empty")
            continue
        book.rows.append(
            {"line": i + 2, "file": Path(os.path.abspath(path.parent / rel)), "cells": cells}
        )
    if problems:
        raise LayoutError(path, problems)
    return book


def is_logbook(path, layout):
    """Whether `path` is a logbook of `layout` (a CSV whose header has its file column).

    Parameters
    ----------
    path : path-like
        A file. [-]
    layout : Layout
        The layout. [-]

    Returns
    -------
    bool

    Raises
    ------
    None
        An unreadable file is not a logbook.
    """
    path = Path(path)
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            head = fh.readline()
    except OSError:
        return False
    import re

    cells = {header_parts(c.strip().strip('"'))[0] for c in re.split(r"[,;\t]", head)}
    return layout.logbook_file_column in cells


def campaign_files(logbook, layout):
    """The run files of a logbook, in its order, once every file and row agree.

    Parameters
    ----------
    logbook : Logbook or str or path-like
        The logbook (read with `layout` when a path). [-]
    layout : Layout or str or path-like
        The layout. [-]

    Returns
    -------
    (Logbook, list of pathlib.Path)

    Raises
    ------
    LayoutError
        Listing every mismatch: a row whose file does not exist, two rows for one file, a file
        of a format the layout maps (.tdms, .csv, .mat) beside the logbook's files without a row.
    """
    if not isinstance(layout, Layout):
        layout = load_layout(layout)
    if not isinstance(logbook, Logbook):
        logbook = load_logbook(logbook, layout)
    problems, seen, files = [], {}, []
    for row in logbook.rows:
        f = row["file"]
        key = os.path.normcase(str(f))
        rel = row["cells"][layout.logbook_file_column]
        if key in seen:
            problems.append(
                f"logbook {logbook.path.name} line {row['line']}: {rel!r} already has a row "
                f"(line {seen[key]}): one row per run file"
            )
            continue
        seen[key] = row["line"]
        if not f.is_file():
            problems.append(
                f"logbook {logbook.path.name} line {row['line']}: no such file {rel!r} "
                f"(relative to {logbook.path.parent})"
            )
            continue
        files.append(f)
    folders = {logbook.path.parent.resolve()} | {f.parent.resolve() for f in files}
    own = {
        os.path.normcase(str(logbook.path.resolve())),
        os.path.normcase(str(layout.path.resolve())),
    }
    for folder in sorted(folders):
        for p in sorted(folder.iterdir()):
            key = os.path.normcase(str(p.resolve()))
            if (
                p.is_file()
                and not p.name.startswith(".")
                and p.suffix.lower() in FORMATS
                and key not in own
                and os.path.normcase(os.path.abspath(p)) not in seen
                and key not in seen
            ):
                problems.append(
                    f"{p}: a run file without its row in logbook {logbook.path.name}: add a "
                    "row, or move the file out of the campaign folder"
                )
    if problems:
        raise LayoutError(logbook.path, problems)
    return logbook, files
