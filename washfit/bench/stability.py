"""``washfit bench stability``: time of v_c(m) for many masses (target: 100 masses < 1 s)."""

from __future__ import annotations

import time

import numpy as np

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)


def register(subparsers):
    p = subparsers.add_parser("stability", help="speed of v_c(m) and k*(m, v)")
    p.add_argument("--masses", type=int, default=100, help="number of masses (default 100)")
    p.add_argument("--repeat", type=int, default=5, help="repetitions; the best is reported")
    p.set_defaults(func=run)


def bench(n_masses=100, repeat=5):
    """Time v_c for `n_masses` masses (0.1-2 kg) with the paper's constants.

    Returns
    -------
    dict
        Best wall times [s] of v_c (with and without the track's modes), of the fastest mode on a
        grid of 10 velocities, and the accuracy of v_c against scipy's brentq [1].
    """
    from scipy.optimize import brentq

    from washfit.model import stability as st

    m = np.geomspace(0.1, 2.0, n_masses)
    out = {"n_masses": n_masses}
    for name, kw in (("v_c", {}), ("v_c_with_track", {"track_length": 5.0})):
        best = np.inf
        for _ in range(repeat):
            t = time.perf_counter()
            r = st.critical_velocity(m, **PAPER, extrapolate=True, **kw)
            best = min(best, time.perf_counter() - t)
        out[f"{name}_seconds"] = best
    # Accuracy: the scalar closed-form F(v) solved by brentq at 1e-15 for a few masses.
    errs = []
    for i in np.linspace(0, n_masses - 1, 5).astype(int):

        def F(v, mm=m[i]):
            a0, a1, a2 = st.instability_polynomial(mm, v, **PAPER)
            return float(st._max_on_interval(a0, a1, a2, 100.0, 125.0**2)[0])

        lo = r["v_c"][i] * 0.95
        vb = brentq(F, lo, r["v_c"][i] * 1.05, xtol=1e-15, rtol=1e-15)
        errs.append(abs(r["v_c"][i] / vb - 1))
    out["v_c_max_rel_diff_vs_brentq"] = float(max(errs))
    t = time.perf_counter()
    st.fastest_mode(m[:, None], np.linspace(0.5, 2.0, 10)[None, :], **PAPER, track_length=5.0)
    out["fastest_mode_seconds_per_case"] = (time.perf_counter() - t) / (n_masses * 10)
    return out


def run(args):
    r = bench(args.masses, args.repeat)
    print(
        f"v_c for {r['n_masses']} masses: {r['v_c_seconds'] * 1e3:.2f} ms "
        f"(with the track's modes: {r['v_c_with_track_seconds'] * 1e3:.2f} ms; target < 1000 ms)"
    )
    print(f"v_c vs scipy brentq: max relative difference {r['v_c_max_rel_diff_vs_brentq']:.1e}")
    print(
        "fastest mode (grid + bounded optimiser): "
        f"{r['fastest_mode_seconds_per_case'] * 1e3:.2f} ms per (m, v)"
    )
    return 0
