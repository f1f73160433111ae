"""Coverage of the free runs' coarsening rate and of its error bar, over simulated coarsening beds.

Run from the repository's root: ``python -m benchmarks.coarsening`` (``--quick``: two runs per
case). Writes ``reports/coarsening_coverage.{md,json}``.

Each trial simulates one free_flat run on a saturating bed (the imprint clipped at A_s) that
coarsens: once the bed reaches A_s / 2 every passage hands a share kappa of each track mode's
power to the next longer mode (:func:`washfit.simulate.freeplow.coarsen`). The run is written as
the rig's TDMS file, read back by washfit.io and analysed by
:func:`washfit.free.freeplow.analyze_free_run`. Truth: the least-squares slope, over the beds the
analysis fitted, of the noiseless beds' centroid wavelength (truth.json's
``bed_wavelength_centroid``: the same estimator on the beds the simulator integrated, cut at the
lap pulses as the telemeters read them). The cells set the noise: the example campaign's sensors,
telemeter-dominated, force-driven; a last cell saturates without coarsening (its truth is the
saturation's own drift of the centroid). Target: 68 +- 5 % coverage of coarsening_rate +-
coarsening_rate_stderr in every cell, and a median relative error of at most 10 % in the
coarsening cells.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time

import numpy as np

from benchmarks import _page

__all__ = ["CELLS", "bench", "coarsening_config", "main", "markdown", "trial", "true_rate"]

NAME = "coarsening_coverage"
TITLE = "Coarsening rate of free runs: coverage of its 1-sigma interval over simulated beds"
MODULE = "benchmarks.coarsening"

COVERAGE_TARGET, COVERAGE_TOLERANCE = 0.683, 0.05
#: Largest accepted median |rate - truth| / |truth| in the coarsening cells. [1]
RELATIVE_TARGET = 0.10

PLOW_MASS, SATURATION, N_LAPS = 0.25, 1e-3, 80
#: (velocity [m s-1], coarsening share kappa [1]) of the cases.
_CASES = ((1.6, 0.3), (1.6, 0.2), (1.4, 0.3))

CELLS = (
    {"name": "example sensors", "sensors": {}, "coarsening": True},
    {
        "name": "telemeter-dominated",
        "sensors": {"free_force_rms": 0.0, "electronic_noise": 0.02},
        "coarsening": True,
    },
    {
        "name": "force-driven",
        "sensors": {"free_force_rms": 0.05, "electronic_noise": 0.0},
        "coarsening": True,
    },
    {"name": "saturating, no coarsening", "sensors": {}, "coarsening": False},
)


def coarsening_config(v, kappa, sat=SATURATION, n_laps=N_LAPS, sensors=None, m=PLOW_MASS):
    """The simulator config of one free_flat run on a saturating, coarsening bed.

    Parameters
    ----------
    v : float
        Velocity. [m s-1]
    kappa : float
        Share of each track mode's power handed to the next longer mode per lap (0: none). [1]
    sat : float, optional
        Saturation amplitude A_s. [m]
    n_laps : int, optional
        Laps. [1]
    sensors : dict, optional
        [sensors] fields that replace the example campaign's.
    m : float, optional
        Plow mass. [kg]

    Returns
    -------
    washfit.simulate.config.CampaignConfig
    """
    import tomllib

    from washfit.simulate.config import load_config

    with open(_page.ROOT / "synthetic_data" / "example_campaign.toml", "rb") as fh:
        cfg = tomllib.load(fh)
    cfg["sensors"].update(sensors or {})
    cfg["group"] = [
        dict(
            scene="free_flat",
            velocity=v,
            plow_mass=m,
            n_laps=int(n_laps),
            saturation_amplitude=sat,
            coarsening=kappa,
        )
    ]
    return load_config(cfg)


def true_rate(truth, first, last):
    """The noiseless beds' coarsening rate over beds first..last (truth.json's centroids). [m]

    Parameters
    ----------
    truth : dict
        The run's truth (``bed_wavelength_centroid``, index = bed).
    first, last : float
        The beds the analysis fitted. [1]

    Returns
    -------
    float
        Least-squares slope of the true centroid wavelength per bed (NaN without two beds). [m]
    """
    lam = np.array([np.nan if x is None else x for x in truth["bed_wavelength_centroid"]], float)
    if not (math.isfinite(first) and math.isfinite(last)):
        return float("nan")
    b = np.arange(int(first), min(int(last), lam.size - 1) + 1)
    ok = np.isfinite(lam[b])
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(b[ok], lam[b][ok], 1)[0])


def noiseless_readings_rate(ds, run, first, last):
    """The rate washfit's estimator gives on the telemeters' noiseless readings. [m]

    The run's dataset with bed_ahead and bed_behind replaced by what the telemeters' spots saw
    before the sensors (the simulator's physical record), through the same beds, centroids and
    slope over beds first..last: what the rate would be without the sensors' noise.

    Parameters
    ----------
    ds : xarray.Dataset
        The run as washfit.io read it.
    run : washfit.simulate.SimulatedRun
        The simulated run (its ``physical`` record).
    first, last : float
        The beds the analysis fitted. [1]

    Returns
    -------
    float
        NaN when the record was cut (its length differs from the physical record's). [m]
    """
    from washfit.free import freeplow as fp
    from washfit.free import saturation

    phys = run.physical
    if not (math.isfinite(first) and ds.sizes["time"] == phys.bed_front.size):
        return float("nan")
    clean = ds.copy()
    clean["bed_ahead"] = ("time", np.asarray(phys.bed_front, float))
    clean["bed_behind"] = ("time", np.asarray(phys.bed_rear, float))
    series = fp.bed_series(clean)
    k = series["bed_behind"]["k"]
    band = fp._band(k, (10.0, 125.0))
    reads = [
        (series[v]["bed"], saturation.wavelength_per_bed(k, series[v]["A"], band)[1])
        for v in ("bed_behind", "bed_ahead")  # noiseless: no dropout, every lap whole
    ]
    bed, lam, _, _ = saturation.combine_readings(reads)
    sel = (bed >= first) & (bed <= last) & np.isfinite(lam)
    return float(np.polyfit(bed[sel], lam[sel], 1)[0]) if sel.sum() >= 2 else float("nan")


def trial(cfg, seed, workdir):
    """One simulated run analysed as washfit analyses it: its coarsening rate, error, truth."""
    from washfit.free.freeplow import analyze_free_run
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    run = simulate_run(cfg.runs[0], cfg, seed=seed)
    path = write_simulated_run(run, workdir)[0]
    ds = read_run(str(path))
    r = analyze_free_run(ds)
    path.unlink()
    lam = [np.nan if x is None else x for x in r["window_wavelength_centroid"]]
    return {
        "beds": r["window_wavelength_bed"],
        "centroid": lam,
        "truth_centroid": run.truth["bed_wavelength_centroid"],
        "rate": r["coarsening_rate"],
        "stderr": r["coarsening_rate_stderr"],
        "error": r["coarsening_error"],
        "truth": true_rate(run.truth, r["coarsening_first"], r["coarsening_last"]),
        "readings": noiseless_readings_rate(ds, run, r["coarsening_first"], r["coarsening_last"]),
        "first": r["coarsening_first"],
        "last": r["coarsening_last"],
        "jumps": r["coarsening_jumps"],
        "onset": run.truth.get("coarsening_onset_lap"),
    }


def _score(rows):
    z = _z(rows, "truth")
    if not z.size:
        return {"n": 0}
    d, s, t = (np.array([r[k] for r in rows], float) for k in ("rate", "stderr", "truth"))
    ok = np.isfinite(d) & np.isfinite(s) & (s > 0) & np.isfinite(t)
    return {
        **_page.coverage(z),
        "median_relative_error": float(np.median(np.abs(d[ok] - t[ok]) / np.abs(t[ok]))),
        "median_truth": float(np.median(t[ok])),
        "median_stderr": float(np.median(s[ok])),
        "from_telemeters": float(np.mean([r["error"] == "telemeters" for r in rows])),
        "with_jumps": float(np.mean([r["jumps"] > 0 for r in rows])),
        "z": z.tolist(),
        "z_readings": _z(rows, "readings").tolist(),
    }


def _z(rows, key):
    d, s, t = (np.array([r[k] for r in rows], float) for k in ("rate", "stderr", key))
    ok = np.isfinite(d) & np.isfinite(s) & (s > 0) & np.isfinite(t)
    return (d[ok] - t[ok]) / s[ok]


def bench(runs_per_case=16, seed=41):
    """Simulate `runs_per_case` runs of every case of every cell; score them.

    Parameters
    ----------
    runs_per_case : int
        Runs per (velocity, kappa) case. [1]
    seed : int
        Seed; the i-th run of the study uses ``seed * 100003 + i``. [1]

    Returns
    -------
    dict
        Per cell: its settings, its pooled score, whether it met its target, its cases.
    """
    out, i = [], 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for cell in CELLS:
            cases, zs, zr, rel = [], [], [], []
            for v, kappa in _CASES if cell["coarsening"] else ((1.6, 0.0), (1.4, 0.0)):
                cfg = coarsening_config(v, kappa, sensors=cell["sensors"])
                rows = []
                for _ in range(int(runs_per_case)):
                    rows.append(trial(cfg, seed * 100003 + i, tmp))
                    i += 1
                score = _score(rows)
                # the first run's trajectory, drawn on the page
                ex = {k: rows[0][k] for k in ("beds", "centroid", "truth_centroid", "first")}
                ex.update(last=rows[0].get("last"), rate=rows[0]["rate"], truth=rows[0]["truth"])
                zs += score.pop("z", [])
                zr += score.pop("z_readings", [])
                score["readings"] = _page.coverage(_z(rows, "readings"))
                rel += [abs(r["rate"] - r["truth"]) / abs(r["truth"]) for r in rows if r["truth"]]
                cases.append({"velocity": v, "kappa": kappa, "score": score, "example": ex})
            pooled = _page.coverage(zs)
            cov = pooled["coverage_1sigma"]
            pooled["median_relative_error"] = float(np.nanmedian(rel)) if rel else float("nan")
            pooled["readings"] = _page.coverage(zr)
            met = abs(cov - COVERAGE_TARGET) <= COVERAGE_TOLERANCE and (
                not cell["coarsening"] or pooled["median_relative_error"] <= RELATIVE_TARGET
            )
            out.append(
                {
                    "name": cell["name"],
                    "sensors": dict(cell["sensors"]),
                    "coarsening": cell["coarsening"],
                    "score": pooled,
                    "met": bool(met),
                    "cases": cases,
                }
            )
    return {
        "n_runs": i,
        "runs_per_case": int(runs_per_case),
        "seed": seed,
        "n_laps": N_LAPS,
        "plow_mass": PLOW_MASS,
        "saturation_amplitude": SATURATION,
        "seconds_per_run": (time.perf_counter() - t0) / max(i, 1),
        "coverage_target": [COVERAGE_TARGET, COVERAGE_TOLERANCE],
        "relative_target": RELATIVE_TARGET,
        "cells": out,
    }


def plot(r, path):
    """One run per case of the first cell: measured and true centroid wavelength per bed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cell = r["cells"][0]
    cases = cell["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.6), sharey=True)
    for ax, c in zip(np.atleast_1d(axes), cases, strict=True):
        ex = c["example"]
        b = np.asarray(ex["beds"], float)
        lam = np.array([np.nan if x is None else x for x in ex["centroid"]], float)
        tru = np.array([np.nan if x is None else x for x in ex["truth_centroid"]], float)
        ax.plot(np.arange(tru.size), 1e3 * tru, "k-", lw=1.5, label="noiseless bed (truth)")
        ax.plot(b, 1e3 * lam, "o", ms=3, color="C0", label="measured (both telemeters)")
        if ex["first"] is not None and math.isfinite(ex["first"]):
            bb = np.array([ex["first"], ex["last"]], float)
            sel = (b >= bb[0]) & (b <= bb[1]) & np.isfinite(lam)
            mid = b[sel].mean()
            ax.plot(
                bb,
                1e3 * (np.mean(lam[sel]) + ex["rate"] * (bb - mid)),
                "C3-",
                lw=2,
                label=f"fitted: {1e3 * ex['rate']:.3f} mm/lap",
            )
            ax.axvspan(bb[0], bb[1], color="0.9", zorder=0)
            ax.set_title(
                f"v {c['velocity']} m/s, kappa {c['kappa']}: true {1e3 * ex['truth']:.3f} mm/lap",
                fontsize=9,
            )
        ax.set_xlabel("bed (lap)")
        ax.legend(fontsize=7, loc="lower right")
    np.atleast_1d(axes)[0].set_ylabel("centroid wavelength [mm]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _noise(sensors):
    if not sensors:
        return "the example's"
    # sorted: a page drawn again from its JSON (keys stored sorted) reads the same
    return ", ".join(f"{k} {v:g}" for k, v in sorted(sensors.items()))


def markdown(r):
    """The page's body: the settings, a row per cell and a row per case."""
    lo, tol = r["coverage_target"]
    lines = [
        (
            f"{r['n_runs']} simulated free_flat runs (m = {r['plow_mass']} kg, {r['n_laps']} laps, "
            f"saturation amplitude {r['saturation_amplitude']:g} m, {r['runs_per_case']} per case, "
            f"seed {r['seed']}), each written as the rig's TDMS file, read back by washfit.io and "
            "analysed by washfit.free.freeplow.analyze_free_run. Truth: the least-squares slope, "
            "over the beds the analysis fitted, of the noiseless beds' centroid wavelength "
            "(truth.json). Coverage: share of runs whose coarsening_rate ± coarsening_rate_stderr "
            f"holds the truth (target {lo:.3f} ± {tol:.2f}); median relative error target ≤ "
            f"{r['relative_target']:.0%} where the bed coarsens. Beside it, the coverage of the "
            "rate washfit's estimator gives on the telemeters' noiseless readings (the "
            "simulator's physical record, before the sensors): it differs from the beds' where "
            "the two telemeters, which cut the lap at their own spots, see the bed differently."
        ),
        "",
        (
            "| cell | noise over the example's | n | coverage ± binomial se | RMS z | "
            "median rel. error | target | coverage (RMS z) against the noiseless readings |"
        ),
        "|---|---|---:|---|---:|---:|---|---|",
    ]
    for c in r["cells"]:
        s = c["score"]
        lines.append(
            f"| {c['name']} | {_noise(c['sensors'])} | {s['n']} | "
            f"{_page.num(s['coverage_1sigma'], '.3f')} ± "
            f"{_page.num(s['coverage_binomial_stderr'], '.3f')} | {_page.num(s['rms_z'], '.2f')} | "
            f"{_page.num(s['median_relative_error'], '.3f')} | {'met' if c['met'] else 'missed'} | "
            f"{_page.num(s['readings']['coverage_1sigma'], '.3f')} "
            f"({_page.num(s['readings']['rms_z'], '.2f')}) |"
        )
    lines += [
        "",
        (
            "| cell | v [m/s] | kappa | median true rate [mm/lap] | median stderr [mm/lap] | "
            "coverage | RMS z | median rel. error | error from both telemeters | pattern jumps | "
            "coverage against the noiseless readings |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in r["cells"]:
        for k in c["cases"]:
            s = k["score"]
            if not s.get("n"):
                continue
            lines.append(
                f"| {c['name']} | {k['velocity']} | {k['kappa']} | "
                f"{1e3 * s['median_truth']:.3f} | {1e3 * s['median_stderr']:.4f} | "
                f"{_page.num(s['coverage_1sigma'], '.3f')} | {_page.num(s['rms_z'], '.2f')} | "
                f"{_page.num(s['median_relative_error'], '.3f')} | "
                f"{s['from_telemeters']:.0%} | {s['with_jumps']:.0%} | "
                f"{_page.num(s['readings']['coverage_1sigma'], '.3f')} |"
            )
    lines += ["", f"Time per run (simulate, write, read, analyse): {r['seconds_per_run']:.2f} s."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m benchmarks.coarsening``: run the study (or redraw its page); print the page."""

    def figure(results):
        caption = (
            f"the first run of each case ({results['cells'][0]['name']}): the centroid "
            "wavelength per bed, measured and of the noiseless beds; the shaded beds are fitted"
        )
        return (lambda path: plot(results, path)), caption

    return _page.study_main(
        argv,
        __doc__,
        MODULE,
        NAME,
        TITLE,
        "two runs per case",
        ("--runs", "runs per case", 16, 2),
        41,
        lambda n, seed, quick: bench(n, seed),
        markdown,
        figure,
    )


if __name__ == "__main__":
    sys.exit(main())
