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
    velocities=(0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0),
    masses=None,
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
):
    """Design the next runs of an analysed campaign and render them as a TOML config.

    Parameters
    ----------
    out_dir : str or path-like
        ``washfit analyze`` output folder.
    target : str
        Target(s), see :func:`washfit.design.optimal.parse_targets`.
    n_runs : int
        Runs to add. [1]
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    scene : str
        Scene of the runs (:func:`washfit.design.optimal.design_scenes`).
    velocities, masses : sequence of float, optional
        The feasible grid (masses default to the campaign's and `default_masses`). [m s-1], [kg]
    default_masses : sequence of float
        Masses added to the campaign's when `masses` is None. [kg]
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

    Returns
    -------
    dict
        ``runs`` (DataFrame), ``targets``, ``toml`` (str), ``summary`` (lines to print),
        ``noise``, ``note``.

    Raises
    ------
    washfit.design.optimal.DesignError
        On missing files or constants, an empty feasible grid, G runs that the campaign's fit
        does not use, or a target that cannot be linearised.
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
    if masses is None:
        own = runs.loc[runs["scene"].isin(d.design_scenes()), "plowed_mass"].to_numpy(float)
        masses = sorted({round(float(m), 6) for m in own[np.isfinite(own)]} | set(default_masses))
    cand = d.candidate_grid(
        velocities,
        masses,
        vals["C0"],
        vals["v0"],
        omega_range=omega_range,
        scene=scene,
        track_length=track_length,
        sample_rate=sample_rate,
        max_duration=max_duration,
        min_duration=min_duration,
    )
    peak = d.force_peak(
        cand, vals, noise["rel_noise"], amplitude=amplitude, sample_rate=sample_rate
    )
    keep = peak < d.lift_limit()
    if not keep.any():
        raise d.DesignError(
            "no feasible run: every candidate's lift would reach the force "
            "sensors' range (lower --amplitude or the masses)"
        )
    cand = cand[keep].reset_index(drop=True)
    ref = None
    if duration_exponent:
        n = runs["n_periods"].to_numpy(float) if "n_periods" in runs else np.array([])
        T = 2 * np.pi * n / runs["omega"].to_numpy(float) if n.size else np.array([])
        T = T[np.isfinite(T)]
        ref = float(np.median(T)) if T.size else None
        if ref is None:
            raise d.DesignError("--noise-duration-exponent needs the runs' n_periods in runs.csv")
    infos = d.run_information(
        cand,
        vals,
        noise["rel_noise"],
        noise["chi_stderr"],
        noise["mu_stderr"],
        spreads=spread,
        duration_exponent=duration_exponent,
        reference_duration=ref,
    )
    p = d.plan(
        F0,
        cand,
        infos,
        vals,
        target,
        n_runs,
        plow_mass=plow_mass,
        domain=domain,
        kind=kind,
        max_repeats=max_repeats,
    )
    lo, hi = noise["rel_noise_range"]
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
            f"criterion {kind}; {len(cand)} feasible candidates (v "
            f"{min(velocities):g}-{max(velocities):g} m/s, <M> {min(masses):g}-{max(masses):g} kg)"
        ),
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
    for t, e in p["targets"].items():
        at = f" at m = {plow_mass:g} kg" if t in ("v_c", "k_star") else ""
        summary.append(
            f"{t}{at} = {e['value']:.5g} {e['unit']}: predicted stderr now "
            f"{e['stderr_now']:.4g}, after {n_runs} runs {e['stderr_after']:.4g} "
            f"({e['stderr_now'] / e['stderr_after']:.2f}x smaller)"
        )
    summary.append(note)
    return {
        "runs": p["runs"],
        "targets": p["targets"],
        "toml": text,
        "summary": summary,
        "noise": noise,
        "note": note,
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
    **grid,
):
    """What the next runs would buy: each target's predicted stderr now and after N designed runs.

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
    **grid
        Passed to :func:`washfit.design.optimal.candidate_grid` (velocities, plowed_masses, ...).

    Returns
    -------
    rows : list of dict
        target, value, unit, stderr_now, and for each N ``stderr_after_N`` and ``runs_N`` (the
        designed runs in words): the first N runs of one design of max(n_runs) runs, ordered so
        that each next run buys the most (or ``reason`` when the target cannot be designed for).
    note : str
        What the prediction includes.
    """
    vals, noise, spread, F0, _, _, note = _setup(runs, constants)
    g = {"velocities": (0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0), "plowed_masses": (0.3, 0.58, 1.0, 1.5)}
    g.update(grid)
    cand = d.candidate_grid(
        g.pop("velocities"), g.pop("plowed_masses"), vals["C0"], vals["v0"], **g
    )
    cand = cand[d.force_peak(cand, vals, noise["rel_noise"]) < d.lift_limit()].reset_index(
        drop=True
    )
    infos = d.run_information(
        cand, vals, noise["rel_noise"], noise["chi_stderr"], noise["mu_stderr"], spreads=spread
    )
    rows = []
    n_max = max(n_runs)
    for t in targets:
        try:
            # One design of the most runs; its runs come in the order that buys most first, so
            # its first n are what n runs would buy (within a few % of an n-run design's own).
            p = d.plan(F0, cand, infos, vals, t, n_max, plow_mass=plow_mass, domain=domain)
        except d.DesignError as exc:
            rows.append({"target": t, "reason": str(exc)})
            continue
        e = p["targets"][t]
        row = {"target": t, "value": e["value"], "unit": e["unit"], "stderr_now": e["stderr_now"]}
        for n in n_runs:
            row[f"stderr_after_{n}"] = float(p["runs"][f"{t}_stderr_after"].iloc[n - 1])
            counts = p["runs"].iloc[:n].groupby(["velocity", "plowed_mass"]).size()
            row[f"runs_{n}"] = ", ".join(
                f"{c}× (v {v:g}, <M> {m:g})" for (v, m), c in counts.items()
            )
        rows.append(row)
    return rows, note
