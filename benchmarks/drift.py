"""Coverage of the free runs' measured drift per lap and of its error bar, over simulated runs.

Run from the repository's root: ``python -m benchmarks.drift`` (``--quick``: two runs per case).
Writes ``reports/drift_coverage.{md,json}``.

Each trial simulates one free_growth run (the rig's TDMS file, read back through washfit.io, the
telemeters' distances taken out by the reader), analyses it with
:func:`washfit.free.freeplow.analyze_free_run` and compares its ``drift`` (-arg lambda / k of the
shaped mode over its linear window) with the exact drift of the simulator's discrete delay system
(:func:`washfit.simulate.freeplow.discrete_growth`). The cells set which noise dominates, as in
:mod:`benchmarks.growth`: force-driven (process noise in the bed) and telemeter-dominated
(measurement noise); a third cell has the simulator's drift switched off (its truth: 0).
Targets: 68 +- 5 % coverage of drift +- drift_stderr, and a median relative error of drift of at
most 5 %, in the first two cells.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time

import numpy as np

from benchmarks import _page
from benchmarks.growth import _FORCE, _TELEMETER, free_growth_config

__all__ = ["CELLS", "bench", "main", "markdown", "trial"]

NAME = "drift_coverage"
TITLE = "Free-run drift per lap: coverage of its 1-sigma interval over simulated runs"
MODULE = "benchmarks.drift"

COVERAGE_TARGET, COVERAGE_TOLERANCE = 0.683, 0.05
#: Largest accepted median |drift - truth| / |truth|. [1]
RELATIVE_TARGET = 0.05

_CASES = ((1.2, 24), (1.2, 16), (1.1, 24), (1.0, 28))

CELLS = (
    {"name": "force-driven", "target": True, "sensors": _FORCE, "drift": True},
    {"name": "telemeter-dominated", "target": True, "sensors": _TELEMETER, "drift": True},
    {"name": "drift switched off", "target": False, "sensors": _TELEMETER, "drift": False},
)
N_LAPS, AMPLITUDE = 14, 1e-3


def _config(v, j, cell):
    cfg = free_growth_config(v, j, 0.0, AMPLITUDE, N_LAPS, cell["sensors"])
    spec = dataclasses.replace(cfg.runs[0], drift=cell["drift"])
    return cfg, spec


def _truth(cfg, spec):
    """The exact drift per lap [m] of the simulated discrete system (0 with drift off)."""
    from washfit.simulate.freeplow import discrete_growth, samples_per_lap

    if not spec.drift:
        return 0.0
    L = cfg.rig.track_length
    n = samples_per_lap(L, spec.velocity, spec.internal_rate)
    _, phase = discrete_growth(
        spec.plow_mass,
        spec.velocity,
        spec.wavenumber,
        L,
        L / spec.velocity / n,
        cfg.constants,
        spec.method,
    )
    return -phase / spec.wavenumber


def trial(cfg, spec, seed, workdir):
    """One simulated run analysed as washfit analyses it: its drift and stderr [m]."""
    from washfit.free.freeplow import analyze_free_run
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    run = simulate_run(spec, cfg, seed=seed)
    path = write_simulated_run(run, workdir)[0]
    r = analyze_free_run(read_run(str(path)))
    path.unlink()
    return {"drift": r["drift"], "drift_stderr": r["drift_stderr"], "sigma": r["sigma"]}


def _score(rows, truth):
    d = np.array([r["drift"] for r in rows], float)
    s = np.array([r["drift_stderr"] for r in rows], float)
    ok = np.isfinite(d) & np.isfinite(s) & (s > 0)
    err = d[ok] - truth
    z = err / s[ok]
    n = int(ok.sum())
    return {
        **_page.coverage(z),
        "bias": float(np.mean(err)) if n else float("nan"),
        "mean_stderr": float(np.mean(s[ok])) if n else float("nan"),
        "median_relative_error": (
            float(np.median(np.abs(err) / abs(truth))) if n and truth else float("nan")
        ),
        "median_abs_drift": float(np.median(np.abs(d[ok]))) if n else float("nan"),
    }


def _pool(cases):
    # a cell's score over its cases: coverage and z pooled, the relative error's median too
    zs, rel = [], []
    for c in cases:
        zs += c["z"]
        rel += c["rel"]
    return {
        **_page.coverage(zs),
        "median_relative_error": float(np.median(rel)) if rel else float("nan"),
    }


def bench(runs_per_case=40, seed=29):
    """Simulate `runs_per_case` runs of every case of every cell; score them.

    Parameters
    ----------
    runs_per_case : int
        Runs per (velocity, mode) case. [1]
    seed : int
        Seed; the i-th run of the study uses ``seed * 100003 + i``. [1]

    Returns
    -------
    dict
        Per cell: its settings, its pooled score, whether it met its targets, its cases.
    """
    out, i = [], 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for cell in CELLS:
            cases = []
            for v, j in _CASES:
                cfg, spec = _config(v, j, cell)
                truth = _truth(cfg, spec)
                rows = []
                for _ in range(int(runs_per_case)):
                    rows.append(trial(cfg, spec, seed * 100003 + i, tmp))
                    i += 1
                d = np.array([r["drift"] for r in rows], float)
                s = np.array([r["drift_stderr"] for r in rows], float)
                ok = np.isfinite(d) & (s > 0)
                cases.append(
                    {
                        "velocity": v,
                        "mode": j,
                        "truth_drift": truth,
                        "score": _score(rows, truth),
                        "z": ((d[ok] - truth) / s[ok]).tolist(),
                        "rel": (np.abs(d[ok] - truth) / abs(truth)).tolist() if truth else [],
                    }
                )
            score = _pool(cases)
            met = None
            if cell["target"]:
                met = bool(
                    abs(score["coverage_1sigma"] - COVERAGE_TARGET) <= COVERAGE_TOLERANCE
                    and score["median_relative_error"] <= RELATIVE_TARGET
                )
            for c in cases:
                c.pop("z")
                c.pop("rel")
            out.append(
                {
                    "name": cell["name"],
                    "sensors": dict(cell["sensors"]),
                    "drift": cell["drift"],
                    "target": cell["target"],
                    "score": score,
                    "met": met,
                    "cases": cases,
                }
            )
    return {
        "n_runs": i,
        "runs_per_case": int(runs_per_case),
        "seed": seed,
        "n_laps": N_LAPS,
        "amplitude": AMPLITUDE,
        "seconds_per_run": (time.perf_counter() - t0) / max(i, 1),
        "coverage_target": [COVERAGE_TARGET, COVERAGE_TOLERANCE],
        "relative_target": RELATIVE_TARGET,
        "cells": out,
    }


def markdown(r):
    """The page's body: the settings, a row per cell and a row per case."""
    lo, tol = r["coverage_target"]
    lines = [
        (
            f"{r['n_runs']} simulated free_growth runs (m = 0.25 kg, {r['n_laps']} laps, "
            f"ripple {r['amplitude']:g} m, {r['runs_per_case']} per case, seed {r['seed']}), each "
            "written as the rig's TDMS file, read back by washfit.io (telemeter distances taken "
            "out) and analysed by washfit.free.freeplow.analyze_free_run. Truth: the drift per lap "
            "of the simulator's discrete delay system, -arg(lambda)/k (0 with the drift switched "
            "off). Coverage: share of runs whose drift ± drift_stderr holds the truth "
            f"(target {lo:.3f} ± {tol:.2f}); median relative error target ≤ "
            f"{r['relative_target']:.0%}."
        ),
        "",
        (
            "| cell | noise (force, electronic) | n | coverage ± binomial se | RMS z | "
            "median rel. error | targets |"
        ),
        "|---|---|---:|---|---:|---:|---|",
    ]
    for c in r["cells"]:
        s = c["score"]
        tgt = "none (truth 0)" if c["met"] is None else ("met" if c["met"] else "missed")
        lines.append(
            f"| {c['name']} | {c['sensors']['free_force_rms']:g} N, "
            f"{c['sensors']['electronic_noise']:g} V | {s['n']} | "
            f"{_page.num(s['coverage_1sigma'], '.3f')} ± "
            f"{_page.num(s['coverage_binomial_stderr'], '.3f')} | {_page.num(s['rms_z'], '.2f')} | "
            f"{_page.num(s['median_relative_error'], '.4f')} | {tgt} |"
        )
    lines += [
        "",
        (
            "| cell | v [m/s] | j | true drift [mm/lap] | coverage | RMS z | bias [mm] | "
            "mean stderr [mm] | median rel. error | median abs. drift [mm] |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in r["cells"]:
        for k in c["cases"]:
            s = k["score"]
            lines.append(
                f"| {c['name']} | {k['velocity']} | {k['mode']} | "
                f"{1e3 * k['truth_drift']:.4f} | {_page.num(s['coverage_1sigma'], '.3f')} | "
                f"{_page.num(s['rms_z'], '.2f')} | {_page.num(1e3 * s['bias'], '+.4f')} | "
                f"{_page.num(1e3 * s['mean_stderr'], '.4f')} | "
                f"{_page.num(s['median_relative_error'], '.4f')} | "
                f"{_page.num(1e3 * s['median_abs_drift'], '.4f')} |"
            )
    lines += ["", f"Time per run (simulate, write, read, analyse): {r['seconds_per_run']:.2f} s."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m benchmarks.drift``: run the study (or redraw its page); print the page."""
    return _page.study_main(
        argv,
        __doc__,
        MODULE,
        NAME,
        TITLE,
        "two runs per case",
        ("--runs", "runs per case", 40, 2),
        29,
        lambda n, seed, quick: bench(n, seed),
        markdown,
    )


if __name__ == "__main__":
    sys.exit(main())
