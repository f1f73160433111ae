"""Which files are scans, of which series, after which lap: a manifest, or the file names.

A manifest is a CSV file whose header has the columns ``file`` (relative to the manifest) and
``lap``, and optionally ``series``, ``velocity [m s-1]``, ``plow_mass [kg]``, ``position_unit``,
``height_unit``, ``track_length [m]`` and any others (carried through to the outputs). A folder
holding a manifest is read through it.

Without a manifest the lap comes from the file name and the series from the folder (the folder's
path below the input folder; the folder's name for files directly in it). The default rule
(:data:`DEFAULT_LAP_PATTERN`): the name without its extension ends with the lap number, and holds
no other number (``Vuelta80.txt``, ``scan_lap05.csv``). ``--lap-pattern REGEX`` replaces it: a
regular expression searched in the name without extension, whose group ``lap`` (or only group) is
the lap number.

Nothing is renumbered or guessed. Refused (the file fails, the reason names the fix): a name with
two candidate numbers (``Vuelta80_2.txt``), a name with no number, two files for one lap of one
series, a spreadsheet that has no text twin. Ignored and listed: files the pattern does not
match (derived files such as ``Vuelta80_filtered.txt``), spreadsheet twins of a text scan
(``Vuelta80.xlsx`` beside ``Vuelta80.txt``), files that are not tables.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from washfit.core.errors import RunFormatError
from washfit.io._files import is_manifest
from washfit.profiles.reader import SPREADSHEET_SUFFIXES, TABLE_SUFFIXES

__all__ = [
    "DEFAULT_LAP_PATTERN",
    "MANIFEST_COLUMNS",
    "Discovery",
    "ScanEntry",
    "discover",
    "is_manifest",
]

#: The default rule, as a regular expression on the name without extension.
DEFAULT_LAP_PATTERN = r"^(?P<prefix>\D*?)(?P<lap>\d+)$"
#: Manifest columns washfit reads (canonical name: accepted spellings).
MANIFEST_COLUMNS = {
    "file": ("file",),
    "lap": ("lap",),
    "series": ("series",),
    "velocity": ("velocity [m s-1]", "velocity", "velocity [m/s]"),
    "plow_mass": ("plow_mass [kg]", "plow_mass"),
    "position_unit": ("position_unit",),
    "height_unit": ("height_unit",),
    "track_length": ("track_length [m]", "track_length"),
}
_FIX_LAP = (
    "rename it to end with its lap number, give --lap-pattern, or list it in a manifest "
    "(columns file, lap)"
)


@dataclass
class ScanEntry:
    """One file to read as the scan after one lap.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    file : str
        Its name as reported (relative to the input folder or manifest).
    series : str
        The experiment it belongs to.
    lap : int or None
        The lap after which it was scanned (None when refused before that was known).
    meta : dict
        Manifest values (velocity [m s-1], plow_mass [kg], units, track_length [m], others).
    refused : str
        Why the file is refused ("" when it is read).
    """

    path: Path
    file: str
    series: str
    lap: int | None
    meta: dict = field(default_factory=dict)
    refused: str = ""


@dataclass
class Discovery:
    """What the inputs hold: scans to read (including refused ones) and files ignored.

    Attributes
    ----------
    entries : list of ScanEntry
    ignored : list of (str, str)
        File and why it is ignored.
    manifests : list of str
    """

    entries: list = field(default_factory=list)
    ignored: list = field(default_factory=list)
    manifests: list = field(default_factory=list)


def _lap_int(value):
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(f) or f != int(f) or f < 0:
        return None
    return int(f)


def _canonical(columns):
    out = {}
    low = {str(c).strip().lower(): c for c in columns}
    for name, spellings in MANIFEST_COLUMNS.items():
        for s in spellings:
            if s.lower() in low:
                out[name] = low[s.lower()]
                break
    return out


def _read_manifest(path, disc):
    import pandas as pd

    path = Path(path)
    try:
        frame = pd.read_csv(
            path, sep=None, engine="python", dtype=str, keep_default_na=False, encoding="utf-8-sig"
        )
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise RunFormatError(path, f"cannot read the scan manifest: {exc}") from None
    cols = _canonical(frame.columns)
    if "file" not in cols or "lap" not in cols:
        raise RunFormatError(path, "a scan manifest needs the columns 'file' and 'lap'", "columns")
    known = set(cols.values())
    disc.manifests.append(str(path))
    for i, row in frame.iterrows():
        rel = str(row[cols["file"]]).strip()
        f = path.parent / rel
        lap = _lap_int(row[cols["lap"]])
        meta = {name: row[c] for name, c in cols.items() if name not in ("file", "lap", "series")}
        meta.update({str(c).strip(): row[c] for c in frame.columns if c not in known})
        series = str(row[cols["series"]]).strip() if "series" in cols else ""
        if not series:
            series = (
                f.parent.relative_to(path.parent).as_posix()
                if f.parent != path.parent
                else path.parent.name
            )
        entry = ScanEntry(f, rel, series, lap, meta)
        if lap is None:
            entry.refused = (
                f"manifest {path.name} line {i + 2}: lap {row[cols['lap']]!r} is not a "
                "whole number >= 0"
            )
        elif not f.is_file():
            entry.refused = f"manifest {path.name} line {i + 2}: no such file {rel!r}"
        disc.entries.append(entry)


def _name_lap(stem, pattern):
    """(lap, reason): the lap number in a name, or why there is none (None, "" = no match)."""
    if pattern is None:
        nums = re.findall(r"\d+", stem)
        if not nums:
            return None, f"no lap number in the name: {_FIX_LAP}"
        mt = re.match(DEFAULT_LAP_PATTERN, stem)
        if mt is None and not stem[-1].isdigit():
            return None, ""
        if len(nums) > 1:
            return None, (f"two candidate lap numbers in the name ({', '.join(nums)}): {_FIX_LAP}")
        return int(mt.group("lap")), None
    mt = re.search(pattern, stem)
    if mt is None:
        return None, ""
    grp = (
        mt.group("lap")
        if "lap" in mt.re.groupindex
        else (mt.group(1) if mt.re.groups else mt.group(0))
    )
    lap = _lap_int(grp)
    if lap is None:
        return None, f"--lap-pattern matched {grp!r}, not a whole number: fix the pattern"
    return lap, None


def _folder_files(folder, disc, pattern, root):
    files = sorted(p for p in folder.rglob("*") if p.is_file() and not p.name.startswith("."))
    stems = {(p.parent, p.stem) for p in files if p.suffix.lower() in TABLE_SUFFIXES}
    for p in files:
        _classify(p, disc, pattern, root, stems)


def _series_of(path, root):
    if root is None or path.parent == root:
        return (root or path.parent).name
    return path.parent.relative_to(root).as_posix()


def _classify(p, disc, pattern, root, stems):
    rel = p.relative_to(root).as_posix() if root is not None else str(p)
    suf = p.suffix.lower()
    series = _series_of(p, root)
    if suf in SPREADSHEET_SUFFIXES:
        if (p.parent, p.stem) in stems:
            disc.ignored.append((rel, "spreadsheet twin of a text scan (derived file)"))
        else:
            disc.entries.append(
                ScanEntry(
                    p,
                    rel,
                    series,
                    None,
                    refused=(
                        f"a spreadsheet ({p.suffix}) is not read: export it as CSV or TXT "
                        "(position, height)"
                    ),
                )
            )
        return
    if suf not in TABLE_SUFFIXES:
        disc.ignored.append((rel, f"not a scan table ({p.suffix or 'no extension'})"))
        return
    if is_manifest(p):
        return
    lap, why = _name_lap(p.stem, pattern)
    if lap is None and why == "":
        disc.ignored.append((rel, "name does not match the lap pattern (derived file?)"))
        return
    disc.entries.append(ScanEntry(p, rel, series, lap, refused=why or ""))


def _not_listed(folder, disc):
    # Scan-like files under a manifest's folder that no manifest lists: named, not read.
    listed = {e.path.resolve() for e in disc.entries} | {Path(m).resolve() for m in disc.manifests}
    for q in sorted(folder.rglob("*")):
        if (
            q.is_file()
            and not q.name.startswith(".")
            and q.resolve() not in listed
            and q.suffix.lower() in TABLE_SUFFIXES + SPREADSHEET_SUFFIXES
        ):
            disc.ignored.append((q.relative_to(folder).as_posix(), "not listed in the manifest"))


def _refuse_duplicates(entries):
    seen = {}
    for e in entries:
        if e.lap is not None and not e.refused:
            seen.setdefault((e.series, e.lap), []).append(e)
    for (series, lap), group in seen.items():
        if len(group) > 1:
            names = ", ".join(e.file for e in group)
            for e in group:
                e.refused = (
                    f"{len(group)} files for lap {lap} of series {series!r} ({names}): keep one, "
                    "or list them in a manifest with their own laps or series"
                )


def discover(inputs, lap_pattern=None):
    """The scans, their series and laps, from manifests, folders and files.

    Parameters
    ----------
    inputs : sequence of path-like
        Manifest CSVs, folders (read through a manifest they hold, else by file names), files.
    lap_pattern : str, optional
        Regular expression replacing :data:`DEFAULT_LAP_PATTERN`.

    Returns
    -------
    Discovery

    Raises
    ------
    RunFormatError
        When an input does not exist, a manifest cannot be read, or the pattern is not a valid
        regular expression.
    """
    if lap_pattern is not None:
        try:
            re.compile(lap_pattern)
        except re.error as exc:
            raise RunFormatError("--lap-pattern", f"not a regular expression: {exc}") from None
    disc = Discovery()
    for item in inputs:
        p = Path(item)
        if not p.exists():
            raise RunFormatError(p, "no such file or folder")
        if p.is_dir():
            manifests = sorted(q for q in p.iterdir() if is_manifest(q))
            if manifests:
                for m in manifests:
                    _read_manifest(m, disc)
                _not_listed(p, disc)
            else:
                _folder_files(p, disc, lap_pattern, p)
        elif is_manifest(p):
            _read_manifest(p, disc)
        else:
            stems = {(p.parent, p.stem)} if p.suffix.lower() in TABLE_SUFFIXES else set()
            before = len(disc.entries)
            _classify(p, disc, lap_pattern, None, stems)
            for e in disc.entries[before:]:
                e.series, e.file = p.parent.resolve().name, str(p)
    _refuse_duplicates(disc.entries)
    return disc
