"""Are the error bars honest when the sand differs from run to run? Random effects, scored.

Run from the repository's root: ``python -m benchmarks.randeff`` (``--quick``: 2 + 2
campaigns). Each run simulates one seed set and stores it as
``reports/data/randeff_seeds/seed<SEED>.{csv,json}`` (one row per campaign, route and constant;
its settings and provenance); the page, ``reports/random_effects_coverage.{md,json}``, scores
every stored seed set together (``--pool-only`` rescores them without simulating). A set run
again on the same seed replaces the stored one.

Simulated campaigns (the tier bench's compact design, :func:`washfit.bench.tiers.bench_config`:
36 runs, granular noise 15 % of |H|), half of them with the sand's run-to-run variation
(``[sand_variation]``, :data:`SAND`: B0 5 %, C0 8 %, ρ 3 % relative, χ 0.02 and μ 0.02 absolute
per run) and half without. Each campaign is simulated to files, read, demodulated at the fast
tier, and its runs table fitted four ways: (two-stage | global fit) × (random-effects | weighted
pooling, ``washfit.laws.fit.POOLINGS``).

Scored against the population truth (``truth.json`` constants: the values the runs are drawn
around) for B0, C0, v0, P, χ, μ, ρ: 1σ coverage (fraction of |z| < 1, z = (estimate − truth) /
the half-width of the constant's ``interval_68``, its stderr where it has none (a t interval's
half-width is t_df(0.8413) stderr, its stderr alone would under-cover by construction);
0.683 when calibrated; its binomial standard deviation over n campaigns is
√(0.683 · 0.317 / n)), RMS z (1 when calibrated), RMS error, and the RMS error of the
random-effects route over the weighted one on the same campaigns. The spreads the campaign
reports (``spread`` in constants.json) are compared with the sand's true standard deviations.
"""

from __future__ import annotations

import json
import logging
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import _page

__all__ = [
    "SAND",
    "campaign_records",
    "main",
    "markdown",
    "per_set_windows",
    "pool_tables",
    "run_set",
    "stored_sets",
    "summarize",
]

log = logging.getLogger("benchmarks.randeff")

#: The page this study writes (reports/NAME.md and .json) and the folder of its seed sets.
NAME = "random_effects_coverage"
TITLE = "Random effects: coverage of the error bars with and without the sand's variation"
MODULE = "benchmarks.randeff"
SEEDS = Path(_page.DATA) / "randeff_seeds"

#: Seed offset of the campaigns without variation. The sand has its own random stream, so a
#: campaign with and one without it drawn from the same seed share every noise draw: the two
#: conditions would be one sample of the noise, not two. The campaigns without variation use
#: seeds seed + OFF_SEED_OFFSET + i.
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
            iv = e.get("interval_68")
            half = (iv[1] - iv[0]) / 2 if iv and None not in iv else se
            z = (val - pop[name]) / half if (val is not None and half) else math.nan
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


def _set_row(st):
    # One stored seed set as a row of the page's table of sets.
    p = st.get("provenance") or {}
    commit = (p.get("commit") or "not recorded")[:12]
    if p.get("dirty"):
        commit += " (uncommitted changes)"
    if p.get("load_start"):
        load = " / ".join(f"{x:.1f}" for x in p["load_start"]) + " at the start"
    elif p.get("load_end"):
        load = " / ".join(f"{x:.1f}" for x in p["load_end"]) + " at the end"
    else:
        load = "–"
    secs = _page.num(p.get("seconds"), ".0f")
    return (
        f"| {st['seed']} / {st['seed'] + OFF_SEED_OFFSET} | {st['n_campaigns']} | {commit} | "
        f"{_page.date_text(p.get('date'))} | {load} | {secs} |"
    )


def markdown(summary, settings):
    """The page's body: the seed sets, coverage · RMS z per route and constant, RMS ratio, spreads.

    Parameters
    ----------
    summary : pandas.DataFrame
        From :func:`summarize`.
    settings : dict
        From :func:`pool_tables`: ``n_campaigns`` (per condition), ``noise``, ``sand``, ``sets``
        (each ``seed``, ``n_campaigns``, ``provenance``) and ``per_set``.

    Returns
    -------
    str
    """
    n = settings["n_campaigns"]
    sand = ", ".join(f"{k} {v:g}" for k, v in settings["sand"].items())
    lines = [
        (
            f"{n} simulated campaigns with the sand's run-to-run variation and {n} without, "
            f"from the {len(settings['sets'])} seed set(s) stored beside this page in "
            f"`{SEEDS.as_posix()}/`. Sand "
            f"variation per run: {sand}; granular noise {settings['noise']:g} of |H|; "
            "demodulation: fast tier. Campaign i of the set of seed S uses seed S + i with "
            f"variation and S + {OFF_SEED_OFFSET} + i without (independent noise)."
        ),
        "",
        (
            "The table above records this run, which "
            + (
                f"simulated the set of seed {settings['simulated_seed']} and scored every stored "
                "set"
                if settings.get("simulated_seed") is not None
                else "simulated nothing and scored the stored sets"
            )
            + "; each set's own run is in the table of the seed sets below."
        ),
        "",
        (
            "Cell: 1σ coverage · RMS z (calibrated: 0.68 · 1.00; binomial sd of a coverage over "
            f"{n} campaigns {math.sqrt(0.683 * 0.317 / max(n, 1)):.3f})."
        ),
        "",
        "## The seed sets",
        "",
        (
            "| seeds (with / without variation) | campaigns per condition | commit | date | "
            "load average (1 / 5 / 15 min) | duration [s] |"
        ),
        "|---|---:|---|---|---|---:|",
        *(_set_row(st) for st in settings["sets"]),
        "",
    ]
    notes = [
        f"- seed {st['seed']}: {st['provenance']['note']}"
        for st in settings["sets"]
        if (st.get("provenance") or {}).get("note")
    ]
    if notes:
        lines += notes + [""]
    names = list(SCORED)

    def rows(sand, fit, pooling):
        return summary[
            (summary["sand"] == sand) & (summary["fit"] == fit) & (summary["pooling"] == pooling)
        ].set_index("name")

    for sand in ("on", "off"):
        lines += [
            f"## sand variation {sand}",
            "",
            "| fit | pooling | " + " | ".join(names) + " |",
            "|---|---|" + "---:|" * len(names),
        ]
        for tier, pooling in ROUTES:
            g = rows(sand, tier, pooling)
            lines.append(
                f"| {tier} | {pooling} | "
                + " | ".join(_cell(g.loc[c]) if c in g.index else "" for c in names)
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
            g = rows(sand, tier, "random_effects")
            lines.append(
                f"| {sand} | {tier} | "
                + " | ".join(f"{g.loc[c, 'rms_ratio']:.3f}" if c in g.index else "" for c in names)
                + " |"
            )
    w = settings.get("per_set")
    if w and w["cells"]:
        lo, hi = w["campaigns_per_set"]
        each = f"{lo}" if lo == hi else f"{lo}–{hi}"
        lines += [
            "",
            f"## The seed sets one by one ({w['route']})",
            "",
            (
                f"Of the {w['cells']} (set, sand, constant) cells ({each} campaigns each), "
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
            g = rows(sand, tier, "random_effects")
            lines.append(
                f"| {tier} | {sand} | "
                + " | ".join(
                    f"{g.loc[c, 'mean_spread']:.3g} ({g.loc[c, 'median_spread']:.3g}); true "
                    f"{g.loc[c, 'spread_truth']:.3g}"
                    for c in _SPREAD
                )
                + " |"
            )
    return "\n".join(lines) + "\n"


def run_set(n_campaigns, seed, data_dir, noise=0.15, provenance=None):
    """Simulate one seed set and store it: ``seed<SEED>.csv`` and ``seed<SEED>.json``.

    Parameters
    ----------
    n_campaigns : int
        Campaigns per condition. [1]
    seed : int
        The set's seed: campaign i with variation uses seed + i, without it seed +
        OFF_SEED_OFFSET + i (independent noise in the two conditions; the routes are compared
        on the same campaigns). [1]
    data_dir : path-like
        Folder of the stored sets (created). [-]
    noise : float
        Granular relative scatter. [1]
    provenance : dict, optional
        :func:`benchmarks._page.start`'s record of this run (finished and stored with the set).

    Returns
    -------
    pathlib.Path
        The set's CSV (one row per campaign, route and constant: :func:`campaign_records`).

    Raises
    ------
    OSError
        When the set cannot be written.
    """
    import pandas as pd

    from washfit.core import atomic

    recs = []
    work = tempfile.mkdtemp(prefix="washfit-benchmarks-randeff-")
    try:
        for i in range(n_campaigns):
            recs += campaign_records(seed + i, SAND, work, noise)
            recs += campaign_records(seed + OFF_SEED_OFFSET + i, None, work, noise)
            log.info("campaign %d/%d", i + 1, n_campaigns)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    data_dir = Path(data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    csv = data_dir / f"seed{seed}.csv"
    atomic.write_text(csv, pd.DataFrame(recs).to_csv(index=False))
    settings = {"n_campaigns": n_campaigns, "noise": noise, "sand": SAND, "seed": seed}
    prov = _page.finish(provenance) if provenance else None
    atomic.write_json(csv.with_suffix(".json"), {"settings": settings, "provenance": prov})
    return csv


def stored_sets(data_dir):
    """The stored seed sets' CSVs in `data_dir`, by seed."""
    paths = Path(data_dir).glob("seed*.csv")
    found = [(int(m.group(1)), p) for p in paths if (m := re.fullmatch(r"seed(\d+)\.csv", p.name))]
    return [p for _, p in sorted(found)]


def pool_tables(csv_paths):
    """Score stored seed sets together: one table over all their campaigns.

    A coverage over n campaigns has the binomial standard deviation √(0.683 · 0.317 / n):
    pooling independent seed sets narrows it.

    Parameters
    ----------
    csv_paths : sequence of path-like
        Seed sets of :func:`run_set` (each with its ``.json`` beside it, when there is one). [-]

    Returns
    -------
    (pandas.DataFrame, dict)
        :func:`summarize` over every campaign, and the settings :func:`markdown` takes.

    Raises
    ------
    ConfigError
        No file, a file without the study's columns, a campaign (seed and sand) in two files
        (one noise sample counted twice), mixed noise or sand settings, or unequal numbers of
        campaigns with and without sand.
    OSError
        When a file cannot be read.
    """
    import pandas as pd

    from washfit.core.errors import ConfigError

    if not csv_paths:
        raise ConfigError("no stored seed set to score (run the study without --pool-only)")
    frames, metas = [], []
    for path in csv_paths:
        f = pd.read_csv(path)
        missing = {"seed", "sand", "fit", "pooling", "name", "z"} - set(f.columns)
        if missing:
            raise ConfigError(
                f"{path}: not a seed set of this study (no column {', '.join(sorted(missing))})"
            )
        frames.append(f)
        side = Path(path).with_suffix(".json")
        metas.append(json.loads(side.read_text(encoding="utf-8")) if side.exists() else {})
    settings = [m.get("settings") or {} for m in metas]
    noises = {s.get("noise") for s in settings} - {None}
    sands = {json.dumps(s.get("sand"), sort_keys=True) for s in settings if s.get("sand")}
    if len(noises) > 1 or len(sands) > 1:
        raise ConfigError(
            "the seed sets come from runs with different noise or sand settings: "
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
            "pool seed sets on different seeds only"
        )
    n = frame.groupby("sand")["seed"].nunique()
    if n.nunique() != 1:
        raise ConfigError(f"unequal numbers of campaigns per condition: {n.to_dict()}")
    summary = summarize(frame.drop(columns="_source"))
    sets = [
        {
            "file": Path(p).name,
            "seed": int(f.loc[f["sand"] == "on", "seed"].min()),
            "n_campaigns": int(f.loc[f["sand"] == "on", "seed"].nunique()),
            "provenance": m.get("provenance"),
        }
        for p, f, m in zip(csv_paths, frames, metas)
    ]
    return summary, {
        "n_campaigns": int(n.iloc[0]),
        "noise": noises.pop() if noises else math.nan,
        "sand": json.loads(sands.pop()) if sands else SAND,
        "sets": sets,
        "per_set": per_set_windows(frames),
    }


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


def main(argv=None):
    """``python -m benchmarks.randeff``: run one seed set, then score every stored set."""
    p = _page.parser(__doc__, "python -m " + MODULE)
    _page.add_output_arguments(p, "2 + 2 campaigns")
    p.add_argument(
        "--campaigns",
        type=int,
        default=None,
        metavar="N",
        help="campaigns per condition (default 100; 2 with --quick)",
    )
    p.add_argument("--seed", type=int, default=5000, help="the set's first seed (default 5000)")
    p.add_argument(
        "--pool-only",
        action="store_true",
        help=f"simulate nothing: score the seed sets stored in {SEEDS.as_posix()}/ of --out",
    )
    args = p.parse_args(argv)
    out = _page.out_folder(args)
    prov = _page.start(MODULE, argv)
    if not args.pool_only:
        n = args.campaigns or (2 if args.quick else 100)
        if n < 1:
            from washfit.core.errors import ConfigError

            raise ConfigError(f"--campaigns must be >= 1, got {n}")
        run_set(n, args.seed, out / SEEDS, provenance=prov)
    summary, settings = pool_tables(stored_sets(out / SEEDS))
    settings["simulated_seed"] = None if args.pool_only else args.seed
    record = {
        "page": NAME,
        "provenance": _page.finish(prov),
        "results": {
            "settings": settings,
            "summary": json.loads(summary.to_json(orient="records")),
        },
    }
    paths = _page.write_page(out, NAME, TITLE, MODULE, markdown(summary, settings), record)
    print(paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, paths.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
