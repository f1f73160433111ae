"""The page of ``washfit compare``: compare.json, compare.html and compare.pdf in one folder.

Built with the report's machinery: :class:`~washfit.report.tables.Section` / ``Table`` objects
rendered by the shared Jinja2 macros and by the PDF's page layout (:func:`washfit.report.pdf.
write_parts`), the figures of :mod:`washfit.report.compare_figures`, each laid out once for its
PNG and its PDF page (:func:`washfit.report.render.render_png`). Every file is written
atomically; the numbers are :mod:`washfit.report.compare`'s.
"""

from __future__ import annotations

import math
from pathlib import Path

import washfit
from washfit.core.atomic import atomic_path, write_json, write_text
from washfit.report.compare import compare_outputs
from washfit.report.tables import Section, Table, _s

__all__ = ["build_compare", "compare_sections"]

TITLE = "washfit comparison"
_SYMBOL = {"B0": "B₀", "C0": "C₀", "v0": "v₀", "chi": "χ", "mu": "μ", "rho": "ρ", "P": "P"}


def _pm(v, e):
    if v is None:
        return "—"
    return f"{_s(v)} ± {_s(e, 2)}" if e is not None else _s(v)


def _p(p):
    if p is None or not math.isfinite(p):
        return "—"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def _test(c):
    # "t(12.3) = 2.1" or "z = 2.1".
    if c.get("z") is None:
        return "—"
    return (f"t({c['df']:.3g})" if c.get("test") == "t" else "z") + f" = {c['z']:.2f}"


def _verdict(c):
    if c.get("p_holm") is None:
        return "untested"
    return "yes" if c["found"] else "no"


def _constants_table(cmp):
    labels = [i["label"] for i in cmp["inputs"]]
    rows, cls = [], []
    for r in [*cmp["constants"], *cmp["critical_velocity"], *cmp.get("groups", [])]:
        if "velocity" in r:
            name = f"{r['name']}, <M> {_s(r['plowed_mass'], 3)}, v {_s(r['velocity'], 3)}"
        elif "name" in r:
            name = f"{_SYMBOL.get(r['name'], r['name'])} [{r['unit']}]"
        else:
            name = f"v_c, m = {_s(r['plow_mass'], 3)} kg"
        for c in r["comparisons"]:
            a = next(v for v in r["values"] if v["label"] == c["a"])
            b = next(v for v in r["values"] if v["label"] == c["b"])
            rows.append(
                [
                    name,
                    _pm(a["value"], a["stderr"]),
                    _pm(b["value"], b["stderr"]),
                    _spread(a, b),
                    _pm(c["difference"], c["stderr"]),
                    _test(c),
                    _p(c["p_value"]),
                    _p(c["p_holm"]),
                    _verdict(c),
                ]
            )
            cls.append("warn" if c["found"] else "")
    pair = " against ".join(labels) if len(labels) == 2 else "each pair"
    return Table(
        f"Constants, v_c and the groups' b and c: {pair}",
        [
            "quantity",
            "A ± stderr",
            "B ± stderr",
            "spread τ of A / B",
            "A − B ± stderr",
            "test",
            "p",
            "p, Holm",
            "differ (Holm 5 %)",
        ],
        rows,
        row_class=cls,
        note=(
            "v_c in m s-1; a group's b in kg s-2 and c in kg s-1 (<M> in kg, v in m s-1). "
            "stderr is the error of each sand's mean (its run-to-run random "
            "effect included where the laws pooled one); τ is the sand's run-to-run spread, "
            "shown, not tested. "
            "Differences: z when both errors are normal, else Welch t with Satterthwaite's "
            "degrees of freedom."
        ),
    )


def _spread(a, b):
    if a.get("spread") is None and b.get("spread") is None:
        return "—"
    return f"{_s(a.get('spread'), 2)} / {_s(b.get('spread'), 2)}"


def _profile_tables(cmp):
    prof = cmp["profiles"]
    by = prof["by"] or "output"
    rows, cls = [], []
    for r in prof["conditions"]:
        for c in r["comparisons"]:
            A, B, g = r["groups"][c["a"]], r["groups"][c["b"]], c["growth"]
            rows.append(
                [
                    _s(r["velocity"], 3),
                    _s(r["plow_mass"], 3),
                    f"{c['a']} − {c['b']}",
                    _pm(A["sigma"], A["sigma_stderr"]),
                    _pm(B["sigma"], B["sigma_stderr"]),
                    _pm(g["difference"], g["stderr"]),
                    _test(g),
                    _p(g["p_holm"]),
                    _s(A["wavelength"], 3),
                    _s(B["wavelength"], 3),
                ]
            )
            cls.append("warn" if g["found"] else "")
    per = Table(
        f"Per condition, series grouped by {by}",
        [
            "v [m s-1]",
            "m [kg]",
            f"{by}s",
            "σ of A / lap",
            "σ of B / lap",
            "σ A − B",
            "test",
            "p, Holm",
            "λ of A [m]",
            "λ of B [m]",
        ],
        rows,
        row_class=cls,
        note="σ: series.csv's sigma_mode ± its stderr; λ: the dominant mode's L/j, last scan.",
    )
    orow, ocls = [], []
    for r in prof["overall"]:
        for c in r["comparisons"]:
            orow.append(
                [
                    r["quantity"],
                    f"{c['a']} − {c['b']}",
                    _s(c["k"], 3),
                    _pm(c["difference"], c["stderr"]) + f" [{r['unit']}]",
                    _s(c["tau"], 2) if c.get("tau") is not None else "—",
                    _test(c),
                    _p(c["p_value"]),
                    _p(c["p_holm"]),
                    _verdict(c),
                ]
            )
            ocls.append("warn" if c["found"] else "")
    overall = Table(
        "Across the conditions",
        [
            "quantity",
            f"{by}s",
            "conditions",
            "mean difference",
            "τ",
            "test",
            "p",
            "p, Holm",
            "differ (Holm 5 %)",
        ],
        orow,
        row_class=ocls,
        note=(
            "Growth: the conditions' differences pooled with a random effect (REML τ, modified "
            "Hartung–Knapp t with k − 1 degrees of freedom); wavelength: the paired t test of "
            "its differences (k − 1 degrees of freedom)."
        ),
    )
    return [overall, per]


def _family_line(cmp):
    t = cmp["tests"]
    found = (
        f"{t['n_found']} difference(s) found at 5 % after Holm's adjustment: "
        + "; ".join(t["found"])
        + "."
        if t["n_found"]
        else "No difference is found at 5 % after Holm's adjustment."
    )
    return (
        f"{t['n']} tests were made; {t['n_nominal']} of them have p < 5 % before adjustment "
        f"(about {0.05 * t['n']:.1f} would by chance alone if nothing differed). " + found
    )


def compare_sections(cmp):
    """The page's sections: the comparison (tables, the family of tests) and the inputs.

    Parameters
    ----------
    cmp : dict
        compare.json's content (:func:`washfit.report.compare.compare_outputs`).

    Returns
    -------
    dict of str to washfit.report.tables.Section
    """
    main = Section("comparison", "Comparison", lines=[_family_line(cmp)])
    main.tables += [_constants_table(cmp)] if cmp["kind"] == "campaigns" else _profile_tables(cmp)
    inputs = Section(
        "inputs",
        "Inputs",
        lines=[f"washfit {washfit.__version__}; nothing refitted: the outputs as saved."],
        tables=[
            Table(
                "Outputs compared",
                ["label", "folder", "tier"],
                [[i["label"], i["path"], i.get("tier") or "—"] for i in cmp["inputs"]],
            )
        ],
    )
    return {"comparison": main, "inputs": inputs}


def _figures(cmp):
    import json

    from washfit.report import compare_figures
    from washfit.report.load import load_results

    if cmp["kind"] == "profiles":
        return compare_figures.profile_figures(cmp)
    paths = [Path(i["path"]) for i in cmp["inputs"]]
    results = [load_results(p) for p in paths]
    stabs = [
        json.loads((p / "stability.json").read_text(encoding="utf-8"))
        if (p / "stability.json").is_file()
        else None
        for p in paths
    ]
    return compare_figures.campaign_figures(cmp, results, stabs)


def _html(cmp, sections, figures, pngs):
    from washfit.report.html import _environment, figure_entries

    figs = figure_entries(figures, pngs)
    toc = [
        {"key": "comparison", "title": sections["comparison"].title, "children": []},
        {"key": "figures", "title": "Figures", "children": figs},
        {"key": "inputs", "title": sections["inputs"].title, "children": []},
    ]
    return (
        _environment()
        .get_template("compare.html.j2")
        .render(
            title=TITLE,
            version=washfit.__version__,
            inputs=" · ".join(i["label"] for i in cmp["inputs"]),
            key_lines=[_family_line(cmp)],
            toc=toc,
            sections=sections,
            figures=figs,
        )
    )


def _pdf(path, cmp, sections, figures):
    from washfit.report import pdf

    parts = [sections["comparison"], *figures, sections["inputs"]]

    def title_lines(page_of):
        out = [(TITLE, "h1"), ("Outputs: " + ", ".join(i["label"] for i in cmp["inputs"]), "p")]
        out += [(x, "p") for x in pdf._wrap(_family_line(cmp), 100)]
        out += [("", ""), ("Contents", "h2")]
        out += [(f"{t[:90]:<92}{page_of[k]:>4}", "toc") for k, t in page_of["order"]]
        left = [f for f in figures if not f.ok]
        if left:
            out += [("", ""), ("Figures left out", "h3")]
            out += [(f"- {f.title}: {f.reason}", "p") for f in left]
        return out

    return pdf.write_parts(path, parts, title_lines, title=TITLE, name="comparison")


def build_compare(folders, out, by=None, labels=None):
    """Compare washfit outputs and write compare.json, compare.html and compare.pdf into `out`.

    Parameters
    ----------
    folders : sequence of path-like
        Two or more ``washfit analyze`` outputs, or ``washfit profiles`` outputs. [-]
    out : path-like
        The folder written (made when missing; each file replaced atomically). [-]
    by : str, optional
        Profiles: the series.csv (manifest) column grouping the series. [-]
    labels : sequence of str, optional
        A name per output (default the folder names). [-]

    Returns
    -------
    dict
        compare.json's content, with ``paths``: the three files written.

    Raises
    ------
    washfit.report.compare.CompareInputError
        When the outputs cannot be compared (see :func:`washfit.report.compare.compare_outputs`).
    OSError
        When a file cannot be written (the previous one is then intact).
    """
    from washfit.report.render import render_png

    cmp = compare_outputs(folders, by=by, labels=labels)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sections = compare_sections(cmp)
    figures = _figures(cmp)
    pngs = {id(f): render_png(f.figure) for f in figures if f.ok}
    paths = [out / "compare.json", out / "compare.html", out / "compare.pdf"]
    write_json(paths[0], cmp)
    write_text(paths[1], _html(cmp, sections, figures, pngs))
    with atomic_path(paths[2]) as tmp:
        _pdf(tmp, cmp, sections, figures)
    return {**cmp, "paths": [str(p) for p in paths]}
