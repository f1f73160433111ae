"""Validation helpers shared by the modules (one check, one message, whichever module asks)."""

from __future__ import annotations

import math

__all__ = ["finite_or_none", "positive_float"]


def positive_float(value, name, error, message="{name}: must be > 0, got {value!r}"):
    """`value` as a float, checked finite and > 0.

    Parameters
    ----------
    value : float
        The number to check. [any unit]
    name : str
        Its name in the message (a parameter or property name).
    error : type
        Exception class raised (the calling module's ``WashfitError`` subclass).
    message : str, optional
        Message template, formatted with ``name`` and ``value`` (the value as given).

    Returns
    -------
    float

    Raises
    ------
    error
        When the value is NaN, infinite or not positive.
    TypeError, ValueError
        When `value` is not a number at all (from ``float``).
    """
    x = float(value)
    if not (math.isfinite(x) and x > 0):
        raise error(message.format(name=name, value=value))
    return x


def finite_or_none(x):
    """`x` as a float, or None when it is None, NaN or infinite (a JSON-ready number).

    Parameters
    ----------
    x : float or None
        The number. [any unit]

    Returns
    -------
    float or None

    Raises
    ------
    TypeError, ValueError
        When `x` is not a number at all (from ``float``).
    """
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None
