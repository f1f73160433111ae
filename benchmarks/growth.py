"""``washfit bench growth``: coverage of the free-growth sigma and its error, over simulated runs.

Each trial simulates one free_growth run (the rig's TDMS file, read back through washfit.io),
measures sigma of the shaped mode with :func:`washfit.free.growth.record_growth` (the linear window
found from the data) and compares it with the exact per-lap growth of the simulator's discrete
delay system (:func:`washfit.simulate.freeplow.discrete_growth`). Cases: linear (the paper's
model) and saturating (``saturation_amplitude``), below and above v_c, at m = 0.25 kg. Earlier
estimators scored on the same design (:data:`PREVIOUS`): the one-lap DFT with a ln|A| line and
the noise from the neighbouring modes (RMS z 0.17-0.43, coverage 1.00 on the linear cases:
errors 2-6x too large), then the GLS AR(1) with a parametric noise model and a trend test at
|z| <= 2.5 (coverage 0.78 linear, 0.58 saturating).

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
#: The previous estimator's 1-sigma coverage on this design (240 runs, seed 15; commit 65fc314,
#: reports/bench_growth.json there): GLS AR(1) with a parametric noise model, |z| <= 2.5. [1]
PREVIOUS = {
    "estimator": "GLS AR(1), parametric force/telemeter noise model, trend test |z| <= 2.5",
    "commit": "65fc314",
    "coverage_1sigma": {"linear": 0.78, "saturating": 0.58, "all": 0.70},
}


def register(subparsers):
    p = subparsers.add_parser(
        "growth", help="coverage of the free-growth sigma (>= 200 simulated runs)"
    )
    p.add_argument("--runs", type=int, default=240, help="simulated runs in all (default 240)")
    p.add_argument("--seed", type=int, default=15, help="seed (default 15)")
    p.add_argument("--out", default="reports", help="folder of the results (default reports/)")
    p.set_defaults(func=run)
    register_ladder(subparsers)


def _config(v, j, sat, amp):
    import tomllib

    from washfit.simulate.config import load_config

    base = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign.toml"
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

    Returns
    -------
    dict
        Per case and overall: coverage of the 1-sigma interval, RMS of z = error / stderr, RMS
        error, mean stderr, bias; the previous estimator's coverage; time per run [s].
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
        cases.append(
            {
                "velocity": v,
                "mode": j,
                "saturation_amplitude": sat,
                "initial_amplitude": amp,
                "truth_sigma": rr[0]["truth"] if rr else None,
                "new": _score(rr),
                "saturating_windows": sum(bool(r["saturates"]) for r in rr),
                "window_last_bed_median": float(
                    np.median([r["window"][1] for r in rr if r["window"]])
                )
                if rr
                else None,
            }
        )
    everything = [r for rr in rows.values() for r in rr]
    lin = [r for c, rr in rows.items() for r in rr if CASES[c][2] == 0]
    sat = [r for c, rr in rows.items() for r in rr if CASES[c][2] > 0]
    from washfit.free.growth import WINDOW_Z

    return {
        "n_runs": n_runs,
        "seed": seed,
        "seconds_per_run": elapsed / max(n_runs, 1),
        "window_z": WINDOW_Z,
        "plow_mass": PLOW_MASS,
        "n_laps": N_LAPS,
        "cases": cases,
        "all": {"new": _score(everything)},
        "linear": {"new": _score(lin)},
        "saturating": {"new": _score(sat)},
        "previous": PREVIOUS,
    }


def _num(x, fmt):
    return "–" if x is None else format(x, fmt)


def markdown(r):
    """The bench's result as a Markdown table."""
    lines = [
        (
            f"# Free-growth sigma: coverage over {r['n_runs']} simulated runs (m = {r['plow_mass']} kg, "
            f"{r['n_laps']} laps, seed {r['seed']})"
        ),
        "",
        (
            "Truth: the exact per-lap growth of the simulator's discrete delay system. Estimator: "
            "washfit.free.growth (two-lap windows in the mode's own basis, least-squares AR(1) ratio with "
            "a Newey-West error, linear window by the trend test |z| <= "
            f"{r.get('window_z', 1.25):g}, sigma at the window's start when it saturates)."
        ),
        "",
        (
            "| v [m/s] | j | A_s [m] | sigma | coverage · RMS z · RMS error · mean stderr | "
            "window ends (median bed) | windows cut |"
        ),
        "|---:|---:|---:|---:|---|---:|---:|",
    ]

    def cell(s):
        keys = ("coverage_1sigma", "rms_z", "rms_error", "mean_stderr")
        if s is None or any(s.get(k) is None for k in keys):
            return "–"  # no run of this case gave a value (a bench of very few runs)
        return (
            f"{s['coverage_1sigma']:.2f} · {s['rms_z']:.2f} · {s['rms_error']:.1e} · "
            f"{s['mean_stderr']:.1e}"
        )

    for c in r["cases"]:
        lines.append(
            f"| {c['velocity']} | {c['mode']} | {c['saturation_amplitude']:g} | "
            f"{_num(c['truth_sigma'], '+.4f')} | {cell(c['new'])} | "
            f"{_num(c['window_last_bed_median'], '.1f')} | {c.get('saturating_windows', '–')} |"
        )
    for name in ("linear", "saturating", "all"):
        s = r[name]
        lines.append(f"| {name} | | | | {cell(s['new'])} (n = {s['new']['n']}) | | |")
    lines += [
        "",
        (
            f"Coverage's binomial standard error over all runs: "
            f"{r['all']['new']['coverage_binomial_stderr']:.3f}. Time per run (simulate, write, read, "
            f"analyse): {r['seconds_per_run']:.2f} s."
        ),
    ]
    prev = r.get("previous")
    if prev:
        cv = prev["coverage_1sigma"]
        lines += [
            "",
            (
                f"Previous estimator ({prev['estimator']}; commit {prev['commit']}), same design: "
                f"coverage {cv['linear']:.2f} linear, {cv['saturating']:.2f} saturating, "
                f"{cv['all']:.2f} all."
            ),
        ]
    return "\n".join(lines) + "\n"


def _write(out, stem, r, text):
    # One bench's results: stem.json (the numbers) and stem.md (the table), printed too.
    from washfit.core.atomic import write_json, write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{stem}.json", r)
    write_text(out / f"{stem}.md", text)
    print(text)
    return 0


def run(args):
    r = bench(args.runs, args.seed)
    return _write(args.out, "bench_growth", r, markdown(r))


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(bench(16), indent=1))


# ---------------------------------------------------------------------------------------------
# washfit bench ladder: coverage of the measured v_c's interval over simulated ladders

#: Ladder design: plow masses [kg], rungs per ladder, rung spacing [m s-1].
LADDER_MASSES = (0.15, 0.25, 0.5)
LADDER_RUNGS = 5
LADDER_STEP = 0.1


def register_ladder(subparsers):
    p = subparsers.add_parser(
        "ladder", help="coverage of the measured v_c interval over simulated ladders"
    )
    p.add_argument("--ladders", type=int, default=60, help="simulated ladders (default 60)")
    p.add_argument("--seed", type=int, default=16, help="seed (default 16)")
    p.add_argument("--out", default="reports", help="folder of the results (default reports/)")
    p.set_defaults(func=run_ladder)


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

    Each ladder: one plow mass of :data:`LADDER_MASSES`, the track mode fastest at its v_c,
    :data:`LADDER_RUNGS` velocities :data:`LADDER_STEP` apart with a random offset around the
    mode's true v_c, one 25-lap run per rung.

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
    base = _config(1.0, 24, 0.0, 1e-3)
    truth = {}
    for m in LADDER_MASSES:
        # the first velocity of a 0.01 m/s grid where a track mode of 10-125 m-1 grows, and that mode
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
                cfg = _config(float(v), j, 0.0, 1e-3)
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


def markdown_ladder(r):
    """The ladder bench's result as Markdown."""
    lines = [
        (
            f"# Measured v_c: interval coverage over {r['n_ladders']} simulated ladders "
            f"({r['rungs']} rungs {r['step']} m/s apart, one 25-lap free_growth run each, seed {r['seed']})"
        ),
        "",
        (
            "Truth: the zero of the exact discrete growth of the ladder's mode. Interval: "
            "washfit.free.ladder (quadratic interpolation, errors propagated + interpolation spread)."
        ),
        "",
        "| m [kg] | mode j | true v_c [m/s] | coverage (1 sigma) | RMS error [m/s] | mean half-width [m/s] | bias [m/s] |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m, s in r["per_mass"].items():
        t = r["truth"][m]
        lines.append(
            f"| {m} | {t['mode']} | {t['v_c']:.4f} | {s['coverage_1sigma']:.2f} | {s['rms_error']:.1e} | "
            f"{s['mean_half_width']:.1e} | {s['bias']:+.1e} |"
        )
    s = r["all"]
    lines.append(
        f"| all | | | {s['coverage_1sigma']:.2f} ± {s['coverage_binomial_stderr']:.2f} | "
        f"{s['rms_error']:.1e} | {s['mean_half_width']:.1e} | {s['bias']:+.1e} |"
    )
    lines += [
        "",
        f"Measured ladders: {s['n_measured']} of {s['n']}. Time per run: {r['seconds_per_run']:.2f} s.",
    ]
    return "\n".join(lines) + "\n"


def run_ladder(args):
    r = bench_ladder(args.ladders, args.seed)
    return _write(args.out, "bench_ladder", r, markdown_ladder(r))
