"""The data schema (``data_schema/*.json``) and its validator.

The schema is data: ``run_properties.schema.json`` (the rig's run properties, the channels each
scene needs and the channel header fields) and ``run_dataset.schema.json`` (the canonical run
dataset). Both are JSON Schema (draft 2020-12), checked with ``jsonschema``; a dataset is first
described as a JSON document by :func:`describe`. What JSON Schema cannot say about arrays (time
strictly increasing and uniform, x within the track, laps counting up) is checked here, on the
arrays. Every check collects all problems; each problem names the property or variable, what was
expected and what was found.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import json
import math
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from washfit.core.errors import SchemaError
from washfit.records._paths import schema_dir

__all__ = [
    "SCENES",
    "SCENE_REGISTRY_ENV",
    "SCHEMA_DIR",
    "Scene",
    "channel_header_problems",
    "channel_spec",
    "check_dataset",
    "dataset_problems",
    "describe",
    "load_schema",
    "property_problems",
    "rig_channels",
    "scene",
    "scene_channels",
    "scene_names",
    "scene_registry_path",
    "scene_variables",
    "scene_varying_channels",
    "scenes",
    "scenes_feeding",
    "scenes_routed",
    "scenes_yielding",
    "use_scene_registry",
    "variable_spec",
]


#: Folder holding the schema files (repository root, next to the package).
SCHEMA_DIR = schema_dir()


def load_schema(name):
    """Load one schema file of ``data_schema/``, with what the scene registry adds to it.

    ``run_properties`` gets the scene enum and each scene's required properties (``allOf`` /
    ``if`` / ``then``), ``run_dataset`` each scene's required variables, from the registry
    (:func:`scene_registry_path`); ``scenes`` is the registry's own schema.

    Parameters
    ----------
    name : str
        ``"run_properties"``, ``"run_dataset"`` or ``"scenes"`` (the file ``<name>.schema.json``).

    Returns
    -------
    dict
        The JSON Schema (do not modify: it is cached).

    Raises
    ------
    FileNotFoundError
        When the schema folder is missing (washfit not run from its source tree).
    SchemaError
        When the scene registry breaks ``scenes.schema.json`` or names unknown channels/variables.
    """
    if name in ("run_properties", "run_dataset"):
        return _schema_with_scenes(name, str(scene_registry_path()))
    return _schema_file(name)


@functools.cache
def _schema_file(name):
    path = SCHEMA_DIR / f"{name}.schema.json"
    if not path.is_file():
        raise FileNotFoundError(f"washfit's data schema {path} is missing")
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


@functools.cache
def _schema_with_scenes(name, registry):
    schema = copy.deepcopy(_schema_file(name))
    found = _registry(registry)
    if name == "run_properties":
        schema["properties"]["scene"]["enum"] = list(found)
        schema["allOf"] = [
            _if_scene(s.name, {"required": list(s.required_properties)}) for s in found.values()
        ]
    else:
        schema["allOf"] = [
            _if_scene(
                s.name,
                {"properties": {"data_vars": {"required": list(s.variables)}}},
                inside="attrs",
            )
            for s in found.values()
        ]
    return schema


def _if_scene(scene, then, inside=None):
    cond = {"properties": {"scene": {"const": scene}}, "required": ["scene"]}
    if inside:
        cond = {"properties": {inside: cond}, "required": [inside]}
    return {"if": cond, "then": then}


@functools.cache
def _validator(name, scenes_file=None, scene=None):
    import jsonschema
    from referencing import Registry, Resource

    props = load_schema("run_properties")
    registry = Registry().with_resources(
        [
            ("run_properties.schema.json", Resource.from_contents(props)),
            (props["$id"], Resource.from_contents(props)),
        ]
    )
    schema = load_schema(name)
    if scene is not None:
        # Only `scene`'s if/then: every other scene's `if` fails on this instance, so it adds no
        # error; evaluating them was half of a run's schema check.
        schema = dict(schema, allOf=[b for b in schema["allOf"] if _branch_scene(b) == scene])
    cls = jsonschema.validators.validator_for(schema)
    return cls(schema, registry=registry, format_checker=cls.FORMAT_CHECKER)


def _branch_scene(branch):
    cond = branch["if"]
    if "attrs" in cond["properties"]:  # run_dataset's: the scene is an attr
        cond = cond["properties"]["attrs"]
    return cond["properties"]["scene"]["const"]


def _live_validator(name, scene=None):
    """The validator of schema `name`; with `scene` (the instance's scene) only its if/then.

    Keyed by the registry in use, so that a registry swapped in (use_scene_registry) is seen. A
    scene that is not a string of the registry gets the whole schema (its enum reports it).
    """
    registry = str(scene_registry_path())
    if not isinstance(scene, str) or scene not in _registry(registry):
        scene = None
    return _validator(name, registry, scene)


@functools.cache
def _channel_validator(scenes_file):
    import jsonschema

    return jsonschema.Draft202012Validator(load_schema("run_properties")["x-channel-properties"])


# ---------------------------------------------------------------------------------------------
# The scene registry (data_schema/scenes.json)

#: Environment variable naming another scene registry file (read at every call, so that worker
#: processes started under :func:`use_scene_registry` see the same one).
SCENE_REGISTRY_ENV = "WASHFIT_SCENE_REGISTRY"


def scene_registry_path():
    """The scene registry in use: ``$WASHFIT_SCENE_REGISTRY``, else ``data_schema/scenes.json``."""
    env = os.environ.get(SCENE_REGISTRY_ENV)
    return Path(env) if env else SCHEMA_DIR / "scenes.json"


@contextlib.contextmanager
def use_scene_registry(path):
    """Use another scene registry file within a ``with`` block (and in processes started in it).

    Parameters
    ----------
    path : str or pathlib.Path
        A file of the form of ``data_schema/scenes.schema.json``.

    Raises
    ------
    SchemaError
        On entry, when the file breaks the registry's schema.
    """
    old = os.environ.get(SCENE_REGISTRY_ENV)
    os.environ[SCENE_REGISTRY_ENV] = str(Path(path).resolve())
    try:
        scenes()  # refuse a bad registry at once, naming the file
        yield
    finally:
        if old is None:
            os.environ.pop(SCENE_REGISTRY_ENV, None)
        else:
            os.environ[SCENE_REGISTRY_ENV] = old


@dataclass(frozen=True)
class Scene:
    """One scene of the registry (``data_schema/scenes.json``; fields as in its schema).

    ``rig`` is "stage" or "arm"; ``route`` the per-run analysis ("transfer" or "freeplow");
    ``reference`` the canonical variable the transfer ratios are taken against (None for none),
    recorded on ``reference_channel``; ``time_channel`` the channel whose timing is the time grid;
    ``ratios`` what its runs.csv rows yield; ``stages`` the campaign stages that read them;
    ``simulate`` how washfit.simulate makes one (generator, run_id_prefix, snap, amplitude,
    whole_laps).
    """

    name: str
    description: str
    rig: str
    required_properties: tuple
    channels: tuple
    varying_channels: tuple
    time_channel: str
    variables: tuple
    reference: str | None
    reference_channel: str | None
    route: str
    ratios: tuple
    stages: tuple
    simulate: dict = field(compare=False)

    @property
    def excited(self):
        """Whether a run has an excitation (amplitude and wavenumber k; free_flat has none)."""
        return "excitation_wavenumber" in self.required_properties

    def feeds(self, stage):
        """Whether the campaign stage `stage` reads this scene's rows."""
        return stage in self.stages


@functools.cache
def _registry(path):
    import jsonschema

    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise SchemaError([f"scene registry: cannot read it ({exc})"], source=path) from None
    problems = [
        f"{'/'.join(map(str, e.absolute_path)) or 'registry'}: {e.message}"
        for e in sorted(
            jsonschema.Draft202012Validator(_schema_file("scenes")).iter_errors(doc),
            key=lambda e: list(map(str, e.absolute_path)),
        )
    ]
    if problems:
        raise SchemaError(problems, source=path)
    channels = _schema_file("run_properties")["x-channels"]
    variables = _schema_file("run_dataset")["properties"]["data_vars"]["properties"]
    found = {}
    for name, spec in doc["scenes"].items():
        problems += _scene_problems(name, spec, channels, variables)
        found[name] = Scene(
            name=name, **{k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
        )
    if problems:
        raise SchemaError(problems, source=path)
    return found


def _scene_problems(name, spec, channels, variables):
    out = [
        f"scenes/{name}/channels: unknown channel {c!r} (not in run_properties x-channels)"
        for c in spec["channels"]
        if c not in channels
    ]
    out += [
        f"scenes/{name}/variables: unknown variable {v!r} (not in run_dataset data_vars)"
        for v in spec["variables"]
        if v not in variables
    ]
    for key in ("varying_channels", "time_channel", "reference_channel"):
        values = spec[key] if isinstance(spec[key], list) else [spec[key]] if spec[key] else []
        out += [
            f"scenes/{name}/{key}: {c!r} is not one of its channels"
            for c in values
            if c not in spec["channels"]
        ]
    if spec["reference"] is not None and spec["reference"] not in spec["variables"]:
        out.append(f"scenes/{name}/reference: {spec['reference']!r} is not one of its variables")
    return out


def scenes():
    """Every scene of the registry, in its order.

    Returns
    -------
    tuple of Scene

    Raises
    ------
    SchemaError
        When the registry file breaks ``scenes.schema.json`` (naming the file and the field).
    """
    return tuple(_registry(str(scene_registry_path())).values())


def scene_names():
    """Names of the registry's scenes, in its order (tuple of str)."""
    return tuple(s.name for s in scenes())


def scene(name):
    """The registry's record of one scene.

    Parameters
    ----------
    name : str
        Scene name (the run property ``scene``).

    Returns
    -------
    Scene

    Raises
    ------
    KeyError
        When `name` is not a scene of the registry (the message lists those that are).
    """
    return _lookup(name)


def _lookup(name):
    found = _registry(str(scene_registry_path()))
    if name not in found:
        raise KeyError(
            f"unknown scene {name!r}: the scene registry {scene_registry_path()} has "
            f"{', '.join(found)}"
        )
    return found[name]


def scenes_feeding(stage):
    """Names of the scenes whose runs the campaign stage `stage` reads (e.g. "laws", "stability").

    Returns
    -------
    tuple of str
        In the registry's order; empty for a stage no scene feeds.
    """
    return tuple(s.name for s in scenes() if stage in s.stages)


def scenes_yielding(ratio):
    """Names of the scenes whose runs yield the quantity `ratio` (e.g. "H", "chi", "G", "sigma").

    Returns
    -------
    tuple of str
    """
    return tuple(s.name for s in scenes() if ratio in s.ratios)


def scenes_routed(route):
    """Names of the scenes whose runs are analysed by `route` ("transfer" or "freeplow")."""
    return tuple(s.name for s in scenes() if s.route == route)


#: The scenes of the shipped registry, as of import (call :func:`scene_names` for the one in use).
SCENES = tuple(_registry(str(SCHEMA_DIR / "scenes.json")))


def scene_channels(scene):
    """Channels a scene needs.

    Parameters
    ----------
    scene : str
        One of :func:`scene_names`.

    Returns
    -------
    list of str

    Raises
    ------
    KeyError
        When `scene` is unknown.
    """
    return list(_lookup(scene).channels)


def scene_varying_channels(scene):
    """Channels that must carry a signal (not constant, not all missing) in a scene.

    Raises
    ------
    KeyError
        When `scene` is unknown.
    """
    return list(_lookup(scene).varying_channels)


def scene_variables(scene):
    """Data variables the canonical dataset of a scene must hold.

    Raises
    ------
    KeyError
        When `scene` is unknown.
    """
    return list(_lookup(scene).variables)


def rig_channels():
    """The rig's channels, in the order of ``run_properties.schema.json`` (its ``x-channels``).

    Returns
    -------
    tuple of str
        ``force_a``, ``force_b``, ``stage_command``, ... as the schema lists them. [-]
    """
    return tuple(_schema_file("run_properties")["x-channels"])


def channel_spec(name):
    """Schema of a known channel (its SI physical unit, whether it has an error level), or None."""
    return load_schema("run_properties")["x-channels"].get(name)


def variable_spec(name):
    """Units, long name and symbol of a canonical variable or coordinate, or None.

    Returns
    -------
    dict or None
        ``{"units": ..., "long_name": ..., "symbol": ...}``.
    """
    ds = load_schema("run_dataset")
    spec = ds["properties"]["data_vars"]["properties"].get(name) or ds["properties"]["coords"][
        "properties"
    ].get(name)
    if spec is None:
        return None
    return {
        "units": spec["x-units"],
        "long_name": spec["x-long_name"],
        "symbol": spec.get("x-symbol", name),
    }


# ---------------------------------------------------------------------------------------------
# Problem messages


def _where(path):
    path = list(path)
    if not path:
        return "dataset"
    head = path[0]
    if head in ("data_vars", "coords") and len(path) >= 2:
        kind = "variable" if head == "data_vars" else "coordinate"
        rest = path[2:]
        if rest[:1] == ["attrs"] and len(rest) >= 2:
            return f"{kind} '{path[1]}' attr '{rest[1]}'"
        return f"{kind} '{path[1]}'" + (f" {'/'.join(map(str, rest))}" if rest else "")
    if head == "attrs" and len(path) >= 2:
        return f"attr '{path[1]}'"
    if head == "dims" and len(path) >= 2:
        return f"dimension '{path[1]}'"
    return "/".join(map(str, path))


def _found(value):
    if isinstance(value, str):
        return f"{value!r} (string)"
    if isinstance(value, bool):
        return f"{value!r} (boolean)"
    if value is None:
        return "null"
    if isinstance(value, (dict, list)):
        text = json.dumps(value, default=str)
        return f"{type(value).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"
    return repr(value)


def _unit_of(error):
    unit = error.schema.get("x-unit") if isinstance(error.schema, dict) else None
    return f" [{unit}]" if unit else ""


def _message(error, prefix_path=(), noun="property", scene=None):
    """Turn a jsonschema error into 'where: expected ..., found ...'."""
    v, val = error.validator, error.validator_value
    path = list(prefix_path) + list(error.absolute_path)
    where = (
        _where(path)
        if prefix_path or path[:1] in (["data_vars"], ["coords"], ["attrs"], ["dims"])
        else None
    )
    if v == "required":
        missing = [
            p for p in val if not isinstance(error.instance, dict) or p not in error.instance
        ]
        base = list(path)
        out = []
        for name in missing:
            w = _where(base + [name]) if (prefix_path or base) else f"{noun} '{name}'"
            why = f" (needed by scene '{scene}')" if scene and "then" in error.schema_path else ""
            out.append(f"{w}: expected present{why}, found missing")
        return out
    if where is None:
        where = f"{noun} '{'/'.join(map(str, path))}'" if path else noun
    unit = _unit_of(error)
    inst = error.instance
    if v == "type":
        exp = " or ".join(val) if isinstance(val, list) else val
        return [f"{where}: expected a {exp}, found {_found(inst)}"]
    if v == "exclusiveMinimum":
        return [f"{where}: expected > {val}{unit}, found {_found(inst)}"]
    if v == "minimum":
        return [f"{where}: expected >= {val}{unit}, found {_found(inst)}"]
    if v == "maximum":
        return [f"{where}: expected <= {val}{unit}, found {_found(inst)}"]
    if v == "exclusiveMaximum":
        return [f"{where}: expected < {val}{unit}, found {_found(inst)}"]
    if v == "enum":
        return [f"{where}: expected one of {', '.join(map(repr, val))}, found {_found(inst)}"]
    if v == "const":
        return [f"{where}: expected {val!r}, found {_found(inst)}"]
    if v == "not":
        if val == {"const": 0}:
            return [f"{where}: expected a non-zero number, found {_found(inst)}"]
        return [f"{where}: expected not {json.dumps(val)}, found {_found(inst)}"]
    if v == "minLength":
        return [f"{where}: expected a non-empty string, found {_found(inst)}"]
    if v == "pattern":
        return [f"{where}: expected a string matching {val}, found {_found(inst)}"]
    if v == "format":
        return [f"{where}: expected a {val} string, found {_found(inst)}"]
    if v == "additionalProperties":
        return [f"{where}: {error.message}"]
    return [f"{where}: {error.message}"]


def _plain(value):
    """Python scalar for a numpy scalar (jsonschema knows only Python types)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _sorted_errors(errors):
    return sorted(errors, key=lambda e: (list(map(str, e.absolute_path)), e.validator))


# ---------------------------------------------------------------------------------------------
# Run properties and channel headers


def property_problems(properties):
    """Every problem of a set of run properties (types, ranges, what the scene needs).

    Parameters
    ----------
    properties : dict
        Run properties as read from a file (numpy scalars allowed).

    Returns
    -------
    list of str
        One line per problem, naming the property, what was expected and what was found; empty
        when the properties are valid. Extra properties are allowed.
    """
    props = {k: _plain(v) for k, v in dict(properties).items()}
    scene = props.get("scene") if isinstance(props.get("scene"), str) else None
    out = []
    for err in _sorted_errors(_live_validator("run_properties", scene).iter_errors(props)):
        out.extend(_message(err, scene=scene))
    out.extend(_nonfinite_problems(props, "property"))
    # jsonschema reports each missing property once per 'required' list: keep one line each.
    return list(dict.fromkeys(out))


def _nonfinite_problems(props, noun):
    # JSON Schema's range keywords let NaN through (every comparison with NaN is false).
    spec = load_schema("run_properties")["properties"]
    out = []
    for key, value in props.items():
        if (
            key in spec
            and spec[key].get("type") == "number"
            and isinstance(value, float)
            and not math.isfinite(value)
        ):
            unit = spec[key].get("x-unit")
            out.append(
                f"{noun} '{key}': expected a finite number{f' [{unit}]' if unit else ''}, found "
                f"{value!r}"
            )
    return out


def channel_header_problems(name, props, need_error_level=None, need_timing=False):
    """Every problem of one channel's header (calibration, units, error level, timing).

    Parameters
    ----------
    name : str
        Channel name.
    props : dict
        The channel's properties.
    need_error_level : bool, optional
        Require ``error_level`` (default: what the schema says of this channel).
    need_timing : bool, default False
        Require ``wf_increment`` and ``wf_start_offset`` (TDMS).

    Returns
    -------
    list of str
    """
    props = {k: _plain(v) for k, v in dict(props).items()}
    registry = str(scene_registry_path())
    key = _header_key(registry, name, need_error_level, need_timing, props)
    known = _HEADER_PROBLEMS.get(key) if key is not None else None
    if known is not None:
        return list(known)
    out = _header_problems(registry, name, props, need_error_level, need_timing)
    if key is not None:
        if len(_HEADER_PROBLEMS) >= _HEADER_MEMO_SIZE:
            _HEADER_PROBLEMS.clear()
        _HEADER_PROBLEMS[key] = tuple(out)
    return out


# A campaign's runs repeat the same few channel headers (calibration, units, timing): each
# distinct one is checked against the schema once per process (64 runs: 448 checks, 7 distinct).
_HEADER_PROBLEMS = {}
_HEADER_MEMO_SIZE = 4096


def _header_key(registry, name, need_error_level, need_timing, props):
    # Exact: type and repr of every value (0.0 and -0.0, 1 and 1.0 and True are told apart);
    # None (no memo) for a value that is not a plain scalar.
    items = []
    for k, v in props.items():
        if not isinstance(v, (str, int, float, type(None))):
            return None
        items.append((k, type(v).__name__, repr(v)))
    return (registry, name, need_error_level, need_timing, tuple(items))


def _header_problems(registry, name, props, need_error_level, need_timing):
    out = []
    for err in _sorted_errors(_channel_validator(registry).iter_errors(props)):
        for line in _message(err, noun=f"channel '{name}' property"):
            out.append(
                line.replace("property '", f"channel '{name}' property '", 1)
                if line.startswith("property '")
                else line
            )
    if need_error_level is None:
        spec = channel_spec(name)
        need_error_level = bool(spec and spec["needs_error_level"])
    if need_error_level and "error_level" not in props:
        out.append(
            f"channel '{name}' property 'error_level': expected present (a telemeter's no-reading "
            "voltage), found missing"
        )
    if need_timing:
        for key in ("wf_increment", "wf_start_offset"):
            if key not in props:
                out.append(f"channel '{name}' property '{key}': expected present, found missing")
    return list(dict.fromkeys(out))


# ---------------------------------------------------------------------------------------------
# Canonical dataset


def _describe_var(da):
    return {
        "dims": list(da.dims),
        "dtype": str(da.dtype),
        "attrs": {str(k): _plain(v) for k, v in da.attrs.items()},
    }


def describe(ds):
    """Describe a dataset as the JSON document ``run_dataset.schema.json`` validates.

    Parameters
    ----------
    ds : xarray.Dataset
        A run dataset.

    Returns
    -------
    dict
        ``{"dims": {name: size}, "coords": {name: {"dims", "dtype", "attrs"}}, "data_vars": {...},
        "attrs": {...}}`` with Python scalars.
    """
    return {
        "dims": {str(k): int(v) for k, v in ds.sizes.items()},
        "coords": {str(k): _describe_var(ds.coords[k]) for k in ds.coords},
        "data_vars": {str(k): _describe_var(ds[k]) for k in ds.data_vars},
        "attrs": {str(k): _plain(v) for k, v in ds.attrs.items()},
    }


def _array_problems(ds):
    out = []
    if "time" in ds.coords and ds["time"].ndim == 1 and ds["time"].size >= 2:
        t = np.asarray(ds["time"].values)
        if not np.issubdtype(t.dtype, np.floating):
            pass  # reported by the schema (dtype)
        elif not np.all(np.isfinite(t)):
            out.append(
                f"coordinate 'time': expected finite values, found {int(np.sum(~np.isfinite(t)))} "
                "non-finite"
            )
        else:
            dt = np.diff(t)
            if np.any(dt <= 0):
                i = int(np.argmax(dt <= 0))
                out.append(
                    f"coordinate 'time': expected strictly increasing, found t[{i + 1}] = "
                    f"{float(t[i + 1])!r} after t[{i}] = {float(t[i])!r}"
                )
            else:
                step = (t[-1] - t[0]) / (t.size - 1)
                dev = float(np.max(np.abs(dt - step)))
                if dev > 1e-6 * step + 1e-12 * max(abs(t[0]), abs(t[-1])):
                    out.append(
                        f"coordinate 'time': expected uniform sampling (step {step!r} s), "
                        f"found steps deviating by up to {dev:.3g} s"
                    )
                rate = ds.attrs.get("sample_rate")
                if (
                    isinstance(_plain(rate), (int, float))
                    and not isinstance(rate, bool)
                    and rate > 0
                    and abs(1.0 / step - rate) > 1e-6 * rate
                ):
                    out.append(
                        f"attr 'sample_rate': expected 1 / time step = {1.0 / step!r} Hz, found "
                        f"{rate!r}"
                    )
    if "x" in ds.coords and np.issubdtype(ds["x"].dtype, np.floating):
        x = np.asarray(ds["x"].values)
        length = _plain(ds.attrs.get("track_length"))
        if not np.all(np.isfinite(x)):
            out.append(
                f"coordinate 'x': expected finite values, found {int(np.sum(~np.isfinite(x)))} "
                "non-finite"
            )
        elif (
            isinstance(length, (int, float))
            and not isinstance(length, bool)
            and length > 0
            and x.size
            and (x.min() < 0 or x.max() >= length)
        ):
            out.append(
                f"coordinate 'x': expected 0 <= x < track_length = {length} [m], "
                f"found range [{float(x.min())!r}, {float(x.max())!r}]"
            )
    if "lap" in ds.coords and np.issubdtype(ds["lap"].dtype, np.integer) and ds["lap"].size:
        lap = np.asarray(ds["lap"].values)
        d = np.diff(lap)
        if lap.min() < 0 or np.any((d != 0) & (d != 1)):
            out.append(
                "coordinate 'lap': expected 0, 1, 2, ... counting up by one at each lap pulse, "
                f"found values from {int(lap.min())} to {int(lap.max())} with steps "
                f"{sorted(set(d.tolist()))[:5]}"
            )
    for name in ds.data_vars:
        values = ds[name].values
        if np.issubdtype(values.dtype, np.floating) and np.any(np.isinf(values)):
            out.append(
                f"variable '{name}': expected finite values or NaN, found "
                f"{int(np.sum(np.isinf(values)))} infinite"
            )
    for key, kind in (("calibrations", dict), ("qc_flags", list)):
        text = ds.attrs.get(key)
        if isinstance(text, str):
            try:
                value = json.loads(text)
            except ValueError as exc:
                out.append(
                    f"attr '{key}': expected a JSON {kind.__name__} string, found unparsable text "
                    f"({exc})"
                )
                continue
            if not isinstance(value, kind):
                out.append(
                    f"attr '{key}': expected a JSON {kind.__name__}, found {type(value).__name__}"
                )
            elif kind is list and not all(isinstance(f, str) for f in value):
                out.append(f"attr '{key}': expected a JSON list of strings, found {text[:60]}")
    created = ds.attrs.get("created")
    if isinstance(created, str):
        try:
            datetime.fromisoformat(created)
        except ValueError:
            out.append(f"attr 'created': expected an ISO 8601 time, found {created!r}")
    for key, value in ds.attrs.items():
        value = _plain(value)
        if isinstance(value, float) and math.isinf(value):
            out.append(f"attr '{key}': expected a finite number, found {value!r}")
    return out


def dataset_problems(ds):
    """Every problem of a canonical run dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset (as read, or after a netCDF round trip).

    Returns
    -------
    list of str
        One line per problem naming the variable, coordinate or attr, what was expected and what
        was found; empty when the dataset is valid.
    """
    doc = describe(ds)
    scene = doc["attrs"].get("scene") if isinstance(doc["attrs"].get("scene"), str) else None
    out = []
    for err in _sorted_errors(_live_validator("run_dataset", scene).iter_errors(doc)):
        out.extend(_message(err, scene=scene))
    out.extend(_nonfinite_problems(doc["attrs"], "attr"))
    out.extend(_array_problems(ds))
    # The same problem may be reached through two schema branches: report it once.
    return list(dict.fromkeys(out))


def check_dataset(ds, source=None):
    """Raise when a run dataset breaks the schema.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset.
    source : str, optional
        The file it comes from, for the message.

    Raises
    ------
    SchemaError
        Listing every problem.
    """
    problems = dataset_problems(ds)
    if problems:
        raise SchemaError(problems, source=source)
