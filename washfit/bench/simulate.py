"""``washfit bench simulate``: the simulator's speed, and the free-plow integrator's step trade.

1. A 30-lap free run at 1 kHz and 1 m/s (150 000 steps): the integration alone (one
   ``scipy.signal.lfilter`` call per lap, state carried) and the whole run (integration, sensors,
   channels, TDMS file). Target: under 5 s. Best of ``--repeat``.
2. Step against accuracy: the per-lap growth rate of a shaped ripple, integrated at several step
   rates with the ``foh`` and ``zoh`` discretisations, against the exact growth of the lap-to-lap
   delay system (``sigma_delay``) and against the paper's eq. growth; with the integration time.

Times depend on the machine and its load: printed, never asserted.
"""

from __future__ import annotations

import functools
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["register", "run", "step_trade", "time_free_run"]


def register(subparsers):
    """Add ``washfit bench simulate``."""
    parser = subparsers.add_parser(
        "simulate",
        help="simulator speed (30-lap free run at 1 kHz) and integrator step trade",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("--repeat", type=int, default=3, help="repetitions, best kept (default 3)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    parser.set_defaults(func=run)


def _best(fn, repeat):
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def time_free_run(repeat=3, rate=1000.0, velocity=1.0, n_laps=30, plow_mass=0.25, mode=24):
    """Time a free run of `n_laps` laps at `rate` (integration alone, and the whole run + file).

    Parameters
    ----------
    repeat : int
        Repetitions (best kept). [1]
    rate : float
        DAQ and integration rate. [Hz]
    velocity : float
        Plow velocity. [m s-1]
    n_laps : int
        Laps. [1]
    plow_mass : float
        Plow mass. [kg]
    mode : int
        Track mode of the initial ripple. [1]

    Returns
    -------
    dict
        steps, integrate_s, whole_run_s, write_s.
    """
    from washfit.simulate import load_config, simulate_run, write_simulated_run
    from washfit.simulate.freeplow import integrate_free_plow, samples_per_lap

    L = 5.0
    n = samples_per_lap(L, velocity, rate)
    k = 2 * np.pi * mode / L
    h0 = 1e-3 * np.cos(k * np.arange(n) * L / n)
    t_int, _ = _best(lambda: integrate_free_plow(h0, plow_mass, velocity, L, n_laps), repeat)
    cfg = load_config(
        {
            "campaign": {"name": "bench", "seed": 1},
            "group": [
                {
                    "scene": "free_growth",
                    "velocity": velocity,
                    "plow_mass": plow_mass,
                    "modes": [mode],
                    "n_laps": n_laps,
                    "sample_rate": rate,
                    "internal_rate": rate,
                }
            ],
        }
    )
    t_run, simrun = _best(lambda: simulate_run(cfg.runs[0], cfg), repeat)
    with tempfile.TemporaryDirectory() as tmp:
        t_write, _ = _best(lambda: write_simulated_run(simrun, tmp), repeat)
    return {
        "steps": n * n_laps,
        "rate": rate,
        "velocity": velocity,
        "n_laps": n_laps,
        "integrate_s": t_int,
        "whole_run_s": t_run,
        "write_s": t_write,
    }


def step_trade(
    rates=(100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0),
    methods=("foh", "zoh"),
    cases=((0.25, 1.2, 24), (0.25, 0.8, 24), (1.0, 1.0, 15)),
    n_laps=30,
    repeat=3,
):
    """Per-lap growth error and time of the free-plow integration against its step.

    Parameters
    ----------
    rates : sequence of float
        Step rates. [Hz]
    methods : sequence of str
        ``cont2discrete`` methods.
    cases : sequence of (m [kg], v [m s-1], j [1])
        Plow mass, velocity and track mode.
    n_laps : int
        Laps. [1]
    repeat : int
        Timing repetitions. [1]

    Returns
    -------
    list of dict
        One row per (case, method, rate): omega_dt, sigma_sim, sigma_delay, sigma_paper,
        err_delay, err_paper, seconds.
    """
    from washfit.simulate.freeplow import integrate_free_plow, lap_amplitudes, samples_per_lap
    from washfit.simulate.truth import sigma_delay, sigma_paper

    L = 5.0
    rows = []
    for m, v, j in cases:
        k = 2 * np.pi * j / L
        sd = sigma_delay(k, m, v, L)[0]
        sp = float(sigma_paper(k, m, v))
        for method in methods:
            for rate in rates:
                n = samples_per_lap(L, v, rate)
                h0 = 1e-3 * np.cos(k * np.arange(n) * L / n)
                sec, (_, beds) = _best(
                    functools.partial(integrate_free_plow, h0, m, v, L, n_laps, method=method),
                    repeat,
                )
                s = float(np.mean(np.diff(np.log(np.abs(lap_amplitudes(beds, j))))[3:]))
                rows.append(
                    {
                        "plow_mass": m,
                        "velocity": v,
                        "mode": j,
                        "method": method,
                        "rate": rate,
                        "omega_dt": v * k * L / v / n,
                        "sigma_sim": s,
                        "sigma_delay": sd,
                        "sigma_paper": sp,
                        "err_delay": s - sd,
                        "err_paper": s - sp,
                        "seconds": sec,
                    }
                )
    return rows


def run(args):
    """Run the benchmark and print its tables."""
    speed = time_free_run(args.repeat)
    print(
        f"30-lap free run, {speed['rate']:.0f} Hz, v = {speed['velocity']} m/s "
        f"({speed['steps']} steps):"
    )
    print(f"  integration (lfilter per lap) {speed['integrate_s'] * 1e3:8.1f} ms")
    print(
        f"  whole run (+ sensors, channels) {speed['whole_run_s'] * 1e3:6.1f} ms   (target < 5 s)"
    )
    print(f"  TDMS write                    {speed['write_s'] * 1e3:8.1f} ms")
    rows = step_trade(repeat=args.repeat)
    print("\nstep vs accuracy: mean per-lap sigma (laps 4-30) - exact delay-system sigma")
    print(
        f"{'m':>5} {'v':>4} {'j':>3} {'method':>6} {'rate Hz':>8} {'omega dt':>9} "
        f"{'err vs exact':>13} {'err vs paper':>13} {'ms':>7}"
    )
    for r in rows:
        print(
            f"{r['plow_mass']:5.2f} {r['velocity']:4.1f} {r['mode']:3d} {r['method']:>6} "
            f"{r['rate']:8.0f} {r['omega_dt']:9.4f} {r['err_delay']:13.2e} "
            f"{r['err_paper']:13.2e} {r['seconds'] * 1e3:7.2f}"
        )
    print(
        "\nfoh: error ~ -(omega dt)^2/12 per lap (the linear interpolation of each lap's input);"
        " zoh: about half, opposite sign; eq. growth itself differs from the exact delay system by"
        " |sigma_delay - sigma_paper| (see 'err vs paper' at small steps)."
    )
    if args.json:
        from washfit.core.atomic import write_json

        write_json(args.json, {"free_run": speed, "step_trade": rows})
    return 0
