"""Quality checks of a run's signals: dead channels (all missing, constant), clipped channels
(samples at the ADC's rails) and their messages.

Used by the readers (``washfit.io``) on every channel: a channel the scene needs to carry a signal
fails the run when it is dead or when any of its samples sits at a rail of the ADC (the signal was
clipped there, so its amplitude and phase are wrong); any other such channel only sets a QC flag.
"""

from __future__ import annotations

import numpy as np

from washfit.core.docs import fill_doc

__all__ = [
    "ADC_FULL_SCALE",
    "NOTE_FLAGS",
    "RAIL_TOLERANCE",
    "describe_saturation",
    "describe_state",
    "qc_flags",
    "saturated_mask",
    "signal_state",
    "split_notes",
]

#: Flags that carry information but no doubt about a result: they go to runs.csv's ``notes``
#: column, not ``flags`` (telemeter samples at the sensor's error level masked as missing, the
#: demodulation leaving masked samples out, the timing taken from the channels rather than from
#: a disagreeing sample_rate property, empty cells of a CSV export).
NOTE_FLAGS = ("masked_samples", "masked_", "sample_rate_mismatch", "nonfinite_")

#: Input range of the rig's DAQ (NI USB-6259, +-10 V): a signal beyond it reads as the rail. [V]
ADC_FULL_SCALE = 10.0

#: Samples within this of a rail count as clipped: 3 LSB of a 16-bit ADC over +-10 V, since the
#: top code is one LSB below +10 V. [V]
RAIL_TOLERANCE = 1e-3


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
        why = (
            f" (every sample at the error level {error_level} V or missing)"
            if error_level is not None
            else " (every sample missing)"
        )
        return f"channel '{channel}': expected a signal, found no valid sample in {v.size}{why}"
    finite = v[np.isfinite(v)]
    return (
        f"channel '{channel}': expected a varying signal, found a constant {float(finite[0])!r} "
        f"over {finite.size} valid samples (dead or disconnected sensor?)"
    )


def saturated_mask(volts, full_scale=ADC_FULL_SCALE, tolerance=RAIL_TOLERANCE):
    """Samples at (or beyond) a rail of the ADC: the signal was clipped there.

    Parameters
    ----------
    volts : array_like
        Raw samples; NaN samples are not saturated. [V]
    full_scale : float, default ADC_FULL_SCALE
        The rails are at +-full_scale. [V]
    tolerance : float, default RAIL_TOLERANCE
        Distance from a rail within which a sample counts as clipped. [V]

    Returns
    -------
    numpy.ndarray of bool
    """
    v = np.asarray(volts, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.abs(v) >= full_scale - tolerance


def describe_saturation(channel, volts, mask, full_scale=ADC_FULL_SCALE):
    """A problem line for a channel the scene needs whose signal clipped at the ADC's rails.

    Parameters
    ----------
    channel : str
        Channel name.
    volts : array_like
        Raw samples. [V]
    mask : array_like of bool
        What :func:`saturated_mask` returned.
    full_scale : float, default ADC_FULL_SCALE
        The rails. [V]

    Returns
    -------
    str
    """
    v = np.asarray(volts, dtype=float)
    m = np.asarray(mask, dtype=bool)
    rails = []
    if np.any(m & (v > 0)):
        rails.append(f"+{full_scale:g} V")
    if np.any(m & (v < 0)):
        rails.append(f"-{full_scale:g} V")
    return (
        f"channel '{channel}': expected samples within the ADC range +-{full_scale:g} V, found "
        f"{int(m.sum())} of {v.size} ({100.0 * m.sum() / max(v.size, 1):.3g} %) at the rail "
        f"{' and '.join(rails)} (saturated: the signal clipped, so its amplitude and phase are "
        f"wrong; lower the gain or the load)"
    )


@fill_doc
def qc_flags(ds):
    """The QC flags of a run dataset.

    Parameters
    ----------
    %(ds)s

    Returns
    -------
    flags : list of str
        The ``qc_flags`` attribute, decoded. [-]
    """
    import json

    text = ds.attrs.get("qc_flags", "[]")
    if isinstance(text, (list, tuple, np.ndarray)):
        # a dataset built in memory may carry the list itself rather than its JSON text
        return [str(f) for f in text]
    try:
        flags = json.loads(text)
    except (TypeError, ValueError):
        return []
    return [str(f) for f in flags] if isinstance(flags, list) else []


def split_notes(flags):
    """Split a run's flags into warnings-worth flags and informational notes.

    Parameters
    ----------
    flags : iterable of str
        QC and analysis flags. [-]

    Returns
    -------
    flags : list of str
        Sorted, without the notes. [-]
    notes : list of str
        Sorted: those equal to or starting with an entry of :data:`NOTE_FLAGS`. [-]
    """
    flags = sorted(set(flags))
    notes = [f for f in flags if f.startswith(NOTE_FLAGS)]
    return [f for f in flags if f not in notes], notes
