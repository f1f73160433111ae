"""Read a campaign's saved results (the files ``washfit analyze`` writes) for the report.

Every file is optional: a missing or unreadable one becomes ``None`` and a one-line reason in
:attr:`Results.problems`, so that the report can leave out what depends on it and say why.
Nothing here recomputes an analysis.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from washfit.errors import WashfitError

__all__ = [
    "FILES",
    "Results",
    "as_results",
    "constant_stderr",
    "constant_value",
    "correlation_matrix",
    "load_results",
]

#: The result files the report reads, by attribute of :class:`Results`.
FILES = {
    "runs": "runs.csv",
    "groups": "groups.csv",
    "gcheck": "gcheck.csv",
    "constants": "constants.json",
    "stability": "stability.json",
    "summary": "summary.json",
}


@dataclass
class Results:
    """A campaign's saved results, as loaded tables.

    Attributes
    ----------
    out_dir : pathlib.Path or None
        The results folder they came from.
    runs, groups, gcheck : pandas.DataFrame or None
        ``runs.csv``, ``groups.csv``, ``gcheck.csv``.
    constants, stability, summary : dict or None
        ``constants.json``, ``stability.json``, ``summary.json``.
    problems : dict
        File name -> one-line reason, for every file that is missing or unreadable.
    """

    out_dir: Path | None = None
    runs: pd.DataFrame | None = None
    groups: pd.DataFrame | None = None
    gcheck: pd.DataFrame | None = None
    constants: dict | None = None
    stability: dict | None = None
    summary: dict | None = None
    problems: dict = field(default_factory=dict)

    def why_missing(self, attr):
        """One-line reason why table `attr` (e.g. ``"groups"``) is not available.

        Parameters
        ----------
        attr : str
            Attribute name, a key of :data:`FILES`.

        Returns
        -------
        str
        """
        name = FILES[attr]
        return self.problems.get(name, f"{name} is empty")


def _read_csv(path):
    # run_id and text columns stay strings; empty cells become NaN (numeric) or "" (text).
    df = pd.read_csv(path, dtype={"run_id": str, "scene": str, "status": str, "reason": str,
                                  "flags": str, "growth": str})
    for col in ("run_id", "scene", "status", "reason", "flags", "growth"):
        if col in df.columns:
            df[col] = df[col].fillna("")
    return df


def _read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def load_results(out_dir):
    """Load every result file of `out_dir` that exists and can be read.

    Parameters
    ----------
    out_dir : str or path-like
        A results folder written by ``washfit analyze``.

    Returns
    -------
    Results

    Raises
    ------
    washfit.errors.WashfitError
        When `out_dir` is not a folder. Missing or unreadable files inside it do not raise; they
        are listed in ``Results.problems``.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ReportInputError(f"{out_dir}: not a results folder (it does not exist or is not a "
                               f"directory)")
    res = Results(out_dir=out_dir)
    for attr, name in FILES.items():
        path = out_dir / name
        if not path.exists():
            res.problems[name] = f"{name} not found in the results folder"
            continue
        try:
            value = _read_csv(path) if name.endswith(".csv") else _read_json(path)
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            res.problems[name] = f"{name} could not be read: {first}"
            continue
        if isinstance(value, pd.DataFrame) and value.empty:
            res.problems[name] = f"{name} has no rows"
            value = None
        if name.endswith(".json") and not isinstance(value, dict):
            res.problems[name] = f"{name} does not hold a JSON object"
            value = None
        setattr(res, attr, value)
    return res


class ReportInputError(WashfitError, ValueError):
    """The folder given to the report is not a results folder."""


def as_results(results):
    """Return `results` as :class:`Results`, loading it when it is a folder.

    Parameters
    ----------
    results : Results or str or path-like
        Loaded results or a results folder.

    Returns
    -------
    Results

    Raises
    ------
    washfit.errors.WashfitError
        When a path is given that is not a folder.
    """
    if isinstance(results, Results):
        return results
    return load_results(results)


def _flt(x):
    """`x` as a float, NaN when it is not a number."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _finite(x):
    x = _flt(x)
    return x if math.isfinite(x) else None


def constant_value(constants, name):
    """Value of constant `name` in a constants.json dict, or None when absent or null.

    Parameters
    ----------
    constants : dict or None
        The constants.json content.
    name : str
        Glossary name (``B0``, ``C0``, ``v0``, ``chi``, ``mu``, ``rho``, ``P``).

    Returns
    -------
    float or None
    """
    return _constant_field(constants, name, "value", bare=True)


def constant_stderr(constants, name):
    """Standard error of constant `name`, or None.

    Parameters
    ----------
    constants : dict or None
        The constants.json content.
    name : str
        Glossary name.

    Returns
    -------
    float or None
    """
    return _constant_field(constants, name, "stderr")


def _constant_field(constants, name, key, bare=False):
    # constants.json holds {name: {"value", "stderr", ...}}; a bare number (`bare`) is a value.
    entry = (constants or {}).get(name)
    if isinstance(entry, dict):
        return _finite(entry.get(key))
    return _finite(entry) if bare else None


def _find_key(obj, predicate, depth=0):
    # Depth-first search for the first key whose name matches; constants.json keeps its fit
    # statistics in a sub-dict whose exact layout is the law-fit module's choice.
    if depth > 4 or not isinstance(obj, dict):
        return None
    for key, value in obj.items():
        if predicate(key) and isinstance(value, (dict, list)):
            return value
    for value in obj.values():
        found = _find_key(value, predicate, depth + 1)
        if found is not None:
            return found
    return None


def correlation_matrix(constants):
    """The correlation matrix of the fitted constants, as a square DataFrame, or None.

    Accepts the layouts a fit writer may choose: ``{"names": [...], "matrix": [[...]]}``, a
    nested dict ``{a: {b: r_ab}}``, or lmfit-style per-parameter ``{"correl": {b: r}}`` entries.

    Parameters
    ----------
    constants : dict or None
        The constants.json content.

    Returns
    -------
    pandas.DataFrame or None
        Symmetric, ones on the diagonal; None when constants.json holds no correlations.
    """
    if not constants:
        return None
    corr = _find_key(constants, lambda k: "correl" in str(k).lower())
    pairs = {}
    if isinstance(corr, dict) and "matrix" in corr:
        names = corr.get("names") or corr.get("parameters") or corr.get("labels")
        mat = np.asarray(corr["matrix"], dtype=float)
        if names and mat.shape == (len(names), len(names)):
            return pd.DataFrame(mat, index=list(names), columns=list(names))
        return None
    if isinstance(corr, dict):
        for a, row in corr.items():
            if isinstance(row, dict):
                for b, r in row.items():
                    r = _finite(r)
                    if r is not None:
                        pairs[(a, b)] = r
            elif isinstance(a, str) and _finite(row) is not None:
                # "B0-C0" / "B0,C0" / "B0|C0" style keys
                for sep in (",", "|", "-", ":", " "):
                    if sep in a:
                        x, y = a.split(sep, 1)
                        pairs[(x.strip(), y.strip())] = _finite(row)
                        break
    if not pairs:
        # lmfit style: constants[name]["correl"] = {other: r}
        for a, entry in constants.items():
            if isinstance(entry, dict) and isinstance(entry.get("correl"), dict):
                for b, r in entry["correl"].items():
                    if _finite(r) is not None:
                        pairs[(a, b)] = _finite(r)
    if not pairs:
        return None
    names = []
    for a, b in pairs:
        for n in (a, b):
            if n not in names:
                names.append(n)
    mat = pd.DataFrame(np.eye(len(names)), index=names, columns=names)
    for (a, b), r in pairs.items():
        mat.loc[a, b] = r
        mat.loc[b, a] = r
    return mat
