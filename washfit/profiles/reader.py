"""Read one lab profile scan: a text table of position and height along one closed lap.

The family of files this reads (issue 13): two columns; tab-, semicolon-, comma- or
whitespace-separated; a header that may carry units (``position [m]``, ``X(mm)``), carry none
(``x<TAB>z centred``) or be absent; a decimal point or a decimal comma; ``#`` or ``%`` comment
lines; NaN (or an empty cell) where the scanner had no return. Spreadsheets (``.xlsx``, ``.xls``,
``.ods``) are refused with the fix (export the sheet as CSV or TXT): washfit has no spreadsheet
dependency. The file is opened read-only and never written.

:func:`read_table` returns the numbers as written (file units) and what the header says about
the units; :mod:`washfit.profiles.geometry` turns them into metres and checks them.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washfit.core.errors import RunFormatError
from washfit.profiles.units import header_unit, length_factor

__all__ = ["SPREADSHEET_SUFFIXES", "TABLE_SUFFIXES", "RawTable", "read_table"]

#: Suffixes of the text tables washfit reads as scans.
TABLE_SUFFIXES = (".txt", ".csv", ".tsv", ".dat", ".asc", ".prn")
#: Spreadsheet suffixes: refused (export as CSV/TXT), or ignored as twins of a text scan.
SPREADSHEET_SUFFIXES = (".xlsx", ".xlsm", ".xls", ".ods")
# Missing-value spellings: pandas' defaults (the fast path parses with them).
_NA = ["nan", "NaN", "NAN", "-nan", "-NaN", "NA", "n/a", "N/A", "null", "NULL", ""]
_COMMENT = ("#", "%", "//")
_DELIMS = {"tab": "\t", "semicolon": ";", "comma": ",", "whitespace": None}
_NUMBER = re.compile(
    r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.IGNORECASE
)


@dataclass(frozen=True)
class RawTable:
    """One scan table as written in the file.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    position, height : numpy.ndarray
        The first two columns, in the file's units (height NaN where missing). [file unit]
    header : tuple of str or None
        The column names, when the file has a header line.
    position_header_unit, height_header_unit : float or None
        Metres per unit named in the header, when it names one. [m]
    delimiter : str
        "tab", "semicolon", "comma" or "whitespace".
    decimal : str
        "." or ",".
    n_columns : int
        Columns per data line (only the first two are read). [1]
    first_data_line : int
        Line number (1-based) of the first data row. [1]
    """

    path: Path
    position: np.ndarray
    height: np.ndarray
    header: tuple | None
    position_header_unit: float | None
    height_header_unit: float | None
    delimiter: str
    decimal: str
    n_columns: int
    first_data_line: int


def _decode(path, data):
    if b"\x00" in data[:4096]:
        raise RunFormatError(path, "not a text table (binary bytes): give the scan as CSV or TXT")
    for enc in ("utf-8-sig", "cp1252"):
        try:
            return data.decode(enc)
        except UnicodeDecodeError:
            continue
    raise RunFormatError(path, "not a text table (undecodable bytes)")  # pragma: no cover


def _is_number(cell):
    return bool(_NUMBER.match(cell.strip())) or cell.strip() in _NA


def _split(line, delim):
    return line.split(_DELIMS[delim]) if _DELIMS[delim] else line.split()


def _detect(line):
    """Delimiter and decimal mark of a data line, or None when it is not one."""
    s = line.strip()
    for delim in ("tab", "semicolon"):
        if _DELIMS[delim] in s:
            cells = [c.strip() for c in s.split(_DELIMS[delim])]
            if len(cells) >= 2 and _is_number(cells[0]) and cells[0] not in _NA:
                return delim, ("," if any("," in c for c in cells) else ".")
            return None
    ws = s.split()
    if (
        len(ws) >= 2
        and all(_is_number(c) and not c.endswith(",") for c in ws[:2])
        and ws[0] not in _NA
    ):
        # "0,25 1,5": whitespace-separated with decimal commas.
        return "whitespace", ("," if any("," in c for c in ws) else ".")
    cells = [c.strip() for c in s.split(",")]
    if len(cells) >= 2 and all(_is_number(c) for c in cells[:2]) and cells[0] not in _NA:
        return "comma", "."
    return None


def _header_cells(line, delim, n):
    if delim == "whitespace":
        # "position [m]  height [mm]": re-attach bracketed units to the name before them.
        toks = []
        for t in line.split():
            if toks and re.fullmatch(r"[\[(].*[\])]", t):
                toks[-1] += " " + t
            else:
                toks.append(t)
        cells = toks
    else:
        cells = [c.strip() for c in line.split(_DELIMS[delim])]
    return tuple(cells[: max(n, 2)])


def _unit_row(cells):
    # A line of bare units under the names ("m  mm", "[m];[µm]").
    bare = [c.strip().strip("[]()") for c in cells[:2]]
    return len(bare) == 2 and all(length_factor(b) is not None for b in bare)


def _locate(path, lines):
    """Index of the first data line, its delimiter and decimal mark, and the header cells."""
    pre = []
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith(_COMMENT):
            continue
        found = _detect(s)
        if found:
            delim, dec = found
            n = len(_split(s, delim))
            header = None
            if pre:
                header = _header_cells(pre[0], delim, n)
                if len(pre) > 1 and _unit_row(_header_cells(pre[-1], delim, n)):
                    units = _header_cells(pre[-1], delim, n)
                    header = tuple(
                        f"{a} [{b.strip().strip('[]()')}]" for a, b in zip(header, units)
                    )
            return i, delim, dec, n, header
        pre.append(s)
        if len(pre) > 20:
            break
    raise RunFormatError(path, "no data rows: expected two numeric columns (position, height)")


def _data_lines(lines, start):
    return [ln for ln in lines[start:] if ln.strip() and not ln.lstrip().startswith(_COMMENT)]


def _line_number(lines, start, k):
    # File line number (1-based) of data row k (0-based).
    seen = -1
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if s and not s.startswith(_COMMENT):
            seen += 1
            if seen == k:
                return i + 1
    return len(lines)


def _fields_agree(body, delim, n):
    """Fast check that every line has `n` fields (False: look line by line)."""
    sep = _DELIMS[delim]
    nlines = body.count("\n") + (0 if body.endswith("\n") else 1)
    if sep is not None:
        return body.count(sep) == (n - 1) * nlines
    return len(body.split()) == n * nlines


def _check_fields(path, lines, start, delim, n):
    """Refuse a ragged line (other than `n` fields), naming it."""
    data = _data_lines(lines, start)
    sep = _DELIMS[delim]
    counts = [ln.count(sep) + 1 if sep else len(ln.split()) for ln in data]
    bad = next((k for k, c in enumerate(counts) if c != n), None)
    if bad is None:
        return
    lineno = _line_number(lines, start, bad)
    raise RunFormatError(
        path,
        f"line {lineno}: {counts[bad]} field(s) where the table has {n} "
        f"({delim}-separated): {data[bad].strip()[:60]!r}",
    )


def _bad_cell(path, lines, start, delim, dec):
    for k, ln in enumerate(_data_lines(lines, start)):
        for c in _split(ln, delim)[:2]:
            c = c.strip()
            if c in _NA:
                continue
            try:
                float(c.replace(",", ".") if dec == "," else c)
            except ValueError:
                lineno = _line_number(lines, start, k)
                return RunFormatError(
                    path, f"line {lineno}: not a number: {c!r} in {ln.strip()[:60]!r}"
                )
    return RunFormatError(path, "a value is not a number")  # pragma: no cover


def _read_text(path):
    try:
        with open(path, "rb") as fh:
            text = _decode(path, fh.read())
    except FileNotFoundError:
        raise RunFormatError(path, "no such profile scan file") from None
    except IsADirectoryError:
        raise RunFormatError(path, "a folder, not a scan file") from None
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text


def _body(text, start):
    # The text from line `start` on, without splitting the whole file.
    off = 0
    for _ in range(start):
        off = text.index("\n", off) + 1
    return text[off:]


_COMMENT_LINE = re.compile(r"^[ \t]*(#|%|//)", re.MULTILINE)


def _parse(path, text, start, delim, dec, n):
    """The first two columns of the data lines, through pandas' C parser."""
    import pandas as pd

    body = _body(text, start)
    lines = None
    if ("#" in body or "%" in body or "//" in body) and _COMMENT_LINE.search(body):
        lines = text.split("\n")
        body = "\n".join(_data_lines(lines, start))
    if not _fields_agree(body, delim, n):
        lines = lines or text.split("\n")
        _check_fields(path, lines, start, delim, n)
    sep = _DELIMS[delim] if delim != "whitespace" else r"\s+"
    try:
        frame = pd.read_csv(
            io.StringIO(body), sep=sep, header=None, decimal=dec, dtype=float, engine="c"
        )
    except (ValueError, pd.errors.ParserError):
        lines = lines or text.split("\n")
        _check_fields(path, lines, start, delim, n)
        raise _bad_cell(path, lines, start, delim, dec) from None
    a = frame.to_numpy(dtype=float)[:, :2]
    bad = np.flatnonzero(~np.isfinite(a[:, 0]))
    if bad.size:
        lineno = _line_number(lines or text.split("\n"), start, int(bad[0]))
        raise RunFormatError(
            path,
            f"line {lineno}: the position is missing or not finite ({bad.size} row(s) like it)",
            "position",
        )
    return a


def read_table(path):
    """Read a scan table's first two columns as written, and the units its header names.

    Parameters
    ----------
    path : str or path-like
        A text table (opened read-only).

    Returns
    -------
    RawTable

    Raises
    ------
    RunFormatError
        When the file is missing, a spreadsheet, binary, has no two numeric columns, has a ragged
        line or a cell that is not a number (the line is named), or a missing position.
    """
    path = Path(path)
    if path.suffix.lower() in SPREADSHEET_SUFFIXES:
        raise RunFormatError(
            path,
            f"a spreadsheet ({path.suffix}) is not read: export the sheet as CSV "
            "or TXT (two columns: position, height) and give that file instead",
        )
    text = _read_text(path)
    # The header and the first data line lie in the first lines: split only those.
    head = text.split("\n") if len(text) <= 8192 else text[:8192].split("\n")[:-1]
    start, delim, dec, n, header = _locate(path, head)
    a = _parse(path, text, start, delim, dec, n)
    pu = header_unit(header[0]) if header else None
    hu = header_unit(header[1]) if header and len(header) > 1 else None
    return RawTable(
        path=path,
        position=a[:, 0],
        height=a[:, 1],
        header=header,
        position_header_unit=pu,
        height_header_unit=hu,
        delimiter=delim,
        decimal=dec,
        n_columns=n,
        first_data_line=start + 1,
    )
