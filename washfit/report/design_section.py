"""The report's design section: which runs carry the information on each constant, and what
the next runs would buy (:mod:`washfit.design.campaign`, computed from runs.csv and
constants.json; nothing is refitted).
"""

from __future__ import annotations

import numpy as np

from washfit.report.tables import Section, Table, _s

__all__ = ["design_section"]

#: Constants whose information is shown, and the targets of "what the next runs would buy".
NAMES = ("B0", "C0", "v0", "P", "chi", "mu")
TARGETS = ("B0", "C0", "v0", "v_c", "k_star")
N_RUNS = (6, 12)


def _plow_mass(res):
    """The plow mass of v_c and k*: 0.25 kg (the paper's example) if the campaign's stability
    has it inside the domain, else the first mass whose v_c lies inside."""
    ents = [
        e
        for e in (res.stability.critical_velocity if res.stability is not None else [])
        if isinstance(e, dict) and e.get("status") == "inside"
    ]
    masses = [float(e["plow_mass"]) for e in ents if e.get("plow_mass")]
    if not masses:
        return None
    return 0.25 if any(abs(m - 0.25) < 1e-9 for m in masses) else masses[0]


def _group_table(info, cols):
    g = info.groupby(["scene", "velocity", "plowed_mass"], sort=True)
    rows, cls = [], []
    for (scene, v, M), grp in g:
        shares = [100 * float(grp[c].sum()) for c in cols]
        rows.append([scene, _s(v), _s(M), str(len(grp))] + [f"{x:.1f}" for x in shares])
        cls.append("")
    # The group carrying most of v0's (or the first column's) information stands out.
    key = "v0" if "v0" in cols else cols[0]
    best = int(np.argmax([float(r[4 + cols.index(key)]) for r in rows])) if rows else None
    if best is not None:
        cls[best] = "extrap"
    return Table(
        "Share of the campaign's information on each constant, per (v, <M>) group [%]",
        ["scene", "v [m s-1]", "<M> [kg]", "runs"] + list(cols),
        rows,
        note=(
            "share_i = g' F^-1 I_i F^-1 g / g' F^-1 g of run i, summed over the group "
            "(F the campaign's Fisher information, g the constant's gradient): the "
            "shares of one constant add to 100 %; highlighted: most of v0's"
        ),
        row_class=cls,
    )


def _top_runs(info, cols):
    rows = []
    for c in cols:
        top = info.nlargest(3, c)
        rows.append(
            [c, "; ".join(f"{r.run_id} ({100 * getattr(r, c):.0f} %)" for r in top.itertuples())]
        )
    return Table(
        "The three runs carrying most of each constant's information", ["constant", "runs"], rows
    )


def _next_table(rows, note, plow_mass):
    cols = (
        ["target", "value", "unit", "stderr now"]
        + [f"after {n} designed runs" for n in N_RUNS]
        + [f"where the {N_RUNS[-1]} runs go", "inside the fitted runs"]
    )
    out, cls = [], []
    for r in rows:
        name = r["target"] + (
            f" (m = {plow_mass:g} kg)" if r["target"] in ("v_c", "k_star") else ""
        )
        if "reason" in r:
            out.append([name, "", "", "", "", "", r["reason"], ""])
            cls.append("warn")
            continue
        after = [
            f"{_s(r[f'stderr_after_{n}'], 3)} ({r['stderr_now'] / r[f'stderr_after_{n}']:.2f}x)"
            for n in N_RUNS
        ]
        out.append(
            [name, _s(r["value"], 5), r["unit"], _s(r["stderr_now"], 3)]
            + after
            + [r[f"runs_{N_RUNS[-1]}"], r["inside"]]
        )
        # a design whose runs leave the fitted runs stands out
        cls.append("" if r["inside"].startswith(_all_inside(r)) else "extrap")
    return Table(
        "What the next runs would buy (each target's own c-optimal design)",
        cols,
        out,
        note=note + f"; the first {N_RUNS[0]} runs are the first chosen of the {N_RUNS[-1]}, "
        "which come in the order that buys most first; for v_c and k_star a quarter of the "
        f"{N_RUNS[-1]} are test runs at the onset (v near v_c, <M> = m/mu, omega near k* v, "
        "whether or not the fitted runs reach it: they test the laws where the target is "
        f"decided) and come last, counted only in the column after {N_RUNS[-1]}; each group of "
        "runs says whether it lies inside the fitted runs, or by which factor it passes them; "
        "`washfit design OUT_DIR --target NAME --runs N --out NEXT.toml` writes such runs as a "
        "campaign config (`--extend` lets the runs chosen leave the fitted runs)",
        row_class=cls,
    )


def _all_inside(r):
    n = r["n_test"]
    chosen = N_RUNS[-1] - n
    words = f"{chosen} of {chosen} chosen"
    return words + (f", {n} of {n} test runs" if n else "")


def design_section(res):
    """The design section of a report.

    Parameters
    ----------
    res : washfit.report.Results
        Loaded results (runs and constants are needed).

    Returns
    -------
    washfit.report.tables.Section
        With a line saying why when the campaign cannot be analysed for its design.
    """
    from washfit.design.campaign import information_table, next_runs_table
    from washfit.design.optimal import DesignError

    sec = Section("design", "Design: where the information lies, and what the next runs would buy")
    if res.runs is None or res.constants is None:
        sec.lines.append(
            "No design: "
            + "; ".join(
                res.why_missing(a) for a in ("runs", "constants") if getattr(res, a) is None
            )
            + "."
        )
        return sec
    m = _plow_mass(res)
    names = NAMES + (("v_c",) if m else ())
    domain = (res.stability.domain or None) if res.stability is not None else None
    try:
        info = information_table(res.runs, res.constants, names, plow_mass=m, domain=domain)
        rows, note = next_runs_table(
            res.runs,
            res.constants,
            TARGETS if m else TARGETS[:3],
            plow_mass=m,
            n_runs=N_RUNS,
            domain=domain,
        )
    except DesignError as exc:
        sec.lines.append(f"No design: {exc}.")
        return sec
    cols = [c for c in names if c in info]
    if not cols:
        sec.lines.append("No design: the campaign's information determines none of the constants.")
        return sec
    sec.lines.append(
        "From the campaign's Fisher information at its fitted constants: each run's share of the "
        "information on each constant, and the predicted standard error of each target after "
        "adding runs chosen to shrink it (excitations between lap harmonics, whole-lap records, "
        "the campaign's measured noise; runs whose force would reach the sensors' range left out)."
    )
    sec.tables += [_group_table(info, cols), _top_runs(info, cols), _next_table(rows, note, m)]
    return sec
