"""From physical signals to the rig's channels: calibrations, noise, quantisation, dropouts.

volts = (physical - offset) / slope, so that a reader's physical = slope * volts + offset gives
the signal back. The telemeters measure a distance: distance = standoff - h.
"""

from __future__ import annotations

import numpy as np

from washfit.simulate import sensors

__all__ = ["CHANNEL_ORDER", "render_channels"]

CHANNEL_ORDER = ("force_a", "force_b", "stage_command", "telemeter_front", "telemeter_rear",
                 "angle", "lap_index")


def render_channels(record, scene, rig, sens, rng):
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

    Returns
    -------
    volts : dict
        {channel: float32 ndarray}. [V]
    properties : dict
        {channel: channel properties (calibration_slope, calibration_offset, physical_unit,
        error_level for the telemeters)}.
    n_dropped : dict
        {telemeter: number of samples at the error level}.
    """
    n = record.time.size
    fs = 1.0 / (record.time[1] - record.time[0]) if n > 1 else 1.0
    phys = {}
    if scene in ("imposed_flat", "rippled_horizontal"):
        phys["force_a"] = rig.load_share * record.lift
        phys["force_b"] = (1 - rig.load_share) * record.lift
        phys["stage_command"] = record.plow_height
    phys["telemeter_front"] = rig.standoff_front - record.bed_front
    phys["telemeter_rear"] = rig.standoff_rear - record.bed_rear
    if scene.startswith("free"):
        phys["angle"] = np.arcsin(record.plow_height / rig.arm_length)
    volts, props, dropped = {}, {}, {}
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
        if "error_level" in cal:
            mask = sensors.dropout_mask(rng, n, fs, sens.dropout_rate, sens.dropout_duration)
            # the sensor's error output, digitised within a few millivolts of it
            v = np.where(mask, cal["error_level"] - 0.002 + 0.001 * rng.uniform(-1, 1, n), v)
            dropped[name] = int(mask.sum())
        v = sensors.quantise(v, sens.quantization_bits)
        volts[name] = v.astype(np.float32)
        p = {"calibration_slope": float(cal["slope"]), "calibration_offset": float(cal["offset"]),
             "physical_unit": cal["physical_unit"]}
        if "error_level" in cal:
            p["error_level"] = float(cal["error_level"])
        props[name] = p
    return volts, props, dropped
