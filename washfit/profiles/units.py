"""Length units of profile scans: names in headers, flags and manifests, to metres."""

from __future__ import annotations

from washfit.core.units import header_candidates

__all__ = ["LENGTH_UNITS", "header_unit", "length_factor", "unit_name"]

#: Length units accepted in headers, flags and manifests, to metres.
LENGTH_UNITS = {
    "m": 1.0,
    "cm": 1e-2,
    "mm": 1e-3,
    "um": 1e-6,
    "µm": 1e-6,
    "μm": 1e-6,
    "micron": 1e-6,
    "microns": 1e-6,
    "nm": 1e-9,
    "in": 0.0254,
    "inch": 0.0254,
}

#: The name a factor is reported under (the first spelling of each factor above).
_NAMES = {1.0: "m", 1e-2: "cm", 1e-3: "mm", 1e-6: "µm", 1e-9: "nm", 0.0254: "in"}


def length_factor(unit):
    """Metres per `unit` as written (else lower-case), or None when unknown.

    Parameters
    ----------
    unit : str
        A unit name, e.g. ``"mm"``, ``"µm"``, ``"um"``.

    Returns
    -------
    float or None
        Metres per unit; None when the unit is unknown. [m]

    Raises
    ------
    None
        Unknown units give None, never an error.
    """
    u = str(unit).strip()
    if u in LENGTH_UNITS:
        return LENGTH_UNITS[u]
    return LENGTH_UNITS.get(u.lower())


def unit_name(factor):
    """The usual name of a length unit given in metres per unit (``1e-3`` -> ``"mm"``).

    Parameters
    ----------
    factor : float
        Metres per unit. [m]

    Returns
    -------
    str
        The name, or the factor written as ``"x 0.0001 m"`` when it is not a named unit.

    Raises
    ------
    TypeError
        When `factor` is not a number.
    """
    for f, name in _NAMES.items():
        if abs(factor - f) <= 1e-12 * f:
            return name
    return f"x {factor:g} m"


def header_unit(name):
    """The length unit named in a column header, or None.

    Parameters
    ----------
    name : str
        Column header, e.g. ``"position [mm]"``, ``"X(mm)"``, ``"z / µm"``, ``"h_mm"``.

    Returns
    -------
    float or None
        Metres per unit of the unit the header names; None when it names none. [m]

    Raises
    ------
    None
        A header without a unit gives None.
    """
    for _name, unit in header_candidates(name):
        factor = length_factor(unit)
        if factor is not None:
            return factor
    return None
