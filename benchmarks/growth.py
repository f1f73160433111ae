"""Coverage of the free-growth sigma and of its error bar, over simulated free_growth runs.

Run from the repository's root: ``python -m benchmarks.growth`` (``--quick``: one run per case).
Writes ``reports/free_growth_coverage.{md,json}``.

Each trial simulates one free_growth run (the rig's TDMS file, read back through washfit.io),
measures sigma of the shaped mode with :func:`washfit.free.growth.record_growth` (the linear window
found from the data) and compares it with the exact per-lap growth of the simulator's discrete
delay system (:func:`washfit.simulate.freeplow.discrete_growth`).

The cells (:data:`CELLS`) set which noise dominates (``free_force_rms``: the force noise driving
the free plow, process noise in the bed; ``electronic_noise``: white voltage noise on every
channel, the telemeters' measurement noise), and each holds a few (velocity, track mode) cases
at m = 0.25 kg: force-driven, telemeter-dominated and mixed noise on growing modes, near-threshold
modes (|sigma| <= 0.03 a lap), beds below v_c that relax to the floor their force noise sustains
(from a ripple above it, or from a bed smoother than it), and saturating runs on the example
campaign's sensors. Targets: 68 +- 5 % coverage of sigma +- stderr in the first four; a verdict
"decayed" or "undetermined", not "grew", in >= 95 % of the runs below v_c; the saturating cell
has none (shown for what the window test leaves there). Scored per cell and per case: coverage of
the 1-sigma interval, RMS of z = error / stderr, RMS error, mean stderr, bias, the verdicts, the
telemeter share of the residual variance.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time

import numpy as np

from benchmarks import _page

__all__ = ["CELLS", "bench", "free_growth_config", "main", "markdown", "trial"]

#: The page this study writes (reports/NAME.md and .json).
NAME = "free_growth_coverage"
TITLE = "Free-growth sigma: coverage of its 1-sigma interval over simulated runs"
MODULE = "benchmarks.growth"

PLOW_MASS = 0.25
#: Coverage of a calibrated 1-sigma interval and the tolerance of the target. [1]
COVERAGE_TARGET, COVERAGE_TOLERANCE = 0.683, 0.05
#: Share of the runs below v_c whose verdict must not be "grew". [1]
VERDICT_TARGET = 0.95

_FORCE = {"free_force_rms": 0.3, "electronic_noise": 0.0}
_TELEMETER = {"free_force_rms": 0.0, "electronic_noise": 0.05}
_MIXED = {"free_force_rms": 0.2, "electronic_noise": 0.035}
_GROWING = ((1.2, 24), (1.2, 16), (1.1, 24))

#: The cells: name, target ("coverage", "verdict" or None), sensor settings over the example
#: campaign's ([sensors] fields), laps, initial ripple amplitude [m], saturation amplitude [m]
#: and the (velocity [m s-1], track mode j) cases.
CELLS = (
    {
        "name": "force-driven",
        "target": "coverage",
        "sensors": _FORCE,
        "n_laps": 14,
        "amplitude": 1e-3,
        "saturation": 0.0,
        "cases": _GROWING,
    },
    {
        "name": "telemeter-dominated",
        "target": "coverage",
        "sensors": _TELEMETER,
        "n_laps": 14,
        "amplitude": 1e-3,
        "saturation": 0.0,
        "cases": _GROWING,
    },
    {
        "name": "mixed",
        "target": "coverage",
        "sensors": _MIXED,
        "n_laps": 14,
        "amplitude": 1e-3,
        "saturation": 0.0,
        "cases": _GROWING,
    },
    {
        "name": "near threshold",
        "target": "coverage",
        "sensors": _MIXED,
        "n_laps": 14,
        "amplitude": 1e-3,
        "saturation": 0.0,
        "cases": ((1.0, 20), (1.0, 24), (1.0, 28), (1.1, 16), (1.1, 32), (0.9, 24)),
    },
    {
        "name": "below v_c, relaxing to the floor",
        "target": "verdict",
        "sensors": _MIXED,
        "n_laps": 14,
        "amplitude": 1e-4,
        "saturation": 0.0,
        "cases": ((0.8, 24), (0.9, 20)),
    },
    {
        "name": "below v_c, roughening to the floor",
        "target": "verdict",
        "sensors": _MIXED,
        "n_laps": 14,
        "amplitude": 1e-6,
        "saturation": 0.0,
        "cases": ((0.8, 24), (0.9, 24)),
    },
    {
        "name": "saturating (example sensors)",
        "target": None,
        "sensors": {},
        "n_laps": 25,
        "amplitude": 5e-4,
        "saturation": 0.01,
        "cases": ((1.2, 24), (1.2, 32), (1.2, 16)),
    },
)


def free_growth_config(v, j, sat, amp, n_laps=14, sensors=None):
    """The simulator config of one free_growth run: the example campaign's rig, one group.

    Parameters
    ----------
    v : float
        Velocity. [m s-1]
    j : int
        Track mode of the initial ripple. [1]
    sat : float
        Saturation amplitude (0: the linear model). [m]
    amp : float
        Initial ripple amplitude. [m]
    n_laps : int, optional
        Laps. [1]
    sensors : dict, optional
        [sensors] fields that replace the example campaign's.

    Returns
    -------
    washfit.simulate.config.CampaignConfig
    """
    import tomllib

    from washfit.simulate.config import load_config

    base = _page.ROOT / "synthetic_data" / "example_campaign.toml"
    with open(base, "rb") as fh:
        cfg = tomllib.load(fh)
    cfg["sensors"].update(sensors or {})
    cfg["group"] = [
        dict(
            scene="free_growth",
            velocity=v,
            plow_mass=PLOW_MASS,
            modes=[j],
            n_laps=int(n_laps),
            saturation_amplitude=sat,
            amplitude=amp,
        )
    ]
    return load_config(cfg)


def _truth(cfg):
    from washfit.simulate.freeplow import discrete_growth, samples_per_lap

    spec = cfg.runs[0]
    L = cfg.rig.track_length
    n = samples_per_lap(L, spec.velocity, spec.internal_rate)
    sigma, _ = discrete_growth(
        spec.plow_mass,
        spec.velocity,
        spec.wavenumber,
        L,
        L / spec.velocity / n,
        cfg.constants,
        spec.method,
    )
    return float(sigma)


def trial(cfg, seed, workdir, truth=None):
    """One simulated run: measured and true sigma, the window, the verdict. [1]"""
    from washfit.free import growth
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run

    spec = cfg.runs[0]
    run = simulate_run(spec, cfg, seed=seed)
    path = write_simulated_run(run, workdir)[0]
    ds = read_run(str(path))
    j = int(run.truth["mode"])
    sig = {"bed_ahead": (ds["bed_ahead"].values, -1), "bed_behind": (ds["bed_behind"].values, 0)}
    res = growth.record_growth(ds["x"].values, ds["lap"].values, sig, cfg.rig.track_length, [j])
    f = res["fits"][0]
    path.unlink()
    return {
        "sigma": f["sigma"],
        "sigma_stderr": f["sigma_stderr"],
        "truth": _truth(cfg) if truth is None else truth,
        "window": f["window"],
        "window_z": f["window_z"],
        "cut": bool(f["window"]) and f["window"][1] < float(res["bed"][-1]) - 1e-9,
        "saturates": f["saturates"],
        "growth": f["growth"],
        "noise_share": f["noise_share"],
    }


def _score(rows, key="sigma", se="sigma_stderr"):
    err = np.array([r[key] - r["truth"] for r in rows], dtype=float)
    s = np.array([r[se] for r in rows], dtype=float)
    ok = np.isfinite(err) & np.isfinite(s) & (s > 0)
    z = err[ok] / s[ok]
    n = int(ok.sum())
    verdicts = [r["growth"] for r in rows]
    share = np.array([r["noise_share"] for r in rows], dtype=float)
    share = share[np.isfinite(share)]
    return {
        **_page.coverage(z),
        "rms_error": float(np.sqrt(np.mean(err[ok] ** 2))) if n else float("nan"),
        "mean_stderr": float(np.mean(s[ok])) if n else float("nan"),
        "bias": float(np.mean(err[ok])) if n else float("nan"),
        "grew": sum(v == "grew" for v in verdicts),
        "undetermined": sum(v == "undetermined" for v in verdicts),
        "decayed": sum(v == "decayed" for v in verdicts),
        "runs": len(rows),
        "windows_cut": sum(bool(r["cut"]) for r in rows),
        "noise_share_median": float(np.median(share)) if share.size else float("nan"),
    }


def _met(cell, score):
    """Whether a cell meets its target (None: it has none)."""
    if cell["target"] == "coverage":
        c = score["coverage_1sigma"]
        return bool(math.isfinite(c) and abs(c - COVERAGE_TARGET) <= COVERAGE_TOLERANCE)
    if cell["target"] == "verdict":
        runs = score["runs"]
        return bool(runs and (runs - score["grew"]) / runs >= VERDICT_TARGET)
    return None


def bench(runs_per_case=50, seed=15):
    """Simulate `runs_per_case` free_growth runs for every case of :data:`CELLS`; score them.

    Parameters
    ----------
    runs_per_case : int
        Runs of each (velocity, mode) case. [1]
    seed : int
        Seed; the i-th run of the study uses ``seed * 100003 + i``. [1]

    Returns
    -------
    dict
        Per cell (``cells``): its settings, its ``score`` (coverage of the 1-sigma interval, RMS
        of z = error / stderr, RMS error, mean stderr, bias, verdict counts, windows cut, median
        telemeter share of the residual variance), whether it met its target (``met``), and its
        cases with their own score; the number of runs and the time per run [s].
    """
    from washfit.free.growth import BOOTSTRAP_DRAWS, WINDOW_Z

    out, i = [], 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for cell in CELLS:
            cases, rows_all = [], []
            for v, j in cell["cases"]:
                cfg = free_growth_config(
                    v, j, cell["saturation"], cell["amplitude"], cell["n_laps"], cell["sensors"]
                )
                truth = _truth(cfg)
                rows = []
                for _ in range(int(runs_per_case)):
                    rows.append(trial(cfg, seed * 100003 + i, tmp, truth))
                    i += 1
                rows_all += rows
                cases.append(
                    {"velocity": v, "mode": j, "truth_sigma": truth, "score": _score(rows)}
                )
            score = _score(rows_all)
            out.append(
                {
                    **{k: cell[k] for k in ("name", "target", "n_laps", "amplitude")},
                    "sensors": dict(cell["sensors"]),
                    "saturation_amplitude": cell["saturation"],
                    "score": score,
                    "met": _met(cell, score),
                    "cases": cases,
                }
            )
    elapsed = time.perf_counter() - t0
    return {
        "n_runs": i,
        "runs_per_case": int(runs_per_case),
        "seed": seed,
        "seconds_per_run": elapsed / max(i, 1),
        "window_z": WINDOW_Z,
        "bootstrap_draws": BOOTSTRAP_DRAWS,
        "plow_mass": PLOW_MASS,
        "coverage_target": [COVERAGE_TARGET, COVERAGE_TOLERANCE],
        "verdict_target": VERDICT_TARGET,
        "cells": out,
    }


def _cell(s):
    # coverage · RMS z · RMS error · mean stderr; a dash where no run of the case gave a value
    keys = ("coverage_1sigma", "rms_z", "rms_error", "mean_stderr")
    if not s or any(_page.num(s.get(k)) == "–" for k in keys):
        return "–"
    return (
        f"{s['coverage_1sigma']:.2f} · {s['rms_z']:.2f} · {s['rms_error']:.1e} · "
        f"{s['mean_stderr']:.1e}"
    )


def _verdicts(s):
    return f"{s['grew']} / {s['undetermined']} / {s['decayed']}"


def _noise(sensors):
    if not sensors:
        return "example campaign"
    return f"{sensors['free_force_rms']:g} N, {sensors['electronic_noise']:g} V"


def _target(c, r):
    if c["target"] == "coverage":
        lo, tol = r["coverage_target"]
        return f"coverage {lo:.3f} ± {tol:.2f}: {'met' if c['met'] else 'missed'}"
    if c["target"] == "verdict":
        s = c["score"]
        share = (s["runs"] - s["grew"]) / max(s["runs"], 1)
        return (
            f"not grew {share:.3f} (≥ {r['verdict_target']:.2f}): {'met' if c['met'] else 'missed'}"
        )
    return "none"


def markdown(r):
    """The page's body: the settings, a row per cell and a row per case."""
    lines = [
        (
            f"{r['n_runs']} simulated free_growth runs (m = {r['plow_mass']} kg, "
            f"{r['runs_per_case']} per case, seed {r['seed']}). Truth: the exact per-lap growth of "
            "the simulator's discrete delay system. Noise: free_force_rms (the force noise "
            "driving the free plow: process noise in the bed) and electronic_noise (white voltage "
            "noise on every channel: the telemeters' measurement noise) over the example "
            "campaign's other sensor effects. Estimator: washfit.free.growth (two-lap windows in "
            "the mode's own basis, least-squares AR(1) ratio; its error a bootstrap-t over "
            f"{r['bootstrap_draws']} series simulated from the fitted bed and telemeter noise, "
            "refitted with both variances re-estimated; "
            f"linear window by the trend test, only a slowing z < -{r['window_z']:g} cutting the "
            "end; sigma at the window's start when it is cut). Coverage is the fraction of runs "
            "whose sigma ± stderr holds the truth (0.683 when calibrated)."
        ),
        "",
        (
            "| cell | noise (force, electronic) | laps | n | coverage ± binomial se | RMS z | "
            "bias | grew / undetermined / decayed | windows cut | telemeter share | target |"
        ),
        "|---|---|---:|---:|---|---:|---:|---|---:|---:|---|",
    ]
    for c in r["cells"]:
        s = c["score"]
        lines.append(
            f"| {c['name']} | {_noise(c['sensors'])} | {c['n_laps']} | {s['n']} | "
            f"{_page.num(s['coverage_1sigma'], '.3f')} ± "
            f"{_page.num(s['coverage_binomial_stderr'], '.3f')} | {_page.num(s['rms_z'], '.2f')} | "
            f"{_page.num(s['bias'], '+.1e')} | {_verdicts(s)} | {s['windows_cut']} | "
            f"{_page.num(s['noise_share_median'], '.2f')} | {_target(c, r)} |"
        )
    lines += [
        "",
        (
            "Per case (the telemeter share is the median of the telemeters' noise variance over "
            "the residual variance of each run's fit):"
        ),
        "",
        (
            "| cell | v [m/s] | j | A_0 [m] | sigma | coverage · RMS z · RMS error · mean stderr | "
            "grew / undetermined / decayed | windows cut | telemeter share |"
        ),
        "|---|---:|---:|---:|---:|---|---|---:|---:|",
    ]
    for c in r["cells"]:
        for k in c["cases"]:
            s = k["score"]
            lines.append(
                f"| {c['name']} | {k['velocity']} | {k['mode']} | {c['amplitude']:g} | "
                f"{_page.num(k['truth_sigma'], '+.4f')} | {_cell(s)} | {_verdicts(s)} | "
                f"{s['windows_cut']} | {_page.num(s['noise_share_median'], '.2f')} |"
            )
    lines += [
        "",
        f"Time per run (simulate, write, read, analyse): {r['seconds_per_run']:.2f} s.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m benchmarks.growth``: run the study (or redraw its page); print the page."""
    return _page.study_main(
        argv,
        __doc__,
        MODULE,
        NAME,
        TITLE,
        "one run per case",
        ("--runs", "runs per case", 50, 1),
        15,
        lambda n, seed, quick: bench(n, seed),
        markdown,
    )


if __name__ == "__main__":
    sys.exit(main())
