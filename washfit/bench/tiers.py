"""``washfit bench tiers``: speed against accuracy of every tier and route, against known truth.

On synthetic campaigns from :func:`washfit.simulate.simulate_campaign` (seeds fixed, several
granular noise levels, a compact version of ``synthetic_data/example_campaign.toml``: H groups at
three velocities and three plowed masses, a G group), every run is read with
:func:`washfit.io.read_run` and analysed with :func:`washfit.demod.transfer.analyze_run` at each
demodulation tier, and each resulting runs table is fitted with
:func:`washfit.laws.fit.fit_campaign` at each fit tier; v_c at one plow mass comes from
:func:`washfit.model.stability.stability_report`. That gives four routes, (demod fast |
accurate) x (fit fast | accurate):

========================  =========================================================
route                     what it is
========================  =========================================================
``fast``                  fast demodulation + two-stage closed-form fit (fast tier)
``fast+global``           fast demodulation + global lmfit fit
``accurate+twostage``     accurate demodulation + two-stage closed-form fit
``accurate``              accurate demodulation + global lmfit fit (accurate tier)
========================  =========================================================

For each route and noise level it reports the wall time per campaign (read + demodulation +
fit + stability) and its peak traced memory (``tracemalloc``, measured in a separate pass so
that tracing does not slow the timed one), the RMS error and bias of B0, C0, v0, chi, mu, rho and
v_c against the truth, RMS error over the Cramer-Rao bound (1 = efficient), and the coverage of
the reported 1-sigma intervals (fraction of |z| < 1; 0.683 when calibrated).

The Cramer-Rao bound of (B0, C0, v0, P) is the inverse Fisher information of the global H model
(:func:`washfit.design.fisher.fisher_information`) at the truth, with each run's true per-component
standard error of H (``H_stderr_expected`` in truth.json: the granular noise the simulator put in);
chi and mu are weighted means of independent runs, bounded by the accurate demodulation's reported
per-run errors; rho and v_c follow by the delta method (:func:`washfit.model.stability.propagate`).

Scaling: time of one run against its number of samples, time of a campaign against its number of
runs (log-log slopes, expected about 1) and the speed-up of 2 worker processes of
:func:`washfit.campaign.analyze_campaign`. Times depend on the machine and its load: they are
measured and written down (with the machine: CPUs, CPU model, load, versions), never asserted.

Outputs (in ``--out``, default ``reports/``): ``bench_tiers.csv`` (one row per noise level, route
and constant), ``bench_tiers_campaigns.csv`` (one row per campaign and route: estimates, errors,
truth, bounds, times), ``bench_tiers.md`` (the tables), ``bench_tiers.png`` (error against time,
one point per route and noise level), ``bench_tiers.json`` (settings, machine, scaling, table).
``--quick`` writes ``bench_tiers_quick.*`` instead, so that a quick look never overwrites the full
run's results.
"""

from __future__ import annotations

import functools
import io
import json
import logging
import math
import os
import platform
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from washfit.core.errors import WashfitError

__all__ = [
    "CONSTANTS",
    "NOISE_LEVELS",
    "PLOW_MASS",
    "ROUTES",
    "ROUTE_NAMES",
    "bench_config",
    "bench_tiers",
    "machine_info",
    "markdown",
    "plot",
    "register",
    "run",
    "run_campaign",
    "scaling",
    "summarize",
    "truth_bounds",
]

log = logging.getLogger("washfit.bench.tiers")

#: (demodulation tier, fit tier) of every route, in the tables' order.
ROUTES = (("fast", "fast"), ("fast", "accurate"), ("accurate", "fast"), ("accurate", "accurate"))
#: Short name of each route.
ROUTE_NAMES = {
    ("fast", "fast"): "fast",
    ("fast", "accurate"): "fast+global",
    ("accurate", "fast"): "accurate+twostage",
    ("accurate", "accurate"): "accurate",
}
#: Constants scored against the truth (v_c at :data:`PLOW_MASS`).
CONSTANTS = ("B0", "C0", "v0", "chi", "mu", "rho", "v_c")
#: Granular relative scatter of H per run (the paper's level is 0.15). [1]
NOISE_LEVELS = (0.05, 0.15, 0.30)
#: Velocities of the bench campaign's H groups at <M> = 0.58 kg. [m s-1]
VELOCITIES = (0.2, 0.3, 0.5, 0.8, 1.2)
#: Plow mass of the scored critical velocity. [kg]
PLOW_MASS = 0.25

_UNITS = {
    "B0": "kg m-1 s-1",
    "C0": "m2 kg-1",
    "v0": "m s-1",
    "chi": "1",
    "mu": "1",
    "rho": "kg m-2",
    "v_c": "m s-1",
    "P": "N m-2",
}


# ----------------------------------------------------------------------------- the campaigns


def bench_config(noise=0.15, seed=1, sample_rate=100.0, min_duration=10.0, n_omega=5, scale=1):
    """The compact bench campaign: a reduced ``example_campaign.toml`` (fewer, shorter runs).

    Like the paper's design (and :func:`washfit.design.fisher.paper_design`): five velocities at
    ⟨M⟩ = 0.58 kg (`n_omega` frequencies from ω_c/3 to 3 ω_c), two more masses at v = 0.5 m/s
    (4 frequencies each) and a G group (3 track modes at ⟨M⟩ = 1 kg, v = 1.5 m/s): 36 runs with
    the defaults, records of whole laps of at least 10 s at 100 Hz; force sensors read at 3 N/V so
    that the noisiest campaigns stay inside the ADC's ±10 V.

    Parameters
    ----------
    noise : float
        Granular relative scatter of each run's H (``[sensors] granular_relative_scatter``). [1]
    seed : int
        Campaign seed. [1]
    sample_rate : float
        DAQ rate of every run. [Hz]
    min_duration : float
        Shortest record (whole laps, whole periods, see the simulator). [s]
    n_omega : int
        Frequencies per velocity group (at least 3). [1]
    scale : int
        Repeat the H groups at `scale` slightly shifted plowed masses (more runs, same physics). [1]

    Returns
    -------
    dict
        A simulator config (:func:`washfit.simulate.load_config` accepts it).

    Raises
    ------
    ValueError
        When `n_omega` < 3 or `scale` < 1.
    """
    if n_omega < 3 or scale < 1:
        raise ValueError(
            f"bench_config: n_omega must be >= 3 and scale >= 1, got {n_omega}, {scale}"
        )
    ratios = [float(r) for r in np.geomspace(1 / 3, 3.0, n_omega).round(3)]
    groups = []
    for s in range(scale):
        dm = 0.02 * s  # a new plowed mass per copy: new run_ids, the same laws
        for v in VELOCITIES:
            groups.append(
                {
                    "scene": "imposed_flat",
                    "velocity": v,
                    "plowed_mass": 0.58 + dm,
                    "omega_over_omega_c": ratios,
                }
            )
        for M in (0.3, 1.0):
            groups.append(
                {
                    "scene": "imposed_flat",
                    "velocity": 0.5,
                    "plowed_mass": M + dm,
                    "omega_over_omega_c": [1 / 3, 0.75, 1.5, 3.0],
                }
            )
    groups.append(
        {"scene": "rippled_horizontal", "velocity": 1.5, "plowed_mass": 1.0, "modes": [6, 9, 13]}
    )
    return {
        "campaign": {"name": "bench_tiers", "seed": int(seed)},
        "sensors": {"granular_relative_scatter": float(noise)},
        # force amplifiers at 3 N/V (the rig's ~1 N/V would clip the high-noise campaigns'
        # force records at the ADC's +-10 V; quantisation stays far below the noise)
        "rig": {"calibrations": {"force_a": {"slope": 3.0}, "force_b": {"slope": 3.0}}},
        "defaults": {
            "sample_rate": float(sample_rate),
            "min_duration": float(min_duration),
            "min_periods": 8,
        },
        "group": groups,
    }


def _critical_velocity(values, plow_mass=PLOW_MASS):
    from washfit.model import stability

    r = stability.critical_velocity(
        plow_mass, *(values[n] for n in stability.CONSTANT_NAMES), extrapolate=True
    )
    return float(np.ravel(r["v_c"])[0])


def truth_bounds(truth, runs=None):
    """True constants (with P and v_c) and their Cramér–Rao bounds for one simulated campaign.

    Parameters
    ----------
    truth : dict
        The content of ``truth.json`` (constants; per run the design and ``H_stderr_expected``).
    runs : pandas.DataFrame, optional
        A runs table of the campaign: its imposed_flat runs' ``chi_stderr`` and ``mu_stderr``
        bound χ and μ (the simulator does not write their true errors); NaN bounds without it.

    Returns
    -------
    (dict, dict)
        Truth and bound per constant (B0, C0, v0, P, chi, mu, rho, v_c). [their units]

    Raises
    ------
    washfit.core.errors.FitError
        When the design's Fisher information is singular.
    """
    from washfit.core.errors import FitError
    from washfit.design.fisher import fisher_information
    from washfit.model import stability

    c = dict(truth["constants"])
    tv = {n: float(c[n]) for n in ("B0", "C0", "v0", "chi", "mu", "rho", "P")}
    tv["v_c"] = _critical_velocity(tv)
    h = [
        r
        for r in truth["runs"].values()
        if r.get("scene") == "imposed_flat" and r.get("H_stderr_expected", 0) > 0
    ]
    if not h:
        raise FitError("truth.json: no imposed_flat run with H_stderr_expected > 0 (noise 0?)")
    w = np.array([r["omega"] for r in h])
    v = np.array([r["velocity"] for r in h])
    M = np.array([r["plowed_mass"] for r in h])
    se = np.array([r["H_stderr_expected"] for r in h])
    F = fisher_information(w, v, M, se, tv["B0"], tv["C0"], tv["v0"], tv["P"])
    try:
        cov4 = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        raise FitError(
            "singular Fisher information: the bench design cannot determine the constants"
        ) from None
    bound = dict(zip(("B0", "C0", "v0", "P"), np.sqrt(np.diag(cov4))))

    def _mean_bound(col):
        if runs is None or col not in runs:
            return math.nan
        sel = runs[(runs["scene"] == "imposed_flat") & runs["status"].isin(("ok", "warn"))]
        s = sel[col].to_numpy(float)
        s = s[np.isfinite(s) & (s > 0)]
        return 1.0 / math.sqrt(np.sum(1.0 / s**2)) if s.size else math.nan

    bound["chi"] = _mean_bound("chi_stderr")
    bound["mu"] = _mean_bound("mu_stderr")
    bound["rho"] = tv["rho"] * math.sqrt(
        (bound["P"] / tv["P"]) ** 2
        + (bound["mu"] / tv["mu"]) ** 2
        + (bound["chi"] / tv["chi"]) ** 2
    )
    cov = np.zeros((6, 6))
    cov[:4, :4] = cov4
    cov[4, 4] = bound["chi"] ** 2 if math.isfinite(bound["chi"]) else 0.0
    cov[5, 5] = bound["mu"] ** 2 if math.isfinite(bound["mu"]) else 0.0
    basis = ("B0", "C0", "v0", "P", "chi", "mu")

    def vc_fun(**cc):
        r = stability.critical_velocity(
            PLOW_MASS, *(np.asarray(cc[n]) for n in stability.CONSTANT_NAMES), extrapolate=True
        )
        return r["v_c"]

    p = stability.propagate(vc_fun, basis, [tv[n] for n in basis], cov, n_samples=2)
    bound["v_c"] = float(np.ravel(p["linear"])[0])
    return tv, bound


def _read_all(folder):
    from washfit.io import list_runs, read_run

    out = []
    for path in list_runs(folder):
        try:
            out.append(read_run(path))
        except (
            WashfitError,
            OSError,
        ) as exc:  # a refused run is left out, said; a reader bug stops
            log.warning("%s: %s", path.name, exc)
    return out


def _estimates(constants, rep):
    from washfit.records.results import CONSTANT_NAMES, Constants

    c = constants if isinstance(constants, Constants) else Constants.from_json(constants)
    est = {n: (c.value(n), c.stderr(n)) for n in CONSTANT_NAMES}
    cv = (rep or {}).get("critical_velocity") or [{}]
    est["v_c"] = (cv[0].get("v_c"), cv[0].get("v_c_stderr"))
    return est


def _route_stages(datasets, demod_tier, fit_tiers, v_c_samples=200, trace=False):
    """Demodulate every dataset at one tier, then fit at each fit tier; time every stage.

    `datasets` may be an iterable of run paths: each is then read and analysed one at a time
    (as ``washfit analyze`` does, memory bounded by one run). With `trace` (tracemalloc
    running), also the peak traced memory of the demodulation and of each fit, each peak counting
    what is held at the time (the runs table). [MB]
    """
    import pandas as pd

    from washfit.demod.transfer import analyze_run
    from washfit.io import read_run
    from washfit.laws.fit import fit_campaign
    from washfit.model.stability import stability_report

    t0 = time.perf_counter()
    rows = []
    for ds in datasets:
        if isinstance(ds, (str, Path)):
            try:
                ds = read_run(ds)
            except (WashfitError, OSError) as exc:  # as _read_all: a refused run is left out, said
                log.warning("%s: %s", Path(ds).name, exc)
                continue
        rows.append(analyze_run(ds, tier=demod_tier))
        del ds
    t_demod = time.perf_counter() - t0
    table = pd.DataFrame(rows)
    peak_demod = tracemalloc.get_traced_memory()[1] / 1e6 if trace else math.nan
    fits = {}
    for ft in fit_tiers:
        if trace:
            tracemalloc.reset_peak()
        t0 = time.perf_counter()
        try:
            fit = fit_campaign(table, tier=ft, profile=False)
            consts, err = fit.constants, None
        except Exception as exc:  # noqa: BLE001  a route that fails is scored failed, with its error
            consts, err = {}, f"{type(exc).__name__}: {exc}"
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        rep = None
        if consts:
            try:
                rep = stability_report(consts, [PLOW_MASS], n_samples=v_c_samples)
            except Exception as exc:  # noqa: BLE001  as the fit: scored failed, with its error
                err = f"stability: {type(exc).__name__}: {exc}"
        t_stab = time.perf_counter() - t0
        peak = max(peak_demod, tracemalloc.get_traced_memory()[1] / 1e6) if trace else math.nan
        fits[ft] = {
            "estimates": _estimates(consts, rep),
            "t_fit": t_fit,
            "t_stability": t_stab,
            "error": err,
            "peak_memory": peak,
        }
    return table, t_demod, fits


def run_campaign(noise, seed, workdir, measure_memory=False, config=None):
    """Simulate one bench campaign and score every route on it.

    Parameters
    ----------
    noise : float
        Granular relative scatter. [1]
    seed : int
        Campaign seed. [1]
    workdir : path-like
        Scratch folder; the campaign is simulated into it and deleted afterwards. [-]
    measure_memory : bool
        Also measure each route's peak traced memory (a second, traced pass). [-]
    config : dict, optional
        Simulator config (default :func:`bench_config` at `noise` and `seed`).

    Returns
    -------
    list of dict
        One record per route: noise, seed, route, demod, fit, time_read, time_demod, time_fit,
        time_stability, time_total [s], peak_memory [MB] (NaN unless measured), n_runs,
        n_failed, error, and per constant ``{name}`` (estimate), ``{name}_stderr``,
        ``{name}_truth``, ``{name}_crb``.

    Raises
    ------
    washfit.core.errors.ConfigError
        When the config is invalid.
    """
    import shutil

    from washfit.simulate import simulate_campaign

    cfg = config if config is not None else bench_config(noise, seed)
    folder = Path(tempfile.mkdtemp(prefix=f"camp-{seed}-", dir=workdir))
    try:
        truth = simulate_campaign(cfg, folder, seed=seed)
        t0 = time.perf_counter()
        datasets = _read_all(folder)
        t_read = time.perf_counter() - t0
        results, tables = {}, {}
        for demod in ("fast", "accurate"):
            table, t_demod, fits = _route_stages(datasets, demod, ("fast", "accurate"))
            tables[demod] = table
            for ft, f in fits.items():
                results[(demod, ft)] = dict(f, t_demod=t_demod, table=table)
        del datasets
        memory = _traced_memory(folder) if measure_memory else {}
        tv, bound = truth_bounds(truth, tables["accurate"])
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return [
        _route_record(noise, seed, route, results[route], t_read, memory, tv, bound)
        for route in ROUTES
    ]


def _traced_memory(folder):
    """Peak traced memory of each route [MB], from a second pass over `folder`'s runs.

    Tracing slows allocation-heavy code, so it is not the timed pass; runs are read and analysed
    one at a time, as washfit analyze does.
    """
    from washfit.io import list_runs

    paths = list_runs(folder)
    memory = {}
    for demod in ("fast", "accurate"):
        tracemalloc.start()
        try:
            _, _, traced = _route_stages(paths, demod, ("fast", "accurate"), trace=True)
        finally:
            tracemalloc.stop()
        for ft, f in traced.items():
            memory[(demod, ft)] = f["peak_memory"]
    return memory


def _route_record(noise, seed, route, r, t_read, memory, tv, bound):
    """One route's record of one campaign: timings, failures, estimates against truth and CRB."""
    table = r["table"]
    rec = {
        "noise": float(noise),
        "seed": int(seed),
        "route": ROUTE_NAMES[route],
        "demod": route[0],
        "fit": route[1],
        "time_read": t_read,
        "time_demod": r["t_demod"],
        "time_fit": r["t_fit"],
        "time_stability": r["t_stability"],
        "time_total": t_read + r["t_demod"] + r["t_fit"] + r["t_stability"],
        "peak_memory": memory.get(route, math.nan),
        "n_runs": len(table),
        "n_failed": int((table["status"] == "failed").sum()),
        "error": r["error"] or "",
    }
    for n in CONSTANTS + ("P",):
        val, se = r["estimates"][n]
        rec[n] = math.nan if val is None else float(val)
        rec[f"{n}_stderr"] = math.nan if se is None else float(se)
        rec[f"{n}_truth"] = tv[n]
        rec[f"{n}_crb"] = bound[n]
    return rec


# ----------------------------------------------------------------------------- aggregation


def summarize(records):
    """Aggregate per-campaign records into the bench table.

    Parameters
    ----------
    records : list of dict or pandas.DataFrame
        From :func:`run_campaign`.

    Returns
    -------
    pandas.DataFrame
        One row per (noise, route, constant): noise, route, demod, fit, constant, unit, truth,
        n_campaigns, n_estimated, rms, bias, rel_rms, crb, rms_over_crb, coverage (fraction of
        |z| < 1), rms_z, time_per_campaign (median) [s], time_demod, time_fit (medians) [s],
        peak_memory (max over the traced campaigns) [MB], failed_runs (mean per campaign).
    """
    import pandas as pd

    df = pd.DataFrame(records)
    rows = []
    for (noise, route), g in df.groupby(["noise", "route"], sort=False):
        for n in CONSTANTS:
            est = g[n].to_numpy(float)
            se = g[f"{n}_stderr"].to_numpy(float)
            tru = g[f"{n}_truth"].to_numpy(float)
            crb = g[f"{n}_crb"].to_numpy(float)
            err = est - tru
            ok = np.isfinite(err)
            e = err[ok]
            zok = ok & np.isfinite(se) & (se > 0)
            z = err[zok] / se[zok]
            rms = float(np.sqrt(np.mean(e**2))) if e.size else math.nan
            cr = float(np.sqrt(np.nanmean(crb**2))) if np.isfinite(crb).any() else math.nan
            rows.append(
                {
                    "noise": float(noise),
                    "route": route,
                    "demod": g["demod"].iloc[0],
                    "fit": g["fit"].iloc[0],
                    "constant": n,
                    "unit": _UNITS[n],
                    "truth": float(np.nanmean(tru)),
                    "n_campaigns": len(g),
                    "n_estimated": int(e.size),
                    "rms": rms,
                    "bias": float(e.mean()) if e.size else math.nan,
                    "bias_stderr": float(e.std(ddof=1) / math.sqrt(e.size))
                    if e.size > 1
                    else math.nan,
                    "rel_rms": rms / abs(float(np.nanmean(tru))) if e.size else math.nan,
                    "crb": cr,
                    "rms_over_crb": rms / cr if cr and math.isfinite(cr) and cr > 0 else math.nan,
                    "coverage": float(np.mean(np.abs(z) < 1)) if z.size else math.nan,
                    "rms_z": float(np.sqrt(np.mean(z**2))) if z.size else math.nan,
                    "time_per_campaign": float(g["time_total"].median()),
                    "time_demod": float(g["time_demod"].median()),
                    "time_fit": float((g["time_fit"] + g["time_stability"]).median()),
                    "peak_memory": float(g["peak_memory"].max())
                    if g["peak_memory"].notna().any()
                    else math.nan,
                    "failed_runs": float(g["n_failed"].mean()),
                }
            )
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- scaling


def _slope(x, y):
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(x[ok], y[ok], 1)[0])


def _best(fn, repeat):
    best = math.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _wait_for_quiet(max_wait, poll=5.0):
    """Wait (at most `max_wait` s) until the 1-min load average leaves a core free for a worker."""
    if not max_wait or not hasattr(os, "getloadavg"):
        return
    limit = max((os.cpu_count() or 1) - 0.7, 0.5)
    t0 = time.perf_counter()
    while os.getloadavg()[0] > limit and time.perf_counter() - t0 < max_wait:
        time.sleep(poll)


def scaling(
    workdir,
    sample_rates=(100, 400, 1600, 6400, 25600),
    run_scales=(1, 2, 4, 8),
    speedup_scale=2,
    speedup_rate=800.0,
    workers=2,
    repeat=3,
    seed=7,
    quiet_wait=120.0,
):
    """Time against samples per run and against runs per campaign; speed-up of `workers`.

    Parameters
    ----------
    workdir : path-like
        Scratch folder. [-]
    sample_rates : sequence of float
        Rates of one 40 s imposed_flat run (samples = 40 x rate). [Hz]
    run_scales : sequence of int
        :func:`bench_config` scales (36, 69, 135 ... runs). [1]
    speedup_scale : int
        Scale of the campaign of the speed-up measurement. [1]
    speedup_rate : float
        Its sample rate (more samples per run: per-run work dominates). [Hz]
    workers : int
        Worker processes of the parallel run. [1]
    repeat : int
        Best of `repeat` for the per-run timings. [1]
    seed : int
        Simulator seed. [1]
    quiet_wait : float
        Before each serial/parallel pair, wait up to this long for the machine's load to leave a
        core free (a shared machine); 0 does not wait. [s]

    Returns
    -------
    dict
        ``samples``: [{n_samples, read_s, fast_s, accurate_s}], ``samples_slope``: {fast,
        accurate, read}; ``runs``: [{n_runs, fast_s, accurate_s}] (read + demodulation + fit of
        the whole campaign), ``runs_slope``; ``speedup``: serial and parallel wall times of
        :func:`washfit.campaign.analyze_campaign` (whole call and its per-run stage) and their
        ratios.
    """
    workdir = Path(workdir)
    out = {
        **_scaling_samples(workdir, sample_rates, repeat, seed),
        **_scaling_runs(workdir, run_scales, repeat, seed),
    }
    if speedup_scale:
        out["speedup"] = _speedup(
            workdir, speedup_scale, speedup_rate, workers, repeat, seed, quiet_wait
        )
    return out


def _scaling_samples(workdir, sample_rates, repeat, seed):
    """Read and per-tier analysis time of one 40 s imposed_flat run against its sample count."""
    import shutil

    from washfit.demod.transfer import analyze_run
    from washfit.io import list_runs, read_run
    from washfit.simulate import simulate_campaign

    out = {"samples": []}
    for rate in sample_rates:
        cfg = {
            "campaign": {"name": "bench_scaling", "seed": seed},
            "defaults": {"sample_rate": float(rate)},
            "run": [
                {
                    "run_id": f"IF-rate{int(rate)}",
                    "scene": "imposed_flat",
                    "velocity": 0.6,
                    "plowed_mass": 0.58,
                    "duration": 40.0,
                    "amplitude": 0.002,
                    "wavenumber": 2 * math.pi * 4.5 / 5.0,
                }
            ],
        }  # omega ~ omega_c: far from the ADC rail
        folder = workdir / f"rate{int(rate)}"
        simulate_campaign(cfg, folder)
        path = list_runs(folder)[0]
        ds = read_run(path)
        rec = {
            "sample_rate": float(rate),
            "n_samples": int(ds.sizes["time"]),
            "read_s": _best(functools.partial(read_run, path), repeat),
        }
        for tier in ("fast", "accurate"):
            rec[f"{tier}_s"] = _best(functools.partial(analyze_run, ds, tier=tier), repeat)
        out["samples"].append(rec)
        shutil.rmtree(folder, ignore_errors=True)
        log.info(
            "scaling: %d samples: read %.3f s, fast %.3f s, accurate %.3f s",
            rec["n_samples"],
            rec["read_s"],
            rec["fast_s"],
            rec["accurate_s"],
        )
    xs = [r["n_samples"] for r in out["samples"]]
    out["samples_slope"] = {
        k: _slope(xs, [r[f"{k}_s"] for r in out["samples"]]) for k in ("read", "fast", "accurate")
    }
    # per-run overheads flatten the small end: the slope of the three largest sizes too
    out["samples_slope_large"] = {
        k: _slope(xs[-3:], [r[f"{k}_s"] for r in out["samples"][-3:]])
        for k in ("read", "fast", "accurate")
    }
    return out


def _scaling_runs(workdir, run_scales, repeat, seed):
    """Read + demodulation + fit time of a whole campaign against its number of runs."""
    import shutil

    from washfit.simulate import simulate_campaign

    out = {"runs": []}
    for scale in run_scales:
        folder = workdir / f"scale{scale}"
        simulate_campaign(bench_config(0.15, seed, scale=scale), folder)
        rec = {"scale": int(scale)}
        for demod, ft in (("fast", "fast"), ("accurate", "accurate")):
            best = math.inf
            for _ in range(max(1, repeat)):
                t0 = time.perf_counter()
                datasets = _read_all(folder)
                _route_stages(datasets, demod, (ft,), v_c_samples=20)
                best = min(best, time.perf_counter() - t0)
            rec["n_runs"] = len(datasets)
            rec[f"{ROUTE_NAMES[(demod, ft)]}_s"] = best
        out["runs"].append(rec)
        shutil.rmtree(folder, ignore_errors=True)
        log.info(
            "scaling: %d runs: fast %.2f s, accurate %.2f s",
            rec["n_runs"],
            rec["fast_s"],
            rec["accurate_s"],
        )
    xr_ = [r["n_runs"] for r in out["runs"]]
    out["runs_slope"] = {
        k: _slope(xr_, [r[f"{k}_s"] for r in out["runs"]]) for k in ("fast", "accurate")
    }
    return out


def _speedup(workdir, speedup_scale, speedup_rate, workers, repeat, seed, quiet_wait):
    """Serial against `workers` processes: wall time of analyze_campaign and its per-run stage."""
    import shutil

    from washfit.campaign import analyze_campaign
    from washfit.io import list_runs
    from washfit.simulate import simulate_campaign

    folder = workdir / "speedup"
    simulate_campaign(
        bench_config(0.15, seed, sample_rate=speedup_rate, scale=speedup_scale), folder
    )
    sp = {
        "n_runs": len(list_runs(folder)),
        "sample_rate": float(speedup_rate),
        "workers": int(workers),
        "tier": "accurate",
        "repeat": int(max(1, repeat)),
        "load_average": [],
        "quiet_wait_s": float(quiet_wait or 0),
    }
    runs = (
        ("serial", {"executor": "serial"}),
        ("parallel", {"executor": "processes", "workers": workers}),
    )
    # Alternate serial and parallel, best of `repeat` each: a shared machine's load comes and
    # goes, and the best times are the least disturbed.
    for _ in range(max(1, repeat)):
        _wait_for_quiet(quiet_wait)
        if hasattr(os, "getloadavg"):
            sp["load_average"].append(round(os.getloadavg()[0], 2))
        for name, kw in runs:
            t0 = time.perf_counter()
            res = analyze_campaign(
                folder,
                workdir / f"out-{name}",
                tier="accurate",
                force=True,
                progress=False,
                report=False,
                **kw,
            )
            wall = time.perf_counter() - t0
            stage = float(res.summary.stages["runs"]["elapsed"])
            sp[f"{name}_wall_s"] = min(sp.get(f"{name}_wall_s", math.inf), wall)
            sp[f"{name}_runs_stage_s"] = min(sp.get(f"{name}_runs_stage_s", math.inf), stage)
            shutil.rmtree(workdir / f"out-{name}", ignore_errors=True)
    sp["speedup_wall"] = sp["serial_wall_s"] / sp["parallel_wall_s"]
    sp["speedup_runs_stage"] = sp["serial_runs_stage_s"] / sp["parallel_runs_stage_s"]
    shutil.rmtree(folder, ignore_errors=True)
    log.info(
        "scaling: %d workers: %.2fx (whole call), %.2fx (per-run stage)",
        workers,
        sp["speedup_wall"],
        sp["speedup_runs_stage"],
    )
    return sp


# ----------------------------------------------------------------------------- machine, outputs


def machine_info():
    """The machine the bench ran on: CPUs, CPU model, load, Python and library versions.

    Returns
    -------
    dict
    """
    import lmfit
    import scipy

    import washfit

    model = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        model = platform.processor()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "nproc": usable,
        "cpu_count": os.cpu_count(),
        "cpu_model": model or "unknown",
        "load_average": [round(x, 2) for x in os.getloadavg()]
        if hasattr(os, "getloadavg")
        else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "lmfit": lmfit.__version__,
        "washfit": washfit.__version__,
    }


def _fmt(x, spec=".3g"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec)


def _route_table(g, cell):
    # One Markdown table of a noise level: a row per route, a column per constant, cell(row).
    lines = ["| route | " + " | ".join(CONSTANTS) + " |\n|---|" + "---:|" * len(CONSTANTS) + "\n"]
    for route, gr in g.groupby("route", sort=False):
        cells = [cell(gr[gr["constant"] == n].iloc[0]) for n in CONSTANTS]
        lines.append(f"| {route} | " + " | ".join(cells) + " |\n")
    return "".join(lines)


def markdown(table, scale=None, machine=None, settings=None):
    """The bench's Markdown: speed table, accuracy tables per noise level, scaling, machine.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`summarize`.
    scale : dict, optional
        From :func:`scaling`.
    machine : dict, optional
        From :func:`machine_info`.
    settings : dict, optional
        Campaigns, noise levels, seeds, the design (printed as given).

    Returns
    -------
    str
    """
    out = io.StringIO()
    _md_intro(out.write, settings)
    _md_speed(out.write, table)
    for noise, g in table.groupby("noise", sort=True):
        _md_accuracy(out.write, noise, g)
    if scale:
        _md_scaling(out.write, scale)
    if machine:
        _md_machine(out.write, machine)
    return out.getvalue()


def _md_intro(w, settings):
    w("# washfit bench tiers: speed against accuracy\n\n")
    if settings:
        w(
            f"{settings.get('n_campaigns', '?')} simulated campaigns per noise level "
            f"({settings.get('n_runs', '?')} runs each: {settings.get('design', '')}); "
            f"seeds {settings.get('seeds', '')}; noise = the granular relative scatter of each "
            "run's H (the paper's level is 0.15). v_c at m = "
            f"{PLOW_MASS} kg. Errors against the simulator's truth; CRB = Cramér–Rao bound of the "
            "design at the truth (1 = efficient); coverage = fraction of campaigns whose reported "
            "±1σ interval holds the truth (0.68 when calibrated).\n\n"
        )
        if settings.get("command"):
            minutes = settings.get("elapsed_s", 0) / 60
            w(f"Command: `{settings['command']}` ({minutes:.1f} min).\n\n")


def _md_speed(w, table):
    w("## Speed per campaign\n\n")
    w(
        "| noise | route | demod | fit | time / campaign [s] | demod [s] | fit + v_c [s] | "
        "peak memory [MB] | failed runs |\n|---:|---|---|---|---:|---:|---:|---:|---:|\n"
    )
    first = table[table["constant"] == CONSTANTS[0]]
    for _, r in first.iterrows():
        w(
            f"| {r['noise']:.2f} | {r['route']} | {r['demod']} | {r['fit']} | "
            f"{_fmt(r['time_per_campaign'], '.2f')} | {_fmt(r['time_demod'], '.2f')} | "
            f"{_fmt(r['time_fit'], '.3f')} | {_fmt(r['peak_memory'], '.1f')} | "
            f"{_fmt(r['failed_runs'], '.1f')} |\n"
        )


def _md_accuracy(w, noise, g):
    """One noise level's accuracy tables (RMS / CRB and coverage, z-scores, bias)."""
    w(f"\n## Accuracy at noise {noise:.2f}\n\n")
    w("Each cell: RMS error / CRB · coverage of ±1σ (relative RMS error in %).\n\n")
    w(
        _route_table(
            g,
            lambda r: (
                f"{_fmt(r['rms_over_crb'], '.2f')}× · "
                f"{_fmt(r['coverage'], '.2f')} ({_fmt(100 * r['rel_rms'], '.2g')}%)"
            ),
        )
    )
    ratios = []
    for demod in ("fast", "accurate"):
        two = g[(g["demod"] == demod) & (g["fit"] == "fast")].set_index("constant")["rms"]
        glob = g[(g["demod"] == demod) & (g["fit"] == "accurate")].set_index("constant")["rms"]
        ratios.append(
            f"{demod} demodulation: "
            + ", ".join(f"{n} {_fmt(two[n] / glob[n], '.2f')}×" for n in ("C0", "v0", "v_c"))
        )
    fits = {}
    for ft in ("fast", "accurate"):
        sel = g[g["fit"] == ft]
        a = sel[sel["demod"] == "fast"].set_index("constant")["rms"]
        b = sel[sel["demod"] == "accurate"].set_index("constant")["rms"]
        fits[ft] = ", ".join(f"{n} {_fmt(a[n] / b[n], '.2f')}×" for n in ("B0", "C0", "v0", "rho"))
    w(
        "\nRMS error of the two-stage fit over the global fit — "
        + "; ".join(ratios)
        + ". RMS error of the fast demodulation over the accurate one — two-stage fit: "
        + fits["fast"]
        + "; global fit: "
        + fits["accurate"]
        + ".\n"
    )
    w("\nRMS of the z-scores (error / reported stderr; 1 when the errors are calibrated):\n\n")
    w(_route_table(g, lambda r: _fmt(r["rms_z"], ".2f")))
    w(
        "\nBias (mean error) in units of its own standard error across campaigns "
        "(|t| > 3 is a significant bias):\n\n"
    )
    w(
        _route_table(
            g,
            lambda r: _fmt(
                r["bias"] / r["bias_stderr"]
                if r["bias_stderr"] and r["bias_stderr"] > 0
                else math.nan,
                "+.1f",
            ),
        )
    )


def _md_scaling(w, scale):
    w("\n## Scaling\n\n")
    if scale.get("samples"):
        s = scale["samples_slope"]
        s2 = scale.get("samples_slope_large", {})
        w(
            "Time of one imposed_flat run against its samples (best of the repeats): log-log "
            f"slope read {_fmt(s['read'], '.2f')}, fast {_fmt(s['fast'], '.2f')}, accurate "
            f"{_fmt(s['accurate'], '.2f')} over all sizes; over the three largest: read "
            f"{_fmt(s2.get('read'), '.2f')}, fast {_fmt(s2.get('fast'), '.2f')}, accurate "
            f"{_fmt(s2.get('accurate'), '.2f')} (fixed per-run costs flatten the small end).\n\n"
            "| samples | read [s] | analyze fast [s] | analyze accurate [s] |\n"
            "|---:|---:|---:|---:|\n"
        )
        for r in scale["samples"]:
            w(
                f"| {r['n_samples']} | {r['read_s']:.4f} | {r['fast_s']:.4f} | "
                f"{r['accurate_s']:.4f} |\n"
            )
    if scale.get("runs"):
        s = scale["runs_slope"]
        w(
            "\nTime of a campaign (read + demodulation + fit) against its runs: log-log slope "
            f"fast {_fmt(s['fast'], '.2f')}, accurate {_fmt(s['accurate'], '.2f')}.\n\n"
            "| runs | fast [s] | accurate [s] |\n|---:|---:|---:|\n"
        )
        for r in scale["runs"]:
            w(f"| {r['n_runs']} | {r['fast_s']:.2f} | {r['accurate_s']:.2f} |\n")
    sp = scale.get("speedup")
    if sp:
        waited = (
            f", each pair after waiting up to {sp['quiet_wait_s']:.0f} s for a free core"
            if sp.get("quiet_wait_s")
            else ""
        )
        w(
            f"\n`washfit analyze --tier {sp['tier']}` on {sp['n_runs']} runs at "
            f"{sp['sample_rate']:.0f} Hz (best of {sp.get('repeat', 1)}, alternated{waited}; "
            f"1-min load average before each pair {sp.get('load_average')}): serial "
            f"{sp['serial_wall_s']:.2f} s (per-run stage {sp['serial_runs_stage_s']:.2f} s), "
            f"{sp['workers']} worker processes {sp['parallel_wall_s']:.2f} s "
            f"({sp['parallel_runs_stage_s']:.2f} s): speed-up {sp['speedup_wall']:.2f}× whole "
            f"call, {sp['speedup_runs_stage']:.2f}× per-run stage.\n"
        )


def _md_machine(w, machine):
    w(
        f"\n## Machine\n\n{machine['nproc']} usable CPUs ({machine['cpu_count']} online), "
        f"{machine['cpu_model']}; load average at the start {machine.get('load_average')}; "
        f"{machine['platform']}; Python {machine['python']}, numpy {machine['numpy']}, "
        f"scipy {machine['scipy']}, lmfit {machine['lmfit']}, washfit {machine['washfit']}. "
        "The machine was shared with other jobs: times are indicative.\n"
    )


def _minor_label(y, _pos):
    # label the 2, 3 and 5 of each decade: log axes spanning less than a decade stay readable
    if y <= 0:
        return ""
    lead = round(y / 10 ** math.floor(math.log10(y)), 6)
    return f"{y:g}" if lead in (2.0, 3.0, 5.0) else ""


def plot(table, path):
    """Error against time, one point per route and noise level, one panel per constant.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`summarize`.
    path : path-like
        PNG to write (atomically). [-]

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from washfit.core.atomic import atomic_path

    markers = {"fast": "o", "fast+global": "s", "accurate+twostage": "^", "accurate": "D"}
    noises = sorted(table["noise"].unique())
    colours = plt.cm.viridis(np.linspace(0.1, 0.85, max(len(noises), 1)))
    fig, axes = plt.subplots(2, 4, figsize=(13, 6.2), constrained_layout=True)
    for ax, n in zip(axes.flat, CONSTANTS):
        sub = table[table["constant"] == n]
        for ci, noise in enumerate(noises):
            g = sub[sub["noise"] == noise]
            for _, r in g.iterrows():
                ax.plot(
                    r["time_per_campaign"],
                    100 * r["rel_rms"],
                    markers.get(r["route"], "x"),
                    color=colours[ci],
                    ms=7,
                    mfc="none" if r["fit"] == "fast" else colours[ci],
                )
            crb = g["crb"].mean() / abs(g["truth"].mean()) * 100
            ax.axhline(crb, color=colours[ci], lw=0.8, ls="--")
        ax.set_title(f"{n} [{_UNITS[n]}]", fontsize=10)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(_minor_label))
        ax.set_xlim(0, None)
        ax.set_xlabel("wall time per campaign [s]")
        ax.set_ylabel("RMS error [% of truth]")
        ax.grid(True, which="both", alpha=0.3)
    ax = axes.flat[-1]
    ax.axis("off")
    for route, mk in markers.items():
        open_ = route in ("fast", "accurate+twostage")
        ax.plot([], [], mk, color="0.3", label=route, mfc="none" if open_ else "0.3")
    for ci, noise in enumerate(noises):
        ax.plot([], [], "-", color=colours[ci], label=f"noise {noise:.2f} (dashed: CRB)")
    ax.legend(
        loc="upper center",
        fontsize=9,
        frameon=False,
        title="route (open: two-stage fit)\ncolour: noise level",
    )
    ax.text(
        0.5,
        0.02,
        "CRB of B0, C0, v0, P from the true per-run noise;\nof χ and μ from the runs' "
        "reported errors\n(accurate demodulation); ρ and v_c by the delta method",
        transform=ax.transAxes,
        ha="center",
        va="bottom",
        fontsize=8,
        color="0.3",
    )
    fig.suptitle("washfit tiers: RMS error against wall time per campaign (simulated, known truth)")
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- the bench


def bench_tiers(
    n_campaigns=50,
    noise_levels=NOISE_LEVELS,
    out_dir="reports",
    quick=False,
    seed=1000,
    memory_campaigns=1,
    with_scaling=True,
    workers=2,
    progress=True,
    command=None,
):
    """Run the whole tier bench and write its table, plot and JSON into `out_dir`.

    Parameters
    ----------
    n_campaigns : int
        Campaigns per noise level. [1]
    noise_levels : sequence of float
        Granular relative scatters. [1]
    out_dir : path-like
        Where the results go (created). [-]
    quick : bool
        Write ``bench_tiers_quick.*`` (a quick look) and a smaller scaling study. [-]
    seed : int
        Base seed: campaign i of noise level j has seed ``seed + 100 j + i``. [1]
    memory_campaigns : int
        Campaigns per noise level whose peak memory is traced. [1]
    with_scaling : bool
        Run the scaling study. [-]
    workers : int
        Workers of the speed-up measurement. [1]
    progress : bool
        Print one line per campaign on stderr. [-]
    command : str, optional
        The command line, recorded in the outputs. [-]

    Returns
    -------
    dict
        ``table`` (pandas.DataFrame from :func:`summarize`), ``records``, ``scaling``, ``machine``,
        ``paths`` (the files written).

    Raises
    ------
    ValueError
        When `n_campaigns` < 1 or no noise level is given.
    """
    import pandas as pd

    if n_campaigns < 1 or not noise_levels:
        raise ValueError("bench_tiers: needs at least one campaign and one noise level")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    machine = machine_info()
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="washfit-bench-tiers-") as tmp:
        records, seeds = _all_campaigns(
            n_campaigns, noise_levels, seed, tmp, memory_campaigns, progress
        )
        scale = _bench_scaling(tmp, quick, workers, progress) if with_scaling else None
    table = summarize(records)
    n_runs = int(pd.DataFrame(records)["n_runs"].iloc[0])
    settings = {
        "n_campaigns": n_campaigns,
        "noise_levels": [float(x) for x in noise_levels],
        "seeds": f"{min(seeds)}–{max(seeds)}",
        "n_runs": n_runs,
        "plow_mass": PLOW_MASS,
        "design": "imposed_flat at v = 0.2, 0.3, 0.5, 0.8, 1.2 m/s (<M> = 0.58 kg, 5 frequencies "
        "ω_c/3–3 ω_c) and <M> = 0.3, 1.0 kg (v = 0.5 m/s, 4 frequencies); "
        "rippled_horizontal at <M> = 1 kg, v = 1.5 m/s (3 modes); 100 Hz, "
        "records ≥ 10 s of whole laps; force sensors at 3 N/V",
        "elapsed_s": time.perf_counter() - t_start,
        "quick": bool(quick),
        "command": command,
    }
    machine["load_average_end"] = (
        [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    )
    paths = _write_bench(
        out_dir,
        "bench_tiers_quick" if quick else "bench_tiers",
        table,
        records,
        scale,
        machine,
        settings,
    )
    return {
        "table": table,
        "records": records,
        "scaling": scale,
        "machine": machine,
        "paths": paths,
        "settings": settings,
    }


def _all_campaigns(n_campaigns, noise_levels, seed, tmp, memory_campaigns, progress):
    """Every campaign's route records, and the seeds (campaign i of noise j: seed + 100 j + i)."""
    records, seeds = [], []
    for j, noise in enumerate(noise_levels):
        for i in range(n_campaigns):
            s = seed + 100 * j + i
            seeds.append(s)
            t0 = time.perf_counter()
            records.extend(run_campaign(noise, s, tmp, measure_memory=i < memory_campaigns))
            if progress:
                print(
                    f"bench tiers: noise {noise:.2f} campaign {i + 1}/{n_campaigns} (seed {s}): "
                    f"{time.perf_counter() - t0:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return records, seeds


def _bench_scaling(tmp, quick, workers, progress):
    """:func:`scaling`, small with `quick`."""
    if progress:
        print("bench tiers: scaling ...", file=sys.stderr, flush=True)
    if quick:
        return scaling(
            tmp,
            sample_rates=(100, 400, 1600),
            run_scales=(1, 2),
            speedup_scale=1,
            speedup_rate=100.0,
            workers=workers,
            repeat=1,
            quiet_wait=0,
        )
    return scaling(tmp, workers=workers)


def _write_bench(out_dir, stem, table, records, scale, machine, settings):
    """Write the bench's CSV, per-campaign CSV, Markdown, PNG and JSON; return their paths."""
    import pandas as pd

    from washfit.core.atomic import write_json, write_text

    paths = {
        "csv": out_dir / f"{stem}.csv",
        "md": out_dir / f"{stem}.md",
        "png": out_dir / f"{stem}.png",
        "json": out_dir / f"{stem}.json",
        "campaigns": out_dir / f"{stem}_campaigns.csv",
    }
    write_text(paths["csv"], table.to_csv(index=False, float_format="%.6g"))
    # every campaign's estimates, errors, truth and bounds: the table can be recomputed from it
    write_text(paths["campaigns"], pd.DataFrame(records).to_csv(index=False, float_format="%.10g"))
    write_text(paths["md"], markdown(table, scale, machine, settings))
    plot(table, paths["png"])
    write_json(
        paths["json"],
        {
            "settings": settings,
            "machine": machine,
            "scaling": scale,
            "table": json.loads(table.to_json(orient="records")),
        },
    )
    return paths


# ----------------------------------------------------------------------------- command line


def register(subparsers):
    """Add ``washfit bench tiers``."""
    p = subparsers.add_parser(
        "tiers",
        help="every tier and route against known truth: time, memory, error, CRB, coverage",
        description="Speed against accuracy of every tier and route (demodulation "
        "fast|accurate x fit fast|accurate) on simulated campaigns with known truth: wall time "
        "and peak memory per campaign, RMS error and bias of B0, C0, v0, chi, mu, rho and v_c, "
        "RMS error over the Cramer-Rao bound, coverage of the 1-sigma intervals; scaling with "
        "samples and runs, speed-up of 2 workers. Writes bench_tiers.{csv,md,png,json} to --out.",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="3 campaigns at one noise level and a small scaling study; writes bench_tiers_quick.*",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("reports"),
        metavar="DIR",
        help="output folder (default reports/)",
    )
    p.add_argument(
        "--campaigns",
        type=int,
        default=None,
        metavar="N",
        help="campaigns per noise level (default 50; 3 with --quick)",
    )
    p.add_argument(
        "--noise",
        type=float,
        nargs="+",
        default=None,
        metavar="LEVEL",
        help=f"granular relative scatter levels (default {' '.join(map(str, NOISE_LEVELS))}; "
        "0.15 with --quick)",
    )
    p.add_argument("--seed", type=int, default=1000, help="base seed (default 1000)")
    p.add_argument(
        "--workers", type=int, default=2, help="workers of the speed-up measurement (default 2)"
    )
    p.add_argument("--no-scaling", action="store_true", help="skip the scaling study")
    p.set_defaults(func=run)


def run(args):
    """Run ``washfit bench tiers`` from parsed arguments; print the Markdown; return 0."""
    # ``washfit bench --quick`` (the bench command's own flag, dest bench_quick) means the same
    quick = bool(getattr(args, "quick", False) or getattr(args, "bench_quick", False))
    n = getattr(args, "campaigns", None) or (3 if quick else 50)
    noise = getattr(args, "noise", None) or ([0.15] if quick else list(NOISE_LEVELS))
    for x in noise:
        if not (math.isfinite(x) and x > 0):
            from washfit.core.errors import ConfigError

            raise ConfigError(f"--noise: levels must be positive numbers, got {x!r}")
    res = bench_tiers(
        n_campaigns=n,
        noise_levels=noise,
        out_dir=getattr(args, "out", Path("reports")),
        quick=quick,
        seed=getattr(args, "seed", 1000),
        with_scaling=not getattr(args, "no_scaling", False),
        workers=getattr(args, "workers", 2),
        command=" ".join(["washfit"] + sys.argv[1:]) if sys.argv else None,
    )
    print(res["paths"]["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(str(p) for p in res["paths"].values()))
    return 0


def run_quick(args=None):
    """``washfit bench --quick``: the quick tier bench into reports/ (or ``args.out``); return 0."""
    import argparse

    ns = argparse.Namespace(
        quick=True,
        out=getattr(args, "out", None) or Path("reports"),
        campaigns=None,
        noise=None,
        seed=1000,
        workers=2,
        no_scaling=False,
    )
    return run(ns)
