"""A lab's own files as washfit runs: the layout file (TOML) and the logbook (CSV).

The layout file (``data_schema/layout.schema.json``; the manual's "bring your own rig") says, for
each of the rig's channels, where it is in the lab's files (a TDMS ``group/channel``, a CSV
column, a MAT variable; by exact name or ``{pattern = "regex"}``), the unit of its raw samples
and the calibration to physical units (physical = slope raw + offset); the rig's fixed properties
with their units; and, for each run property, where it comes from: a ``constant``, a ``logbook``
column, a ``file`` property or a part of the ``file_name``, with its unit. The logbook
(:mod:`washfit.io.logbook`) lists the runs, one row per file (relative to the logbook), the
conditions in columns whose headers carry their units (``velocity [km h-1]``).

:func:`map_run` reads one file with them into the :class:`~washfit.io.header.RawRun` every
reader returns; the canonical run dataset follows as for washfit's own layouts. Nothing is
guessed: every mistake (a channel not in the file, a unit of the wrong dimension, a condition
missing from the logbook) is listed, naming the file, the layout's line and key or the logbook's
line and column, and the run is not read at all.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washfit.core.errors import RunSchemaError, WashfitError
from washfit.io._files import read_bytes
from washfit.io.header import RawRun
from washfit.io.sources import read_source
from washfit.io.units import convert, dimension_text, factor_to, parse_unit
from washfit.records import schema

__all__ = [
    "DERIVED_PROPERTIES",
    "Layout",
    "LayoutError",
    "lap_speed_problem",
    "load_layout",
    "map_run",
    "read_mapped",
]

#: Properties a layout may give that washfit derives a run property from:
#: excitation_frequency f [Hz] -> excitation_wavenumber = 2 pi f / velocity [m-1].
DERIVED_PROPERTIES = {"excitation_frequency": "Hz"}

_SOURCES = ("constant", "logbook", "file", "file_name")


class LayoutError(WashfitError, ValueError):
    """A layout file (or a logbook read with it) is wrong; every problem is listed.

    Parameters
    ----------
    path : str or path-like
        The layout file or logbook at fault.
    problems : list of str
        Each naming the line and the key (or column), what was expected and what was found.
    """

    def __init__(self, path, problems):
        self.path = str(path)
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{self.path}: {len(self.problems)} problem(s):\n{lines}")

    def __reduce__(self):
        return (type(self), (self.path, self.problems))


def _line_of(text, keys):
    """The line (1-based) where the key path `keys` is written in a TOML text.

    The key's own line; else the line of its deepest enclosing table or inline table (a key
    that is missing is reported where it belongs); 0 when none is found.
    """
    keys = tuple(keys)
    best, depth, current = 0, -1, ()
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        head = re.fullmatch(r"\[\[?\s*([^\]]+?)\s*\]\]?", line)
        if head:
            current = tuple(p.strip().strip('"') for p in head.group(1).split("."))
            path = current
        else:
            mt = re.match(r'"?([^"=]+?)"?\s*=', line)
            if not mt:
                continue
            path = current + tuple(p.strip().strip('"') for p in mt.group(1).split("."))
        if path == keys:
            return n
        if len(path) < len(keys) and path == keys[: len(path)] and len(path) > depth:
            best, depth = n, len(path)
    return best


@dataclass
class Layout:
    """A layout file as read and checked.

    Attributes
    ----------
    path : pathlib.Path
    sha256 : str
    text : str
        The file's text (for line numbers). [-]
    channels : dict
        {rig channel: its table}. [-]
    properties : dict
        {run property: {source: ..., "unit": ...}}, the ``[rig]`` values as constants. [-]
    time : dict
        The ``[time]`` table. [-]
    logbook_file_column : str
        The logbook column naming each run's file. [-]
    """

    path: Path
    sha256: str
    text: str
    channels: dict
    properties: dict
    time: dict
    logbook_file_column: str = "file"

    def where(self, *keys):
        """``"NAME line N [a.b.c]"``: where a key is written, for messages.

        Parameters
        ----------
        *keys : str
            The key path. [-]

        Returns
        -------
        str
        """
        n = _line_of(self.text, keys)
        at = f" line {n}" if n else ""
        return f"layout {self.path.name}{at} [{'.'.join(keys)}]"

    def logbook_columns(self):
        """{logbook column: run property} of the properties taken from the logbook.

        Returns
        -------
        dict
        """
        return {
            spec["logbook"]: name for name, spec in self.properties.items() if "logbook" in spec
        }


def _target_unit(name):
    """The unit a run property is held in (the schema's x-unit; Hz for a derived one)."""
    if name in DERIVED_PROPERTIES:
        return DERIVED_PROPERTIES[name]
    spec = schema.load_schema("run_properties")["properties"].get(name)
    return None if spec is None else spec.get("x-unit")


def _is_number_property(name):
    if name in DERIVED_PROPERTIES:
        return True
    spec = schema.load_schema("run_properties")["properties"].get(name)
    return bool(spec) and spec.get("type") in ("number", "integer")


def load_layout(path):
    """Read and check a layout file.

    Parameters
    ----------
    path : str or path-like
        The layout file (TOML). [-]

    Returns
    -------
    Layout

    Raises
    ------
    LayoutError
        Listing every problem, each with its line and key: not TOML, against the schema
        (``data_schema/layout.schema.json``), a channel washfit does not know, a unit unknown
        or of the wrong dimension, a bad pattern, a property with no or two sources.
    RunFormatError
        When the file cannot be read.
    """
    import jsonschema

    path = Path(path)
    data, digest = read_bytes(path, digest=True)
    text = data.decode("utf-8", errors="replace")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise LayoutError(path, [f"not valid TOML: {exc}"]) from None
    layout_table = doc.get("layout")
    if isinstance(layout_table, dict) and layout_table.get("proposal"):
        raise LayoutError(
            path,
            [
                (
                    f"line {_line_of(text, ['layout', 'proposal'])} [layout.proposal]: this "
                    "layout is still a proposal (washfit inspect --suggest-layout): check every "
                    "line, then set proposal = false"
                )
            ],
        )
    problems = []
    validator = jsonschema.Draft202012Validator(schema.load_schema("layout"))
    for err in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.path))):
        keys = [str(k) for k in err.path]
        n = _line_of(text, keys)
        problems.append(f"line {n} [{'.'.join(keys) or '(top)'}]: {err.message}")
    if problems:
        raise LayoutError(path, problems)
    layout = Layout(
        path=path,
        sha256=digest,
        text=text,
        channels=doc.get("channels", {}),
        properties={},
        time=doc.get("time", {}),
        logbook_file_column=doc.get("logbook", {}).get("file", "file"),
    )
    problems += _check_channels(layout)
    for name, value in doc.get("rig", {}).items():
        layout.properties[name] = {"constant": value["value"], "unit": value["unit"], "_key": "rig"}
    for name, spec in doc.get("properties", {}).items():
        if name in layout.properties:
            problems.append(
                f"{layout.where('properties', name)}: also given in [rig]; give it once"
            )
        layout.properties[name] = {**spec, "_key": "properties"}
    problems += _check_properties(layout)
    if problems:
        raise LayoutError(path, problems)
    return layout


def _check_channels(layout):
    problems = []
    known = schema.rig_channels()
    for name, spec in layout.channels.items():
        if name not in known:
            problems.append(
                f"{layout.where('channels', name)}: expected one of the rig's channels "
                f"({', '.join(known)}), found {name!r}"
            )
            continue
        if not any(k in spec for k in ("tdms", "csv", "mat")):
            problems.append(
                f"{layout.where('channels', name)}: expected where the channel is (tdms, csv "
                "or mat), found none"
            )
        for fmt in ("tdms", "csv", "mat"):
            src = spec.get(fmt)
            if isinstance(src, dict):
                try:
                    re.compile(src["pattern"])
                except re.error as exc:
                    problems.append(
                        f"{layout.where('channels', name, fmt)}: not a valid pattern: {exc}"
                    )
        raw = parse_unit(spec["raw_unit"])
        if raw is None or raw[1] != {"V": 1}:
            what = "unknown" if raw is None else dimension_text(raw[1])
            problems.append(
                f"{layout.where('channels', name, 'raw_unit')}: expected a voltage (V, mV) as "
                f"the DAQ records it, found {spec['raw_unit']!r} ({what})"
            )
        want = schema.channel_spec(name)["physical_unit"]
        factor, why = factor_to(spec["unit"], want)
        if factor is None:
            problems.append(
                f"{layout.where('channels', name, 'unit')}: expected a unit convertible to "
                f"{want!r} (channel {name}), found {spec['unit']!r}: {why}"
            )
        if (
            "slope" not in spec
            and raw is not None
            and factor_to(spec["raw_unit"], spec["unit"])[0] is None
        ):
            problems.append(
                f"{layout.where('channels', name)}: expected a 'slope' [{spec['unit']} per "
                f"{spec['raw_unit']}] (physical = slope raw + offset), found none"
            )
        for key in ("slope", "offset", "error_level"):
            v = spec.get(key)
            if v is not None and (not math.isfinite(v) or (key == "slope" and v == 0)):
                problems.append(
                    f"{layout.where('channels', name, key)}: expected a finite number"
                    f"{' other than 0' if key == 'slope' else ''}, found {v!r}"
                )
    return problems


def _check_properties(layout):
    problems = []
    for name, spec in layout.properties.items():
        key = spec["_key"]
        given = [s for s in _SOURCES if s in spec]
        if key == "properties" and len(given) != 1:
            problems.append(
                f"{layout.where(key, name)}: expected one source ({', '.join(_SOURCES)}), "
                f"found {', '.join(given) or 'none'}"
            )
            continue
        if "file_name" in spec:
            try:
                rx = re.compile(spec["file_name"])
            except re.error as exc:
                problems.append(f"{layout.where(key, name, 'file_name')}: not a pattern: {exc}")
                continue
            if rx.groups > 1 and "value" not in rx.groupindex:
                problems.append(
                    f"{layout.where(key, name, 'file_name')}: expected one group (or a group "
                    f"named 'value'), found {rx.groups}"
                )
        target = _target_unit(name)
        unit = spec.get("unit")
        if unit is not None and target is not None:
            factor, why = factor_to(unit, target)
            if factor is None:
                at = (
                    layout.where(key, name, "unit")
                    if key == "properties"
                    else layout.where(key, name)
                )
                problems.append(
                    f"{at}: expected a unit convertible to {target!r} (property {name}), found "
                    f"{unit!r}: {why}"
                )
        elif unit is not None and parse_unit(unit) is None:
            problems.append(f"{layout.where(key, name, 'unit')}: unknown unit {unit!r}")
    return problems


# --------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------


def _find(sf, layout, name, problems, table=None):
    """The signal of rig channel `name` in the file, or None (a problem then says why).

    `table` (default: the channel's ``[channels.NAME]``) is the layout table naming it.
    """
    keys = ("channels", name) if table is None else (table,)
    spec = layout.channels[name] if table is None else layout.time
    src = spec.get(sf.kind)
    if src is None:
        problems.append(
            f"{_what(name, table)}: {layout.where(*keys)} says where it is in "
            f"{', '.join(k for k in ('tdms', 'csv', 'mat') if k in spec)} files, not in "
            f"{sf.kind} files like {sf.path.name}: add '{sf.kind} = ...'"
        )
        return None
    names = list(sf.signals)
    if isinstance(src, str):
        hits = [n for n in names if n == src]
        if not hits and sf.kind == "csv":  # a column named without its unit
            hits = [n for n in names if _bare(n) == src]
        what = repr(src)
    else:
        rx = re.compile(src["pattern"])
        hits = [n for n in names if rx.fullmatch(n)]
        what = f"pattern {src['pattern']!r}"
    if len(hits) == 1:
        return sf.signals[hits[0]]
    has = ", ".join(repr(n) for n in names) or "none"
    if not hits:
        problems.append(
            f"{_what(name, table)}: {layout.where(*keys, sf.kind)} = {what}: no such "
            f"signal in {sf.path.name} (it has: {has})"
        )
    else:
        problems.append(
            f"{_what(name, table)}: {layout.where(*keys, sf.kind)} = {what} matches "
            f"{len(hits)} signals of {sf.path.name} ({', '.join(map(repr, hits))}): make it "
            "match one"
        )
    return None


def _what(name, table):
    return f"channel '{name}'" if table is None else name


def _bare(header):
    from washfit.core.units import header_parts

    return header_parts(header, accept=lambda u: parse_unit(u) is not None)[0]


def _channel_props(sig, spec, layout, name, sf, problems):
    """The rig's channel properties (volts, slope per volt) of a mapped signal, or None."""
    to_volt = float(parse_unit(spec["raw_unit"])[0])
    if sig.unit is not None:
        declared = parse_unit(sig.unit)
        if (
            declared is None
            or not math.isclose(declared[0], to_volt, rel_tol=1e-12)
            or declared[1] != {"V": 1}
        ):
            problems.append(
                f"channel '{name}': {sf.path.name} declares signal {sig.name!r} in "
                f"{sig.unit!r}, but {layout.where('channels', name, 'raw_unit')} says "
                f"{spec['raw_unit']!r}: correct the layout (or the file)"
            )
            return None
    phys_factor = 1.0
    slope = spec.get("slope")
    if slope is None:
        slope = float(factor_to(spec["raw_unit"], spec["unit"])[0])
    props = {
        "calibration_slope": float(slope) / to_volt,  # per volt: the samples are turned into V
        "calibration_offset": float(spec.get("offset", 0.0)),
        "physical_unit": spec["unit"],
        "unit_string": "V",
        "layout_source": sig.name,
        "layout_raw_unit": spec["raw_unit"],
    }
    if spec["unit"] not in ("N", "m", "rad", "V") and _udunits_name(spec["unit"]) is None:
        # A unit header.to_udunits does not spell (e.g. "kN m-0"): calibrate to SI here.
        phys_factor = float(parse_unit(spec["unit"])[0])
        props["calibration_slope"] *= phys_factor
        props["calibration_offset"] *= phys_factor
        props["physical_unit"] = schema.channel_spec(name)["physical_unit"]
    if "error_level" in spec:
        props["error_level"] = float(spec["error_level"]) * to_volt
    return props


def _udunits_name(unit):
    from washfit.io.header import to_udunits

    return to_udunits(unit)


def _timing(sf, layout, signals, problems):
    """(time array or None, {channel: (increment, start)}); TDMS uses its wf_ properties."""
    spec = layout.time.get(sf.kind)
    if spec is None and sf.kind == "tdms":
        timing = {}
        for name, sig in signals.items():
            if sig.increment is None or sig.increment <= 0:
                problems.append(
                    f"channel '{name}': signal {sig.name!r} of {sf.path.name} has no wf_increment"
                    f"; give the time in {layout.where('time')} (tdms = ...)"
                )
                continue
            timing[name] = (sig.increment, sig.start or 0.0)
        return None, timing
    if spec is None:
        problems.append(
            f"time: {layout.where('time')} says where the sample times are in "
            f"{', '.join(layout.time) or 'no'} files, not in {sf.kind} files like "
            f"{sf.path.name}: add '{sf.kind} = ...'"
        )
        return None, {}
    sig = _find(sf, layout, "time", problems, table="time")
    if sig is None:
        return None, {}
    # The unit the file names (a CSV header's) is the times'; the layout's is for the others.
    unit = sig.unit or layout.time.get("unit")
    if unit is None:
        problems.append(
            f"time: {layout.where('time')}: expected the unit of {sig.name!r} ('unit = \"s\"' "
            "or a header unit), found none"
        )
        return None, {}
    factor, why = factor_to(unit, "s")
    if factor is None:
        problems.append(f"time: {layout.where('time', 'unit')}: {why}")
        return None, {}
    from washfit.io.csvjson import _time_problem

    t = sig.values * float(factor)
    bad = _time_problem(t) if t.size >= 2 else "expected at least 2 samples"
    if bad:
        problems.append(f"time: signal {sig.name!r} of {sf.path.name}: {bad}")
        return None, {}
    return t, {"_time": sig.name}


def _cell(row, column):
    # An empty cell: the run has no such condition (a scene that needs it says so).
    value = row["cells"].get(column)
    if value is None or str(value).strip() == "":
        return None
    return str(value).strip()


def _text_value(name, value):
    """A property that is not a number of the schema: text, or a number written as text."""
    if name in ("run_id", "campaign", "scene") or not isinstance(value, str):
        return str(value) if name in ("run_id", "campaign", "scene") else value
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            continue
    return value


def _property_value(name, spec, sf, row, logbook, layout, problems):
    """(value in the schema's unit, or None when a problem says why)."""
    where = layout.where(spec["_key"], name)
    unit = spec.get("unit")
    if "constant" in spec:
        value = spec["constant"]
    elif "logbook" in spec:
        if row is None:
            return None  # no logbook (or no row): said once, by map_run
        column = spec["logbook"]
        value = _cell(row, column)
        if value is None:
            return None
        header_unit = logbook.units.get(column)
        if header_unit is not None and unit is not None:
            f, _ = factor_to(header_unit, unit)
            if f is None or not math.isclose(f, 1.0, rel_tol=1e-12):
                problems.append(
                    f"property '{name}': {logbook.path.name} column {column!r} is in "
                    f"{header_unit!r}, {where} says {unit!r}: they must agree (or drop one)"
                )
                return None
        unit = header_unit or unit
    elif "file" in spec:
        key = spec["file"]
        if key not in sf.properties:
            has = ", ".join(map(repr, sf.properties)) or "none"
            problems.append(
                f"property '{name}': {where} = file {key!r}: no such property in "
                f"{sf.path.name} (it has: {has})"
            )
            return None
        value = sf.properties[key]
    else:
        rx = re.compile(spec["file_name"])
        mt = rx.search(sf.path.stem)
        if mt is None:
            problems.append(
                f"property '{name}': {where} file_name {spec['file_name']!r} does not match "
                f"the name {sf.path.stem!r}"
            )
            return None
        value = mt.group("value") if "value" in rx.groupindex else mt.group(rx.groups and 1)
    if not _is_number_property(name):
        return _text_value(name, value)
    try:
        number = float(value)
        text = value if isinstance(value, str) else repr(number)
    except (TypeError, ValueError):
        at = (
            f"{logbook.path.name} line {row['line']} column {spec['logbook']!r}"
            if "logbook" in spec
            else where
        )
        problems.append(f"property '{name}': expected a number at {at}, found {value!r}")
        return None
    target = _target_unit(name)
    if target is not None:
        if unit is None:
            problems.append(
                f"property '{name}': expected its unit (convertible to {target!r}) in {where} "
                "or the logbook's header, found none"
            )
            return None
        factor, why = factor_to(unit, target)
        if factor is None:
            src = f"{logbook.path.name} column {spec['logbook']!r}" if "logbook" in spec else where
            problems.append(f"property '{name}': {src}: {why}")
            return None
        number = convert(text, factor)
    elif unit is not None:
        number = convert(text, parse_unit(unit)[0])
    return int(number) if name == "n_laps" else number


def map_run(path, layout, logbook=None):
    """Read a lab's file with a layout (and its logbook row) into a raw run.

    Parameters
    ----------
    path : str or path-like
        The run file (TDMS, CSV or .mat). [-]
    layout : Layout or str or path-like
        The layout (or its file). [-]
    logbook : washfit.io.logbook.Logbook, optional
        The logbook holding the run's row (required when a property comes from it). [-]

    Returns
    -------
    RawRun
        The rig's channels in volts with their calibrations, the run properties in the schema's
        units, reader the file's format (``layout_file`` among the attrs).

    Raises
    ------
    RunFormatError
        When the file cannot be read.
    RunSchemaError
        Listing every mapping problem (channel, unit, property, time), each naming the file and
        the layout's line and key or the logbook's line and column; no part of the run is read.
    LayoutError
        When the layout file is wrong.
    """
    path = Path(path)
    if not isinstance(layout, Layout):
        layout = load_layout(layout)
    sf = read_source(path)
    problems = []
    row = logbook.row_for(path, problems) if logbook is not None else None
    if logbook is None and layout.logbook_columns():
        names = ", ".join(layout.logbook_columns().values())
        problems.append(
            f"properties {names}: {layout.path.name} takes them from a logbook; give the "
            "logbook (as the path, or --logbook LOGBOOK)"
        )
    signals, chan_props = {}, {}
    for name, spec in layout.channels.items():
        sig = _find(sf, layout, name, problems)
        if sig is None:
            continue
        props = _channel_props(sig, spec, layout, name, sf, problems)
        if props is not None:
            signals[name], chan_props[name] = sig, props
    time, timing = _timing(sf, layout, signals, problems)
    props = {}
    for name, spec in layout.properties.items():
        value = _property_value(name, spec, sf, row, logbook, layout, problems)
        if value is not None:
            props[name] = value
    if "excitation_frequency" in props:
        f = props.pop("excitation_frequency")
        v = props.get("velocity")
        if isinstance(v, float) and v > 0:
            props["excitation_wavenumber"] = 2 * math.pi * f / v
    if "sample_rate" not in props:
        dt = (time[-1] - time[0]) / (time.size - 1) if time is not None else None
        dt = dt if dt is not None else next(iter(timing.values()), (None,))[0]
        if dt:
            props["sample_rate"] = _round_rate(1.0 / dt)
    problems += _missing_properties(props, layout, row, logbook)
    if problems:
        raise RunSchemaError(path, problems)
    return _raw_run(sf, layout, logbook, row, signals, chan_props, time, timing, props)


def _round_rate(rate):
    # A rate computed from a time column: the integer (or 1/1000) it is within 1e-9 of.
    for q in (1.0, 1e-3):
        r = round(rate / q) * q
        if abs(r - rate) <= 1e-9 * rate:
            return r
    return rate


def _missing_properties(props, layout, row, logbook):
    scene = props.get("scene")
    if scene not in schema.scene_names():
        return []  # the schema names the scene's problem
    need = set(schema.load_schema("run_properties")["required"]) | set(
        schema.scene(scene).required_properties
    )
    if "excitation_frequency" in layout.properties:
        need = {"excitation_frequency" if p == "excitation_wavenumber" else p for p in need}
    out = []
    have = set(props) | ({"excitation_frequency"} if "excitation_wavenumber" in props else set())
    for p in sorted(need - have):
        spec = layout.properties.get(p)
        if spec is None:
            out.append(
                f"property '{p}': needed by scene '{scene}', not in {layout.where('properties')} "
                "(or [rig]): say where it comes from"
            )
        elif "logbook" in spec and row is not None:
            out.append(
                f"property '{p}': needed by scene '{scene}', but {logbook.path.name} line "
                f"{row['line']} column {spec['logbook']!r} is empty"
            )
    return out


def _raw_run(sf, layout, logbook, row, signals, chan_props, time, timing, props):
    from washfit.io.header import ChannelHeader

    headers, volts = {}, {}
    for name, sig in signals.items():
        cp = dict(chan_props[name])
        if name in timing:
            cp["wf_increment"], cp["wf_start_offset"] = timing[name]
        header, probs = ChannelHeader.from_properties(name, cp, need_timing=time is None)
        if header is None or probs:
            raise RunSchemaError(sf.path, probs or [f"channel '{name}': no usable header"])
        headers[name] = header
        to_volt = float(parse_unit(layout.channels[name]["raw_unit"])[0])
        volts[name] = sig.values * to_volt
    n = min(v.size for v in volts.values()) if volts else 0
    if volts and max(v.size for v in volts.values()) != n:
        sizes = ", ".join(f"{k} {v.size}" for k, v in volts.items())
        raise RunSchemaError(sf.path, [f"channels: expected one length, found {sizes}"])
    mapped = {s.name for s in signals.values()} | {timing.pop("_time", None)}
    extra = {
        "layout_file": layout.path.name,
        "layout_sha256": layout.sha256,
        "layout_unmapped": json.dumps(sorted(set(sf.signals) - mapped)),
    }
    if logbook is not None and row is not None:
        extra.update(
            {
                "logbook_file": logbook.path.name,
                "logbook_sha256": logbook.sha256,
                "logbook_line": int(row["line"]),
            }
        )
    return RawRun(
        path=sf.path,
        reader=sf.kind,
        properties=props,
        headers=headers,
        volts=volts,
        time=time,
        sha256=sf.sha256,
        qc_flags=list(sf.flags),
        cropped_samples=sf.cropped_samples,
        extra_attrs=extra,
    )


def read_mapped(path, layout, logbook=None):
    """Read a lab's file with a layout (and logbook) into the canonical run dataset.

    Parameters
    ----------
    path : str or path-like
        The run file. [-]
    layout : Layout or str or path-like
        The layout. [-]
    logbook : washfit.io.logbook.Logbook or str or path-like, optional
        The logbook (read with `layout` when a path). [-]

    Returns
    -------
    xarray.Dataset
        The canonical run dataset.

    Raises
    ------
    RunFormatError, RunSchemaError, LayoutError
        See :func:`map_run`.
    """
    from washfit.io.canonical import build_dataset
    from washfit.io.logbook import Logbook, load_logbook

    if not isinstance(layout, Layout):
        layout = load_layout(layout)
    if logbook is not None and not isinstance(logbook, Logbook):
        logbook = load_logbook(logbook, layout)
    ds = build_dataset(map_run(path, layout, logbook))
    problem = lap_speed_problem(ds, layout)
    if problem:
        raise RunSchemaError(path, [problem])
    return ds


#: Factors a unit mistake in a velocity or a length makes (km/h read as m/s: 3.6, ...).
_UNIT_SLIPS = {3.6: "km h-1", 1000.0: "mm s-1 or m", 100.0: "cm", 10.0: "dm or mm/cm", 60.0: "min"}


def lap_speed_problem(ds, layout):
    """What is wrong when the lap pulses contradict the velocity and the track length, or "".

    The plow goes round the track in L / v: the laps the pulses time must agree with it (within
    5 %). A velocity or a length in the wrong unit (a logbook's km/h read as m/s) breaks that,
    though every value is in range; the message names the factor found and the unit it suggests,
    as the profile scans do.

    Parameters
    ----------
    ds : xarray.Dataset
        A canonical run dataset (``lap`` counts the pulses). [-]
    layout : Layout
        Its layout (to name where velocity and track_length come from). [-]

    Returns
    -------
    str
        "" when they agree, or when fewer than two pulses time a lap. [-]
    """
    lap = np.asarray(ds["lap"].values)
    t = np.asarray(ds["time"].values)
    steps = t[1:][np.diff(lap) > 0]
    if steps.size < 2:
        return ""
    measured = float(np.median(np.diff(steps)))
    v, length = float(ds.attrs["velocity"]), float(ds.attrs["track_length"])
    expected = length / v
    ratio = measured / expected
    if abs(ratio - 1) <= 0.05:
        return ""
    slip = next(
        (
            f" (x {f:g} or 1/{f:g}: a unit slip? {u})"
            for f, u in _UNIT_SLIPS.items()
            if abs(ratio / f - 1) < 0.05 or abs(ratio * f - 1) < 0.05
        ),
        "",
    )
    src = {
        k: layout.where(layout.properties[k]["_key"], k) if k in layout.properties else k
        for k in ("velocity", "track_length")
    }
    return (
        f"lap pulses: expected a lap every track_length / velocity = {length:.6g} m / "
        f"{v:.6g} m s-1 = {expected:.6g} s, found {measured:.6g} s between pulses, "
        f"{ratio:.4g} times that{slip}: check the units of velocity ({src['velocity']}) and "
        f"track_length ({src['track_length']})"
    )
