"""A design from an analysed campaign: its constants, its runs' measured noise, its information.

The glue between ``washfit analyze``'s outputs (``constants.json``, ``runs.csv``) and the pure
functions of :mod:`washfit.design.optimal`: used by ``washfit design`` and by the report's section
on where the campaign's information lies and what the next runs would buy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from washfit.core.docs import fill_doc
from washfit.core.glossary import G as GRAVITY
from washfit.design import config as dc
from washfit.design import evidence as ev
from washfit.design import optimal as d
from washfit.records import schema
from washfit.records.results import Constants, ResultsError, StabilityReport, read_runs

__all__ = [
    "campaign_noise",
    "constants_values",
    "design_from_outputs",
    "information_table",
    "load_campaign",
    "next_runs_table",
    "run_spreads",
]

#: What the predicted variance does and does not include, said wherever a prediction is shown.
SPREAD_NOTE = (
    "Cramér–Rao stderr of the campaign's global model at its fitted constants, from "
    "the runs' measured stderr; the sand's run-to-run spread of the laws is {spread}"
)


def _record(constants):
    """A :class:`washfit.records.results.Constants` from the record or the constants.json dict."""
    return constants if isinstance(constants, Constants) else Constants.from_json(constants)


def load_campaign(out_dir):
    """The runs table, constants and stability of a ``washfit analyze`` output folder.

    Parameters
    ----------
    out_dir : str or path-like
        The folder (``runs.csv`` and ``constants.json``; ``stability.json`` if there).

    Returns
    -------
    runs : pandas.DataFrame
    constants : washfit.records.results.Constants
    stability : washfit.records.results.StabilityReport or None

    Raises
    ------
    washfit.design.optimal.DesignError
        When runs.csv or constants.json is missing or unreadable (the message names it).
    washfit.records.results.ResultsError
        When a file is not of its record's form (the file and the field named).
    """
    out = Path(out_dir)
    cpath, rpath, spath = out / "constants.json", out / "runs.csv", out / "stability.json"
    try:
        constants = Constants.read(cpath)
        runs = read_runs(rpath)
    except FileNotFoundError as exc:
        raise d.DesignError(f"{exc.filename}: no such file (run `washfit analyze` first)") from None
    except (ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, ResultsError):
            raise
        raise d.DesignError(f"{rpath}: not a readable runs table ({exc})") from None
    missing = [c for c in _COLUMNS if c not in runs]
    if missing:
        raise d.DesignError(f"{rpath}: column(s) {missing} missing")
    stability = StabilityReport.read(spath) if spath.exists() else None
    return runs, constants, stability


def constants_values(constants):
    """B0, C0, v0, P, chi, mu, rho of a campaign (P from ρ, μ, χ when absent).

    Parameters
    ----------
    constants : washfit.records.results.Constants or dict
        The campaign's constants (the record, or the constants.json dict).

    Returns
    -------
    dict
        name -> value. [their units]

    Raises
    ------
    washfit.design.optimal.DesignError
        When a constant is null (with the reason the fit gave).
    """
    c = _record(constants)
    vals = {n: c.value(n) for n in ("B0", "C0", "v0", "P", "chi", "mu", "rho")}
    if vals["P"] is None and None not in (vals["rho"], vals["mu"], vals["chi"]):
        vals["P"] = vals["mu"] * GRAVITY * vals["rho"] * vals["chi"]
    bad = {n: c.reason(n) for n in d.BASIS if vals[n] is None}
    if bad:
        raise d.DesignError(
            "the campaign does not determine "
            + "; ".join(f"{n} ({r})" for n, r in bad.items())
            + ": a design needs every constant's value"
        )
    if vals["rho"] is None:
        vals["rho"] = vals["P"] / (vals["mu"] * GRAVITY * vals["chi"])
    return vals


def campaign_noise(runs, values):
    """The campaign's measured per-run noise: median stderr/|H|, and one run's χ and μ stderr.

    Returns
    -------
    dict
        ``rel_noise`` [1], ``rel_noise_range`` (10th and 90th percentiles) [1], ``chi_stderr``,
        ``mu_stderr`` [1] (None when the table has none), ``n_runs`` [1].
    """
    r = d.relative_noise(runs, values)
    out = {
        "rel_noise": float(np.median(r)),
        "rel_noise_range": [float(x) for x in np.percentile(r, [10, 90])],
        "n_runs": int(r.size),
    }
    for col in ("chi_stderr", "mu_stderr"):
        s = runs[col].to_numpy(float) if col in runs else np.array([])
        s = s[np.isfinite(s) & (s > 0)]
        out[col] = float(np.median(s)) if s.size else None
    return out


def run_spreads(constants):
    """The sand's run-to-run spreads as the laws' fit reports them (each constant's ``spread``).

    Parameters
    ----------
    constants : washfit.records.results.Constants or dict
        The constants (an entry may carry ``"spread": {"value", "stderr", "unit"}``, the
        run-to-run standard deviation of that constant).

    Returns
    -------
    dict
        Relative τ of B0, C0, P [1] and absolute spreads of chi, mu [1], for the constants that
        carry one; empty when the fit estimated none.
    """
    c = _record(constants)
    out = {}
    for name in ("B0", "C0", "P", "chi", "mu"):
        e = c.estimates.get(name)
        if e is None:
            continue
        # a Spread record where the results layer models it, else the raw {"value", ...} entry
        sp = getattr(e, "spread", None) or e.extra.get("spread")
        val = sp.get("value") if isinstance(sp, dict) else getattr(sp, "value", None)
        if not isinstance(val, (int, float)) or not math.isfinite(val) or val < 0:
            continue
        if name in ("chi", "mu"):
            out[name] = float(val)
        elif e.value:
            out[name] = float(val) / abs(float(e.value))
    return out


def _spread_note(spreads):
    if not spreads:
        return "not included (the fit estimated none)"
    parts = [
        f"tau_{k} = {v:.3g}" + ("" if k in ("chi", "mu") else " (relative)")
        for k, v in spreads.items()
    ]
    return "included, as the fit estimated it: " + ", ".join(parts)


_COLUMNS = ("scene", "velocity", "plowed_mass", "omega", "H_re", "H_im", "H_stderr")


def _setup(runs, constants, use_g=None):
    missing = [c for c in _COLUMNS if c not in runs]
    if missing:
        raise d.DesignError(f"the runs table has no column(s) {missing}: no run measured H")
    vals = constants_values(constants)
    noise = campaign_noise(runs, vals)
    spread = run_spreads(constants)
    if use_g is None:
        use_g = bool(_record(constants).method.get("G_runs_in_fit", False))
    F0, per = d.campaign_information(runs, vals, use_g=use_g, spreads=spread)
    note = SPREAD_NOTE.format(spread=_spread_note(spread))
    return vals, noise, spread, F0, per, use_g, note


def design_from_outputs(
    out_dir,
    target,
    n_runs,
    plow_mass=None,
    scene="imposed_flat",
    velocities=None,
    masses=None,
    default_velocities=(0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0),
    default_masses=(0.3, 0.58, 1.0, 1.5),
    omega_range=None,
    max_duration=300.0,
    min_duration=30.0,
    kind="c",
    max_repeats=None,
    sample_rate=100.0,
    track_length=5.0,
    amplitude=0.002,
    duration_exponent=0.0,
    extend=None,
    test_runs=None,
):
    """Design the next runs of an analysed campaign and render them as a TOML config.

    The runs that shrink the target's error are chosen inside the region the campaign's laws
    were fitted on (the paper's design for a campaign without fitted runs), unless `extend`
    lets them reach beyond it; for v_c and k_star, test runs stand at the onset
    (:mod:`washfit.design.evidence`).

    Parameters
    ----------
    out_dir : str or path-like
        ``washfit analyze`` output folder.
    target : str
        Target(s), see :func:`washfit.design.optimal.parse_targets`.
    n_runs : int
        Runs to add, the test runs among them. [1]
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    scene : str
        Scene of the runs (:func:`washfit.design.optimal.design_scenes`).
    velocities, masses : sequence of float, optional
        The rig's velocities and plowed masses the runs chosen may use (default the campaign's
        own and `default_velocities`, `default_masses`, with the onset's v_c and m/μ for v_c
        and k_star). [m s-1], [kg]
    default_velocities, default_masses : sequence of float
        Added to the campaign's own when `velocities` or `masses` is None. [m s-1], [kg]
    omega_range : (float, float), optional
        Excitations the stage can impose. [rad s-1]
    max_duration, min_duration : float
        Record length limits. [s]
    kind : {"c", "D"}
        Criterion.
    max_repeats : int, optional
        Most times one candidate may be chosen.
    sample_rate : float
        DAQ rate. [Hz]
    track_length : float
        Track length. [m]
    amplitude : float
        Stage amplitude A_y. [m]
    duration_exponent : float
        stderr ∝ (T_ref/T)^e, T_ref the campaign's median record length. [1]
    extend : see :func:`washfit.design.evidence.parse_extend`
        How far beyond the fitted runs the design may reach (default: not at all).
    test_runs : int, optional
        Runs at the onset (default a quarter of `n_runs` for v_c and k_star, else 0).

    Returns
    -------
    dict
        ``runs`` (DataFrame, with each run's role and validity), ``targets``, ``toml`` (str),
        ``csv`` (str), ``record`` (the JSON-ready design), ``summary`` (lines to print),
        ``noise``, ``note``.

    Raises
    ------
    washfit.design.optimal.DesignError
        On missing files or constants, an empty feasible grid or none inside the region, G
        runs that the campaign's fit does not use, or a target that cannot be linearised.
    """
    runs, constants, stability = load_campaign(out_dir)
    vals, noise, spread, F0, _, use_g, note = _setup(runs, constants)
    # v_c and k* inside the domain the campaign's stability stage used
    domain = (stability.domain or None) if stability is not None else None
    if scene not in d.design_scenes():
        raise d.DesignError(
            f"--scene {scene!r}: a design chooses among {d.design_scenes()} (the "
            "scene registry's scenes feeding the fisher stage)"
        )
    if "G" in schema.scene(scene).ratios and not use_g:
        raise d.DesignError(
            f"{scene} runs (G) inform the constants only when the analysis fits G "
            "with H; this campaign's fit did not (constants.json method."
            "G_runs_in_fit is false): design runs of a scene yielding H instead"
        )
    own = runs.loc[runs["scene"].isin(d.design_scenes())]
    onset_grid = velocities is None and masses is None
    if masses is None:
        masses = _with_own(default_masses, own["plowed_mass"])
    if velocities is None:
        velocities = _with_own(default_velocities, own["velocity"])
    ref = None
    if duration_exponent:
        n = runs["n_periods"].to_numpy(float) if "n_periods" in runs else np.array([])
        T = 2 * np.pi * n / runs["omega"].to_numpy(float) if n.size else np.array([])
        T = T[np.isfinite(T)]
        ref = float(np.median(T)) if T.size else None
        if ref is None:
            raise d.DesignError("--noise-duration-exponent needs the runs' n_periods in runs.csv")
    dregion = ev.design_region(runs, constants, extend)
    p = ev.propose(
        F0,
        vals,
        target,
        n_runs,
        dregion,
        noise,
        velocities=velocities,
        masses=masses,
        onset_grid=onset_grid,
        plow_mass=plow_mass,
        domain=domain,
        n_test=test_runs,
        scene=scene,
        omega_range=omega_range,
        kind=kind,
        max_repeats=max_repeats,
        spreads=spread,
        duration_exponent=duration_exponent,
        reference_duration=ref,
        track_length=track_length,
        sample_rate=sample_rate,
        max_duration=max_duration,
        min_duration=min_duration,
        amplitude=amplitude,
    )
    cand = p["candidates"]
    lo, hi = noise["rel_noise_range"]
    where = _where_lines(p)
    header = [
        (
            f"from {Path(out_dir) / 'constants.json'} and {noise['n_runs']} runs of "
            f"{Path(out_dir) / 'runs.csv'}"
        ),
        f"noise of a new run: the campaign's median stderr/|H| {noise['rel_noise']:.3f} per "
        f"component (10-90 %: {lo:.3f}-{hi:.3f})"
        + (
            f", scaled as (T_ref/T)^{duration_exponent:g}"
            if duration_exponent
            else ", whatever the record's length"
        ),
        note + ".",
        (
            f"criterion {kind}; {int((cand['role'] == 'precision').sum())} feasible candidates "
            f"(v {min(velocities):g}-{max(velocities):g} m/s, <M> {min(masses):g}-"
            f"{max(masses):g} kg), {int(_allowed(cand).sum())} of them inside the region "
            "the design may choose in"
        ),
        *where,
    ]
    text = dc.config_text(
        p["runs"],
        p["targets"],
        vals,
        name=f"{Path(out_dir).name}_next",
        track_length=track_length,
        sample_rate=sample_rate,
        amplitude=amplitude,
        header=header,
    )
    summary = []
    n_prec = n_runs - p["n_test"]
    for t, e in p["targets"].items():
        at = f" at m = {plow_mass:g} kg" if t in ("v_c", "k_star") else ""
        line = (
            f"{t}{at} = {e['value']:.5g} {e['unit']}: predicted stderr now "
            f"{e['stderr_now']:.4g}, after the {n_prec} runs chosen "
            f"{e['stderr_after_precision']:.4g} "
            f"({e['stderr_now'] / e['stderr_after_precision']:.2f}x smaller)"
        )
        if p["n_test"]:
            line += (
                f"; with the {p['n_test']} test runs too {e['stderr_after']:.4g} "
                "(if the laws hold at the onset)"
            )
        summary.append(line)
    summary += where
    summary.append(note)
    record = design_record(p, kind=kind, n_runs=n_runs, plow_mass=plow_mass, note=note)
    return {
        "runs": p["runs"],
        "targets": p["targets"],
        "toml": text,
        "csv": design_csv(p["runs"], dc.run_ids(p["runs"])),
        "record": record,
        "summary": summary,
        "noise": noise,
        "note": note,
    }


def _allowed(cand):
    return (cand["role"] == "precision") & cand["within_design_region"].astype(bool)


def _where_lines(p):
    """Where the design's runs go against the fitted region, in words (a few lines)."""
    dr, runs = p["region"], p["runs"]
    lines = ["candidates chosen by the criterion: inside " + dr.describe()]
    prec = runs[runs["role"] == "precision"]
    tests = runs[runs["role"] == "test"]
    if len(prec):
        r = ev.reach(prec)
        n_out = r["n_outside"]
        lines.append(
            f"{len(prec) - n_out} of the {len(prec)} runs chosen lie inside the fitted runs"
            + (
                f"; the design extrapolates: {n_out} lie outside them, reaching "
                + ev.reach_words(r)
                if n_out
                else ""
            )
        )
    if len(tests):
        r = ev.reach(tests)
        lines.append(
            f"{len(tests)} test runs at the onset, where the target is decided: "
            + (
                "inside the fitted runs"
                if not r["n_outside"]
                else f"{r['n_outside']} outside the fitted runs, reaching {ev.reach_words(r)}: "
                "they measure H where the laws were not fitted, to compare with the "
                "prediction given for each"
            )
        )
    lines += p["notes"]
    return lines


#: Columns of the design's CSV, in order (those present).
CSV_COLUMNS = (
    "order",
    "run_id",
    "role",
    "test_point",
    "scene",
    "velocity",
    "plowed_mass",
    "omega",
    "wavenumber",
    "omega_over_omega_c",
    "n_laps",
    "n_periods",
    "duration",
    "harmonic_distance",
    "amplitude_scale",
    "inside_fitted",
    "within_design_region",
    "region_verdict",
    "velocity_side",
    "velocity_factor",
    "omega_side",
    "omega_factor",
    "plowed_mass_side",
    "plowed_mass_factor",
    "pred_re",
    "pred_im",
    "pred_stderr_re",
    "pred_stderr_im",
    "run_stderr",
)


#: The columns of a run's setting and role (the JSON's per-run fields).
_SETTING = CSV_COLUMNS[CSV_COLUMNS.index("role") : CSV_COLUMNS.index("amplitude_scale") + 1]


def design_csv(runs, run_ids):
    """The designed runs as CSV text: one row a run, its setting, role, validity, prediction.

    Parameters
    ----------
    runs : pandas.DataFrame
        :func:`washfit.design.evidence.propose`'s runs.
    run_ids : sequence of str
        Their run_ids in the TOML.

    Returns
    -------
    str
    """
    t = runs.assign(order=np.arange(1, len(runs) + 1), run_id=list(run_ids))
    cols = [c for c in CSV_COLUMNS if c in t] + [c for c in t if c.endswith("_stderr_after")]
    return t[cols].to_csv(index=False)


def design_record(p, kind="c", n_runs=None, plow_mass=None, note=""):
    """The design as JSON-ready data: targets, onset, region, reach and each run's validity.

    Parameters
    ----------
    p : dict
        :func:`washfit.design.evidence.propose`'s result.
    kind : str
        Criterion.
    n_runs : int, optional
        Runs asked. [1]
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    note : str
        What the predicted stderr includes.

    Returns
    -------
    dict
    """
    runs = p["runs"]
    ids = dc.run_ids(runs)
    out_runs = []
    for rid, (_, r), rec in zip(ids, runs.iterrows(), p["records"]):
        row = {"run_id": rid}
        for c in _SETTING:
            if c in r:
                row[c] = r[c].item() if hasattr(r[c], "item") else r[c]
        row["stderr_after"] = {
            c[: -len("_stderr_after")]: float(r[c]) for c in runs if c.endswith("_stderr_after")
        }
        row["predicted"] = {
            "re": float(r["pred_re"]),
            "im": float(r["pred_im"]),
            "model_stderr_re": float(r["pred_stderr_re"]),
            "model_stderr_im": float(r["pred_stderr_im"]),
            "run_stderr": float(r["run_stderr"]),
        }
        row["within_design_region"] = bool(r["within_design_region"])
        row["campaign_validity"] = rec
        out_runs.append(row)
    return {
        "criterion": kind,
        "n_runs": n_runs if n_runs is not None else len(runs),
        "n_test": p["n_test"],
        "plow_mass": plow_mass,
        "targets": p["targets"],
        "note": note,
        "onset": p["onset"],
        "region": p["region"].to_dict(),
        "reach": {
            "precision": ev.reach(runs[runs["role"] == "precision"]),
            "test": ev.reach(runs[runs["role"] == "test"]),
        },
        "extrapolates": bool(
            (~runs.loc[runs["role"] == "precision", "inside_fitted"].astype(bool)).any()
        ),
        "runs": out_runs,
    }


@fill_doc
def information_table(
    runs, constants, names=("B0", "C0", "v0", "P", "chi", "mu"), plow_mass=None, domain=None
):
    """Share of the campaign's information on each constant carried by each run.

    Parameters
    ----------
    %(runs_constants)s
    names : sequence of str
        Constants (and v_c, k_star with `plow_mass`).
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    domain : dict, optional
        Validity domain of v_c (stability.json's; default 0.2-2 m/s, 10-125 m-1).

    Returns
    -------
    pandas.DataFrame
        run_id, scene, velocity, plowed_mass, omega, and one share column per name (summing to 1
        over the runs). [1]

    Raises
    ------
    washfit.design.optimal.DesignError
        When a constant is undetermined.
    """
    vals, _, _, F, per, _, _ = _setup(runs, constants)
    out = runs[["run_id", "scene", "velocity", "plowed_mass", "omega"]].copy()
    for n in names:
        try:
            _, g = d.target_gradient(n, vals, plow_mass, domain)
            out[n] = d.information_shares(per, F, g)
        except d.DesignError:
            continue  # a constant the campaign does not determine has no shares to show
    return out


@fill_doc
def next_runs_table(
    runs,
    constants,
    targets=("B0", "C0", "v0", "v_c"),
    plow_mass=0.25,
    n_runs=(6, 12),
    domain=None,
    extend=None,
    **grid,
):
    """What the next runs would buy: each target's predicted stderr now and after N designed runs.

    The runs are chosen inside the region the campaign's laws were fitted on (unless `extend`),
    with test runs at the onset for v_c and k_star (:func:`washfit.design.evidence.propose`).

    Parameters
    ----------
    %(runs_constants)s
    targets : sequence of str
        Targets (v_c and k_star at `plow_mass`).
    plow_mass : float
        Plow mass of v_c and k_star. [kg]
    n_runs : sequence of int
        Numbers of added runs to show. [1]
    domain : dict, optional
        Validity domain of v_c (stability.json's).
    extend : see :func:`washfit.design.evidence.parse_extend`
    **grid
        ``velocities``, ``plowed_masses`` (with the campaign's own), and what
        :func:`washfit.design.evidence.propose` takes (omega_range, n_test, ...).

    Returns
    -------
    rows : list of dict
        target, value, unit, stderr_now, and for each N ``stderr_after_N`` and ``runs_N`` (the
        designed runs in words, each group with its place against the fitted runs): the first
        N runs chosen by one design of max(n_runs) runs, ordered so that each next run buys the
        most, then its test runs; ``n_test``, ``stderr_after_precision`` (without the test
        runs), ``inside`` (the runs in words against the fitted runs), ``onset``; or ``reason``
        when the target cannot be designed for.
    note : str
        What the prediction includes, and the region the runs were chosen in.
    """
    vals, noise, spread, F0, _, _, note = _setup(runs, constants)
    g = {"velocities": (0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0), "plowed_masses": (0.3, 0.58, 1.0, 1.5)}
    g.update(grid)
    own = runs.loc[runs["scene"].isin(d.design_scenes())]
    velocities = _with_own(g.pop("velocities"), own["velocity"])
    masses = _with_own(g.pop("plowed_masses"), own["plowed_mass"])
    dregion = ev.design_region(runs, constants, extend)
    rows = []
    n_max = max(n_runs)
    for t in targets:
        try:
            # One design of the most runs; the runs chosen come in the order that buys most
            # first, so its first n are what n runs would buy (within a few % of an n-run
            # design's own); its test runs come last.
            p = ev.propose(
                F0,
                vals,
                t,
                n_max,
                dregion,
                noise,
                velocities=velocities,
                masses=masses,
                plow_mass=plow_mass,
                domain=domain,
                spreads=spread,
                **g,
            )
        except d.DesignError as exc:
            rows.append({"target": t, "reason": str(exc)})
            continue
        e = p["targets"][t]
        row = {
            "target": t,
            "value": e["value"],
            "unit": e["unit"],
            "stderr_now": e["stderr_now"],
            "stderr_after_precision": e["stderr_after_precision"],
            "n_test": p["n_test"],
            "onset": p["onset"],
        }
        chosen = p["runs"]
        n_prec = n_max - p["n_test"]
        for n in n_runs:
            # the first n runs chosen; with n = the whole design, its test runs too
            part = chosen.iloc[: min(n, n_max)]
            row[f"stderr_after_{n}"] = float(part[f"{t}_stderr_after"].iloc[-1])
            row[f"runs_{n}"] = _runs_in_words(part)
        row["inside"] = _inside_words(chosen, n_prec)
        rows.append(row)
    return rows, note + "; runs chosen inside " + dregion.describe()


def _with_own(grid, own):
    x = np.asarray(own, float)
    return sorted({round(float(v), 6) for v in x[np.isfinite(x)]} | set(map(float, grid)))


def _runs_in_words(part):
    """ "9× (v 1, <M> 1, inside); test 3× (v 0.91, <M> 0.44, omega 1.6-2.5x)"."""
    out = []
    for role, grp in part.groupby("role", sort=False):
        tag = "test " if role == "test" else ""
        for (v, m), gg in grp.groupby(["velocity", "plowed_mass"], sort=True):
            verdicts = sorted(set(gg["region_verdict"]))
            out.append(f"{tag}{len(gg)}× (v {v:g}, <M> {m:g}, {'; '.join(verdicts)})")
    return ", ".join(out)


def _inside_words(chosen, n_prec):
    prec, tests = chosen.iloc[:n_prec], chosen.iloc[n_prec:]
    words = f"{int(prec['inside_fitted'].sum())} of {len(prec)} chosen"
    if len(tests):
        words += f", {int(tests['inside_fitted'].sum())} of {len(tests)} test runs"
    return words + " inside the fitted runs"
