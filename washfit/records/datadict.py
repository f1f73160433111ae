"""washfit's data dictionary: the unit and meaning of every column and key it writes.

One source of truth, kept as data in ``data_schema/``: ``columns.json`` for the CSV outputs
(runs.csv, groups.csv, gcheck.csv and the profile scans' scans.csv, series.csv: per column its
unit, kind and long_name) and the JSON Schemas of constants.json, stability.json and summary.json
(the ``description`` of each key, unit in square brackets). The tests check both against real
outputs (a column written but not documented fails, so does one documented and never written)
and check the manual's page against :func:`markdown`; ``python -m washfit.records.datadict --write``
renders it there (:data:`PAGE`, ``docs/data_dictionary.md``).
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path

from washfit.records._paths import schema_file

__all__ = [
    "CSV_FILES",
    "JSON_FILES",
    "NC_FILES",
    "column",
    "columns",
    "json_keys",
    "markdown",
    "nc_variables",
    "sync_page",
    "undocumented_keys",
]

#: The CSV outputs the dictionary covers, in the page's order.
CSV_FILES = ("runs.csv", "groups.csv", "gcheck.csv", "scans.csv", "series.csv")
#: The JSON outputs (their schemas are data_schema/<name>.schema.json).
JSON_FILES = ("constants.json", "stability.json", "summary.json")
#: The netCDF outputs; their variables are declared in code (the growth Dataset's registry,
#: :data:`washfit.records.growth.FIELDS`, and :data:`washfit.records.spectra.VARIABLES`).
NC_FILES = ("growth.nc", "spectra.nc")
#: The manual's page that holds the generated block, relative to the repository's root.
PAGE = "docs/data_dictionary.md"
#: Markers of the generated block in the page.
BEGIN, END = (
    f"<!-- data dictionary: begin (python -m washfit.records.datadict --write {PAGE}) -->",
    "<!-- data dictionary: end -->",
)


@functools.lru_cache(maxsize=1)
def columns():
    """Return the column dictionary of the CSV outputs.

    Returns
    -------
    dict
        File name (:data:`CSV_FILES`) -> column -> ``{"unit", "kind", "long_name"}``; unit a
        UDUNITS string ("1" dimensionless, "" text), kind "number", "text" or "list" (a JSON
        list in one cell). [-]

    Raises
    ------
    FileNotFoundError
        When data_schema/columns.json is not installed.
    """
    data = json.loads(schema_file("columns.json").read_text(encoding="utf-8"))
    return {f: data[f] for f in CSV_FILES}


def column(file, name):
    """Return the entry of one column.

    Parameters
    ----------
    file : str
        A name of :data:`CSV_FILES`. [-]
    name : str
        The column. [-]

    Returns
    -------
    dict
        ``{"unit", "kind", "long_name"}``.

    Raises
    ------
    KeyError
        When the column is not in the dictionary (naming the file and the column).
    """
    try:
        return columns()[file][name]
    except KeyError:
        raise KeyError(f"{file}: column {name!r} is not in data_schema/columns.json") from None


def json_keys(file, nested=False):
    """Return the keys of a JSON output with their descriptions, from its schema.

    Parameters
    ----------
    file : str
        A name of :data:`JSON_FILES`. [-]
    nested : bool, default False
        Also the keys inside the top-level ones, as paths: ``counts.ok`` (an object's key),
        ``runs[].path`` (in each item of a list), ``stages.*.status`` (in each value of a map).
        The keys of a shared definition of the schema (``$defs``), such as constants.json's
        estimate, are listed once under its name: ``(estimate).value``. [-]

    Returns
    -------
    dict
        Key or path -> description ("" when the schema gives none), in the schema's order. [-]

    Raises
    ------
    FileNotFoundError
        When the schema is not installed.
    """
    schema = _output_schema(file)
    if not nested:
        return {k: v.get("description", "") for k, v in schema.get("properties", {}).items()}
    out = {}
    _keys_of(schema, schema, "", out, set())
    return out


def _output_schema(file):
    # The JSON Schema of the JSON output `file` (``constants.json`` -> constants.schema.json).
    return json.loads(
        schema_file(file.replace(".json", ".schema.json")).read_text(encoding="utf-8")
    )


def _resolve(node, root):
    # A "$ref": "#/$defs/name" replaced by its target (one level), and the name.
    ref = node.get("$ref", "") if isinstance(node, dict) else ""
    if not ref.startswith("#/"):
        return node, None
    target = root
    for part in ref[2:].split("/"):
        target = target[part]
    return target, ref.rsplit("/", 1)[-1]


def _keys_of(node, root, path, out, listed):
    # The keys an object of schema `node` may hold, under `path`, into `out` (path -> description).
    for key, sub in node.get("properties", {}).items():
        p = f"{path}.{key}" if path else key
        target, _ = _resolve(sub, root)
        out[p] = sub.get("description") or target.get("description", "")
        _inside(sub, root, p, out, listed)


def _inside(node, root, path, out, listed):
    # What a value of schema `node` holds: an object's keys, a list's items, a map's values.
    # A shared definition's keys are listed once, under its name.
    target, name = _resolve(node, root)
    if name is not None:
        if name in listed or not _has_keys(target):
            return
        listed.add(name)
        path = f"({name})"
    _keys_of(target, root, path, out, listed)
    if isinstance(target.get("items"), dict):
        _inside(target["items"], root, path + "[]", out, listed)
    values = [target.get("additionalProperties"), *target.get("patternProperties", {}).values()]
    for sub in values:
        if isinstance(sub, dict):
            _inside(sub, root, path + ".*", out, listed)
    for sub in target.get("anyOf", []) + target.get("oneOf", []):
        _inside(sub, root, path, out, listed)


def undocumented_keys(file, data):
    """Return the keys of `data` (a JSON output, loaded) that its schema does not describe.

    Parameters
    ----------
    file : str
        A name of :data:`JSON_FILES`. [-]
    data : dict
        The file's content. [-]

    Returns
    -------
    list of str
        Paths, as :func:`json_keys` with ``nested=True`` writes them (``runs[].path``), of the
        keys written in an object whose schema names no such key, or names it without a
        description; a key of a map (an object whose keys are data, such as ``stages``) is not
        one. Empty when every key is described. [-]

    Raises
    ------
    FileNotFoundError
        When the schema is not installed.
    """
    schema = _output_schema(file)
    out = []
    _check(data, schema, schema, "", out)
    return sorted(set(out))


def _check(data, node, root, path, out):
    # Walk `data` along its schema `node`, collecting the paths of undescribed keys into `out`.
    target, name = _resolve(node, root)
    path = f"({name})" if name is not None and _has_keys(target) else path
    if isinstance(data, dict):
        props, extra = target.get("properties", {}), target.get("additionalProperties")
        for key, value in data.items():
            p = f"{path}.{key}" if path else key
            if key in props:
                sub, _ = _resolve(props[key], root)
                if not (props[key].get("description") or sub.get("description")):
                    out.append(p)
                _check(value, props[key], root, p, out)
            elif isinstance(extra, dict):
                _check(value, extra, root, f"{path}.*", out)
            elif extra is not False:  # false: the schema's validation refuses the key anyway
                out.append(p)
    elif isinstance(data, list) and isinstance(target.get("items"), dict):
        for value in data:
            _check(value, target["items"], root, path + "[]", out)
    for sub in target.get("anyOf", []) + target.get("oneOf", []):
        if _has_keys(_resolve(sub, root)[0]):
            _check(data, sub, root, path, out)


def _has_keys(node):
    # Whether a schema describes an object with named keys somewhere inside.
    if not isinstance(node, dict):
        return False
    return (
        bool(node.get("properties"))
        or any(_has_keys(node.get(k)) for k in ("items", "additionalProperties"))
        or any(_has_keys(s) for s in node.get("anyOf", []) + node.get("oneOf", []))
    )


def nc_variables(file):
    """Return the variables and coordinates of a netCDF output with their dims, units, meaning.

    Parameters
    ----------
    file : str
        A name of :data:`NC_FILES`. [-]

    Returns
    -------
    dict
        Name -> ``{"dims", "unit", "long_name"}``, coordinates first; read off an empty
        Dataset built by the writer's own function, so the page cannot drift from the files. [-]

    Raises
    ------
    KeyError
        When `file` is not one of :data:`NC_FILES`.
    """
    from washfit.records.growth import growth_dataset
    from washfit.records.spectra import spectra_dataset

    build = {"growth.nc": lambda: growth_dataset([], []), "spectra.nc": lambda: spectra_dataset([])}
    ds = build[file]()
    out = {}
    for name in [*ds.coords, *ds.data_vars]:
        v = ds[name]
        out[name] = {
            "dims": " × ".join(v.dims),
            "unit": v.attrs.get("units", ""),
            "long_name": v.attrs.get("long_name", "")
            + (f" ({v.attrs['comment']})" if v.attrs.get("comment") else ""),
        }
    return out


def _cell(text):
    # Markdown table cell: a pipe would split it, <M> would be taken for an HTML tag.
    return (
        str(text).replace("|", "\\|").replace("\n", " ").replace("<", "&lt;").replace(">", "&gt;")
    )


def markdown():
    """Render the dictionary as the manual's tables (one section per file).

    Returns
    -------
    str
        Markdown between :data:`BEGIN` and :data:`END`, both included.
    """
    out = [BEGIN, ""]
    for f, cols in columns().items():
        out += [f"## `{f}`", "", "| column | unit | meaning |", "|---|---|---|"]
        out += [
            f"| `{c}` | {_cell(e['unit'] or '—')} | {_cell(e['long_name'])} |"
            for c, e in cols.items()
        ]
        out.append("")
    for f in NC_FILES:
        out += [f"## `{f}`", "", "| variable | dims | unit | meaning |", "|---|---|---|---|"]
        out += [
            f"| `{n}` | {e['dims']} | {_cell(e['unit'] or '—')} | {_cell(e['long_name'])} |"
            for n, e in nc_variables(f).items()
        ]
        out.append("")
    for f in JSON_FILES:
        out += [
            f"## `{f}`",
            "",
            f"Described in `data_schema/{f.replace('.json', '.schema.json')}`.",
            "",
            "| key | meaning [unit] |",
            "|---|---|",
        ]
        out += [f"| `{k}` | {_cell(d)} |" for k, d in json_keys(f, nested=True).items()]
        out.append("")
    out.append(END)
    return "\n".join(out)


def sync_page(path, write=False):
    """Check (or rewrite) a page's data-dictionary block against :func:`markdown`.

    Parameters
    ----------
    path : str or path-like
        The page, normally :data:`PAGE`. [-]
    write : bool
        Replace the block when it differs (atomically). [-]

    Returns
    -------
    bool
        True when the block was already up to date.

    Raises
    ------
    ValueError
        When the page has no block between :data:`BEGIN` and :data:`END`.
    """
    from washfit.core.atomic import write_text

    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        raise ValueError(f"{path}: no data dictionary block ({BEGIN} ... {END})")
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    new = head + markdown() + tail
    if new != text and write:
        write_text(path, new)
    return new == text


def main(argv=None):
    """``python -m washfit.records.datadict [--write [PAGE]]``: print the tables or write PAGE."""
    p = argparse.ArgumentParser(
        prog="python -m washfit.records.datadict", description=__doc__.splitlines()[0]
    )
    p.add_argument(
        "--write",
        metavar="PAGE",
        nargs="?",
        const=PAGE,
        help=f"replace the page's generated block (default {PAGE}, from the repository's root)",
    )
    args = p.parse_args(argv)
    if args.write:
        same = sync_page(args.write, write=True)
        print(f"{args.write}: {'up to date' if same else 'data dictionary rewritten'}")
    else:
        print(markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
