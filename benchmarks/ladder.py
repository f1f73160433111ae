"""Coverage of a ladder's measured v_c interval, over simulated velocity ladders.

Run from the repository's root: ``python -m benchmarks.ladder`` (``--quick``: one ladder per
plow mass). Writes ``reports/ladder_vc_coverage.{md,json}``.

Each ladder: one plow mass of :data:`LADDER_MASSES`, the track mode fastest at its v_c,
:data:`LADDER_RUNGS` velocities :data:`LADDER_STEP` apart with a random offset around the mode's
true v_c, one 25-lap free_growth run per rung (simulated, written, read back), sigma measured per
run by :func:`washfit.free.growth.record_growth` and the ladder's v_c and 1-sigma interval by
:func:`washfit.free.ladder.ladder_critical_velocity`. The truth is the zero of the exact discrete
growth of the ladder's mode. Scored per mass and over all ladders: coverage of the interval, RMS
error, mean half-width and bias of v_c.

The hard regime (:data:`HARD_CELLS`, :func:`bench_hard`), ladder by ladder in seconds: sigma drawn
around sigma = 0.3 (v - v_c) a lap with rung errors comparable to |sigma| one rung away from v_c,
two or three replicates a rung, uneven spacing, beds below v_c read through a noise floor (the
ln |A| slope of a bed relaxing to a floor a tenth of its initial amplitude), a curved sigma(v).
Per cell: coverage of the ladders that give an interval (a side the ladder leaves unbounded
reaches past the truth), the median bias over the median half-width, and how many ladders give
a closed interval, a bound or nothing. Targets: coverage 0.68 +- 0.05, |bias| <= 0.3 half-width.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time

import numpy as np

from benchmarks import _page
from benchmarks.growth import free_growth_config

__all__ = [
    "HARD_CELLS",
    "LADDER_MASSES",
    "bench_hard",
    "bench_ladder",
    "fastest_track_mode",
    "hard_ladder",
    "main",
    "markdown",
    "mode_critical_velocity",
]

#: The page this study writes (reports/NAME.md and .json).
NAME = "ladder_vc_coverage"
TITLE = "Measured v_c: coverage of its 1-sigma interval over simulated velocity ladders"
MODULE = "benchmarks.ladder"

#: Ladder design: plow masses [kg], rungs per ladder, rung spacing [m s-1].
LADDER_MASSES = (0.15, 0.25, 0.5)
LADDER_RUNGS = 5
LADDER_STEP = 0.1
#: Coverage of a calibrated 1-sigma interval and the tolerance of the target. [1]
COVERAGE_TARGET, COVERAGE_TOLERANCE = 0.683, 0.05


#: The hard regime's cells: rungs [m s-1], rung error [1], replicates, noise floor, curvature.
_EVEN = (0.8, 0.9, 1.0, 1.1, 1.2)
HARD_CELLS = {
    "errors ~ |sigma| one rung away": dict(rungs=_EVEN, err=0.03),
    "errors twice that": dict(rungs=_EVEN, err=0.06),
    "two replicates a rung": dict(rungs=_EVEN, err=0.03, reps=2),
    "three replicates, errors 0.06": dict(rungs=_EVEN, err=0.06, reps=3),
    "uneven spacing": dict(rungs=(0.7, 0.85, 0.95, 1.02, 1.25), err=0.03),
    "beds below v_c at a noise floor": dict(rungs=_EVEN, err=0.03, floor=10.0),
    "noise floor, two replicates": dict(rungs=_EVEN, err=0.03, floor=3.0, reps=2),
    "curved sigma(v), errors 0.01": dict(rungs=_EVEN, err=0.01, curvature=0.5),
    "seven rungs, errors 0.02": dict(rungs=(0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3), err=0.02),
}
#: True v_c [m s-1] and slope of sigma(v) [s m-1] of the hard cells.
HARD_VC, HARD_SLOPE = 1.0, 0.3


def _through_floor(sigma, laps=14, ratio=10.0):
    # The ln|A| slope over `laps` laps of a bed whose amplitude starts `ratio` times above a
    # noise floor: a decay is read flattened towards 0.
    n = np.arange(laps)
    return np.array([np.polyfit(n, np.log(ratio * np.exp(s * n) + 1.0), 1)[0] for s in sigma])


def hard_ladder(cell, rng):
    """One ladder of a hard cell: per run, velocity [m s-1], sigma [1] and its stderr [1].

    Parameters
    ----------
    cell : dict
        An entry of :data:`HARD_CELLS`. [-]
    rng : numpy.random.Generator
        Draws the errors (each run's error varies by +-30 % about the cell's). [-]

    Returns
    -------
    v, sigma, stderr : numpy.ndarray
    """
    v = np.repeat(np.asarray(cell["rungs"], float), cell.get("reps", 1))
    x = v - HARD_VC
    s = HARD_SLOPE * x + cell.get("curvature", 0.0) * x**2
    if cell.get("floor"):
        s = _through_floor(s, ratio=cell["floor"])
    e = cell["err"] * rng.uniform(0.7, 1.3, v.size)
    return v, s + e * rng.standard_normal(v.size), e


def score_hard(cell, trials, seed):
    """Coverage, bias and outcomes of `trials` ladders of one hard cell.

    Parameters
    ----------
    cell : dict
        An entry of :data:`HARD_CELLS`. [-]
    trials : int
        Ladders. [1]
    seed : int
        Seed. [1]

    Returns
    -------
    dict
        ``coverage`` (of the ladders with an interval) [1], ``coverage_stderr`` [1],
        ``bias_over_half_width`` [1], ``median_half_width`` [m s-1], ``statuses`` (counts).
    """
    from washfit.free.ladder import ladder_critical_velocity

    rng = np.random.default_rng(seed)
    hits, err, half, statuses = [], [], [], {}
    for _ in range(trials):
        rec = ladder_critical_velocity(*hard_ladder(cell, rng))
        statuses[rec["status"]] = statuses.get(rec["status"], 0) + 1
        if rec["status"] not in ("measured", "bounded"):
            continue  # a bound or an unresolved ladder claims no interval
        lo = rec["v_c_low"] if math.isfinite(rec["v_c_low"]) else -math.inf
        hi = rec["v_c_high"] if math.isfinite(rec["v_c_high"]) else math.inf
        hits.append(lo <= HARD_VC <= hi)
        if rec["status"] == "measured":
            err.append(rec["v_c"] - HARD_VC)
            half.append((hi - lo) / 2)
    cov = float(np.mean(hits)) if hits else float("nan")
    return {
        "coverage": cov,
        "coverage_stderr": math.sqrt(cov * (1 - cov) / len(hits)) if hits else float("nan"),
        "bias_over_half_width": float(np.median(err) / np.median(half)) if half else float("nan"),
        "median_half_width": float(np.median(half)) if half else float("nan"),
        "statuses": statuses,
    }


def bench_hard(trials=2000, seed=26):
    """Every hard cell: :func:`score_hard` with `trials` ladders each.

    Parameters
    ----------
    trials : int
        Ladders a cell. [1]
    seed : int
        Seed of the first cell (the next ones follow). [1]

    Returns
    -------
    dict
        {"trials", "seed", "cells": {name: score}}.
    """
    cells = {
        name: score_hard(cell, trials, seed + i)
        for i, (name, cell) in enumerate(HARD_CELLS.items())
    }
    return {"trials": trials, "seed": seed, "cells": cells}


def mode_critical_velocity(plow_mass, mode, cfg, lo=0.3, hi=2.5):
    """The true v_c of one track mode in the simulator's discrete system (brentq). [m s-1]"""
    from scipy.optimize import brentq

    from washfit.simulate.freeplow import discrete_growth, samples_per_lap

    L = cfg.rig.track_length
    k = 2 * math.pi * mode / L
    rate = 2000.0

    def f(v):
        n = samples_per_lap(L, v, rate)
        return discrete_growth(plow_mass, v, k, L, L / v / n, cfg.constants)[0]

    return brentq(f, lo, hi, xtol=1e-9)


def mode_critical_velocity_sign(plow_mass, mode, velocity, cfg):
    """Exact growth per lap of a track mode at (m, v) (the continuous delay system). [1]"""
    from washfit.simulate.truth import sigma_delay

    L = cfg.rig.track_length
    return sigma_delay(2 * math.pi * mode / L, plow_mass, velocity, L, cfg.constants)[0]


def fastest_track_mode(plow_mass, velocity, cfg):
    """The track mode of largest exact growth at (m, v), over 10-125 m-1. [1]"""
    from washfit.simulate.truth import sigma_delay, track_modes

    L = cfg.rig.track_length
    ks = track_modes(L, 10.0, 125.0)
    sig = [sigma_delay(k, plow_mass, velocity, L, cfg.constants)[0] for k in ks]
    return round(ks[int(np.argmax(sig))] * L / (2 * math.pi))


def bench_ladder(n_ladders=120, seed=16):
    """Simulate `n_ladders` ladders of free_growth runs; coverage of [v_c_low, v_c_high].

    Each ladder as the module describes it; ladder i has the mass ``LADDER_MASSES[i % 3]``.

    Parameters
    ----------
    n_ladders : int
        Ladders. [1]
    seed : int
        Seed of the rung offsets and of the runs. [1]

    Returns
    -------
    dict
        Coverage of the 1-sigma interval (overall and per mass), RMS error of v_c [m s-1], mean
        half-width [m s-1], statuses, time per run [s].
    """
    from washfit.free import growth
    from washfit.free.ladder import ladder_critical_velocity
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    rng = np.random.default_rng(seed)
    base = free_growth_config(1.0, 24, 0.0, 1e-3)
    truth = {}
    for m in LADDER_MASSES:
        # the first velocity of a 0.01 m/s grid where a track mode of 10-125 m-1 grows, and that
        # mode
        for v in np.arange(0.3, 2.5, 0.01):
            j = fastest_track_mode(m, v, base)
            if mode_critical_velocity_sign(m, j, v, base) > 0:
                break
        truth[m] = (j, mode_critical_velocity(m, j, base, lo=v - 0.3, hi=v + 0.01))
    rows = []
    t0 = time.perf_counter()
    n_runs = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n_ladders):
            m = LADDER_MASSES[i % len(LADDER_MASSES)]
            j, vc = truth[m]
            start = vc - LADDER_STEP * (LADDER_RUNGS // 2) - rng.uniform(0, LADDER_STEP)
            vs = np.round(start + LADDER_STEP * np.arange(LADDER_RUNGS), 4)
            sig, err = [], []
            for r, v in enumerate(vs):
                cfg = free_growth_config(float(v), j, 0.0, 1e-3)
                cfg = type(cfg)(
                    **{
                        **cfg.__dict__,
                        "runs": tuple(
                            type(cfg.runs[0])(
                                **{
                                    **cfg.runs[0].__dict__,
                                    "plow_mass": m,
                                    "plowed_mass": m / cfg.constants.mu,
                                }
                            )
                            for _ in (0,)
                        ),
                    }
                )
                run = simulate_run(cfg.runs[0], cfg, seed=seed * 1000003 + i * 101 + r)
                path = write_simulated_run(run, tmp)[0]
                ds = read_run(str(path))
                s = {
                    "bed_ahead": (ds["bed_ahead"].values, -1),
                    "bed_behind": (ds["bed_behind"].values, 0),
                }
                f = growth.record_growth(
                    ds["x"].values, ds["lap"].values, s, cfg.rig.track_length, [j]
                )["fits"][0]
                sig.append(f["sigma"])
                err.append(f["sigma_stderr"])
                path.unlink()
                n_runs += 1
            rec = ladder_critical_velocity(vs, sig, err)
            lo = rec["v_c_low"] if math.isfinite(rec["v_c_low"]) else -math.inf
            hi = rec["v_c_high"] if math.isfinite(rec["v_c_high"]) else math.inf
            rows.append(
                {
                    "plow_mass": m,
                    "mode": j,
                    "truth": vc,
                    "v_c": rec["v_c"],
                    "low": rec["v_c_low"],
                    "high": rec["v_c_high"],
                    "status": rec["status"],
                    "method": rec["method"],
                    "covered": bool(lo <= vc <= hi),
                    # the rungs as measured, so that the ladders can be scored again
                    "velocities": [float(x) for x in vs],
                    "sigma": [float(x) for x in sig],
                    "sigma_stderr": [float(x) for x in err],
                }
            )
    elapsed = time.perf_counter() - t0

    def score(rr):
        meas = [r for r in rr if r["status"] == "measured"]
        err = np.array([r["v_c"] - r["truth"] for r in meas])
        half = np.array([(r["high"] - r["low"]) / 2 for r in meas])
        given = [r for r in rr if r["status"] in ("measured", "bounded")]
        cov = float(np.mean([r["covered"] for r in given])) if given else float("nan")
        return {
            "n": len(rr),
            "n_measured": len(meas),
            "coverage_1sigma": cov,
            "coverage_binomial_stderr": math.sqrt(cov * (1 - cov) / max(len(given), 1))
            if given
            else float("nan"),
            "rms_error": float(np.sqrt(np.mean(err**2))) if meas else float("nan"),
            "mean_half_width": float(np.nanmean(half)) if meas else float("nan"),
            "bias": float(np.mean(err)) if meas else float("nan"),
        }

    return {
        "n_ladders": n_ladders,
        "seed": seed,
        "rungs": LADDER_RUNGS,
        "step": LADDER_STEP,
        "seconds_per_run": elapsed / max(n_runs, 1),
        "truth": {str(m): {"mode": j, "v_c": vc} for m, (j, vc) in truth.items()},
        "all": score(rows),
        "per_mass": {
            str(m): score([r for r in rows if r["plow_mass"] == m]) for m in LADDER_MASSES
        },
        "ladders": rows,
    }


def markdown(r):
    """The page's body: the design, a row per plow mass and the row over all ladders."""
    num = _page.num
    lines = [
        (
            f"{r['n_ladders']} simulated ladders of {r['rungs']} rungs {r['step']} m/s apart, one "
            f"25-lap free_growth run per rung (seed {r['seed']}), cycled over the plow masses "
            "below. "
            "Truth: the zero of the exact discrete growth of the ladder's mode. Interval: "
            "washfit.free.ladder (rungs pooled, a weighted quadratic through the rungs nearest "
            "the crossing, Fieller's 1-sigma set). Coverage is the fraction of the ladders with "
            "an interval (a side left unbounded reaches past the truth) whose interval holds the "
            "true v_c (0.683 when calibrated); RMS error, half-width and bias over the closed "
            "intervals."
        ),
        "",
        (
            "| m [kg] | mode j | true v_c [m/s] | coverage (1 sigma) | RMS error [m/s] | "
            "mean half-width [m/s] | bias [m/s] |"
        ),
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m, s in r["per_mass"].items():
        t = r["truth"][m]
        lines.append(
            f"| {m} | {t['mode']} | {t['v_c']:.4f} | {num(s['coverage_1sigma'], '.2f')} | "
            f"{num(s['rms_error'], '.1e')} | {num(s['mean_half_width'], '.1e')} | "
            f"{num(s['bias'], '+.1e')} |"
        )
    s = r["all"]
    lines.append(
        f"| all | | | {num(s['coverage_1sigma'], '.2f')} ± "
        f"{num(s['coverage_binomial_stderr'], '.2f')} | {num(s['rms_error'], '.1e')} | "
        f"{num(s['mean_half_width'], '.1e')} | {num(s['bias'], '+.1e')} |"
    )
    cov = s["coverage_1sigma"]
    met = math.isfinite(cov) and abs(cov - COVERAGE_TARGET) <= COVERAGE_TOLERANCE
    lines += [
        "",
        (
            f"Measured ladders: {s['n_measured']} of {s['n']}. Target over all ladders: coverage "
            f"{COVERAGE_TARGET} ± {COVERAGE_TOLERANCE}: {'met' if met else 'missed'}. Time per "
            f"run: {r['seconds_per_run']:.2f} s."
        ),
    ]
    if r.get("hard"):
        lines += ["", *_hard_markdown(r["hard"])]
    return "\n".join(lines) + "\n"


def _hard_markdown(h):
    num = _page.num
    out = [
        "## The hard regime",
        "",
        (
            f"{h['trials']} ladders a cell (seed {h['seed']} onwards), sigma = {HARD_SLOPE} "
            f"(v - {HARD_VC}) a lap drawn with each run's error (the cell's, +-30 %). Coverage "
            "over the ladders that give an interval (target 0.68 +- 0.05), bias as the median "
            "error over the median half-width of the closed intervals (target within +-0.3)."
        ),
        "",
        "| cell | coverage (1 sigma) | bias / half-width | median half-width [m/s] | outcomes |",
        "|---|---:|---:|---:|---|",
    ]
    # The cells in HARD_CELLS' order (the JSON stores them by name, sorted).
    names = [n for n in HARD_CELLS if n in h["cells"]] + sorted(set(h["cells"]) - set(HARD_CELLS))
    for name in names:
        c = h["cells"][name]
        st = ", ".join(f"{k} {v}" for k, v in sorted(c["statuses"].items()))
        out.append(
            f"| {name} | {num(c['coverage'], '.3f')} ± {num(c['coverage_stderr'], '.3f')} | "
            f"{num(c['bias_over_half_width'], '+.2f')} | {num(c['median_half_width'], '.3f')} | "
            f"{st} |"
        )
    return out


def main(argv=None):
    """``python -m benchmarks.ladder``: run the study (or redraw its page); print the page."""

    def measure(n, seed, quick):
        results = bench_ladder(n, seed)
        results["hard"] = bench_hard(100 if quick else 2000)
        return results

    return _page.study_main(
        argv,
        __doc__,
        MODULE,
        NAME,
        TITLE,
        f"one ladder per plow mass ({len(LADDER_MASSES)} ladders)",
        ("--ladders", "simulated ladders", 120, len(LADDER_MASSES)),
        16,
        measure,
        markdown,
    )


if __name__ == "__main__":
    sys.exit(main())
