"""Coverage of the free-growth sigma and of its error bar, over simulated free_growth runs.

Run from the repository's root: ``python -m benchmarks.growth`` (``--quick``: one run per case).
Writes ``reports/free_growth_coverage.{md,json}``.

Each trial simulates one free_growth run (the rig's TDMS file, read back through washfit.io),
measures sigma of the shaped mode with :func:`washfit.free.growth.record_growth` (the linear window
found from the data) and compares it with the exact per-lap growth of the simulator's discrete
delay system (:func:`washfit.simulate.freeplow.discrete_growth`). Cases (:data:`CASES`): linear
(the paper's model) and saturating (``saturation_amplitude``), below and above v_c, at
m = 0.25 kg. Scored per case and over the linear, saturating and all runs: coverage of the 1-sigma
interval, RMS of z = error / stderr, RMS error, mean stderr and bias.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import _page

__all__ = ["CASES", "bench", "free_growth_config", "main", "markdown", "trial"]

#: The page this study writes (reports/NAME.md and .json).
NAME = "free_growth_coverage"
TITLE = "Free-growth sigma: coverage of its 1-sigma interval over simulated runs"
MODULE = "benchmarks.growth"

#: The trial cases: (velocity [m s-1], track mode j, saturation amplitude [m], initial ripple [m]).
CASES = (
    (0.8, 20, 0.0, 1e-3),
    (0.8, 28, 0.0, 1e-3),
    (1.2, 16, 0.0, 1e-3),
    (1.2, 24, 0.0, 1e-3),
    (1.2, 32, 0.0, 1e-3),
    (1.2, 24, 0.01, 5e-4),
    (1.2, 32, 0.01, 5e-4),
    (1.2, 16, 0.01, 5e-4),
)
PLOW_MASS = 0.25
N_LAPS = 25


def free_growth_config(v, j, sat, amp):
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

    Returns
    -------
    washfit.simulate.config.CampaignConfig
    """
    import tomllib

    from washfit.simulate.config import load_config

    base = _page.ROOT / "synthetic_data" / "example_campaign.toml"
    with open(base, "rb") as fh:
        cfg = tomllib.load(fh)
    cfg["group"] = [
        dict(
            scene="free_growth",
            velocity=v,
            plow_mass=PLOW_MASS,
            modes=[j],
            n_laps=N_LAPS,
            saturation_amplitude=sat,
            amplitude=amp,
        )
    ]
    return load_config(cfg)


def trial(cfg, seed, workdir):
    """One simulated run: measured and true sigma. [1]"""
    from washfit.free import growth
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
    truth, _ = discrete_growth(
        spec.plow_mass,
        spec.velocity,
        spec.wavenumber,
        L,
        L / spec.velocity / n,
        cfg.constants,
        spec.method,
    )
    sig = {"bed_ahead": (ds["bed_ahead"].values, -1), "bed_behind": (ds["bed_behind"].values, 0)}
    res = growth.record_growth(ds["x"].values, ds["lap"].values, sig, L, [j])
    f = res["fits"][0]
    path.unlink()
    return {
        "sigma": f["sigma"],
        "sigma_stderr": f["sigma_stderr"],
        "truth": truth,
        "window": f["window"],
        "window_z": f["window_z"],
        "saturates": f["saturates"],
        "growth": f["growth"],
    }


def _score(rows, key="sigma", se="sigma_stderr"):
    err = np.array([r[key] - r["truth"] for r in rows])
    s = np.array([r[se] for r in rows])
    ok = np.isfinite(err) & np.isfinite(s) & (s > 0)
    z = err[ok] / s[ok]
    n = int(ok.sum())
    cov = float(np.mean(np.abs(z) <= 1)) if n else float("nan")
    return {
        "n": n,
        "coverage_1sigma": cov,
        "coverage_binomial_stderr": math.sqrt(cov * (1 - cov) / max(n, 1)),
        "rms_z": float(np.sqrt(np.mean(z**2))) if n else float("nan"),
        "rms_error": float(np.sqrt(np.mean(err[ok] ** 2))) if n else float("nan"),
        "mean_stderr": float(np.mean(s[ok])) if n else float("nan"),
        "bias": float(np.mean(err[ok])) if n else float("nan"),
    }


def bench(n_runs=240, seed=15):
    """Simulate `n_runs` free_growth runs over :data:`CASES`; coverage of sigma +- stderr.

    Parameters
    ----------
    n_runs : int
        Runs in all, cycled over the cases. [1]
    seed : int
        Seed; run i uses ``seed * 100003 + i``. [1]

    Returns
    -------
    dict
        Per case (``cases``) and over the ``linear``, ``saturating`` and ``all`` runs, in
        ``score``: coverage of the 1-sigma interval, RMS of z = error / stderr, RMS error, mean
        stderr, bias; the settings; time per run [s].
    """
    from washfit.free.growth import WINDOW_Z

    configs = [free_growth_config(*c) for c in CASES]
    rows = {i: [] for i in range(len(CASES))}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n_runs):
            c = i % len(CASES)
            rows[c].append(trial(configs[c], seed * 100003 + i, tmp))
    elapsed = time.perf_counter() - t0
    cases = []
    for c, (v, j, sat, amp) in enumerate(CASES):
        rr = rows[c]
        ends = [r["window"][1] for r in rr if r["window"]]
        cases.append(
            {
                "velocity": v,
                "mode": j,
                "saturation_amplitude": sat,
                "initial_amplitude": amp,
                "truth_sigma": rr[0]["truth"] if rr else None,
                "score": _score(rr),
                "saturating_windows": sum(bool(r["saturates"]) for r in rr),
                "window_last_bed_median": float(np.median(ends)) if ends else None,
            }
        )
    everything = [r for rr in rows.values() for r in rr]
    lin = [r for c, rr in rows.items() for r in rr if CASES[c][2] == 0]
    sat = [r for c, rr in rows.items() for r in rr if CASES[c][2] > 0]
    return {
        "n_runs": n_runs,
        "seed": seed,
        "seconds_per_run": elapsed / max(n_runs, 1),
        "window_z": WINDOW_Z,
        "plow_mass": PLOW_MASS,
        "n_laps": N_LAPS,
        "cases": cases,
        "all": {"score": _score(everything)},
        "linear": {"score": _score(lin)},
        "saturating": {"score": _score(sat)},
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


def markdown(r):
    """The page's body: the settings, a row per case and the linear, saturating and all rows."""
    lines = [
        (
            f"{r['n_runs']} simulated free_growth runs (m = {r['plow_mass']} kg, {r['n_laps']} "
            f"laps, seed {r['seed']}), cycled over the {len(r['cases'])} cases below. Truth: the "
            "exact per-lap growth of the simulator's discrete delay system. Estimator: "
            "washfit.free.growth (two-lap windows in the mode's own basis, least-squares AR(1) "
            "ratio with a Newey-West error, linear window by the trend test |z| <= "
            f"{r['window_z']:g}, sigma at the window's start when it saturates). Coverage is the "
            "fraction of runs whose sigma ± stderr holds the truth (0.683 when calibrated)."
        ),
        "",
        (
            "| v [m/s] | j | A_s [m] | sigma | coverage · RMS z · RMS error · mean stderr | "
            "window ends (median bed) | windows cut |"
        ),
        "|---:|---:|---:|---:|---|---:|---:|",
    ]
    for c in r["cases"]:
        lines.append(
            f"| {c['velocity']} | {c['mode']} | {c['saturation_amplitude']:g} | "
            f"{_page.num(c['truth_sigma'], '+.4f')} | {_cell(c['score'])} | "
            f"{_page.num(c['window_last_bed_median'], '.1f')} | {c['saturating_windows']} |"
        )
    for name in ("linear", "saturating", "all"):
        s = r[name]["score"]
        lines.append(f"| {name} | | | | {_cell(s)} (n = {s['n']}) | | |")
    lines += [
        "",
        (
            "Coverage's binomial standard error over all runs: "
            f"{_page.num(r['all']['score']['coverage_binomial_stderr'], '.3f')}. Time per run "
            f"(simulate, write, read, analyse): {r['seconds_per_run']:.2f} s."
        ),
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """``python -m benchmarks.growth``: run the study (or redraw its page); print the page."""
    p = _page.parser(__doc__, "python -m " + MODULE)
    _page.add_output_arguments(p, "one run per case (8 runs)")
    p.add_argument("--runs", type=int, default=None, help="simulated runs in all (default 240)")
    p.add_argument("--seed", type=int, default=15, help="seed (default 15)")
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
        results = bench(args.runs or (len(CASES) if args.quick else 240), args.seed)
        record = {"page": NAME, "provenance": _page.finish(prov), "results": results}
    paths = _page.write_page(
        _page.out_folder(args), NAME, TITLE, MODULE, markdown(record["results"]), record
    )
    print(paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, paths.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
