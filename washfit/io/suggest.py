"""A starting layout for a lab's file: ``washfit inspect FILE --suggest-layout``.

It lists what the file holds (signals with their units and ranges, timing, properties) as a layout
file marked ``proposal = true``, and proposes a rig channel only where the samples show it: the
channel of lap pulses (two levels, rising edges), and, given the run's logbook row, the one that
oscillates at the logbook's frequency most cleanly (the imposed trajectory, ``stage_command``).
Everything else is left for a person, commented out; :func:`washfit.io.layout.load_layout`
refuses a layout still marked as a proposal.
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.units import header_parts
from washfit.io.sources import read_source
from washfit.io.units import factor_to, parse_unit

__all__ = ["lap_pulse_evidence", "oscillation_fraction", "suggest_layout"]


def lap_pulse_evidence(values):
    """Rising edges of a two-level pulse train, or None when `values` is not one.

    Parameters
    ----------
    values : array_like
        Samples. [any unit]

    Returns
    -------
    int or None
        The number of rising edges when the samples sit at two levels (fewer than 2 % between
        20 % and 80 % of the range, the high level under 30 % of the time) and the edges come
        regularly (at least 3, their intervals within 5 % of each other: one per lap; a
        telemeter's dropouts to its error level come at random); None otherwise. [1]
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 10:
        return None
    lo, hi = float(v.min()), float(v.max())
    if not hi > lo:
        return None
    u = (v - lo) / (hi - lo)
    middle = np.mean((u > 0.2) & (u < 0.8))
    high = np.mean(u >= 0.8)
    rising = np.flatnonzero((u[1:] >= 0.5) & (u[:-1] < 0.5))
    if not (middle < 0.02 and 0 < high < 0.3 and rising.size >= 3):
        return None
    gaps = np.diff(rising)
    if np.ptp(gaps) > 0.05 * np.mean(gaps) + 1:
        return None
    return int(rising.size)


def oscillation_fraction(values, frequency, dt):
    """Fraction of a signal's variance in a sine at `frequency` (least squares over the record).

    Parameters
    ----------
    values : array_like
        Samples. [any unit]
    frequency : float
        Frequency of the sine. [Hz]
    dt : float
        Sample interval. [s]

    Returns
    -------
    float
        In [0, 1]; 0 for a constant signal. [1]
    """
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    t = np.arange(v.size) * dt
    v, t = v[ok] - np.mean(v[ok]), t[ok]
    total = float(np.sum(v * v))
    if total <= 0 or v.size < 4:
        return 0.0
    w = 2 * math.pi * frequency
    design = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(design, v, rcond=None)
    fit = design @ coef
    return float(np.clip(np.sum(fit * fit) / total, 0.0, 1.0))


def _frequency(logbook, path):
    """The run's frequency [Hz] from its logbook row: the one column whose header is in Hz."""
    if logbook is None:
        return None, None
    row = logbook.row_for(path, [])
    if row is None:
        return None, None
    cols = [c for c, u in logbook.units.items() if (factor_to(u, "Hz")[0] is not None)]
    if len(cols) != 1:
        return None, None
    text = str(row["cells"].get(cols[0], "")).strip()
    try:
        f = float(text) * float(factor_to(logbook.units[cols[0]], "Hz")[0])
    except ValueError:
        return None, None
    return (f, cols[0]) if f > 0 else (None, None)


def _dt(sf, signals):
    incs = {s.increment for s in signals.values() if s.increment}
    if len(incs) == 1:
        return incs.pop(), "each channel's wf_increment"
    for s in signals.values():
        base, unit = header_parts(s.name, accept=lambda u: parse_unit(u) is not None)
        f = factor_to(unit, "s")[0] if unit else None
        named = base.lower() in ("t", "time", "temps", "zeit")
        if (f is not None or named) and s.values.size > 2:
            d = np.diff(s.values)
            if np.all(d > 0) and np.ptp(d) <= 1e-6 * np.mean(d):
                return float(np.mean(d)) * float(f or 1), s.name
    return None, None


def _q(text):
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def suggest_layout(path, logbook=None):
    """A proposal of a layout file for a lab's file, as TOML text.

    Parameters
    ----------
    path : str or path-like
        A lab's TDMS, CSV or .mat file. [-]
    logbook : washfit.io.logbook.Logbook, optional
        Its logbook: the run's frequency (the one column in Hz) is then evidence too. [-]

    Returns
    -------
    str
        The layout, ``[layout] proposal = true``, every guess with its evidence in a comment.

    Raises
    ------
    RunFormatError
        When the file cannot be read.
    """
    sf = read_source(path)
    kind, sig = sf.kind, sf.signals
    dt, time_src = _dt(sf, sig)
    freq, freq_col = _frequency(logbook, sf.path)
    out = [
        f"# PROPOSAL written by `washfit inspect {sf.path.name} --suggest-layout`: a starting",
        "# point, not a layout. Check every line against the rig and its notebook, fill in what",
        "# is marked '?', then set proposal = false (washfit refuses a layout still marked so).",
        "[layout]",
        f"name = {_q(sf.path.stem + ' layout')}",
        "proposal = true",
        "",
        "# What the file holds:",
    ]
    for s in sig.values():
        v = s.values[np.isfinite(s.values)]
        rng = f"[{v.min():.6g}, {v.max():.6g}]" if v.size else "all missing"
        out.append(f"#   {s.name!r:32} {s.values.size} samples {rng} {s.unit or 'no unit'}")
    for k, v in sf.properties.items():
        out.append(f"#   property {k!r} = {v!r}")
    out += ["", "[logbook]", 'file = "file"', "", "[time]"]
    if time_src and kind != "tdms":
        out.append(f"{kind} = {_q(time_src)}   # strictly increasing, uniform: {dt:.6g} s")
    elif time_src:
        out.append(f"# TDMS: {time_src} ({dt:.6g} s) gives the time")
    else:
        out.append(f"# {kind} = ?   no time found: name the time column / variable and its unit")
    used = set()
    laps = {n: lap_pulse_evidence(s.values) for n, s in sig.items()}
    laps = {n: e for n, e in laps.items() if e}
    proposals = {}
    if len(laps) == 1:
        name, edges = next(iter(laps.items()))
        proposals["lap_index"] = (name, f"two levels, {edges} rising edge(s): the lap pulses")
    if freq and dt:
        fr = {n: oscillation_fraction(s.values, freq, dt) for n, s in sig.items() if n not in laps}
        fr = {n: f for n, f in fr.items() if n != time_src}
        if fr:
            ranked = sorted(fr, key=fr.get, reverse=True)
            best = ranked[0]
            second = 1 - fr[ranked[1]] if len(ranked) > 1 else 1.0
            # The imposed trajectory is a clean sine: its residual ten times below any other's.
            if fr[best] > 0.9 and (1 - fr[best]) < 0.1 * second:
                proposals["stage_command"] = (
                    best,
                    (
                        f"{100 * fr[best]:.1f} % of its variance at the logbook's {freq_col} = "
                        f"{freq:.6g} Hz: the imposed trajectory"
                    ),
                )
            others = [f"{n!r} {100 * f:.1f} %" for n, f in fr.items() if n != best and f > 0.05]
            if others:
                out.append(f"# also oscillating at {freq:.6g} Hz: {', '.join(others)}")
    for canonical, (name, why) in proposals.items():
        s = sig[name]
        used.add(name)
        out += ["", f"[channels.{canonical}]   # evidence: {why}", f"{kind} = {_q(name)}"]
        raw = (
            s.unit if s.unit and parse_unit(s.unit) and parse_unit(s.unit)[1] == {"V": 1} else None
        )
        out.append(f"raw_unit = {_q(raw)}" if raw else 'raw_unit = "?"   # V or mV?')
        if canonical == "lap_index":
            out.append('unit = "V"')
        else:
            out += [
                'unit = "?"   # mm, m',
                'slope = "?"   # [unit per raw_unit], from the calibration',
            ]
    rest = [n for n in sig if n not in used and n != time_src]
    if rest:
        out += [
            "",
            "# Not recognised; map each to force_a, force_b, telemeter_front, telemeter_rear,",
        ]
        out.append("# angle ... or leave it out (it is then listed in the run's layout_unmapped):")
        for n in rest:
            out.append(f"# [channels.?]  {kind} = {_q(n)}  raw_unit = ?  unit = ?  slope = ?")
    out += ["", "[rig]   # fixed properties, each { value = ..., unit = ... }"]
    for p in (
        "track_length",
        "plow_width",
        "plow_angle",
        "telemeter_front_offset",
        "telemeter_rear_offset",
    ):
        out.append(f"# {p} = {{ value = ?, unit = ? }}")
    out += ["", "[properties]", 'run_id = { file_name = "^(.+)$" }   # the file name']
    out.append("# campaign = { constant = ? }   scene = { constant = ? } or { logbook = ? }")
    if logbook is not None:
        for c in logbook.columns:
            if c == "file":
                continue
            unit = logbook.units.get(c)
            out.append(f"# ? = {{ logbook = {_q(c)} }}   # {unit or 'no unit'}")
    for k in sf.properties:
        out.append(f"# ? = {{ file = {_q(k)} }}")
    return "\n".join(out) + "\n"
