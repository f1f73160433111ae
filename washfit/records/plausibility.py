"""Physical plausibility of what a run measures: the ranges of ``data_schema/plausibility.json``.

A unit that converts is not always the right one: a sidecar whose ``stage_command`` says "mm" on
data in metres passes every schema check and gives chi = 900; ``force_a`` in "kN" gives mu = 293.
:func:`check_run` compares a run's results (chi, mu, |H|/v, |G|, the reference's amplitude against
the imposed one, the track length) with their plausible ranges; :func:`check_quantity` does it
for one value (a scan's height spread). Each value off its range is a :class:`Problem` naming the
quantity, the factor it is off by when that is a power of ten, and the unit that would explain
it (the channel's ``physical_unit`` or the run property, a prefixed unit first).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

from washfit.records._paths import schema_file

__all__ = ["Problem", "check_quantity", "check_run", "ranges"]


@dataclass(frozen=True)
class Problem:
    """A value outside its plausible range.

    Attributes
    ----------
    quantity : str
        Its name in plausibility.json (``chi``, ``mu``, ...). [-]
    value : float
        The value. [the quantity's unit]
    message : str
        The value, the range, the factor and the likely unit, in words. [-]
    """

    quantity: str
    value: float
    message: str

    @property
    def flag(self):
        """The QC flag of the run: ``implausible_<quantity>``."""
        return f"implausible_{self.quantity}"


@functools.lru_cache(maxsize=1)
def ranges():
    """Return data_schema/plausibility.json, checked against its schema.

    Returns
    -------
    dict
        ``{"quantities": {name: spec}, "units": {si_unit: {symbol: factor}}}``. [-]

    Raises
    ------
    washfit.core.errors.SchemaError
        When the file breaks plausibility.schema.json (every problem named).
    """
    import jsonschema

    from washfit.core.errors import SchemaError

    with open(schema_file("plausibility.json"), encoding="utf-8") as fh:
        data = json.load(fh)
    with open(schema_file("plausibility.schema.json"), encoding="utf-8") as fh:
        schema = json.load(fh)
    errors = [
        f"{'/'.join(map(str, e.absolute_path)) or 'the file'}: {e.message}"
        for e in jsonschema.Draft202012Validator(schema).iter_errors(data)
    ]
    if errors:
        raise SchemaError(f"data_schema/plausibility.json: {'; '.join(errors)}")
    return data


def _number(x):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        try:
            x = float(x)
        except (TypeError, ValueError):
            return None
    x = float(x)
    return x if math.isfinite(x) else None


def _abs2(row, re, im):
    a, b = _number(row.get(re)), _number(row.get(im))
    return None if a is None or b is None else math.hypot(a, b)


def _values(row, attrs):
    # The quantities of plausibility.json a run has, from its runs.csv row and its attrs.
    v = _number(row.get("velocity", attrs.get("velocity")))
    h = _abs2(row, "H_re", "H_im")
    ref = _abs2(row, "ref_re", "ref_im")
    amp = _number(attrs.get("excitation_amplitude"))
    return {
        "chi": _number(row.get("chi")),
        "mu": _number(row.get("mu")),
        "H_over_v": h / v if h is not None and v else None,
        "G": _abs2(row, "G_re", "G_im"),
        "reference_amplitude": ref / amp if ref is not None and amp else None,
        "track_length": _number(attrs.get("track_length")),
    }


def _declared(attrs):
    # {channel: (physical_unit, si_unit, si_factor)} from the dataset's calibrations attr.
    try:
        cal = json.loads(attrs.get("calibrations") or "{}")
    except (TypeError, ValueError):
        return {}
    out = {}
    for name, c in cal.items() if isinstance(cal, dict) else ():
        if isinstance(c, dict) and _number(c.get("si_factor")):
            out[name] = (str(c.get("physical_unit")), str(c.get("si_unit")), float(c["si_factor"]))
    return out


def _property_units():
    from washfit.records.schema import load_schema

    props = load_schema("run_properties")["properties"]
    return {k: p.get("x-unit") for k, p in props.items() if isinstance(p, dict)}


def check_run(row, attrs):
    """The run's results that lie outside their plausible range.

    Parameters
    ----------
    row : dict
        The run's runs.csv row (chi, mu, H_re, H_im, G_re, G_im, ref_re, ref_im, velocity,
        scene). [-]
    attrs : dict
        The run dataset's attrs (its properties and ``calibrations``). [-]

    Returns
    -------
    list of Problem
        Empty when every quantity the run has is plausible. [-]
    """
    scene = row.get("scene") or attrs.get("scene")
    declared = _declared(attrs)
    from washfit.records.schema import scene as scene_entry
    from washfit.records.schema import scene_names

    reference = scene_entry(scene).reference_channel if scene in scene_names() else None
    props = {}
    for name, value in attrs.items():
        if _number(value) is not None:
            props[name] = _number(value)
    problems = []
    specs = ranges()["quantities"]
    for name, value in _values(row, attrs).items():
        spec = specs.get(name)
        if spec is None or value is None:
            continue
        if spec["scenes"] is not None and scene not in spec["scenes"]:
            continue
        p = check_quantity(name, value, declared, props, reference)
        if p is not None:
            problems.append(p)
    return problems


def check_quantity(name, value, declared=None, properties=None, reference=None):
    """Whether one value of quantity `name` is plausible.

    Parameters
    ----------
    name : str
        A quantity of plausibility.json. [-]
    value : float
        Its value. [the quantity's unit]
    declared : dict, optional
        ``{channel or "height_unit": (unit as given, SI unit, factor to SI)}``: the units the
        value was converted with (named when a prefix would explain the value). [-]
    properties : dict, optional
        The run's numeric properties (named when in another unit would explain it). [-]
    reference : str, optional
        The scene's reference channel (for ``reference_channel`` in depends_on). [-]

    Returns
    -------
    Problem or None
    """
    spec = ranges()["quantities"][name]
    lo, hi = spec["range"]
    if lo <= value <= hi:
        return None
    unit = "" if spec["unit"] == "1" else f" {spec['unit']}"
    text = (
        f"{name} = {value:.4g}{unit} is outside its plausible range [{lo:g}, {hi:g}]{unit} "
        "(data_schema/plausibility.json)"
    )
    declared = declared or {}
    likely, factor = _prefixed(value, spec, declared, reference)
    if not likely:
        factor = _factor(value, spec)
        if factor is not None:
            likely = _likely_units(
                factor, spec["depends_on"], declared, properties or {}, reference
            )
    if factor is not None:
        text += (
            f", about {max(factor, 1 / factor):g} times too {'large' if factor > 1 else 'small'}"
        )
    if likely:
        text += ": likely " + " or ".join(likely)
    return Problem(name, float(value), text)


def _prefixed(value, spec, declared, reference):
    # A channel given in a prefixed unit (mm, kN) whose SI reading would put `value` in range:
    # the common mistake, named first. The factor is that prefix's (exact for a quantity of that
    # channel alone; of the right order for a sum, force_a + force_b).
    lo, hi = spec["range"]
    found, factor = [], None
    for dep, e in spec["depends_on"].items():
        dep = reference if dep == "reference_channel" else dep
        if dep not in declared:
            continue
        given, si, scale = declared[dep]
        if math.isclose(scale, 1.0) or given == si:
            continue
        if lo <= value * scale ** (-e) <= hi:
            found.append(_unit_text(dep, given, si))
            factor = factor or scale**e
    return found, factor


def _unit_text(dep, given, sym):
    if dep == "height_unit":
        return f"the height unit '{given}' (the heights look like {sym})"
    return f"{dep}'s physical_unit '{given}' (the data look like {sym})"


def _factor(value, spec):
    # The power of ten `value` is off its typical value by (within a factor 2), when dividing
    # by it lands in range.
    if value <= 0:
        return None
    off = math.log10(value / spec["typical"])
    k = round(off)
    lo, hi = spec["range"]
    if k == 0 or abs(off - k) > 0.3 or not lo <= value / 10.0**k <= hi:
        return None
    return 10.0**k


def _symbol(units, si, scale):
    # The unit of SI unit `si` whose factor to it is `scale` (within 1e-6), or None.
    for sym, f in units.get(si, {}).items():
        if sym != "description" and math.isclose(f, scale, rel_tol=1e-6):
            return sym
    return None


def _likely_units(factor, depends_on, declared, properties, reference):
    # Which unit would explain a value `factor` times off: for each thing it depends on (to the
    # power e), the unit it would have had to be given in. A prefixed unit given (mm, kN) comes
    # first: a wrong prefix is the common mistake.
    units = ranges()["units"]
    first, then = [], []
    prop_units = None
    for dep, e in depends_on.items():
        off = factor ** (1.0 / e)  # how many times too large the dependency's value is
        if dep == "reference_channel":
            dep = reference
        if dep in declared:
            given, si, scale = declared[dep]
            sym = _symbol(units, si, scale / off)
            if sym is None or sym == given:
                continue
            (first if not math.isclose(scale, 1.0) else then).append(_unit_text(dep, given, sym))
        elif dep in properties:
            if prop_units is None:
                prop_units = _property_units()
            si = prop_units.get(dep)
            sym = _symbol(units, si, 1.0 / off) if si else None
            if sym is None or sym == si:
                continue
            then.append(f"{dep} = {properties[dep]:g} (it looks like {sym}, not {si})")
    return first if first else then[:2]
