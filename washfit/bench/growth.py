"""``washfit bench growth``: coverage of the free-growth sigma and its error, over simulated runs.

Each trial simulates one free_growth run (the rig's TDMS file, read back through washfit.io),
measures sigma of the shaped mode with :func:`washfit.growth.record_growth` (the linear window
found from the data) and compares it with the exact per-lap growth of the simulator's discrete
delay system (:func:`washfit.simulate.freeplow.discrete_growth`). Cases: linear (the paper's
model) and saturating (``saturation_amplitude``), below and above v_c, at m = 0.25 kg. The
previous estimator (one-lap DFT, ln|A| line fit, noise from the neighbouring modes; still
``washfit.freeplow.fit_growth``) is scored on the same runs.

Results: ``reports/bench_growth.json`` and ``reports/bench_growth.md``.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

#: The trial cases: (velocity [m s-1], track mode j, saturation amplitude [m], initial ripple [m]).
CASES = (
    (0.8, 20, 0.0, 1e-3), (0.8, 28, 0.0, 1e-3), (1.2, 16, 0.0, 1e-3), (1.2, 24, 0.0, 1e-3),
    (1.2, 32, 0.0, 1e-3), (1.2, 24, 0.01, 1e-3), (1.2, 32, 0.01, 1e-3), (1.0, 28, 0.01, 1e-3),
)
PLOW_MASS = 0.25
N_LAPS = 25


def register(subparsers):
    p = subparsers.add_parser("growth", help="coverage of the free-growth sigma (>= 200 simulated runs)")
    p.add_argument("--runs", type=int, default=240, help="simulated runs in all (default 240)")
    p.add_argument("--seed", type=int, default=15, help="seed (default 15)")
    p.add_argument("--out", default="reports", help="folder of the results (default reports/)")
    p.set_defaults(func=run)


def _config(v, j, sat, amp):
    import tomllib

    from washfit.simulate.config import load_config

    base = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign.toml"
    with open(base, "rb") as fh:
        cfg = tomllib.load(fh)
    cfg["group"] = [dict(scene="free_growth", velocity=v, plow_mass=PLOW_MASS, modes=[j], n_laps=N_LAPS,
                         saturation_amplitude=sat, amplitude=amp)]
    return load_config(cfg)


def _old_sigma(ds, j):
    from washfit.freeplow import analyze_free_run

    out = analyze_free_run(ds)
    return out["sigma"], out["sigma_stderr"]


def trial(cfg, seed, workdir):
    """One simulated run: measured and true sigma (new and old estimator). [1]"""
    from washfit import growth
    from washfit.io import read_run
    from washfit.simulate import simulate_run, write_simulated_run
    from washfit.simulate.freeplow import discrete_growth, samples_per_lap

    spec = cfg.runs[0]
    run = simulate_run(spec, cfg, seed=seed)
    path = write_simulated_run(run, workdir)[0]
    ds = read_run(str(path))
    j = int(run.truth["mode"])
    L = cfg.rig.track_length
    n = samples_per_lap(L, spec.velocity, spec.internal_rate)
    truth, _ = discrete_growth(spec.plow_mass, spec.velocity, spec.wavenumber, L, L / spec.velocity / n,
                               cfg.constants, spec.method)
    sig = {"bed_ahead": (ds["bed_ahead"].values, -1), "bed_behind": (ds["bed_behind"].values, 0)}
    res = growth.record_growth(ds["x"].values, ds["lap"].values, sig, L, [j])
    f = res["fits"][0]
    old, old_se = _old_sigma(ds, j)
    path.unlink()
    return {"sigma": f["sigma"], "sigma_stderr": f["sigma_stderr"], "truth": truth,
            "window": f["window"], "window_z": f["window_z"], "old_sigma": old, "old_stderr": old_se,
            "growth": f["growth"]}


def _score(rows, key="sigma", se="sigma_stderr"):
    err = np.array([r[key] - r["truth"] for r in rows])
    s = np.array([r[se] for r in rows])
    ok = np.isfinite(err) & np.isfinite(s) & (s > 0)
    z = err[ok] / s[ok]
    n = int(ok.sum())
    cov = float(np.mean(np.abs(z) <= 1)) if n else float("nan")
    return {"n": n, "coverage_1sigma": cov, "coverage_binomial_stderr": math.sqrt(cov * (1 - cov) / max(n, 1)),
            "rms_z": float(np.sqrt(np.mean(z ** 2))) if n else float("nan"),
            "rms_error": float(np.sqrt(np.mean(err[ok] ** 2))) if n else float("nan"),
            "mean_stderr": float(np.mean(s[ok])) if n else float("nan"),
            "bias": float(np.mean(err[ok])) if n else float("nan")}


def bench(n_runs=240, seed=15):
    """Simulate `n_runs` free_growth runs over :data:`CASES`; coverage of sigma +- stderr.

    Returns
    -------
    dict
        Per case and overall: coverage of the 1-sigma interval, RMS of z = error / stderr, RMS
        error, mean stderr, bias, for the new and the old estimator; time per run [s].
    """
    configs = [_config(*c) for c in CASES]
    rows = {i: [] for i in range(len(CASES))}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n_runs):
            c = i % len(CASES)
            r = trial(configs[c], seed * 100003 + i, tmp)
            rows[c].append(r)
    elapsed = time.perf_counter() - t0
    cases = []
    for c, (v, j, sat, amp) in enumerate(CASES):
        rr = rows[c]
        cases.append({"velocity": v, "mode": j, "saturation_amplitude": sat, "initial_amplitude": amp,
                      "truth_sigma": rr[0]["truth"] if rr else None,
                      "new": _score(rr), "old": _score(rr, "old_sigma", "old_stderr"),
                      "window_last_bed_median": float(np.median([r["window"][1] for r in rr if r["window"]]))
                      if rr else None})
    everything = [r for rr in rows.values() for r in rr]
    lin = [r for c, rr in rows.items() for r in rr if CASES[c][2] == 0]
    sat = [r for c, rr in rows.items() for r in rr if CASES[c][2] > 0]
    return {"n_runs": n_runs, "seed": seed, "seconds_per_run": elapsed / max(n_runs, 1),
            "plow_mass": PLOW_MASS, "n_laps": N_LAPS, "cases": cases,
            "all": {"new": _score(everything), "old": _score(everything, "old_sigma", "old_stderr")},
            "linear": {"new": _score(lin), "old": _score(lin, "old_sigma", "old_stderr")},
            "saturating": {"new": _score(sat), "old": _score(sat, "old_sigma", "old_stderr")}}


def markdown(r):
    """The bench's result as a Markdown table."""
    lines = [(f"# Free-growth sigma: coverage over {r['n_runs']} simulated runs (m = {r['plow_mass']} kg, "
             f"{r['n_laps']} laps, seed {r['seed']})"), "",
             ("Truth: the exact per-lap growth of the simulator's discrete delay system. New: "
             "washfit.growth (two-lap windows in the mode's own basis, AR(1) + telemeter noise, "
             "linear window). Old: one-lap DFT, ln|A| line, noise from the neighbouring modes."), "",
             ("| v [m/s] | j | A_s [m] | sigma | new: coverage · RMS z · RMS error · mean stderr | "
             "old: coverage · RMS z · RMS error · mean stderr | window ends (median bed) |"),
             "|---:|---:|---:|---:|---|---|---:|"]

    def cell(s):
        return (f"{s['coverage_1sigma']:.2f} · {s['rms_z']:.2f} · {s['rms_error']:.1e} · "
                f"{s['mean_stderr']:.1e}")

    for c in r["cases"]:
        lines.append(f"| {c['velocity']} | {c['mode']} | {c['saturation_amplitude']:g} | "
                     f"{c['truth_sigma']:+.4f} | {cell(c['new'])} | {cell(c['old'])} | "
                     f"{c['window_last_bed_median']:.1f} |")
    for name in ("linear", "saturating", "all"):
        s = r[name]
        lines.append(f"| {name} | | | | {cell(s['new'])} (n = {s['new']['n']}) | {cell(s['old'])} | |")
    lines += ["", (f"Coverage's binomial standard error over all runs: "
              f"{r['all']['new']['coverage_binomial_stderr']:.3f}. Time per run (simulate, write, read, "
              f"both analyses): {r['seconds_per_run']:.2f} s.")]
    return "\n".join(lines) + "\n"


def run(args):
    from washfit.atomic import write_json, write_text

    r = bench(args.runs, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "bench_growth.json", r)
    write_text(out / "bench_growth.md", markdown(r))
    print(markdown(r))
    return 0


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(bench(16), indent=1))
