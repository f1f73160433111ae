"""Quality checks of a run's signals: dead channels (all missing, constant) and their messages.

Used by the readers (``washfit.io``) on every channel after calibration: a channel the scene needs
to carry a signal fails the run; any other dead channel only sets a QC flag.
"""

from __future__ import annotations

import numpy as np

__all__ = ["signal_state", "describe_state", "qc_flags"]


def signal_state(values):
    """Classify a calibrated signal.

    Parameters
    ----------
    values : array_like
        Samples; NaN marks missing ones. [any]

    Returns
    -------
    str
        ``"ok"``, ``"all_nan"`` (no valid sample, or an empty record) or ``"constant"`` (every
        valid sample equal: a dead or disconnected sensor).
    """
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return "all_nan"
    if finite.size == 1 or finite.min() == finite.max():
        return "constant"
    return "ok"


def describe_state(channel, state, values, error_level=None):
    """A problem line for a channel that the scene needs but that carries no signal.

    Parameters
    ----------
    channel : str
        Channel name.
    state : str
        What :func:`signal_state` returned.
    values : array_like
        The calibrated samples. [any]
    error_level : float, optional
        The channel's error level, mentioned when every sample sat at it. [V]

    Returns
    -------
    str
    """
    v = np.asarray(values, dtype=float)
    if state == "all_nan":
        why = (f" (every sample at the error level {error_level} V or missing)" if error_level is not None
               else " (every sample missing)")
        return f"channel '{channel}': expected a signal, found no valid sample in {v.size}{why}"
    finite = v[np.isfinite(v)]
    return (f"channel '{channel}': expected a varying signal, found a constant {float(finite[0])!r} "
            f"over {finite.size} valid samples (dead or disconnected sensor?)")


def qc_flags(ds):
    """The QC flags of a run dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        A canonical run dataset.

    Returns
    -------
    list of str
    """
    import json

    text = ds.attrs.get("qc_flags", "[]")
    try:
        flags = json.loads(text)
    except (TypeError, ValueError):
        return []
    return [str(f) for f in flags] if isinstance(flags, list) else []
