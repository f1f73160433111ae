"""``washfit bench randeff``: are the error bars honest when the sand differs from run to run?

Simulated campaigns (the tier bench's compact design, :func:`washfit.bench.tiers.bench_config`:
36 runs, granular noise 15 % of |H|), half of them with the sand's run-to-run variation
(``[sand_variation]``: B0 5 %, C0 8 %, ρ 3 % relative, χ 0.02 and μ 0.02 absolute per run, the
issue's figures plus μ) and half without. Each campaign is simulated to files, read, demodulated at
the fast tier (the bench tiers shows the two demodulation tiers within 4 % of each other in RMS
error on these records, at a third of the time), and its runs table fitted four ways:
(two-stage | global fit) × (random-effects | weighted pooling, ``washfit.laws.fit.POOLINGS``).

Scored against the population truth (``truth.json`` constants: the values the runs are drawn
around) for B0, C0, v0, P, χ, μ, ρ: 1σ coverage (fraction of |z| < 1, z = (estimate − truth) /
stderr; 0.683 when calibrated; its binomial standard deviation over n campaigns is
√(0.683 · 0.317 / n), 0.047 at n = 100), RMS z (1 when calibrated), RMS error, and the RMS error
of the random-effects route over the weighted one on the same campaigns. The spreads the
campaign reports (``spread`` in constants.json) are compared with the sand's true standard
deviations.

Outputs (``--out``, default ``reports/``): ``bench_randeff.csv`` (one row per campaign, route
and constant), ``bench_randeff.md`` (the tables), ``bench_randeff.json`` (settings, machine,
tables). ``--quick`` (2 + 2 campaigns) writes ``bench_randeff_quick.*`` and is what the test
suite runs.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = [
    "SAND",
    "bench_randeff",
    "campaign_records",
    "markdown",
    "per_set_windows",
    "pool_tables",
    "register",
    "run",
    "summarize",
]

log = logging.getLogger("washfit.bench.randeff")

#: Seed offset of the campaigns without variation. The sand has its own random stream, so a
#: campaign with and one without it drawn from the same seed share every noise draw (their
#: standardised H errors correlate at 0.999999): the two conditions would be one sample of the
#: noise, not two. The campaigns without variation use seeds seed + OFF_SEED_OFFSET + i.
OFF_SEED_OFFSET = 1_000_000
#: The sand's run-to-run standard deviations of the "with variation" campaigns.
SAND = {"B0_relative": 0.05, "C0_relative": 0.08, "rho_relative": 0.03, "chi": 0.02, "mu": 0.02}
#: Constants scored.
SCORED = ("B0", "C0", "v0", "P", "chi", "mu", "rho")
#: Routes: (fit tier, pooling).
ROUTES = (
    ("accurate", "random_effects"),
    ("accurate", "weighted"),
    ("fast", "random_effects"),
    ("fast", "weighted"),
)
_SPREAD = ("B0", "C0", "P", "chi", "mu")
#: The issue's windows: 1σ coverage 0.683 ± 0.05, RMS z 0.85–1.15.
COVERAGE_WINDOW, RMS_Z_WINDOW = 0.05, (0.85, 1.15)


def true_spreads(constants, sand):
    """The sand's true run-to-run standard deviation of B0, C0, P, χ, μ. [SI]

    P = μ g ρ χ: independent normal draws give P a relative variance of the sum of the three
    (to first order).
    """
    rel_p = math.sqrt(
        (sand["mu"] / constants["mu"]) ** 2
        + sand["rho_relative"] ** 2
        + (sand["chi"] / constants["chi"]) ** 2
    )
    return {
        "B0": sand["B0_relative"] * constants["B0"],
        "C0": sand["C0_relative"] * constants["C0"],
        "P": rel_p * constants["P"],
        "chi": sand["chi"],
        "mu": sand["mu"],
    }


def campaign_records(seed, sand, workdir, noise=0.15):
    """Simulate one campaign (with `sand`, or without when None), fit it every way, score it.

    Parameters
    ----------
    seed : int
        Campaign seed. [1]
    sand : dict or None
        ``[sand_variation]`` of the campaign.
    workdir : path-like
        Scratch folder (the campaign is deleted afterwards).
    noise : float
        Granular relative scatter of H. [1]

    Returns
    -------
    list of dict
        One per (route, constant): seed, sand ("on"/"off"), fit, pooling, name, value, stderr,
        truth, z, spread, spread_truth, error (the route's exception, "" when none), time_fit [s].
    """
    import pandas as pd

    from washfit.bench.tiers import _read_all, bench_config
    from washfit.demod.transfer import analyze_run
    from washfit.laws.fit import fit_campaign
    from washfit.simulate import simulate_campaign

    cfg = bench_config(noise, seed)
    cfg["campaign"]["name"] = "bench_randeff"
    if sand:
        cfg["sand_variation"] = dict(sand)
    folder = Path(tempfile.mkdtemp(prefix=f"re-{seed}-", dir=workdir))
    try:
        truth = simulate_campaign(cfg, folder, seed=seed)
        table = pd.DataFrame([analyze_run(ds, tier="fast") for ds in _read_all(folder)])
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    pop = truth["constants"]
    spread_truth = true_spreads(pop, sand) if sand else dict.fromkeys(_SPREAD, 0.0)
    out = []
    for tier, pooling in ROUTES:
        t0 = time.perf_counter()
        try:
            consts, err = (
                fit_campaign(table, tier=tier, profile=False, pooling=pooling).constants,
                "",
            )
        except Exception as exc:  # noqa: BLE001 - a route that fails is scored as failed
            consts, err = {}, f"{type(exc).__name__}: {exc}"
        dt = time.perf_counter() - t0
        for name in SCORED:
            e = consts.get(name) or {}
            val, se = e.get("value"), e.get("stderr")
            z = (val - pop[name]) / se if (val is not None and se) else math.nan
            sp = (e.get("spread") or {}).get("value")
            out.append(
                {
                    "seed": int(seed),
                    "sand": "on" if sand else "off",
                    "fit": tier,
                    "pooling": pooling,
                    "name": name,
                    "value": math.nan if val is None else float(val),
                    "stderr": math.nan if se is None else float(se),
                    "truth": float(pop[name]),
                    "z": float(z),
                    "spread": math.nan if sp is None else float(sp),
                    "spread_truth": spread_truth.get(name, math.nan),
                    "error": err,
                    "time_fit": dt,
                }
            )
    return out


def summarize(frame):
    """Per (sand, fit, pooling, name): n, coverage, RMS z, bias z, RMS error, mean spread.

    Parameters
    ----------
    frame : pandas.DataFrame
        Records of :func:`campaign_records`.

    Returns
    -------
    pandas.DataFrame
        Also ``rms_ratio``: RMS error of the route over the weighted route of the same fit tier
        on the same campaigns (random-effects rows; 1 on the weighted ones).
    """
    d = frame.copy()
    d["err"] = d["value"] - d["truth"]
    ok = np.isfinite(d["z"])

    def agg(g):
        z = g["z"][np.isfinite(g["z"])]
        e = g["err"][np.isfinite(g["err"])]
        sp = g["spread"][np.isfinite(g["spread"])]
        return {
            "n": int(z.size),
            "coverage": float(np.mean(np.abs(z) < 1)) if z.size else math.nan,
            "rms_z": float(np.sqrt(np.mean(z**2))) if z.size else math.nan,
            "mean_z": float(z.mean()) if z.size else math.nan,
            "rms_error": float(np.sqrt(np.mean(e**2))) if e.size else math.nan,
            "mean_spread": float(sp.mean()) if sp.size else math.nan,
            "median_spread": float(sp.median()) if sp.size else math.nan,
            "spread_truth": float(g["spread_truth"].iloc[0]),
            "truth": float(g["truth"].iloc[0]),
        }

    rows = []
    keys = ["sand", "fit", "pooling", "name"]
    for k, g in d[ok | ~ok].groupby(keys, sort=False):
        rows.append(dict(zip(keys, k), **agg(g)))
    import pandas as pd

    s = pd.DataFrame(rows)
    ref = s[s["pooling"] == "weighted"].set_index(["sand", "fit", "name"])["rms_error"]
    s["rms_ratio"] = [
        r["rms_error"] / ref.get((r["sand"], r["fit"], r["name"]), math.nan)
        for _, r in s.iterrows()
    ]
    return s


def _cell(r):
    return f"{r['coverage']:.2f} · {r['rms_z']:.2f}"


def markdown(summary, settings):
    """The bench's Markdown: coverage · RMS z per route and constant, RMS ratio, spreads."""
    n = settings["n_campaigns"]
    head = f"# washfit bench randeff ({n} campaigns with sand variation, {n} without)"
    if "sources" in settings:  # pooled stored tables (pool_tables)
        origin = (
            f"pooled from {len(settings['sources'])} stored runs of the bench: "
            + "; ".join(settings["sources"])
            + "."
        )
    else:
        origin = (
            f"seeds {settings.get('seed', '?')}+i with variation, "
            f"{settings.get('seed_off', '?')}+i without (independent noise); machine load "
            f"{settings.get('load', 'n/a')}; {settings.get('seconds', 0):.0f} s."
        )
    setup = (
        f"Sand variation per run: {', '.join(f'{k} {v:g}' for k, v in settings.get('sand', SAND).items())}; granular "
        f"noise {settings['noise']:g} of |H|; demodulation: fast tier; {origin}"
    )
    cell = (
        "Cell: 1σ coverage · RMS z (calibrated: 0.68 · 1.00; binomial sd of a coverage over "
        f"{n} campaigns {math.sqrt(0.683 * 0.317 / max(n, 1)):.3f})."
    )
    lines = [head, "", setup, "", cell, ""]
    names = list(SCORED)
    for sand in ("on", "off"):
        lines += [
            f"## sand variation {sand}",
            "",
            "| fit | pooling | " + " | ".join(names) + " |",
            "|---|---|" + "---:|" * len(names),
        ]
        for tier, pooling in ROUTES:
            g = summary[
                (summary["sand"] == sand)
                & (summary["fit"] == tier)
                & (summary["pooling"] == pooling)
            ].set_index("name")
            lines.append(
                f"| {tier} | {pooling} | "
                + " | ".join(_cell(g.loc[n]) if n in g.index else "" for n in names)
                + " |"
            )
        lines.append("")
    lines += [
        "## RMS error of the random-effects route over the weighted one (same campaigns)",
        "",
        "| sand | fit | " + " | ".join(names) + " |",
        "|---|---|" + "---:|" * len(names),
    ]
    for sand in ("off", "on"):
        for tier in ("accurate", "fast"):
            g = summary[
                (summary["sand"] == sand)
                & (summary["fit"] == tier)
                & (summary["pooling"] == "random_effects")
            ].set_index("name")
            lines.append(
                f"| {sand} | {tier} | "
                + " | ".join(f"{g.loc[n, 'rms_ratio']:.3f}" if n in g.index else "" for n in names)
                + " |"
            )
    if settings.get("per_set"):
        w = settings["per_set"]
        lo, hi = w["campaigns_per_set"]
        each = f"{lo}" if lo == hi else f"{lo}–{hi}"
        lines += [
            "",
            f"## The stored runs one by one ({w['route']})",
            "",
            (
                f"Of the {w['cells']} (run, sand, constant) cells ({each} campaigns each), "
                f"{w['coverage_outside']} have a coverage outside 0.683 ± {COVERAGE_WINDOW} (a "
                f"calibrated estimator puts {w['expected_outside']:.1f} there by chance) and "
                f"{w['rms_z_outside']} an RMS z outside {RMS_Z_WINDOW[0]}–{RMS_Z_WINDOW[1]}."
            ),
        ]
    lines += [
        "",
        "## Spread (the sand's run-to-run standard deviation): mean (median) reported vs true",
        "",
        "| fit | sand | " + " | ".join(_SPREAD) + " |",
        "|---|---|" + "---:|" * len(_SPREAD),
    ]
    for tier in ("accurate", "fast"):
        for sand in ("on", "off"):
            g = summary[
                (summary["sand"] == sand)
                & (summary["fit"] == tier)
                & (summary["pooling"] == "random_effects")
            ].set_index("name")
            lines.append(
                f"| {tier} | {sand} | "
                + " | ".join(
                    f"{g.loc[n, 'mean_spread']:.3g} ({g.loc[n, 'median_spread']:.3g}); true "
                    f"{g.loc[n, 'spread_truth']:.3g}"
                    for n in _SPREAD
                )
                + " |"
            )
    return "\n".join(lines) + "\n"


def bench_randeff(
    n_campaigns=100, out_dir="reports", quick=False, seed=5000, noise=0.15, command=None
):
    """Run the bench: `n_campaigns` with sand variation and `n_campaigns` without.

    Parameters
    ----------
    n_campaigns : int
        Campaigns per condition. [1]
    out_dir : path-like
        Output folder. [-]
    quick : bool
        Write ``bench_randeff_quick.*`` (the smoke test's short run).
    seed : int
        First seed: campaign i with variation uses seed + i, without it seed + OFF_SEED_OFFSET
        + i (independent noise in the two conditions; the routes are compared on the same
        campaigns). [1]
    noise : float
        Granular relative scatter. [1]
    command : str, optional
        Command line recorded in the JSON.

    Returns
    -------
    dict
        ``summary`` (pandas.DataFrame), ``paths`` {csv, md, json}.

    Raises
    ------
    OSError
        When the output cannot be written.
    """
    import os

    import pandas as pd

    from washfit.bench.tiers import machine_info
    from washfit.core import atomic

    t0 = time.perf_counter()
    recs = []
    work = tempfile.mkdtemp(prefix="washfit-bench-randeff-")
    try:
        for i in range(n_campaigns):
            recs += campaign_records(seed + i, SAND, work, noise)
            recs += campaign_records(seed + OFF_SEED_OFFSET + i, None, work, noise)
            log.info("campaign %d/%d", i + 1, n_campaigns)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    frame = pd.DataFrame(recs)
    summary = summarize(frame)
    settings = {
        "n_campaigns": n_campaigns,
        "noise": noise,
        "sand": SAND,
        "seed": seed,
        "seed_off": seed + OFF_SEED_OFFSET,
        "seconds": time.perf_counter() - t0,
        "load": " ".join(f"{x:.1f}" for x in os.getloadavg()),
        "command": command,
        "machine": machine_info(),
    }
    out = Path(out_dir)
    stem = "bench_randeff_quick" if quick else "bench_randeff"
    paths = {"csv": out / f"{stem}.csv", "md": out / f"{stem}.md", "json": out / f"{stem}.json"}
    atomic.write_text(paths["csv"], frame.to_csv(index=False))
    atomic.write_text(paths["md"], markdown(summary, settings))
    atomic.write_text(
        paths["json"],
        json.dumps(
            {"settings": settings, "summary": json.loads(summary.to_json(orient="records"))},
            indent=1,
            default=str,
        )
        + "\n",
    )
    return {"summary": summary, "paths": paths}


def pool_tables(csv_paths, out_dir="reports"):
    """Score stored runs of the bench together: one table over all their campaigns.

    One run of 100 campaigns places a coverage within ±0.047 (1 sd); pooling independent seed
    sets narrows it (0.019 over 600).

    Parameters
    ----------
    csv_paths : sequence of path-like
        ``bench_randeff.csv`` files of :func:`bench_randeff` runs on different seeds. [-]
    out_dir : path-like
        Output folder of ``bench_randeff_pooled.{md,json}``. [-]

    Returns
    -------
    dict
        ``summary`` (pandas.DataFrame, :func:`summarize` over every campaign), ``paths`` {md, json}.

    Raises
    ------
    ConfigError
        Fewer than one file, a file without the bench's columns, a campaign (seed and sand) in
        two files (one noise sample counted twice), or unequal numbers of campaigns with and
        without sand.
    OSError
        When a file cannot be read or the output cannot be written.
    """
    import pandas as pd

    from washfit.core import atomic
    from washfit.core.errors import ConfigError

    if not csv_paths:
        raise ConfigError("--pool needs at least one bench_randeff.csv")
    frames, settings = [], []
    for path in csv_paths:
        f = pd.read_csv(path)
        missing = {"seed", "sand", "fit", "pooling", "name", "z"} - set(f.columns)
        if missing:
            raise ConfigError(
                f"{path}: not a bench_randeff.csv (no column {', '.join(sorted(missing))})"
            )
        frames.append(f)
        meta = Path(path).with_suffix(".json")
        settings.append(
            json.loads(meta.read_text(encoding="utf-8"))["settings"] if meta.exists() else {}
        )
    noises = {s.get("noise") for s in settings} - {None}
    sands = {json.dumps(s.get("sand"), sort_keys=True) for s in settings if s.get("sand")}
    if len(noises) > 1 or len(sands) > 1:
        raise ConfigError(
            "the files come from benches with different noise or sand settings: "
            f"noise {sorted(noises)}, sand {sorted(sands)}"
        )
    frame = pd.concat(
        [f.assign(_source=str(p)) for p, f in zip(csv_paths, frames)], ignore_index=True
    )
    owners = frame.groupby(["seed", "sand"])["_source"].nunique()
    if (owners > 1).any():
        seed, sand = owners[owners > 1].index[0]
        raise ConfigError(
            f"campaign seed {seed} (sand {sand}) is in more than one of the files: "
            "pool runs on different seeds only"
        )
    n = frame.groupby("sand")["seed"].nunique()
    if n.nunique() != 1:
        raise ConfigError(f"unequal numbers of campaigns per condition: {n.to_dict()}")
    summary = summarize(frame.drop(columns="_source"))
    sources = [
        f"{p} ({f[f['sand'] == 'on']['seed'].nunique()} + {f[f['sand'] == 'off']['seed'].nunique()})"
        for p, f in zip(csv_paths, frames)
    ]
    settings = {
        "n_campaigns": int(n.iloc[0]),
        "noise": noises.pop() if noises else math.nan,
        "sand": json.loads(sands.pop()) if sands else SAND,
        "sources": sources,
        "per_set": per_set_windows(frames),
    }
    out = Path(out_dir)
    paths = {"md": out / "bench_randeff_pooled.md", "json": out / "bench_randeff_pooled.json"}
    atomic.write_text(paths["md"], markdown(summary, settings))
    atomic.write_text(
        paths["json"],
        json.dumps(
            {"settings": settings, "summary": json.loads(summary.to_json(orient="records"))},
            indent=1,
            default=str,
        )
        + "\n",
    )
    return {"summary": summary, "paths": paths}


def per_set_windows(frames, fit="accurate", pooling="random_effects"):
    """How many (set, sand, constant) cells of one route fall outside the issue's windows.

    A calibrated estimator's coverage over n campaigns is binomial(n, 0.683)/n: the count it
    puts outside 0.683 ± 0.05 by chance alone is given beside the one found.

    Parameters
    ----------
    frames : sequence of pandas.DataFrame
        Each one run of the bench (:func:`campaign_records` rows). [-]
    fit, pooling : str
        The route counted. [-]

    Returns
    -------
    dict
        ``route``, ``cells``, ``coverage_outside``, ``rms_z_outside``, ``expected_outside``
        (the calibrated estimator's mean count), ``campaigns_per_set`` (their range). [1]
    """
    from washfit.stats.distributions import norm_cdf

    p = norm_cdf(1.0) - norm_cdf(-1.0)
    cells = outside = rms_out = 0
    expected, sizes = 0.0, []
    for f in frames:
        s = summarize(f)
        s = s[(s["fit"] == fit) & (s["pooling"] == pooling)]
        for _, r in s.iterrows():
            n = int(r["n"])
            cells += 1
            sizes.append(n)
            outside += int(abs(r["coverage"] - p) > COVERAGE_WINDOW)
            rms_out += int(not RMS_Z_WINDOW[0] <= r["rms_z"] <= RMS_Z_WINDOW[1])
            expected += sum(
                math.comb(n, k) * p**k * (1 - p) ** (n - k)
                for k in range(n + 1)
                if abs(k / n - p) > COVERAGE_WINDOW
            )
    return {
        "route": f"{fit}, {pooling}",
        "cells": cells,
        "coverage_outside": outside,
        "rms_z_outside": rms_out,
        "expected_outside": round(expected, 2),
        "campaigns_per_set": [min(sizes), max(sizes)] if sizes else [],
    }


def register(subparsers):
    """Add ``washfit bench randeff``."""
    p = subparsers.add_parser(
        "randeff",
        help="coverage of the error bars with and without the sand's run-to-run variation",
        description="Simulated campaigns with and without run-to-run sand variation, fitted with "
        "random-effects and weighted pooling: 1-sigma coverage, RMS z and RMS error of "
        "B0, C0, v0, P, chi, mu, rho; spreads against the truth. Writes "
        "bench_randeff.{csv,md,json} to --out.",
    )
    p.add_argument(
        "--campaigns",
        type=int,
        default=None,
        metavar="N",
        help="campaigns per condition (default 100; 2 with --quick)",
    )
    p.add_argument(
        "--quick", action="store_true", help="2 + 2 campaigns; writes bench_randeff_quick.*"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("reports"),
        metavar="DIR",
        help="output folder (default reports/)",
    )
    p.add_argument("--seed", type=int, default=5000, help="first seed (default 5000)")
    p.add_argument(
        "--pool",
        type=Path,
        nargs="+",
        metavar="CSV",
        help="simulate nothing: score stored bench_randeff.csv files of runs on "
        "different seeds together; writes bench_randeff_pooled.{md,json} to --out",
    )
    p.set_defaults(func=run)


def run(args):
    """Run ``washfit bench randeff`` from parsed arguments; print the Markdown; return 0."""
    if args.pool:
        res = pool_tables(args.pool, args.out)
        print(res["paths"]["md"].read_text(encoding="utf-8"))
        print("written: " + ", ".join(str(p) for p in res["paths"].values()))
        return 0
    n = args.campaigns or (2 if args.quick else 100)
    if n < 1:
        from washfit.core.errors import ConfigError

        raise ConfigError(f"--campaigns must be >= 1, got {n}")
    res = bench_randeff(
        n,
        args.out,
        quick=args.quick,
        seed=args.seed,
        command=" ".join(["washfit"] + sys.argv[1:]) if sys.argv else None,
    )
    print(res["paths"]["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(str(p) for p in res["paths"].values()))
    return 0
