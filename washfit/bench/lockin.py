"""``washfit bench lockin``: each lock-in tier's throughput and its efficiency against the CRB.

Throughput is samples per second per channel on one record (best of ``--repeat``), beside the
machine's memory-bound reference (``x.sum()`` over the same array) and the naive
``x @ exp(-1j ω t)``. Efficiency is the Monte-Carlo rms error of A per component over the
Cramér–Rao bound (1 is the limit), with the coverage of the reported 1σ intervals, on

- white noise (no nuisance: both tiers should reach the bound), and
- a record with quadratic drift, a lap-periodic disturbance (three lap harmonics) and AR(1)
  coloured noise, against the coloured-noise bound (white-equivalent density at ω); the fast tier
  (plain DFT) is biased there, the accurate one is not.
"""

from __future__ import annotations

import json
import math
import platform
import time

import numpy as np

__all__ = ["bench", "register", "run"]


def register(subparsers):
    p = subparsers.add_parser("lockin", help="lock-in tiers: throughput and efficiency vs the CRB")
    p.add_argument(
        "--samples",
        type=float,
        default=2**25,
        help="samples of the throughput record (default 2^25)",
    )
    p.add_argument("--repeat", type=int, default=5, help="repetitions; the best is reported")
    p.add_argument("--trials", type=int, default=400, help="Monte-Carlo trials per case")
    p.add_argument("--quick", action="store_true", help="small sizes, for a look (seconds)")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON (atomic)")
    p.set_defaults(func=run)


def _best(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _ar1(rng, n, a, sigma_e, shape=()):
    from scipy.signal import lfilter

    e = rng.standard_normal(shape + (n,)) * sigma_e
    e[..., 0] /= math.sqrt(1 - a * a)
    return lfilter([1.0], [1.0, -a], e, axis=-1)


def _throughput(n, repeat):
    from washfit.demod import lockin as L

    rng = np.random.default_rng(0)
    dt, omega = 1e-3, 2 * np.pi * 3.3
    x = rng.standard_normal(n)
    out = {"samples": n}
    ref = _best(lambda: x.sum(), repeat)
    out["memory_reference_sum"] = n / ref
    out["fast_float64"] = n / _best(lambda: L.demodulate_fast(x, omega, dt), repeat)
    # What transfer.analyze_run uses: noise density from the DFT bins next to omega, skipping the
    # lap harmonics (one extra pass over the record).
    out["fast_line_aware"] = n / _best(
        lambda: L.demodulate_fast(x, omega, dt, lap_omega=0.377), repeat
    )
    x32 = x.astype(np.float32)
    out["fast_float32"] = n / _best(lambda: L.demodulate_fast(x32, omega, dt), repeat)
    xc = rng.standard_normal((8, n // 8))
    out["fast_8_channels_per_channel"] = n / _best(lambda: L.demodulate_fast(xc, omega, dt), repeat)

    def streamed():
        d = L.FastDemodulator(omega, dt, n)
        for a in range(0, n, 1 << 20):
            d.update(x[a : a + (1 << 20)])
        d.result()

    out["fast_streamed_1M_chunks"] = n / _best(streamed, repeat)
    m = min(n, 1 << 21)
    t = np.arange(m) * dt
    out["naive_x_at_exp"] = m / _best(lambda: x[:m] @ np.exp(-1j * omega * t), max(1, repeat // 2))
    ma = min(n, 1 << 19)
    lap = np.remainder(0.377 * t[:ma], 2 * np.pi)
    out["accurate"] = ma / _best(
        lambda: L.demodulate_accurate(x[:ma], omega, dt, lap_phase=lap, lap_omega=0.377),
        max(1, repeat // 2),
    )
    out["accurate_samples"] = ma
    return out


def _efficiency(trials):
    from washfit.demod import lockin as L

    rng = np.random.default_rng(1)
    res = {}
    # White noise: all trials as channels of one fast call; accurate trial by trial.
    dt, n, sigma = 1e-2, 4000, 0.2
    omega, A = 2 * np.pi * 1.37, 0.3 - 0.1j
    t = np.arange(n) * dt
    x = np.real(A * np.exp(1j * omega * t)) + sigma * rng.standard_normal((trials, n))
    fast = L.demodulate_fast(x, omega, dt)
    acc = [L.demodulate_accurate(row, omega, dt) for row in x]
    crb = L.crb_stderr(sigma, fast.n_samples)
    res["white"] = {
        "fast": _stats(fast.amplitude - A, fast.stderr, crb),
        "accurate": _stats(
            np.array([r.amplitude for r in acc]) - A, np.array([r.stderr for r in acc]), crb
        ),
    }
    # Drift + lap disturbance + AR(1) noise.
    fs, duration, v, length = 100.0, 40.0, 0.3, 5.0
    dt, n = 1 / fs, int(duration * fs)
    w_lap = 2 * np.pi * v / length
    omega = 15.5 * w_lap
    t = np.arange(n) * dt
    lap = np.remainder(w_lap * t + 0.3, 2 * np.pi)
    A, a, se = 0.2 * np.exp(0.7j), 0.6, 0.05
    ef, sf, ea, sa = [], [], [], []
    for _ in range(trials):
        x = (
            np.real(A * np.exp(1j * omega * t))
            + 0.3 * np.cos(lap)
            + 0.2 * np.sin(2 * lap + 1)
            + 0.15 * np.cos(3 * lap)
            + 0.5 * (t / duration) ** 2
            + _ar1(rng, n, a, se)
        )
        rf = L.demodulate_fast(x, omega, dt)
        ra = L.demodulate_accurate(x, omega, dt, lap_phase=lap, lap_omega=w_lap)
        ef.append(rf.amplitude - A)
        sf.append(rf.stderr)
        ea.append(ra.amplitude - A)
        sa.append(ra.stderr)
    white_equiv = se**2 / abs(1 - a * np.exp(-1j * omega * dt)) ** 2
    crb = L.crb_stderr(math.sqrt(white_equiv), ra.n_samples)
    res["drift_lap_coloured"] = {
        "fast": _stats(np.array(ef), np.array(sf), crb),
        "accurate": _stats(np.array(ea), np.array(sa), crb),
    }
    return res


def _stats(err, stderr, crb):
    err = np.ravel(err)
    stderr = np.ravel(stderr)
    rms = float(np.sqrt(np.mean(np.abs(err) ** 2) / 2))
    cover = float(np.mean(np.r_[np.abs(err.real) < stderr, np.abs(err.imag) < stderr]))
    return {
        "rms_over_crb": rms / crb,
        "bias_over_crb": float(abs(np.mean(err)) / crb),
        "stderr_over_crb": float(np.mean(stderr) / crb),
        "coverage_1sigma": cover,
        "trials": int(err.size),
    }


def bench(samples=2**25, repeat=5, trials=400):
    """Measure throughput and efficiency of the lock-in tiers.

    Parameters
    ----------
    samples : int
        Samples of the throughput record. [1]
    repeat : int
        Repetitions of each timing; the best is kept. [1]
    trials : int
        Monte-Carlo trials per efficiency case. [1]

    Returns
    -------
    dict
        ``throughput`` (samples/s per channel per route), ``efficiency`` (per case and tier:
        rms/CRB, bias/CRB, stderr/CRB, coverage), ``machine``.
    """
    import os

    return {
        "throughput": _throughput(int(samples), repeat),
        "efficiency": _efficiency(int(trials)),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
            "load_average": list(os.getloadavg()),
        },
    }


def run(args):
    samples, repeat, trials = args.samples, args.repeat, args.trials
    if args.quick:
        samples, repeat, trials = min(samples, 2**22), min(repeat, 2), min(trials, 100)
    r = bench(samples, repeat, trials)
    tp = r["throughput"]
    print(
        f"lock-in throughput, {tp['samples']:.3g} samples, samples/s per channel "
        f"(machine load {r['machine']['load_average'][0]:.2f} on {r['machine']['cpus']} cpus):"
    )
    for key, label in (
        ("memory_reference_sum", "memory reference (x.sum())"),
        ("fast_float64", "fast, float64"),
        ("fast_line_aware", "fast, float64, lap-aware noise (as in runs)"),
        ("fast_float32", "fast, float32"),
        ("fast_8_channels_per_channel", "fast, 8 channels (per channel)"),
        ("fast_streamed_1M_chunks", "fast, streamed in 1M chunks"),
        ("naive_x_at_exp", "naive x @ exp(-1j w t)"),
        ("accurate", f"accurate ({tp['accurate_samples']} samples, BIC search)"),
    ):
        print(f"  {label:<42s} {tp[key]:10.3g}")
    print(
        f"  fast / naive: {tp['fast_float64'] / tp['naive_x_at_exp']:.0f}x; "
        f"fast / memory reference: {tp['fast_float64'] / tp['memory_reference_sum']:.2f}"
    )
    print("efficiency (rms error per component / Cramer-Rao bound; coverage of 1-sigma):")
    for case, tiers in r["efficiency"].items():
        for tier, s in tiers.items():
            print(
                f"  {case:<20s} {tier:<9s} rms/CRB {s['rms_over_crb']:6.3f}  bias/CRB "
                f"{s['bias_over_crb']:6.3f}  stderr/CRB {s['stderr_over_crb']:6.3f}  "
                f"coverage {s['coverage_1sigma']:.3f}  ({s['trials']} trials)"
            )
    if args.json:
        from washfit.core.atomic import write_json

        write_json(args.json, r)
    return 0


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(bench(2**22, 2, 50), indent=1))
