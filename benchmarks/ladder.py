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
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import _page
from benchmarks.growth import free_growth_config

__all__ = [
    "LADDER_MASSES",
    "bench_ladder",
    "fastest_track_mode",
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


def bench_ladder(n_ladders=60, seed=16):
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
                }
            )
    elapsed = time.perf_counter() - t0

    def score(rr):
        meas = [r for r in rr if r["status"] == "measured"]
        err = np.array([r["v_c"] - r["truth"] for r in meas])
        half = np.array([(r["high"] - r["low"]) / 2 for r in meas])
        cov = float(np.mean([r["covered"] for r in meas])) if meas else float("nan")
        return {
            "n": len(rr),
            "n_measured": len(meas),
            "coverage_1sigma": cov,
            "coverage_binomial_stderr": math.sqrt(cov * (1 - cov) / max(len(meas), 1))
            if meas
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
            "washfit.free.ladder (quadratic interpolation, errors propagated + interpolation "
            "spread). Coverage is the fraction of measured ladders whose interval holds the true "
            "v_c (0.683 when calibrated)."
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
    lines += [
        "",
        (
            f"Measured ladders: {s['n_measured']} of {s['n']}. Time per run: "
            f"{r['seconds_per_run']:.2f} s."
        ),
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m benchmarks.ladder``: run the study (or redraw its page); print the page."""
    p = _page.parser(__doc__, "python -m " + MODULE)
    _page.add_output_arguments(p, f"one ladder per plow mass ({len(LADDER_MASSES)} ladders)")
    p.add_argument("--ladders", type=int, default=None, help="simulated ladders (default 60)")
    p.add_argument("--seed", type=int, default=16, help="seed (default 16)")
    p.add_argument(
        "--from-json",
        type=Path,
        metavar="FILE",
        help="measure nothing: draw the page again from a JSON this study wrote",
    )
    args = p.parse_args(argv)
    if args.from_json:
        record = _page.read_record(args.from_json)
    else:
        prov = _page.start(MODULE, argv)
        n = args.ladders or (len(LADDER_MASSES) if args.quick else 60)
        results = bench_ladder(n, args.seed)
        record = {"page": NAME, "provenance": _page.finish(prov), "results": results}
    paths = _page.write_page(
        _page.out_folder(args), NAME, TITLE, MODULE, markdown(record["results"]), record
    )
    print(paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, paths.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
