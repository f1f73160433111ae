"""The numbers of ``washfit compare``: two or more outputs side by side, each difference tested.

Campaign outputs (``washfit analyze``): every constant of constants.json (B0, C0, v0, χ, μ, ρ, P)
with its standard error, its degrees of freedom and the sand's run-to-run spread τ, the
predicted critical velocity v_c(m) of stability.json at the plow masses both outputs hold, and
b and c of groups.csv in each (⟨M⟩, v) group both hold; for
every pair of outputs, the difference with its error and a z or Welch t test
(:func:`washfit.stats.difference.difference`). A constant's stderr is the error of the sand's
mean, with the between-run scatter (random effect τ) already in it where the laws pooled one, so
two sands are compared on their means, and their spreads are shown beside them.

Profile outputs (``washfit profiles``): the series of every folder, grouped by a manifest
column (``--by sand``; default: the output folder), matched on their condition (velocity, plow
mass); per matched condition the growth σ and the wavelength λ of each group and their
difference, and across conditions the mean difference (:func:`washfit.stats.difference.
mean_difference`: random-effects pool of the growth differences, a paired t of the wavelength
ones).

Every test of one comparison is one family: its p-values are Holm-adjusted
(:func:`washfit.stats.difference.holm`) and the number of tests is reported, so that one small p
among many is read as what it is. Nothing is refitted: the inputs are read as saved.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import washfit
from washfit.core.errors import WashfitError
from washfit.stats.difference import difference, holm, mean_difference

__all__ = [
    "CONSTANTS",
    "CompareInputError",
    "compare_campaigns",
    "compare_outputs",
    "compare_profiles",
    "output_kind",
]

#: The constants compared, in constants.json's names and the report's order.
CONSTANTS = ("B0", "C0", "v0", "chi", "mu", "rho", "P")
#: Level at which a difference is called found (on the Holm-adjusted p). [1]
ALPHA = 0.05
#: Plow masses (and profile conditions) count as the same within this relative tolerance. [1]
MATCH_REL = 1e-3


class CompareInputError(WashfitError, ValueError):
    """An input of ``washfit compare`` is not a washfit output, or the inputs cannot be compared."""


def output_kind(folder):
    """Which washfit output `folder` is: ``"campaign"`` or ``"profiles"``.

    Parameters
    ----------
    folder : path-like
        An output folder. [-]

    Returns
    -------
    str

    Raises
    ------
    CompareInputError
        When it is neither (no constants.json, no profiles.json), naming the folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise CompareInputError(f"{folder}: not a folder")
    if (folder / "constants.json").is_file():
        return "campaign"
    if (folder / "profiles.json").is_file() and (folder / "series.csv").is_file():
        return "profiles"
    raise CompareInputError(
        f"{folder}: neither a washfit analyze output (no constants.json) nor a washfit "
        "profiles output (no profiles.json and series.csv)"
    )


def _labels(folders, labels):
    if labels:
        if len(labels) != len(folders):
            raise CompareInputError(f"{len(labels)} labels given for {len(folders)} outputs")
        names = [str(x) for x in labels]
    else:
        names = [Path(f).resolve().name for f in folders]
    if len(set(names)) < len(names):  # two folders of one name: number them
        names = [f"{n} ({i + 1})" for i, n in enumerate(names)]
    return names


def _num(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _read_json(path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CompareInputError(f"{path}: cannot be read as JSON: {exc}") from None


def _entry(label, est):
    # One output's estimate of a constant: value, stderr, df and the sand's spread.
    est = est if isinstance(est, dict) else {}
    spread = est.get("spread") if isinstance(est.get("spread"), dict) else {}
    return {
        "label": label,
        "value": _num(est.get("value")),
        "stderr": _num(est.get("stderr")),
        "df": _num(est.get("df")),
        "spread": _num(spread.get("value")),
        "spread_stderr": _num(spread.get("stderr")),
        "reason": est.get("reason") or "",
    }


def _pairs(entries, key="label"):
    # Every pair (i < j) of entries that both hold a value and an error: their test.
    out = []
    for a, b in itertools.combinations(entries, 2):
        d = difference(a["value"], a["stderr"], b["value"], b["stderr"], a.get("df"), b.get("df"))
        out.append(
            {"a": a[key], "b": b[key], **{k: _num(v) if k != "test" else v for k, v in d.items()}}
        )
    return out


def _v_c_entries(label, stability):
    # {plow mass: entry} of the predicted v_c in stability.json.
    out = {}
    for e in (stability or {}).get("critical_velocity") or []:
        m, vc = _num(e.get("plow_mass")), _num(e.get("v_c"))
        if m is not None and vc is not None:
            out[m] = {
                "label": label,
                "value": vc,
                "stderr": _num(e.get("v_c_stderr")),
                "df": None,
                "extrapolated": bool(e.get("extrapolated")),
            }
    return out


def _same(a, b):
    return abs(a - b) <= MATCH_REL * max(abs(a), abs(b))


#: groups.csv's coefficients compared per matched (⟨M⟩, v) group, with their units.
GROUP_COEFFICIENTS = (("b", "kg s-2"), ("c", "kg s-1"))


def _group_rows(label, folder):
    # {(plowed_mass, velocity): {b, b_stderr, c, c_stderr}} of groups.csv ({} when absent).
    path = Path(folder) / "groups.csv"
    if not path.is_file():
        return {}
    import pandas as pd

    try:
        t = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise CompareInputError(f"{path}: cannot be read: {exc}") from None
    need = ["plowed_mass", "velocity"] + [
        f"{n}{x}" for n, _ in GROUP_COEFFICIENTS for x in ("", "_stderr")
    ]
    lack = [c for c in need if c not in t.columns]
    if lack:
        raise CompareInputError(f"{path}: no column {', '.join(repr(c) for c in lack)}")
    return {
        (float(r["plowed_mass"]), float(r["velocity"])): {c: _num(r[c]) for c in need[2:]}
        for _, r in t.iterrows()
    }


def _groups(names, folders):
    # b and c of every (<M>, v) group all outputs hold, each with each pair's test.
    tables = [_group_rows(lab, f) for lab, f in zip(names, folders)]
    out = []
    for M, v in sorted(tables[0]):
        rows = [
            next((r for (m2, v2), r in t.items() if _same(M, m2) and _same(v, v2)), None)
            for t in tables
        ]
        if any(r is None for r in rows):
            continue
        for name, unit in GROUP_COEFFICIENTS:
            entries = [
                {"label": lab, "value": r[name], "stderr": r[f"{name}_stderr"], "df": None}
                for lab, r in zip(names, rows)
            ]
            out.append(
                {
                    "name": name,
                    "plowed_mass": M,
                    "velocity": v,
                    "unit": unit,
                    "values": entries,
                    "comparisons": _pairs(entries),
                }
            )
    return out


def compare_campaigns(folders, labels=None):
    """Compare the constants and v_c(m) of ``washfit analyze`` outputs.

    Parameters
    ----------
    folders : sequence of path-like
        Two or more output folders (constants.json each; stability.json where present). [-]
    labels : sequence of str, optional
        A name per folder (default its folder name). [-]

    Returns
    -------
    dict
        compare.json's content (``data_schema/compare.schema.json``): ``inputs``, ``constants``
        (per constant: unit, each output's entry, each pair's test), ``critical_velocity`` (per
        shared plow mass), ``groups`` (b and c of groups.csv per (⟨M⟩, v) group all outputs
        hold), ``tests`` (the family: count, Holm, level, what was found).

    Raises
    ------
    CompareInputError
        When fewer than two folders are given, one holds no readable constants.json, or a
        groups.csv lacks a column.
    """
    folders = [Path(f) for f in folders]
    if len(folders) < 2:
        raise CompareInputError("washfit compare needs at least two outputs")
    names = _labels(folders, labels)
    consts, stabs = [], []
    for f in folders:
        consts.append(_read_json(f / "constants.json"))
        st = f / "stability.json"
        stabs.append(_read_json(st) if st.is_file() else None)
    rows = []
    for name in CONSTANTS:
        entries = [_entry(lab, c.get(name)) for lab, c in zip(names, consts)]
        unit = next((c[name].get("unit") for c in consts if isinstance(c.get(name), dict)), "")
        rows.append({"name": name, "unit": unit, "values": entries, "comparisons": _pairs(entries)})
    vc = [_v_c_entries(lab, s) for lab, s in zip(names, stabs)]
    masses = sorted(vc[0])
    shared = [m for m in masses if all(any(_same(m, x) for x in d) for d in vc[1:])]
    v_c = []
    for m in shared:
        entries = [next(e for x, e in d.items() if _same(m, x)) for d in vc]
        v_c.append(
            {"plow_mass": m, "unit": "m s-1", "values": entries, "comparisons": _pairs(entries)}
        )
    groups = _groups(names, folders)
    out = {
        "kind": "campaigns",
        "washfit_version": washfit.__version__,
        "inputs": [
            {"label": lab, "path": str(f.resolve()), "tier": c.get("tier")}
            for lab, f, c in zip(names, folders, consts)
        ],
        "constants": rows,
        "critical_velocity": v_c,
        "groups": groups,
    }
    out["tests"] = _family(
        [(f"{r['name']}: {c['a']} − {c['b']}", c) for r in rows for c in r["comparisons"]]
        + [
            (f"v_c at m = {r['plow_mass']:.3g} kg: {c['a']} − {c['b']}", c)
            for r in v_c
            for c in r["comparisons"]
        ]
        + [
            (
                (
                    f"{r['name']} at <M> = {r['plowed_mass']:.3g} kg, v = {r['velocity']:.3g} "
                    f"m s-1: {c['a']} − {c['b']}"
                ),
                c,
            )
            for r in groups
            for c in r["comparisons"]
        ]
    )
    return out


def _family(tests):
    # Holm over every test of the comparison (name, test dict): the family's size and what it
    # finds; each test gets its p_holm and whether it is found, in place.
    tested = [(n, t) for n, t in tests if t.get("p_value") is not None]
    adj = holm([t["p_value"] for _, t in tested]) if tested else []
    for (_, t), p in zip(tested, adj):
        t["p_holm"], t["found"] = float(p), bool(p < ALPHA)
    for _, t in tests:
        t.setdefault("p_holm", None)
        t.setdefault("found", False)
    found = [n for n, t in tested if t["found"]]
    return {
        "n": len(tested),
        "adjustment": "holm",
        "alpha": ALPHA,
        "n_nominal": sum(1 for _, t in tested if t["p_value"] < ALPHA),
        "n_found": len(found),
        "found": found,
    }


def _read_series(folder):
    from washfit.records.results import read_profile_table

    try:
        return read_profile_table(Path(folder) / "series.csv")
    except (OSError, ValueError) as exc:
        raise CompareInputError(f"{folder}/series.csv: cannot be read: {exc}") from None


def _group_value(rows):
    # One group's growth and wavelength at one condition: its series pooled (one: as it is).
    import numpy as np

    s = np.asarray(rows["sigma_mode"], float)
    se = np.asarray(rows["sigma_mode_stderr"], float)
    lam = np.asarray(rows["wavelength_last"], float)
    ok = np.isfinite(s) & np.isfinite(se) & (se > 0)
    if ok.sum() >= 2:
        from washfit.stats.meta import pool

        p = pool(s[ok], se[ok])
        sig, sig_se, df = float(p.estimate[0]), float(p.stderr[0]), p.stderr_df
    elif ok.sum() == 1:
        sig, sig_se, df = float(s[ok][0]), float(se[ok][0]), None
    else:
        sig, sig_se, df = None, None, None
    fin = lam[np.isfinite(lam)]
    return {
        "n_series": len(rows),
        "series": [str(x) for x in rows["series"]],
        "sigma": sig,
        "sigma_stderr": sig_se,
        "sigma_df": None if df is None else float(df),
        "wavelength": float(fin.mean()) if fin.size else None,
    }


def compare_profiles(folders, by=None, labels=None):
    """Compare growth and wavelength of ``washfit profiles`` outputs, grouped by a column.

    Parameters
    ----------
    folders : sequence of path-like
        One or more profiles output folders (series.csv each). [-]
    by : str, optional
        The series.csv column (a manifest's, e.g. ``sand``) whose values are the groups; default
        the output folder (then at least two folders). [-]
    labels : sequence of str, optional
        A name per folder, the groups when `by` is None (default the folder names). [-]

    Returns
    -------
    dict
        compare.json's content: ``inputs``, ``profiles`` (``by``, ``groups``, ``conditions``:
        per matched (velocity, plow mass) each group's σ and λ and each pair's differences,
        ``overall``: per pair and quantity the mean difference across conditions), ``tests``.

    Raises
    ------
    CompareInputError
        When a series.csv lacks the `by` column or a column compared, fewer than two groups are
        found, or no condition is shared by two groups.
    """
    import pandas as pd

    folders = [Path(f) for f in folders]
    names = _labels(folders, labels)
    tables = []
    for lab, f in zip(names, folders):
        t = _read_series(f)
        need = ["series", "velocity", "plow_mass", "sigma_mode", "sigma_mode_stderr"]
        need += ["wavelength_last"] + ([by] if by else [])
        lack = [c for c in need if c not in t.columns]
        if lack:
            raise CompareInputError(
                f"{f}/series.csv: no column {', '.join(repr(c) for c in lack)}"
                + (f" (the manifest column given by --by {by})" if by in lack else "")
            )
        t = t.assign(_output=lab)
        tables.append(t)
    series = pd.concat(tables, ignore_index=True)
    key = by or "_output"
    series[key] = series[key].astype(str)
    groups = sorted(series[key].unique()) if by else names
    if len(groups) < 2:
        raise CompareInputError(
            f"only one group ({groups[0] if groups else 'none'}) in "
            + (f"column {by!r}" if by else "the outputs")
            + ": nothing to compare"
        )
    conds = _conditions(series)
    rows = []
    for v, m in conds:
        at = series[_near(series["velocity"], v) & _near(series["plow_mass"], m)]
        vals = {g: _group_value(at[at[key] == g]) for g in groups if (at[key] == g).any()}
        if len(vals) < 2:
            continue
        comps = []
        for a, b in itertools.combinations(vals, 2):
            A, B = vals[a], vals[b]
            g = difference(
                A["sigma"],
                A["sigma_stderr"],
                B["sigma"],
                B["sigma_stderr"],
                A["sigma_df"],
                B["sigma_df"],
            )
            lam = (
                A["wavelength"] - B["wavelength"]
                if A["wavelength"] is not None and B["wavelength"] is not None
                else None
            )
            comps.append(
                {
                    "a": a,
                    "b": b,
                    "growth": {k: (_num(x) if k != "test" else x) for k, x in g.items()},
                    "wavelength_difference": lam,
                }
            )
        rows.append({"velocity": v, "plow_mass": m, "groups": vals, "comparisons": comps})
    if not rows:
        raise CompareInputError(
            "no condition (velocity, plow mass) is shared by two groups: nothing to compare"
        )
    overall = []
    for a, b in itertools.combinations(groups, 2):
        pair = [c for r in rows for c in r["comparisons"] if (c["a"], c["b"]) == (a, b)]
        if not pair:
            continue
        gd = [c["growth"]["difference"] for c in pair]
        gs = [c["growth"]["stderr"] for c in pair]
        gd = [math.nan if x is None else x for x in gd]
        gs = [math.nan if x is None else x for x in gs]
        ld = [
            math.nan if c["wavelength_difference"] is None else c["wavelength_difference"]
            for c in pair
        ]
        for quantity, res, unit in (
            ("growth", mean_difference(gd, gs), "1"),
            ("wavelength", mean_difference(ld), "m"),
        ):
            overall.append(
                {
                    "quantity": quantity,
                    "unit": unit,
                    "comparisons": [
                        {
                            "a": a,
                            "b": b,
                            **{k: (_num(x) if k != "test" else x) for k, x in res.items()},
                        }
                    ],
                }
            )
    out = {
        "kind": "profiles",
        "washfit_version": washfit.__version__,
        "inputs": [
            {"label": lab, "path": str(f.resolve()), "tier": None} for lab, f in zip(names, folders)
        ],
        "profiles": {
            "by": by,
            "groups": list(groups),
            "conditions": rows,
            "overall": overall,
        },
    }
    out["tests"] = _family(
        [
            (f"{r['quantity']}, all conditions: {c['a']} − {c['b']}", c)
            for r in overall
            for c in r["comparisons"]
        ]
        + [
            (
                (
                    f"growth at v = {r['velocity']:.3g} m s-1, m = {r['plow_mass']:.3g} kg: "
                    f"{c['a']} − {c['b']}"
                ),
                c["growth"],
            )
            for r in rows
            for c in r["comparisons"]
        ]
    )
    return out


def _near(col, x):
    # Rows of a column within MATCH_REL of x.
    import numpy as np

    c = np.asarray(col, float)
    return np.abs(c - x) <= MATCH_REL * np.maximum(np.abs(c), abs(x))


def _conditions(series):
    # The distinct (velocity, plow mass) of the series, each once (within MATCH_REL).
    out = []
    for v, m in zip(series["velocity"].astype(float), series["plow_mass"].astype(float)):
        if (
            math.isfinite(v)
            and math.isfinite(m)
            and not any(_same(v, a) and _same(m, b) for a, b in out)
        ):
            out.append((v, m))
    return sorted(out)


def compare_outputs(folders, by=None, labels=None):
    """Compare washfit outputs: campaigns (:func:`compare_campaigns`) or profiles
    (:func:`compare_profiles`), whichever they all are.

    Parameters
    ----------
    folders : sequence of path-like
        Output folders, all of one kind. [-]
    by : str, optional
        Profiles only: the series.csv column grouping the series. [-]
    labels : sequence of str, optional
        A name per folder. [-]

    Returns
    -------
    dict
        compare.json's content.

    Raises
    ------
    CompareInputError
        When the folders are of different kinds, `by` is given for campaigns, or as the two
        functions raise.
    """
    kinds = [output_kind(f) for f in folders]
    if len(set(kinds)) > 1:
        listing = ", ".join(f"{f} ({k})" for f, k in zip(folders, kinds))
        raise CompareInputError(f"the outputs are of different kinds: {listing}")
    if kinds[0] == "campaign":
        if by:
            raise CompareInputError("--by groups profile series; campaigns are compared whole")
        return compare_campaigns(folders, labels)
    return compare_profiles(folders, by=by, labels=labels)
