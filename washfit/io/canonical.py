"""From a reader's raw run (headers + volts) to the canonical run dataset.

The same for every raw format: calibration to SI, telemeter error levels to NaN, the signal checks
of ``washfit.core.qc``, the plow height and the lift, the bed ahead of and behind the plow moved
into the plow tip's frame (``washfit.io.shift``), the lap and track-position coordinates from the
lap pulses, the attrs (run properties, calibrations, QC, provenance), then the schema check.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np
import xarray as xr

import washfit
from washfit.core import lazy_dask, qc
from washfit.core.errors import RunSchemaError, SchemaError
from washfit.io.shift import shift_samples
from washfit.records import schema

lazy_dask.install()  # xarray skips importing dask until dask is imported

__all__ = [
    "KNOWN_CHANNELS",
    "LAP_THRESHOLD",
    "attr_value",
    "build_dataset",
    "lap_and_position",
    "lap_crossings",
]

#: Level the lap pulse crosses on its rising edge. [V]
LAP_THRESHOLD = 2.5

#: Channels of the rig, in the order the dataset keeps them (the data schema's order).
KNOWN_CHANNELS = schema.rig_channels()

_CANONICAL = ("lift", "force_a", "force_b", "plow_height", "angle", "bed_ahead", "bed_behind")


def attr_value(value):
    """A value netCDF can hold as an attribute: str, int or float; structures as JSON strings.

    Parameters
    ----------
    value : object
        A run property as read.

    Returns
    -------
    str, int or float
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str)):
        return value
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.datetime64):
        value = value.astype(str).tolist()
    if isinstance(value, np.datetime64):
        return str(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, (list, tuple, dict)):
        return json.dumps(value, default=str, allow_nan=True)
    return str(value)


def lap_crossings(volts, time, threshold=LAP_THRESHOLD):
    """Times of the rising edges of the lap pulse, interpolated between samples.

    Parameters
    ----------
    volts : array_like
        Lap pulse channel. [V]
    time : array_like
        Time of its samples. [s]
    threshold : float, default LAP_THRESHOLD
        Level crossed on the rising edge. [V]

    Returns
    -------
    numpy.ndarray
        Crossing times, increasing. [s]
    """
    v = np.asarray(volts, dtype=float)
    t = np.asarray(time, dtype=float)
    if v.size < 2:
        return np.empty(0)
    with np.errstate(invalid="ignore"):
        below = v[:-1] < threshold
        above = v[1:] >= threshold
    i = np.nonzero(below & above)[0]
    frac = (threshold - v[i]) / (v[i + 1] - v[i])
    return t[i] + frac * (t[i + 1] - t[i])


def lap_and_position(time, crossings, velocity, track_length):
    """Lap number and track position of the plow tip at each sample.

    Parameters
    ----------
    time : array_like
        Sample times. [s]
    crossings : array_like
        Lap pulse times (plow tip at x = 0). [s]
    velocity : float
        Plow velocity. [m s-1]
    track_length : float
        Track length. [m]

    Returns
    -------
    lap : numpy.ndarray of int32
        0 before the first pulse, +1 at each pulse; a sample within one sample period of a
        pulse is counted on the side its x puts it (see below). [1]
    x : numpy.ndarray of float64
        v (t - t_pulse) mod L from the first pulse (from the first sample when there is none),
        in [0, L). [m]

    Notes
    -----
    When a lap lasts a whole number of samples, or every few laps when it does not, a sample
    falls on a pulse. The pulse's interpolated time is then off by the quantisation of the
    pulse channel (~1e-6 s), and the counter and x (taken from the first pulse) can put that
    sample on opposite sides of the pulse: lap n with x = L - 1e-15 m, or lap n - 1 with x = 0.
    For such ties (a disagreement within one sample period of a pulse) x decides, so that
    lap L + x increases with time through every lap boundary.
    """
    t = np.asarray(time, dtype=float)
    c = np.asarray(crossings, dtype=float)
    lap = np.searchsorted(c, t, side="right").astype(np.int32)
    t_ref = c[0] if c.size else t[0]
    L = float(track_length)
    x = np.mod(velocity * (t - t_ref), L)
    # mod can round up to L itself for tiny negative arguments.
    x[x >= L] = 0.0
    if c.size and t.size > 1:
        dt = np.diff(t)
        tol = float(np.median(dt))
        # Only samples within tol of a pulse can be ties: on increasing times, look at those
        # (a window of 2 tol each side, the same test then decides); else at every sample.
        idx = _near(t, c, 2 * tol) if dt.min() > 0 else slice(None)
        li, ti, xi = lap[idx], t[idx], x[idx]
        prev = c[np.clip(li - 1, 0, c.size - 1)]
        nxt = c[np.clip(li, 0, c.size - 1)]
        late = (
            (li > 0) & (ti - prev < tol) & (xi > 0.5 * L)
        )  # just after a pulse, x at the lap's end
        early = (li < c.size) & (nxt - ti < tol) & (xi < 0.5 * L)  # just before one, x at the start
        li[late] -= 1
        li[early] += 1
        lap[idx] = li
    return lap, x


def _near(t, c, width):
    """Indices of the (increasing) times `t` within `width` of any of the times `c`."""
    lo = np.searchsorted(t, c - width, side="left")
    hi = np.searchsorted(t, c + width, side="right")
    n = np.maximum(hi - lo, 0)
    if not n.sum():
        return np.zeros(0, dtype=np.intp)
    # the ranges [lo, hi) concatenated, then each index once (two pulses may share samples)
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
    return np.unique(np.arange(n.sum()) + starts)


def _fail(raw, problems):
    raise RunSchemaError(raw.path, problems)


def build_dataset(raw):
    """Turn a reader's :class:`~washfit.io.header.RawRun` into the canonical run dataset.

    The steps: the scene's registry record (:func:`washfit.records.schema.scene`), the time grid,
    the calibrated channels and their checks, the canonical variables, the laps, the extra channels,
    the attrs; every problem of a step is collected before the run fails, to report all at once.

    Parameters
    ----------
    raw : washfit.io.header.RawRun
        Properties, channel headers and volts as the reader found them.

    Returns
    -------
    xarray.Dataset
        The canonical run dataset (see ``data_schema/run_dataset.schema.json``).

    Raises
    ------
    RunSchemaError
        Listing every problem of the properties, channel headers and channel contents.
    SchemaError
        When the dataset built does not follow the schema (a bug, or an exotic extra property).
    """
    props = dict(raw.properties)
    problems = list(raw.problems) + schema.property_problems(props)
    flags = list(raw.qc_flags)
    scene = props.get("scene")
    if scene not in schema.scene_names():
        # property_problems already names the unknown scene; nothing scene-specific can be checked.
        _fail(raw, problems)
    sc = schema.scene(scene)
    problems += _missing_channels(raw, sc, problems)
    # Go on with the channels even when properties are wrong, to report everything at once.
    names = list(raw.volts)
    n = len(raw.volts[names[0]]) if names else 0
    if n < 2:
        _fail(raw, problems + [f"channels: expected at least 2 samples, found {n}"])
    grid = _time_grid(raw, props, sc, names, n, problems, flags)
    physical, masked, saturated = _calibrate(raw, sc, names, problems, flags)
    if problems:
        _fail(raw, problems)
    data = _canonical_signals(props, sc, physical, grid, problems)
    if problems:
        _fail(raw, problems)
    lap, x = _laps(props, physical, grid, flags)
    extras = _extra_channels(raw, names, physical, grid, flags)
    ds = _assemble(raw, props, grid, lap, x, data, extras, flags, (masked, saturated))
    problems = schema.dataset_problems(ds)
    if problems:
        raise SchemaError(problems, source=str(raw.path))
    return ds


def _missing_channels(raw, sc, problems):
    return [
        f"channel '{name}': expected present (needed by scene '{sc.name}'), found missing"
        for name in sc.channels
        if name not in raw.headers and not any(p.startswith(f"channel '{name}'") for p in problems)
    ]


@dataclass(frozen=True)
class _Grid:
    """The dataset's time grid: samples `time` = t0 + dt i, and each channel's own start. [s]"""

    time: np.ndarray
    t0: float
    dt: float
    starts: dict

    def moved(self, values, channel, delay_s=0.0):
        """`values` of `channel` on the grid, delayed by `delay_s`: y(t) = values(t - delay_s)."""
        n = self.time.size
        with np.errstate(over="ignore"):
            delay = (delay_s + (self.starts[channel] - self.t0)) / self.dt
        if abs(delay) < 1e-9:
            return values
        if not abs(delay) < n:  # shifted past the record (or an absurd velocity): nothing left
            return np.full(n, np.nan)
        return shift_samples(values, delay)


def _time_grid(raw, props, sc, names, n, problems, flags):
    """The grid of the scene's time channel (the plow height's); a text export's own times."""
    rate_prop = props.get("sample_rate")
    rate_ok = (
        isinstance(rate_prop, (int, float)) and not isinstance(rate_prop, bool) and rate_prop > 0
    )
    ref = (
        sc.time_channel
        if sc.time_channel in raw.headers
        else next((c for c in ("stage_command", "angle", "force_a") if c in raw.headers), names[0])
    )
    if raw.time is not None:
        t_raw = np.asarray(raw.time, dtype=float)
        dt = (t_raw[-1] - t_raw[0]) / (n - 1)
        t0 = t_raw[0]
        # A text export rounds its times: when they agree with the sample rate, use its exact step
        # (the same grid as the TDMS file of the same run).
        nominal = 1.0 / float(rate_prop) if rate_ok else None
        if nominal and abs(dt - nominal) <= 1e-6 * nominal:
            dt = nominal
        starts = {c: t0 for c in names}
    else:
        dt = raw.headers[ref].increment
        t0 = raw.headers[ref].start
        starts = {c: raw.headers[c].start for c in names}
        for c in names:
            inc = raw.headers[c].increment
            if abs(inc - dt) > 1e-9 * dt:
                problems.append(
                    f"channel '{c}' property 'wf_increment': expected {dt!r} s like channel "
                    f"'{ref}', found {inc!r}"
                )
    rate = 1.0 / dt
    if rate_ok and not math.isclose(rate, float(rate_prop), rel_tol=1e-6):
        # The channels' timing is authoritative; keep what the property said.
        flags.append("sample_rate_mismatch")
        props["sample_rate_property"] = props["sample_rate"]
        props["sample_rate"] = rate
    return _Grid(time=t0 + dt * np.arange(n), t0=t0, dt=dt, starts=starts)


def _calibrate(raw, sc, names, problems, flags):
    """Volts to SI, telemeter error levels to NaN, signal checks: (physical, masked, saturated)."""
    physical, masked_total, saturated_total = {}, 0, 0
    for c in names:
        h = raw.headers[c]
        volts = np.asarray(raw.volts[c], dtype=float)
        bad = ~np.isfinite(volts)
        if bad.any():
            flags.append(f"nonfinite_{c}")
        mask = h.error_mask(volts)
        if mask.any():
            flags.append(f"masked_{c}")
            masked_total += int(mask.sum())
        # A clipped signal (at the ADC's rails, not the telemeters' error level) is wrong, not
        # missing: a channel the scene needs fails the run, any other is flagged.
        clipped = (
            qc.saturated_mask(volts) & ~mask if c != "lap_index" else np.zeros(volts.shape, bool)
        )
        if clipped.any():
            if c in sc.channels:
                problems.append(qc.describe_saturation(c, volts, clipped))
            else:
                flags.append(f"saturated_{c}")
                saturated_total += int(clipped.sum())
        with np.errstate(invalid="ignore", over="ignore"):
            values = h.to_physical(np.where(mask | bad, np.nan, volts))
        if np.isinf(values).any():
            problems.append(
                f"channel '{c}': expected finite values from calibration_slope {h.slope!r} and "
                f"calibration_offset {h.offset!r}, found {int(np.isinf(values).sum())} infinite"
            )
            continue
        physical[c] = values
        kind = qc.signal_state(values)
        if kind != "ok":
            if c in sc.varying_channels:
                problems.append(qc.describe_state(c, kind, values, error_level=h.error_level))
            else:
                flags.append(f"{kind}_{c}")
    return physical, masked_total, saturated_total


def _canonical_signals(props, sc, physical, grid, problems):
    """Lift, forces, angle, plow height and the beds ahead of / behind the tip, on the grid."""
    data = {}
    if "force_a" in physical and "force_b" in physical:
        fa, fb = (
            grid.moved(physical["force_a"], "force_a"),
            grid.moved(physical["force_b"], "force_b"),
        )
        data["lift"] = fa + fb
        data["force_a"], data["force_b"] = fa, fb
    else:
        for c in ("force_a", "force_b"):
            if c in physical:
                data[c] = grid.moved(physical[c], c)
    if "angle" in physical:
        data["angle"] = grid.moved(physical["angle"], "angle")
    if sc.rig == "stage":
        data["plow_height"] = grid.moved(physical["stage_command"], "stage_command")
    else:
        # y = arm_length sin(angle) (+ a constant the rig does not record).
        data["plow_height"] = float(props["arm_length"]) * np.sin(data["angle"])
    velocity = float(props["velocity"])
    n = grid.time.size
    for c, var, sign, offset_key in (
        ("telemeter_front", "bed_ahead", 1.0, "telemeter_front_offset"),
        ("telemeter_rear", "bed_behind", -1.0, "telemeter_rear_offset"),
    ):
        if c not in physical:
            continue
        h = -physical[c]
        if np.any(np.isfinite(h)):
            h = h - np.nanmean(h)
        # bed_ahead(t) = h_front(t - d_front / v); bed_behind(t) = h_rear(t + d_rear / v).
        with np.errstate(over="ignore"):
            shift_s = sign * float(props[offset_key]) / velocity
        data[var] = grid.moved(h, c, shift_s)
        if c in sc.varying_channels and not np.any(np.isfinite(data[var])):
            problems.append(
                f"variable '{var}': expected valid samples after the telemeter shift of "
                f"{abs(shift_s):.4g} s ({offset_key} = {props[offset_key]} m / velocity = "
                f"{velocity} m s-1), found none (record of {n} samples = {n * grid.dt:.4g} s)"
            )
    return data


def _laps(props, physical, grid, flags):
    """Lap number and track position from the lap pulses."""
    if "lap_index" in physical:
        lap_time = grid.starts["lap_index"] + grid.dt * np.arange(grid.time.size)
        crossings = lap_crossings(physical["lap_index"], lap_time)
    else:
        crossings = np.empty(0)
    if crossings.size == 0:
        flags.append("no_lap_pulse")
    return lap_and_position(
        grid.time, crossings, float(props["velocity"]), float(props["track_length"])
    )


def _extra_channels(raw, names, physical, grid, flags):
    """Channels the rig does not know, in physical units under their own names."""
    extras = {}
    for c in names:
        if c in KNOWN_CHANNELS:
            continue
        h = raw.headers[c]
        if h.si_unit is None:
            flags.append(f"unknown_unit_{c}")
        var = c if c not in _CANONICAL and c not in ("time", "x", "lap") else f"{c}_channel"
        extras[var] = (grid.moved(physical[c], c), h.si_unit or h.physical_unit, c)
    return extras


def _assemble(raw, props, grid, lap, x, data, extras, flags, counts):
    """The dataset: coords, canonical then extra variables, run properties and provenance attrs."""
    coords = {
        "time": ("time", grid.time, _var_attrs("time")),
        "x": ("time", x.astype(np.float64), _var_attrs("x")),
        "lap": ("time", lap, _var_attrs("lap")),
    }
    variables = {}
    for var in _CANONICAL:
        if var in data:
            variables[var] = ("time", np.asarray(data[var], dtype=np.float64), _var_attrs(var))
    for var, (values, unit, channel) in extras.items():
        variables[var] = (
            "time",
            np.asarray(values, dtype=np.float64),
            {"units": unit, "long_name": f"extra channel {channel}", "symbol": channel},
        )
    masked, saturated = counts
    provenance = {
        "calibrations": json.dumps(
            {c: raw.headers[c].calibration() for c in raw.volts}, sort_keys=True
        ),
        "qc_flags": json.dumps(list(dict.fromkeys(flags))),
        "qc_masked_samples": int(masked),
        "qc_cropped_samples": int(raw.cropped_samples),
        "qc_saturated_samples": int(saturated),
        "source_file": raw.path.name,
        "source_sha256": raw.sha256,
        "reader": raw.reader,
        "washfit_version": washfit.__version__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    provenance.update({k: attr_value(v) for k, v in raw.extra_attrs.items()})
    attrs = {}
    for key, value in props.items():
        # A run property named like one of washfit's own attrs is kept, under another name.
        name = f"property_{key}" if key in provenance else str(key)
        if name != key:
            flags.append(f"renamed_property_{key}")
        attrs[name] = attr_value(value)
    provenance["qc_flags"] = json.dumps(list(dict.fromkeys(flags)))
    attrs.update(provenance)
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def _var_attrs(name):
    spec = schema.variable_spec(name)
    return {"units": spec["units"], "long_name": spec["long_name"], "symbol": spec["symbol"]}
