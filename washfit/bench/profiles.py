"""``washfit bench profiles``: 100 lab scans of 17 000 points, from files to series (target ≤ 2 s).

The scans are written first (50 series of two scans, laps 5 and 80, tab-separated, m and mm),
untimed. Timed, best of ``--repeat``: (1) reading and analysing every scan and series
(:func:`washfit.campaign.profiles.analyze_scans`), (2) the whole command without the report
(adds finding the files, hashing them and writing the outputs), (3) the modes and figures alone
on arrays already in memory. Times depend on the machine and its load: printed, never asserted.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

__all__ = ["bench", "register", "run"]


def register(subparsers):
    """Add ``washfit bench profiles``."""
    p = subparsers.add_parser(
        "profiles",
        help="speed of washfit profiles (100 scans of 17 k points)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--scans", type=int, default=100, help="number of scans (default 100)")
    p.add_argument("--points", type=int, default=17000, help="points per scan (default 17000)")
    p.add_argument("--repeat", type=int, default=3, help="repetitions, best kept (default 3)")
    p.set_defaults(func=run)


def _best(fn, repeat):
    best, out = float("inf"), None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench(n_scans=100, n_points=17000, repeat=3, folder=None):
    """Time washfit profiles on `n_scans` simulated scans of `n_points` points.

    Returns
    -------
    dict
        ``analyse_seconds`` (read + scans + series), ``command_seconds`` (without the report),
        ``modes_seconds`` (arrays in memory), ``scans``, ``points``, ``bytes`` (of the files), and
        ``sigma_mode_error`` (mean |σ − truth| / stderr over the series). [s], [1], [B]

    Raises
    ------
    OSError
        When the temporary folder cannot be written.
    """
    import numpy as np

    from washfit.campaign.profiles import analyze_scans, run_profiles
    from washfit.profiles import naming, spectrum
    from washfit.profiles.analysis import Settings
    from washfit.simulate.scans import ScanSeriesSpec, scan_heights, write_scan_campaign

    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        tmp = Path(tmp)
        specs = [
            ScanSeriesSpec(
                series=f"s{i:03d}",
                laps=(5, 80),
                mode=8 + i % 20,
                sigma=0.01 + 0.0005 * i,
                n_points=n_points,
                amplitude0=2e-5,
            )
            for i in range(max(1, n_scans // 2))
        ]
        truth = write_scan_campaign(tmp / "in", specs, seed=7)
        size = sum(f.stat().st_size for f in (tmp / "in").rglob("*.txt"))
        st = Settings()
        t_an, (results, rows, _) = _best(
            lambda: analyze_scans(naming.discover([tmp / "in"]), st), repeat
        )
        t_cmd, _ = _best(lambda: run_profiles([tmp / "in"], tmp / "out", st, report=False), repeat)
        rng = np.random.default_rng(1)
        arrays = [scan_heights(specs[0], 5, rng) for _ in range(n_scans)]
        L = specs[0].track_length
        t_modes, _ = _best(
            lambda: [
                spectrum.mode_figures(*spectrum.scan_modes(x, h, L)[:2], st.band) for x, h in arrays
            ],
            repeat,
        )
    z = [abs(r["sigma_mode"] - t["sigma"]) / r["sigma_mode_stderr"] for r, t in zip(rows, truth)]
    return {
        "scans": len(results),
        "points": n_points,
        "bytes": size,
        "analyse_seconds": t_an,
        "command_seconds": t_cmd,
        "modes_seconds": t_modes,
        "sigma_mode_error": float(np.mean(z)),
    }


def run(args):
    """Print the bench's figures; return 0."""
    r = bench(args.scans, args.points, args.repeat)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{r['scans']} scans of {r['points']} points ({r['bytes'] / 1e6:.1f} MB of text), "
        f"load {load:.2f}:"
    )
    print(f"  read + analyse scans and series: {r['analyse_seconds']:.2f} s (target <= 2 s)")
    print(f"  whole command without the report: {r['command_seconds']:.2f} s")
    print(f"  track modes and figures alone (arrays in memory): {r['modes_seconds'] * 1e3:.0f} ms")
    print(f"  sigma_mode against the truth: mean |error| / stderr = {r['sigma_mode_error']:.2f}")
    return 0
