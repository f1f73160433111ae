"""The report's tables, built once from the loaded results and rendered by both HTML and PDF.

A :class:`Table` is plain strings (title, column names, rows, an optional note and per-row
classes such as ``"warn"``), so the two renderers show the same content.
"""

from __future__ import annotations

import json
import math
import platform
import shlex
from dataclasses import dataclass, field

import numpy as np

import washfit
from washfit.core.docs import fill_doc
from washfit.core.glossary import SYMBOLS
from washfit.laws.region import short_verdict
from washfit.model.models import H_model
from washfit.records.results import GROUP_COLUMNS, library_versions
from washfit.report.load import (
    constant_spread,
    constant_stderr,
    constant_value,
    correlation_matrix,
    estimated_spread,
    to_float,
)
from washfit.report.style import close_to, column, format_value

__all__ = [
    "PAPER",
    "Section",
    "Table",
    "build_sections",
    "campaign_name",
    "key_results",
    "paper_comparison",
    "status_counts",
]

#: The paper's values (value, stderr or None, unit) and where they come from.
PAPER = {
    "mu": (0.56, None, "1", "paper, 45° blade"),
    "chi": (0.9, 0.05, "1", "paper"),
    "B0": (560.0, None, "kg m-1 s-1", "paper"),
    "C0": (8.7e-2, None, "m2 kg-1", "paper (printed as m kg-1)"),
    "v0": (0.10, 0.01, "m s-1", "paper"),
    "rho": (180.0, None, "kg m-2", "implied by the paper's jerk example"),
    "P": (0.56 * 9.81 * 180.0 * 0.9, None, "N m-2", "μgρχ from the values above"),
}
CONSTANTS = ("B0", "C0", "v0", "chi", "mu", "rho", "P")
_UNICODE = {"B0": "B₀", "C0": "C₀", "v0": "v₀", "chi": "χ", "mu": "μ", "rho": "ρ", "P": "P = μgρχ"}


@dataclass
class Table:
    """A table of strings.

    Attributes
    ----------
    title : str
    columns : list of str
    rows : list of list of str
    note : str
        One line under the table (empty for none).
    row_class : list of str
        Per row: "" or "warn" / "fail" / "extrap" (highlighted).
    """

    title: str
    columns: list
    rows: list
    note: str = ""
    row_class: list = field(default_factory=list)

    def __post_init__(self):
        if not self.row_class:
            self.row_class = [""] * len(self.rows)


@dataclass
class Section:
    """A report section: a heading, lines of text and tables.

    Attributes
    ----------
    key : str
        HTML anchor.
    title : str
    lines : list of str
        Paragraphs (plain text).
    tables : list of Table
    """

    key: str
    title: str
    lines: list = field(default_factory=list)
    tables: list = field(default_factory=list)


def _s(x, digits=4):
    """A cell: numbers to `digits` significant digits, NaN/None to an empty cell."""
    if x is None:
        return ""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(x):
            return ""
        return f"{x:.{digits}g}"
    if isinstance(x, (list, tuple)):
        return ", ".join(_s(v, digits) for v in x)
    if isinstance(x, dict):
        return json.dumps(x, sort_keys=True, default=str)
    return str(x)


# ----------------------------------------------------------------------------- campaign


@fill_doc
def status_counts(res):
    """Runs per status: summary.json's counts, else runs.csv's, else None.

    Parameters
    ----------
    %(res)s

    Returns
    -------
    dict or None
        ``{"ok", "warn", "failed"}`` -> number of runs.
    """
    if res.summary is not None:
        return {k: res.summary.counts.get(k, 0) for k in ("ok", "warn", "failed")}
    if res.runs is not None and "status" in res.runs.columns:
        vc = res.runs["status"].value_counts()
        return {k: int(vc.get(k, 0)) for k in ("ok", "warn", "failed")}
    return None


@fill_doc
def campaign_name(res):
    """The campaign's name as summary.json records it, or "".

    Parameters
    ----------
    %(res)s

    Returns
    -------
    str
        summary.json's ``campaign`` (else ``campaign_dir``); "" when none is set.
    """
    s = res.summary
    return "" if s is None else (s.campaign or s.campaign_dir or "")


def _summary_runs(res):
    return [] if res.summary is None else [r for r in res.summary.runs if isinstance(r, dict)]


def campaign_section(res):
    """Section 1: the campaign (runs by scene and status, warnings/failures, settings, times)."""
    sec = Section("campaign", "Campaign")
    name = campaign_name(res)
    if name:
        sec.lines.append(f"Campaign: {name}")
    counts = status_counts(res)
    if counts:
        total = sum(int(v or 0) for v in counts.values())
        sec.lines.append(
            f"{total} run(s): {counts['ok']} ok, {counts['warn']} with warnings, "
            f"{counts['failed']} failed."
        )
    else:
        sec.lines.append("No run counts: " + res.why_missing("summary") + ".")
    if res.runs is not None and {"scene", "status"}.issubset(res.runs.columns):
        sec.tables.append(_scene_table(res.runs))
    problems = _problems_table(res)
    if problems is not None:
        sec.tables.append(problems)
    else:
        sec.lines.append("No run has a warning or failed.")
    settings = _settings_table(res)
    if settings is not None:
        sec.tables.append(settings)
    if res.summary is not None and res.summary.stages:
        sec.tables.append(_stage_table(res.summary))
    else:
        sec.lines.append(
            "No stage times recorded"
            + ("" if res.summary else f" ({res.why_missing('summary')})")
            + "."
        )
    per_run = [r.get("elapsed") for r in _summary_runs(res) if isinstance(r.get("elapsed"), dict)]
    if per_run:
        keys = sorted({k for e in per_run for k in e})
        tot = {k: sum(float(e.get(k) or 0) for e in per_run) for k in keys}
        sec.lines.append(
            "Per-run work (summed over runs, including cached results' original cost): "
            + ", ".join(f"{k} {tot[k]:.3g} s" for k in keys)
            + "."
        )
    return sec


def _scene_table(runs):
    tab = runs.assign(scene=runs["scene"].replace("", "(unknown)"))
    pv = tab.groupby(["scene", "status"]).size().unstack(fill_value=0)
    cols = [c for c in ("ok", "warn", "failed") if c in pv.columns] + sorted(
        c for c in pv.columns if c not in ("ok", "warn", "failed")
    )
    rows = [
        [sc] + [str(int(pv.loc[sc, c])) for c in cols] + [str(int(pv.loc[sc].sum()))]
        for sc in sorted(pv.index)
    ]
    return Table("Runs by scene and status", ["scene"] + cols + ["total"], rows)


def _problems_table(res):
    # Every warning and failure with its reason: summary.json's (it includes unreadable files),
    # then runs.csv's for runs the summary does not list.
    rows, cls, seen = [], [], set()
    for r in _summary_runs(res):
        st = str(r.get("status", ""))
        if st in ("warn", "failed"):
            rid = _s(r.get("run_id"))
            seen.add(rid)
            rows.append([_s(r.get("path")), rid, st, _s(r.get("reason"))])
            cls.append("fail" if st == "failed" else "warn")
    if res.runs is not None and "status" in res.runs.columns:
        for r in res.runs.itertuples():
            st = str(getattr(r, "status", ""))
            rid = str(getattr(r, "run_id", ""))
            if st in ("warn", "failed") and rid not in seen:
                reason = getattr(r, "reason", "") or ""
                flags = getattr(r, "flags", "") or ""
                rows.append(["", rid, st, "; ".join(x for x in (reason, flags) if x)])
                cls.append("fail" if st == "failed" else "warn")
    if not rows:
        return None
    return Table("Warnings and failures", ["file", "run", "status", "reason"], rows, row_class=cls)


def _settings_table(res):
    settings = dict(res.summary.settings) if res.summary is not None else {}
    if "tier" not in settings and res.constants is not None and res.constants.tier:
        settings["tier"] = res.constants.tier
    if res.summary is not None and res.summary.started:
        settings["started"] = res.summary.started
    if not settings:
        return None
    return Table(
        "Settings", ["setting", "value"], [[k, _s(v)] for k, v in sorted(settings.items())]
    )


def _stage_table(summary):
    # `washfit analyze` builds this report while its own stage is "pending": "pending" here
    # means "this report".
    rows, cls = [], []
    rep = summary.stages.get("report")
    this_run = isinstance(rep, dict) and rep.get("status") == "pending"
    for k, v in sorted(summary.stages.items()):  # as summary.json lists them (key-sorted)
        st = str(v.get("status", ""))
        if k == "report" and this_run:
            st = "built by this run"
        rows.append([k, st, _s(v.get("elapsed"), 3), _s(v.get("reason"))])
        cls.append("fail" if st == "failed" else ("warn" if st == "skipped" else ""))
    note = ""
    if summary.elapsed_total is not None:
        note = f"Total wall time {_s(summary.elapsed_total, 3)} s" + (
            " before the report." if this_run else "."
        )
    return Table(
        "Time per stage",
        ["stage", "status", "elapsed [s]", "reason"],
        rows,
        row_class=cls,
        note=note,
    )


# ----------------------------------------------------------------------------- constants


@fill_doc
def paper_comparison(constants):
    """Rows of the constants table: campaign value ± stderr beside the paper's value.

    Parameters
    ----------
    %(constants_or_none)s

    Returns
    -------
    list of list of str
        [name, symbol, campaign, unit, paper, deviation, note] per constant: the campaign's value
        ± its standard error, with "t, n df" when the error is Student-t (a Hartung–Knapp pooled
        mean); the deviation counts the campaign's 1σ as its 1σ interval's half-width
        (t_df(0.8413) stderr, the stderr itself when normal).
    list of str
        Row classes ("warn" when the campaign is more than 3σ from the paper's value).
    """
    rows, cls = [], []
    for name in CONSTANTS:
        entry = None if constants is None else constants.estimates.get(name)
        val, err = constant_value(constants, name), constant_stderr(constants, name)
        df = _stderr_df(entry)
        unit = entry.unit if entry is not None and entry.unit else SYMBOLS[name].unit
        pv, pe, _, src = PAPER[name]
        paper = format_value(pv, pe) if pe else f"{pv:.3g}"
        note, dev, c = "", "", ""
        if val is None:
            note = "not in constants.json" if entry is None else (entry.reason or "not determined")
            cell = "—"
        else:
            cell = format_value(val, err) + (f" (t, {_s(df, 3)} df)" if df is not None else "")
            one_sigma = _one_sigma(entry, val, err)
            tot = math.hypot(one_sigma, pe or 0.0)
            if tot > 0:
                z = (val - pv) / tot
                dev = f"{z:+.1f}σ"
                if abs(z) > 3:
                    c = "warn"
            else:
                dev = f"{100 * (val - pv) / pv:+.1f}%"
        sp = constant_spread(constants, name) if val is not None else None
        spread = f"run-to-run spread ± {format_value(sp)}" if sp else ""
        rows.append(
            [
                name,
                _UNICODE[name],
                cell,
                unit,
                paper,
                dev,
                "; ".join(x for x in (note, spread, src if val is not None else "") if x),
            ]
        )
        cls.append(c)
    return rows, cls


def _one_sigma(entry, val, err):
    """Half-width of an estimate's 1σ interval: interval_68's (t_df(0.8413) stderr for a t
    error), the stderr itself without one."""
    iv = None if entry is None else entry.extra.get("interval_68")
    if isinstance(iv, (list, tuple)) and len(iv) == 2 and all(to_float(x) == x for x in iv):
        return max(val - iv[0], iv[1] - val)
    return err or 0.0


def _stderr_df(entry):
    """The t degrees of freedom of an estimate's stderr (constants.json ``df``), None: normal."""
    df = to_float(None if entry is None else entry.extra.get("df"))
    return df if math.isfinite(df) else None


def _get(d, *keys):
    for k in keys:
        d = d.get(k) if isinstance(d, dict) else None
    return d


def _test_words(test, what):
    # A law test as a sentence: the slope (or exponent) and whether the data reject the law.
    if not isinstance(test, dict):
        return None
    t = f", t on {test['df']} df" if test.get("df") is not None else ""
    if "consistent_with_1" in test:
        verdict = "consistent with 1" if test.get("consistent_with_1") else "not consistent with 1"
        return [
            what,
            (
                f"exponent {_s(test.get('exponent'))} ± {_s(test.get('stderr'))}: {verdict} "
                f"(p = {_s(test.get('p_value'))}{t}, {test.get('n_groups', '?')} groups)"
            ),
        ]
    verdict = "significant" if test.get("significant") else "not significant"
    return [
        what,
        (
            f"slope {_s(test.get('slope'))} ± {_s(test.get('stderr'))}: {verdict} "
            f"(p = {_s(test.get('p_value'))}{t}, {test.get('n_points', '?')} points)"
        ),
    ]


#: The laws of constants.json's laws.lack_of_fit, in words.
_LAW_WORDS = {
    "H_law": "H of every run (the global fit)",
    "b_law": "b = B0 v over the groups",
    "omega_c_law": "ω_c √⟨M⟩ = (v + v0)/√C0 over the groups",
    "omega_c_phase_law": "the same through the phase-crossing ω_c",
    "P_groups": "P, one value over the groups",
    "c_vs_mass": "c = A_v ⟨M⟩^α over the groups",
}


def lack_of_fit_rows(constants):
    """Each law's lack of fit as rows: law, Q on df (p), what it did to the error bars, role.

    Parameters
    ----------
    constants : washfit.records.results.Constants
        The campaign's constants. [-]

    Returns
    -------
    list of list of str
        ``[law, "Q on df", p, error bars, sets]`` per law of ``laws.lack_of_fit``; empty
        without it.
    list of str
        Row classes ("warn" where p is below the law's alpha).
    """
    lack = _get(constants.laws, "lack_of_fit") or {}
    order = list(_LAW_WORDS)
    rows, cls = [], []
    # in _LAW_WORDS' order (constants.json sorts its keys), others after them by name
    for name in sorted(lack, key=lambda n: (order.index(n) if n in order else len(order), n)):
        rec = lack[name]
        if not isinstance(rec, dict):
            continue
        factors = rec.get("stderr_factor") or {}
        bars = "not widened"
        if rec.get("inflated"):
            grew = ", ".join(f"{k} ×{_s(v, 3)}" for k, v in factors.items() if v is not None)
            bars = f"widened: {_s(rec.get('inflation'))}" + (f" ({grew})" if grew else "")
        sets = rec.get("constants") or []
        rows.append(
            [
                _LAW_WORDS.get(name, name),
                f"{_s(rec.get('Q'))} on {_s(rec.get('df'))}",
                _s(rec.get("p_value"), 3),
                bars,
                ", ".join(sets) if sets else "check (its constants under laws)",
            ]
        )
        p, alpha = rec.get("p_value"), rec.get("alpha")
        cls.append("warn" if p is not None and alpha is not None and p < alpha else "")
    return rows, cls


def provenance_rows(constants):
    """The constants' provenance as a short table in words, grouped (route, data, fit, laws, G).

    Parameters
    ----------
    constants : washfit.records.results.Constants
        The campaign's constants. [-]

    Returns
    -------
    list of list of str
        Rows ``[group, what, value]``; the group is named on its first row only.
    """
    m, fs, gc, laws = constants.method, constants.fit_statistics, constants.g_check, constants.laws
    rows = {
        "Route": [
            ["tier", _s(constants.tier or m.get("tier"))],
            ["group fits", _s(m.get("groups"))],
            ["standard errors", _s(m.get("stderr"))],
            ["G runs in the fit", "yes" if m.get("G_runs_in_fit") else "no"],
        ],
        "Data": [
            [
                "runs fitted",
                (
                    f"{_s(fs.get('n_runs'))} runs in {_s(fs.get('n_groups'))} "
                    f"(⟨M⟩, v) groups: {_s(fs.get('n_masses'))} masses, "
                    f"{_s(fs.get('n_velocities'))} velocities"
                ),
            ],
            ["data points, free parameters", f"{_s(fs.get('ndata'))}, {_s(fs.get('nfree'))}"],
        ],
        "Fit": [
            ["reduced χ²", _s(fs.get("redchi"))],
            ["error scale applied", _s(fs.get("stderr_scale"))],
        ],
        "Laws": [
            r
            for r in (
                _test_words(_get(laws, "b_vs_mass"), "b against ⟨M⟩ (b = B0 v: none)"),
                _test_words(_get(laws, "c_vs_mass"), "c ∝ ⟨M⟩^α"),
                _test_words(_get(laws, "chi_vs_velocity"), "χ against v (none)"),
                _test_words(_get(laws, "chi_vs_wavenumber"), "χ against k (none)"),
            )
            if r
        ],
        "G check": (
            [
                [
                    "G predicted against measured",
                    (
                        f"reduced χ² {_s(gc.get('redchi'))} over {_s(gc.get('ndata'))} points, "
                        f"p = {_s(gc.get('p_value'))}"
                    ),
                ]
            ]
            if gc.get("ndata")
            else [["G predicted against measured", _s(gc.get("reason") or "no G runs")]]
        ),
    }
    out = []
    for group, items in rows.items():
        items = [i for i in items if i[1] not in ("", "—", "None")]
        out += [[group if j == 0 else "", *item] for j, item in enumerate(items)]
    return out


def _lack_alpha(constants):
    lack = _get(constants.laws, "lack_of_fit") or {}
    return next((r.get("alpha") for r in lack.values() if isinstance(r, dict)), None)


def constants_section(res):
    """Section 2: constants beside the paper's values, fit statistics, correlations."""
    sec = Section("constants", "Constants of the lift-force laws")
    if res.constants is None:
        sec.lines.append(f"No constants: {res.why_missing('constants')}.")
    rows, cls = paper_comparison(res.constants)
    sec.tables.append(
        Table(
            "Constants: campaign against the paper",
            ["name", "symbol", "campaign (± stderr)", "unit", "paper", "deviation", "note"],
            rows,
            note="± is the standard error. Where t degrees of freedom are given the error is "
            "Student-t (a Hartung–Knapp pooled mean of few runs) and the 1σ (68 %) interval is "
            "wider than ± stderr: constants.json's interval_68. Deviation: (campaign − paper) in "
            "units of the combined 1σ (the campaign's as that 68 % half-width) where the paper "
            "gives an uncertainty, else in percent. Rows more than 3σ off are highlighted.",
            row_class=cls,
        )
    )
    if res.constants is not None:
        mrows = []
        for name in CONSTANTS:
            e = res.constants.estimates.get(name)
            if e is not None and (e.method or e.profile_interval):
                extra = ""
                pi = e.profile_interval
                if isinstance(pi, dict):
                    extra = "; profile interval " + ", ".join(
                        f"{k} {_s(v)}"
                        for k, v in sorted(pi.items())
                        if not isinstance(v, (dict, list))
                    )
                mrows.append([name, _s(e.method) + extra])
        if mrows:
            sec.tables.append(Table("Method per constant", ["name", "method"], mrows))
        lrows, lcls = lack_of_fit_rows(res.constants)
        if lrows:
            sec.tables.append(
                Table(
                    "Lack of fit of each law",
                    ["law", "Q on df", "p", "error bars", "sets"],
                    lrows,
                    row_class=lcls,
                    note="Q: the points' chi-square about the law with their errors (the runs' "
                    "sand in them where it is carried). A law with p below "
                    f"{_s(_lack_alpha(res.constants))} gets a between-point tau2 (REML) and a "
                    "Hartung–Knapp t error, or the Birge scale max(1, √(Q/df)); highlighted "
                    "rows are those. 'sets': the constants whose error bars the law gives.",
                )
            )
        prov = provenance_rows(res.constants)
        if prov:
            sec.tables.append(
                Table(
                    "How they were obtained",
                    ["", "what", "value"],
                    prov,
                    note="Every figure in full: constants.json (its keys in the manual's data "
                    "dictionary).",
                )
            )
        corr = correlation_matrix(res.constants)
        if corr is not None:
            names = list(corr.index)
            rows = [[a] + [f"{corr.loc[a, b]:+.2f}" for b in names] for a in names]
            sec.tables.append(
                Table(
                    "Correlation of the fitted constants",
                    [""] + names,
                    rows,
                    note="|r| close to 1 means the campaign hardly separates the two.",
                )
            )
        else:
            sec.lines.append("constants.json holds no correlation matrix.")
    return sec


# ----------------------------------------------------------------------------- stability


def stability_section(res):
    """Section 4: stability predictions with their domain and extrapolation flags."""
    sec = Section("stability", "Stability predictions")
    st = res.stability
    if st is None:
        sec.lines.append(f"No stability predictions: {res.why_missing('stability')}.")
        return sec
    dom = st.domain or {}
    v, k = dom.get("velocity"), dom.get("wavenumber")
    sec.lines.append(
        f"Validity domain: v = {_range(v)} m s-1, k = {_range(k)} m-1 (the paper's, the range of "
        f"its imprint measurements), where v_c and k* are sought; results outside it are flagged. "
        f"Whether a prediction lies inside the runs this campaign's laws were fitted on is the "
        f"'fitted runs' column."
    )
    if st.status and st.status != "ok":
        sec.lines.append(f"Status: {st.status}" + (f" — {st.reason}" if st.reason else ""))
    entries = [e for e in st.critical_velocity if isinstance(e, dict)]
    if entries:
        cols = [
            "plow_mass [kg]",
            "v_c [m s-1]",
            "k* [m-1]",
            "k* track [m-1]",
            "v_c track [m s-1]",
            "λ jerk [m]",
            "status",
            "fitted runs",
            "note",
        ]
        rows, cls = [], []
        for e in entries:
            rows.append(
                [
                    _s(e.get("plow_mass")),
                    _pm(e.get("v_c"), e.get("v_c_stderr")),
                    _pm(e.get("k_star"), e.get("k_star_stderr")),
                    _s(e.get("k_star_track")),
                    _s(e.get("v_c_track")),
                    _s(e.get("jerk_wavelength"), 3),
                    _s(e.get("status")) or ("extrapolated" if e.get("extrapolated") else ""),
                    short_verdict(e.get("campaign_validity")),
                    "" if e.get("reason") == "v_c inside the domain" else _s(e.get("reason")),
                ]
            )
            flagged = (
                bool(e.get("extrapolated"))
                or (e.get("campaign_validity") or {}).get("inside_campaign") is False
                or e.get("v_c") is None
                or e.get("status") not in (None, "inside")
                or bool(e.get("k_star_on_edge"))
            )
            cls.append("extrap" if flagged else "")
        sec.tables.append(
            Table(
                "Critical velocity and fastest-growing mode per plow mass",
                cols,
                rows,
                row_class=cls,
                note="Highlighted rows: extrapolated, on the domain's edge, no instability "
                "inside the domain, or beyond the runs the laws were fitted on. Fitted runs: "
                "whether (v_c, ω* = k* v_c, ⟨M⟩ = m/μ) lies inside those runs, else each "
                "dimension outside and its factor past the fitted end (ω at that velocity). "
                f"{_fitted_runs_line(st)} ± is 1σ from the constants' covariance.",
            )
        )
    else:
        sec.lines.append("stability.json lists no critical velocity.")
    pl = st.power_law
    if isinstance(pl, dict) and pl:
        if pl.get("exponent") is not None:
            exponent = format_value(
                to_float(pl.get("exponent")), to_float(pl.get("exponent_stderr"))
            )
            sec.lines.append(
                f"Power law v_c ∝ m^e: e = {exponent} "
                f"for m = {_range(pl.get('mass_range'))} kg (the paper: 0.35 for 0.1–2 kg)."
                + (
                    " With the extrapolated masses: e = "
                    f"{_s(pl.get('exponent_with_extrapolated'), 3)}."
                    if pl.get("exponent_with_extrapolated") is not None
                    else ""
                )
            )
        elif pl.get("reason"):
            sec.lines.append(f"No power law: {pl['reason']}.")
    od = [e for e in st.outside_domain if isinstance(e, dict)]
    if od:
        sec.tables.append(
            Table(
                "Instabilities outside the domain (not used for v_c)",
                ["plow_mass [kg]", "branch", "below v [m s-1]", "note"],
                [
                    [
                        _s(e.get("plow_mass")),
                        _s(e.get("branch")),
                        _s(e.get("velocity_below")),
                        _s(e.get("note")),
                    ]
                    for e in od
                ],
                row_class=["extrap"] * len(od),
            )
        )
    fm = [e for e in st.fastest_modes if isinstance(e, dict)]
    if fm:
        sec.tables.append(
            Table(
                "Fastest-growing mode k*(m, v)",
                [
                    "plow_mass [kg]",
                    "v [m s-1]",
                    "k* [m-1]",
                    "σ*",
                    "k* track [m-1]",
                    "σ track",
                    "drift* [mm/lap]",
                    "λ jerk [m]",
                    "fitted runs",
                    "flags",
                ],
                [
                    [
                        _s(e.get("plow_mass")),
                        _s(e.get("velocity")),
                        _pm(e.get("k_star"), e.get("k_star_stderr")),
                        _s(e.get("sigma_star"), 3),
                        _s(e.get("k_star_track")),
                        _s(e.get("sigma_track"), 3),
                        _mm_pm(e.get("drift_star"), e.get("drift_star_stderr")),
                        _s(e.get("jerk_wavelength"), 3),
                        short_verdict(e.get("campaign_validity")),
                        ", ".join(
                            x
                            for x, f in (
                                ("extrapolated", e.get("extrapolated")),
                                ("on edge", e.get("on_edge")),
                            )
                            if f
                        )
                        or _s(e.get("reason")),
                    ]
                    for e in fm
                ],
                row_class=[
                    "extrap"
                    if e.get("extrapolated")
                    or e.get("on_edge")
                    or (e.get("campaign_validity") or {}).get("inside_campaign") is False
                    else ""
                    for e in fm
                ],
                note="drift*: −arg R / k of k* per lap, along the plow's travel. ± is 1σ from "
                "the constants' covariance, drift*'s with k* moving with the constants; none "
                "where k* is on the k range's edge.",
            )
        )
    for note in st.notes:
        sec.lines.append(f"Note: {note}")
    from washfit.report.beyond_tables import beyond_tables  # it builds on this module

    lines, tables = beyond_tables(res)
    sec.lines += lines
    sec.tables += tables
    return sec


def _fitted_runs_line(st):
    """The runs the laws were fitted on, in words, and how many predictions lie inside them."""
    fr = getattr(st, "fitted_region", None) or {}
    if not fr:
        return "The campaign fitted no laws: no prediction is judged against its runs."
    cv = [e.get("campaign_validity") or {} for e in st.critical_velocity if isinstance(e, dict)]
    n_in = sum(1 for c in cv if c.get("inside_campaign") is True)
    n = sum(1 for c in cv if c.get("inside_campaign") is not None)
    return (
        f"The laws were fitted on {fr.get('n_runs')} {'/'.join(fr.get('scenes', []))} runs: v "
        f"{_range(fr.get('velocity'))} m s-1, ω {_range(fr.get('omega'))} rad s-1, ⟨M⟩ "
        f"{_range(fr.get('plowed_mass'))} kg; {n_in} of {n} predicted v_c lie inside them."
    )


def _range(r):
    """[lo, hi] as "lo–hi"."""
    if isinstance(r, (list, tuple)) and len(r) == 2:
        return f"{_s(r[0], 3)}–{_s(r[1], 3)}"
    return _s(r) or "(not given)"


def _pm(v, e):
    v, e = to_float(v), to_float(e)
    if not math.isfinite(v):
        return ""
    return format_value(v, e) if math.isfinite(e) and e > 0 else f"{v:.4g}"


def _mm_pm(v, e):
    """A length and its error [m] as "value ± error" in mm; the value alone without an error."""
    v, e = 1e3 * to_float(v), 1e3 * to_float(e)
    return _pm(v, e) if math.isfinite(e) and e > 0 else _s(v, 3)


_COLUMN_UNITS = {
    "plow_mass": "kg",
    "v_c": "m s-1",
    "v_c_stderr": "m s-1",
    "k_star": "m-1",
    "k_star_track": "m-1",
    "k_star_stderr": "m-1",
    "velocity": "m s-1",
    "plowed_mass": "kg",
    "omega": "rad s-1",
    "wavenumber": "m-1",
    "b": "kg s-2",
    "c": "kg s-1",
    "P": "N m-2",
    "omega_c": "rad s-1",
    "b_stderr": "kg s-2",
    "c_stderr": "kg s-1",
    "P_stderr": "N m-2",
    "omega_c_stderr": "rad s-1",
}


def _units(col):
    u = _COLUMN_UNITS.get(col)
    return f"{col} [{u}]" if u else col


# ----------------------------------------------------------------------------- quality


def _H_residuals(res):
    """Per imposed_flat run: RMS z (per component) of H against its group's fit."""
    out = {}
    g, r = res.groups, res.runs
    if g is None or r is None or not {"b", "c", "P", "plowed_mass", "velocity"}.issubset(g.columns):
        return out
    M, v = column(r, "plowed_mass"), column(r, "velocity")
    H = column(r, "H_re") + 1j * column(r, "H_im")
    w, e = column(r, "omega"), column(r, "H_stderr")
    for row in g.itertuples():
        sel = (
            close_to(M, row.plowed_mass)
            & close_to(v, row.velocity)
            & np.isfinite(H)
            & (w > 0)
            & (e > 0)
        )
        if not np.isfinite([row.b, row.c, row.P]).all():
            continue
        for i in np.flatnonzero(sel):
            d = (H[i] - H_model(w[i], row.b, row.c, row.P, row.velocity)) / e[i]
            out[str(r["run_id"].iloc[i])] = math.sqrt((d.real**2 + d.imag**2) / 2)
    return out


def _flags(value):
    """runs.csv flags (";"-joined, or a JSON list) as "a, b"."""
    text = (
        ""
        if value is None or (isinstance(value, float) and not math.isfinite(value))
        else str(value)
    )
    text = text.strip()
    if text.startswith("["):
        try:
            return ", ".join(str(x) for x in json.loads(text))
        except ValueError:
            pass
    return ", ".join(x.strip() for x in text.split(";") if x.strip())


def quality_section(res):
    """Section 5: per-run quality (SNR, flags, residuals) and per-group fit statistics."""
    sec = Section("quality", "Per-run quality")
    r = res.runs
    if r is None:
        sec.lines.append(f"No per-run results: {res.why_missing('runs')}.")
        return sec
    zH = _H_residuals(res)
    zG = {}
    if res.gcheck is not None and "run_id" in res.gcheck.columns:
        zG = dict(zip(res.gcheck["run_id"].astype(str), column(res.gcheck, "z")))
    snr, nper = column(r, "snr"), column(r, "n_periods")
    rows, cls = [], []
    for i, row in enumerate(r.itertuples()):
        rid = str(getattr(row, "run_id", ""))
        st = str(getattr(row, "status", ""))
        flags = _flags(getattr(row, "flags", ""))
        res_cell = ""
        if rid in zH:
            res_cell = f"H: {zH[rid]:.2f}"
        elif rid in zG and np.isfinite(zG[rid]):
            res_cell = f"G: {zG[rid]:.2f}"
        rows.append(
            [
                rid,
                str(getattr(row, "scene", "")),
                st,
                _s(snr[i], 3),
                _s(nper[i], 3),
                flags,
                res_cell,
            ]
        )
        cls.append({"failed": "fail", "warn": "warn"}.get(st, ""))
    sec.tables.append(
        Table(
            "Runs",
            ["run", "scene", "status", "SNR", "periods", "flags", "residual z"],
            rows,
            row_class=cls,
            note="Residual z: H runs, RMS per component of (H − group fit)/stderr; G runs, the G "
            "check's z. about 1 is expected; much larger means the run disagrees with its group's "
            "fit.",
        )
    )
    g = res.groups
    if g is not None:
        # groups.csv's fit columns (not the phase crossover, frequencies counted, flags).
        hidden = ("omega_c_phase", "omega_c_phase_stderr", "n_omega", "flags")
        cols = [c for c in GROUP_COLUMNS if c not in hidden and c in g.columns]
        rows = [[_s(v) for v in rec] for rec in g[cols].itertuples(index=False)]
        sec.tables.append(
            Table(
                "Per-group fits of H (groups.csv)",
                [_units(c) for c in cols],
                rows,
                note="redchi: reduced χ² of the group's fit (≈ 1 when the errors are right).",
            )
        )
    return sec


# ----------------------------------------------------------------------------- provenance


def _lib_versions():
    # The installed libraries of summary.json's versions, by lower-case name.
    return {name.lower(): v for name, v in library_versions().items() if v is not None}


def provenance_section(res):
    """Section 6: versions, command line, input hashes, and the files the report could not use."""
    sec = Section("provenance", "Provenance")
    s = res.summary
    cmd = None if s is None or not s.command else " ".join(shlex.quote(str(x)) for x in s.command)
    sec.lines.append(
        f"Command line: {cmd}" if cmd else "Command line: not recorded in summary.json."
    )
    versions = {str(k).lower(): v for k, v in (s.versions if s is not None else {}).items()}
    mine = {"washfit": washfit.__version__, **_lib_versions(), "python": platform.python_version()}
    names = list(dict.fromkeys(["washfit", "python"] + sorted(set(versions) | set(mine))))
    rows = [[n, _s(versions.get(n)), _s(mine.get(n))] for n in names]
    sec.tables.append(
        Table(
            "Versions",
            ["package", "analysis (summary.json)", "this report"],
            rows,
            note="" if versions else "summary.json records no versions of the analysis.",
        )
    )
    # Input hashes: every input file (a CSV run's JSON sidecar too), with the run it belongs to.
    hrows = []
    owner = {}
    for r in _summary_runs(res):
        for pth in (r.get("inputs") or {}) if isinstance(r.get("inputs"), dict) else ():
            owner[pth] = r.get("run_id")
        if r.get("path") is not None:
            owner.setdefault(r.get("path"), r.get("run_id"))
    hashes = s.inputs if s is not None else {}
    hrows = [[str(k), _s(owner.get(k)), str(v)] for k, v in sorted(hashes.items())]
    if hrows:
        from pathlib import PurePath

        if all(not r[1] or PurePath(r[0]).stem == r[1] for r in hrows):
            # Run ids are the file names: the column would only repeat them.
            sec.tables.append(
                Table("Input files (sha256)", ["file", "sha256"], [[r[0], r[2]] for r in hrows])
            )
        else:
            sec.tables.append(Table("Input files (sha256)", ["file", "run", "sha256"], hrows))
    else:
        sec.lines.append("No input hashes recorded.")
    if res.problems:
        sec.tables.append(
            Table(
                "Result files the report could not use",
                ["file", "reason"],
                [[k, v] for k, v in sorted(res.problems.items())],
            )
        )
    if res.out_dir is not None:
        gen = getattr(res, "generation", None)
        sec.lines.append(
            f"Results folder: {res.out_dir.name}" + (f", generation {gen}" if gen else "")
        )
    return sec


def _zero_spreads(constants):
    """Names whose run-to-run spread was estimated and is 0 (the glossary's order)."""
    return [n for n in ("B0", "C0", "P", "chi", "mu") if estimated_spread(constants, n) == 0]


@fill_doc
def key_results(res):
    """A few lines for the top of the report: the constants and v_c(m) against the paper.

    Parameters
    ----------
    %(res)s

    Returns
    -------
    list of str
    """
    out = []
    parts = []
    spreads = False
    for name in ("B0", "C0", "v0", "chi", "mu", "rho"):
        val, err = constant_value(res.constants, name), constant_stderr(res.constants, name)
        if val is None:
            continue
        pv, pe, unit, _ = PAPER[name]
        u = "" if unit == "1" else f" {unit}"
        sp = constant_spread(res.constants, name)
        spreads = spreads or sp is not None
        cell = (
            f"{format_value(val, sp)}{u} (mean ± {format_value(err) if err else 'n/a'})"
            if sp
            else f"{format_value(val, err)}{u}"
        )
        parts.append(
            f"{_UNICODE[name]} = {cell} (paper {format_value(pv, pe) if pe else f'{pv:.3g}'})"
        )
    if parts:
        out.append("Constants: " + "; ".join(parts) + ".")
    elif res.constants is None:
        out.append(f"No constants: {res.why_missing('constants')}.")
    if spreads:
        out.append(
            "x ± s (mean ± e): s is the sand's run-to-run spread, what one run scatters by "
            "(as the paper writes χ = 0.9 ± 0.05); e is the standard error of the campaign's "
            "mean over its runs."
        )
    elif zeros := _zero_spreads(res.constants):
        out.append(
            "No run-to-run spread of the sand was found (τ = 0 for "
            f"{', '.join('P' if z == 'P' else _UNICODE[z] for z in zeros)}): each ± "
            "above is the standard error of the campaign's mean, not the run-to-run scatter "
            "that the paper's ± 0.05 on χ describes."
        )
    st = res.stability
    pl = st.power_law if st is not None else {}
    if pl.get("exponent") is not None:
        out.append(
            "Critical velocity v_c ∝ "
            f"m^({format_value(to_float(pl['exponent']), to_float(pl.get('exponent_stderr')))}) "
            f"for m = {_range(pl.get('mass_range'))} kg (paper: exponent 0.35 for 0.1–2 kg)."
        )
    ents = [
        e
        for e in (st.critical_velocity if st is not None else [])
        if isinstance(e, dict) and e.get("v_c") is not None
    ]
    if ents:
        out.append(
            "v_c: "
            + ", ".join(
                f"{_s(e['plow_mass'], 3)} kg → {_pm(e['v_c'], e.get('v_c_stderr'))} m s-1"
                + (" (extrapolated)" if e.get("extrapolated") else "")
                for e in ents[:6]
            )
            + ("…" if len(ents) > 6 else "")
            + "."
        )
    return out


@fill_doc
def build_sections(res):
    """All text sections of the report (figures are separate), in order.

    Parameters
    ----------
    %(res)s

    Returns
    -------
    dict
        key -> Section for campaign, constants, stability, design, quality, provenance, and
        ``scans`` (the lab profile scans) when the results hold scans.
    """
    from washfit.report.design_section import design_section  # it builds on this module

    out = {
        "campaign": campaign_section(res),
        "constants": constants_section(res),
        "stability": stability_section(res),
        "design": design_section(res),
        "quality": quality_section(res),
        "provenance": provenance_section(res),
    }
    if getattr(res, "scans", None) is not None:
        from washfit.report.profiles import profiles_sections

        sec = profiles_sections(res.scans)["scans"]
        out["scans"] = Section(
            "scans",
            "Lab profile scans",
            lines=[
                (
                    "The scans listed in the campaign folder's scan manifest, analysed as washfit "
                    "profiles does (scans.csv, series.csv, profiles.json)."
                )
            ]
            + sec.lines,
            tables=sec.tables,
        )
    return out
