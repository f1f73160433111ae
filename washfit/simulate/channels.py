"""From physical signals to the rig's channels: calibrations, noise, quantisation, dropouts.

volts = (physical - offset) / slope, so that a reader's physical = slope * volts + offset gives
the signal back. The telemeters measure a distance: distance = standoff - h.

A signal that leaves what the rig can record is never written clipped or as NaN:
:class:`OutOfRangeError` (a ConfigError naming the run, the channel, the time and, for a free run,
the lap) is raised when a free plow's tip is higher than its arm is long (the ripple outgrew the
arm, and the linear model long before) or any channel's analog voltage reaches the ADC's rails
(``washfit.core.qc``: +-10 V less its 1 mV tolerance; a reader fails such a run). ``simulate_run``
refuses a stage run with it, and stops a free run after the last whole lap before it.
"""

from __future__ import annotations

import numpy as np

from washfit.core import qc
from washfit.core.errors import ConfigError
from washfit.records import schema
from washfit.simulate import sensors

__all__ = ["CHANNEL_ORDER", "OutOfRangeError", "render_channels"]

#: The rig's channels in the order a run file holds them (the data schema's order).
CHANNEL_ORDER = schema.rig_channels()


class OutOfRangeError(ConfigError):
    """A simulated signal leaves what the rig records, first at sample `index` (time `time` [s])."""

    def __init__(self, message, index, time):
        super().__init__(message)
        self.index = int(index)
        self.time = float(time)


def _lap(record, i, velocity, track_length):
    """' (lap N)' of a free run's sample i (its laps start at t = 0), '' for a stage run."""
    if velocity is None:
        return ""
    return f" (lap {int(velocity * float(record.time[i]) // track_length) + 1})"


def render_channels(record, scene, rig, sens, rng, run_id="run", velocity=None):
    """Voltages of every channel the scene records.

    Parameters
    ----------
    record : PhysicalRecord
        Physical signals.
    scene : str
        The scene (stage scenes have force_a, force_b, stage_command; free scenes angle).
    rig : RigConfig
        Calibrations and geometry.
    sens : SensorConfig
        Electronic noise, quantisation, dropouts.
    rng : numpy.random.Generator
        Random source of the run.
    run_id : str
        Named in the errors.
    velocity : float, optional
        Plow velocity of a free run (the errors then name the lap). [m s-1]

    Returns
    -------
    volts : dict
        {channel: float32 ndarray}. [V]
    properties : dict
        {channel: channel properties (calibration_slope, calibration_offset, physical_unit,
        error_level for the telemeters)}.
    n_dropped : dict
        {telemeter: number of samples at the error level}.

    Raises
    ------
    ConfigError
        When a free plow's tip height exceeds its arm length, or a channel's voltage reaches the
        ADC's rails (the run is not what the rig could record).
    """
    n = record.time.size
    fs = 1.0 / (record.time[1] - record.time[0]) if n > 1 else 1.0
    phys, arm = _physical(record, scene, rig, run_id, velocity)
    volts, props, dropped, clip = _digitise(phys, record, rig, sens, rng, fs)
    # the earliest of the two problems is the one a stopped free run must end before
    if clip is not None and (arm is None or clip[0] < arm[0]):
        raise _clip_error(clip, record, run_id, velocity, rig, n)
    if arm is not None:
        raise OutOfRangeError(arm[1], arm[0], record.time[arm[0]])
    return volts, props, dropped


def _physical(record, scene, rig, run_id, velocity):
    """The channels' physical signals by the scene's rig; (phys, arm problem or None)."""
    phys, arm = {}, None
    rig_kind = schema.scene(scene).rig
    if rig_kind == "stage":
        phys["force_a"] = rig.load_share * record.lift
        phys["force_b"] = (1 - rig.load_share) * record.lift
        phys["stage_command"] = record.plow_height
    phys["telemeter_front"] = rig.standoff_front - record.bed_front
    phys["telemeter_rear"] = rig.standoff_rear - record.bed_rear
    if rig_kind == "arm":
        over = np.abs(record.plow_height) >= rig.arm_length
        ratio = record.plow_height / rig.arm_length
        if over.any():
            i = int(np.argmax(over))
            arm = (
                i,
                (
                    f"run {run_id}: the free plow's tip height reached "
                    f"{record.plow_height[i]:+.3g} m, beyond the arm_length {rig.arm_length} m, at "
                    f"t = {record.time[i]:.4g} s{_lap(record, i, velocity, rig.track_length)}: the "
                    "ripple outgrew the arm (and the linear model long before)"
                ),
            )
            ratio = np.clip(ratio, -1.0, 1.0)  # no NaN angle; the run is refused or stopped below
        phys["angle"] = np.arcsin(ratio)
    return phys, arm


def _digitise(phys, record, rig, sens, rng, fs):
    """Volts of each channel (noise, dropouts, quantisation); the earliest clip, or None."""
    n = record.time.size
    volts, props, dropped = {}, {}, {}
    clip = None
    for name in CHANNEL_ORDER:
        if name == "lap_index":
            v = sensors.lap_pulse(record.time, record.pulse_times, fs)
        elif name in phys:
            cal = rig.calibrations[name]
            v = (phys[name] - cal["offset"]) / cal["slope"]
        else:
            continue
        if sens.electronic_noise > 0:
            v = v + sens.electronic_noise * rng.standard_normal(n)
        cal = rig.calibrations[name]
        rail = qc.saturated_mask(v) if name != "lap_index" else np.zeros(n, dtype=bool)
        if rail.any():
            # the earliest clip over all channels is reported (the draws keep their order)
            i = int(np.argmax(rail))
            if clip is None or i < clip[0]:
                clip = (i, name, float(v[np.argmax(np.abs(v))]), int(rail.sum()), cal)
        if "error_level" in cal:
            mask = sensors.dropout_mask(rng, n, fs, sens.dropout_rate, sens.dropout_duration)
            # the sensor's error output, digitised within a few millivolts of it
            v = np.where(mask, cal["error_level"] - 0.002 + 0.001 * rng.uniform(-1, 1, n), v)
            dropped[name] = int(mask.sum())
        v = sensors.quantise(v, sens.quantization_bits)
        volts[name] = v.astype(np.float32)
        p = {
            "calibration_slope": float(cal["slope"]),
            "calibration_offset": float(cal["offset"]),
            "physical_unit": cal["physical_unit"],
        }
        if "error_level" in cal:
            p["error_level"] = float(cal["error_level"])
        props[name] = p
    return volts, props, dropped, clip


def _clip_error(clip, record, run_id, velocity, rig, n):
    i, name, worst, count, cal = clip
    unit = cal["physical_unit"]
    return OutOfRangeError(
        f"run {run_id}: channel '{name}' reaches {worst:+.4g} V, beyond the ADC range "
        f"+-{qc.ADC_FULL_SCALE:g} V ({count} of {n} samples would clip, first at t = "
        f"{record.time[i]:.4g} s{_lap(record, i, velocity, rig.track_length)}); its "
        f"calibration_slope {cal['slope']!r} {unit}/V records "
        f"+-{qc.ADC_FULL_SCALE * abs(cal['slope']):.3g} {unit} about {cal['offset']!r}",
        i,
        record.time[i],
    )
