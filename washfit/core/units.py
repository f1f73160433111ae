"""Units written in table headers: ``velocity [km h-1]``, ``X(mm)``, ``z / µm``, ``h_mm``.

One parser of header units for every table washfit reads (the profile scans' tables and
manifests, the runs' logbooks): :func:`header_parts` splits a header into its name and the unit
text it carries; what the unit means is the reader's business (:mod:`washfit.profiles.units`
for lengths, :mod:`washfit.io.units` for the run properties).
"""

from __future__ import annotations

import re

__all__ = ["header_candidates", "header_parts"]

_UNIT_PATTERNS = [
    re.compile(r"\[\s*([^\]]+?)\s*\]"),  # x [mm]
    re.compile(r"\(\s*([^)]+?)\s*\)"),  # x (mm)
    re.compile(r"/\s*([^\s/]+)\s*$"),  # x / mm
    re.compile(r"\bin\s+([A-Za-zµμ]+)\s*$"),  # position in mm
    re.compile(r"_([A-Za-zµμ]+)$"),  # x_mm
]


def header_candidates(header):
    """Every (name, unit text) split of `header` the header patterns allow, most explicit first.

    Parameters
    ----------
    header : str
        A column header. [-]

    Returns
    -------
    list of (str, str)
        The header without the unit (stripped) and the unit as written, one per pattern that
        matches: ``[...]``, ``(...)``, ``/ unit``, ``in unit``, ``_unit``. [-]

    Raises
    ------
    None
        A header without a unit gives an empty list.
    """
    text = str(header).strip()
    out = []
    for pat in _UNIT_PATTERNS:
        mt = pat.search(text)
        if mt:
            name = (text[: mt.start()] + text[mt.end() :]).strip()
            out.append((name, mt.group(1).strip()))
    return out


def header_parts(header, accept=None):
    """The name and unit text of a column header (``"sand [g]"`` -> ``("sand", "g")``).

    Parameters
    ----------
    header : str
        A column header. [-]
    accept : callable, optional
        ``accept(unit_text)`` is true for a unit the caller knows; the first split whose unit it
        accepts is taken (``"x_mm"`` is a unit, ``"run_id"`` is not). Without it, the first split
        of a bracketed unit, ``[...]`` or ``(...)``. [-]

    Returns
    -------
    (str, str or None)
        The name and the unit text; ``(header, None)`` when it names no unit. [-]

    Raises
    ------
    None
        A header without a unit gives ``(header, None)``.
    """
    text = str(header).strip()
    for i, (name, unit) in enumerate(header_candidates(text)):
        if accept is None:
            if text.endswith(("]", ")")):
                return name, unit
            continue
        if accept(unit):
            return name, unit
    return text, None
