"""Units of a layout file and a logbook: ``km h-1``, ``m/s``, ``g``, ``mV``, ``Hz``, ``deg``.

:func:`parse_unit` turns a unit as a lab writes it into its dimension (powers of m, kg, s, V,
rad) and the factor to SI; :func:`factor_to` converts between two units of one dimension and
says why when they are not. Single words LabVIEW writes ("Newtons", "Millimeters") come from
:func:`washfit.io.header.to_udunits`; header units (``sand [g]``) from
:func:`washfit.core.units.header_parts`.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

from washfit.io.header import to_udunits

__all__ = ["convert", "dimension_text", "factor_to", "parse_unit"]

_1 = Fraction(1)
# SI base of each symbol: (factor, {dimension: power}); rational factors as Fractions, so that
# 2.16 km h-1 is 0.6 m s-1 to the last bit (the value a lab typed, not 0.6000000000000001).
_BASE = {
    "m": (_1, {"m": 1}),
    "g": (Fraction(1, 1000), {"kg": 1}),
    "s": (_1, {"s": 1}),
    "h": (Fraction(3600), {"s": 1}),
    "min": (Fraction(60), {"s": 1}),
    "Hz": (_1, {"s": -1}),
    "N": (_1, {"kg": 1, "m": 1, "s": -2}),
    "Pa": (_1, {"kg": 1, "m": -1, "s": -2}),
    "V": (_1, {"V": 1}),
    "rad": (_1, {"rad": 1}),
    "deg": (math.pi / 180, {"rad": 1}),
    "degree": (math.pi / 180, {"rad": 1}),
    "degrees": (math.pi / 180, {"rad": 1}),
    "°": (math.pi / 180, {"rad": 1}),
    "1": (_1, {}),
    "%": (Fraction(1, 100), {}),
}
_PREFIX = {
    "k": Fraction(1000),
    "c": Fraction(1, 100),
    "m": Fraction(1, 1000),
    "u": Fraction(1, 10**6),
    "µ": Fraction(1, 10**6),
    "μ": Fraction(1, 10**6),
    "n": Fraction(1, 10**9),
}
_SUPERSCRIPT = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")
_TOKEN = re.compile(r"^([^\d^+-]+?)\^?([+-]?\d+)?$")
_UDUNITS_DIMS = {"V": {"V": 1}, "rad": {"rad": 1}, "degC": {"degC": 1}, "K": {"K": 1}}


def _symbol(sym):
    if sym in _BASE:
        return _BASE[sym]
    if len(sym) > 1 and sym[0] in _PREFIX and sym[1:] in _BASE and sym[1:] not in ("1", "%"):
        f, dims = _BASE[sym[1:]]
        return _PREFIX[sym[0]] * f, dims
    return None


def _dims_of_udunits(unit):
    # The UDUNITS strings to_udunits returns, as dimensions.
    if unit in _UDUNITS_DIMS:
        return _UDUNITS_DIMS[unit]
    parsed = _compound(unit)
    return parsed[1] if parsed else None


def _compound(text):
    """(factor, dims) of a product of powers: "km h-1", "m/s", "kg m-1 s-1", "m s^-2"."""
    text = text.translate(_SUPERSCRIPT).replace("·", " ").replace("*", " ")
    parts = text.split("/")
    factor, dims = _1, {}
    for i, part in enumerate(parts):
        tokens = part.split()
        if not tokens or (i and len(tokens) != 1):
            return None  # "m/" or "m / s h": ambiguous
        for tok in tokens:
            mt = _TOKEN.match(tok)
            if mt is None:
                return None
            found = _symbol(mt.group(1))
            if found is None:
                return None
            power = int(mt.group(2) or 1) * (-1 if i else 1)
            f, d = found
            factor *= f**power
            for k, p in d.items():
                dims[k] = dims.get(k, 0) + p * power
    return factor, {k: p for k, p in dims.items() if p}


def parse_unit(text):
    """The SI factor and dimension of a unit as a lab writes it.

    Parameters
    ----------
    text : str
        E.g. ``"km h-1"``, ``"m/s"``, ``"mm"``, ``"g"``, ``"mV"``, ``"Hz"``, ``"deg"``,
        ``"Newtons"``, ``"m-1"``. [-]

    Returns
    -------
    (fractions.Fraction or float, dict) or None
        The factor that turns a value in `text` into SI (a Fraction when it is rational), and
        the dimension as {base: power} over m, kg, s, V and rad (``{}`` for a number); None
        when the unit is unknown. [-]

    Raises
    ------
    None
        An unknown unit gives None.
    """
    if not isinstance(text, str):
        return None
    text = text.strip()
    parsed = _compound(text) if text else (_1, {})
    if parsed is not None:
        return parsed
    word = to_udunits(text)
    if word is not None:
        dims = _dims_of_udunits(word[0])
        if dims is not None:
            return word[1], dims
    return None


def dimension_text(dims):
    """A dimension as a unit string of SI bases (``{"m": 1, "s": -1}`` -> ``"m s-1"``).

    Parameters
    ----------
    dims : dict
        {base: power}. [-]

    Returns
    -------
    str
        ``"1"`` for a number. [-]
    """
    order = ["kg", "m", "s", "V", "rad"]
    keys = sorted(dims, key=lambda k: order.index(k) if k in order else len(order))
    return " ".join(k if p == 1 else f"{k}{p}" for k, p in ((k, dims[k]) for k in keys)) or "1"


def factor_to(unit, target):
    """The factor from `unit` to `target`, or why there is none.

    Parameters
    ----------
    unit, target : str
        Two units (see :func:`parse_unit`). [-]

    Returns
    -------
    (fractions.Fraction or float or None, str)
        The factor (value in `target` = factor * value in `unit`) and ""; or None and the
        reason (an unknown unit, or two dimensions). [-]

    Raises
    ------
    None
        Problems are returned, not raised.
    """
    a, b = parse_unit(unit), parse_unit(target)
    if a is None:
        return None, f"unknown unit {unit!r}"
    if b is None:
        return None, f"unknown unit {target!r}"
    if a[1] != b[1]:
        return None, (
            f"{unit!r} is {dimension_text(a[1])}, not {dimension_text(b[1])} like {target!r}"
        )
    return a[0] / b[0], ""


def convert(value, factor):
    """`value` times a unit factor, exactly when both are decimal (``"2.16"`` km/h -> 0.6).

    Parameters
    ----------
    value : str or float
        The number as written (a logbook cell) or read. [unit]
    factor : fractions.Fraction or float
        From :func:`factor_to`. [-]

    Returns
    -------
    float
        The value converted, correctly rounded when `value` is decimal text and `factor`
        rational. [target unit]

    Raises
    ------
    ValueError
        When `value` is not a number.
    """
    if isinstance(factor, Fraction):
        try:
            exact = Fraction(value.strip()) if isinstance(value, str) else Fraction(value)
        except (ValueError, OverflowError):  # "nan", "inf", hex floats: plain arithmetic
            return float(value) * float(factor)
        return float(exact * factor)
    return float(value) * float(factor)
