"""Do the designed runs buy what the design predicts? Designed runs against runs on the grid.

Run from the repository's root: ``python -m benchmarks.design`` (``--quick``: 3 table-level
campaigns and 1 end to end). Writes ``reports/designed_runs_gain.{md,json,png}`` and the
per-campaign tables it is drawn from, ``reports/data/designed_runs_gain_campaigns.csv`` and
``reports/data/designed_runs_gain_end_to_end.csv``.

Table level: each of ``--campaigns`` simulated campaigns (the paper's design,
:func:`washfit.design.fisher.paper_design`: 5 velocities at ⟨M⟩ = 0.58 kg and 4 masses at
0.5 m/s, 6 frequencies a group, and 6 G runs; the paper's constants as truth; per-component noise
15 % of |H|, as the simulator's granular scatter) is fitted by the pipeline's global fit
(``fit_campaign``, accurate tier). From those fitted constants and the campaign's measured per-run
noise, :func:`washfit.design.optimal.plan` chooses N runs for each target; N more runs on the
paper's grid (spread over its groups and frequencies) are the comparison. Both sets are simulated
with fresh noise, each added to the campaign, refitted, and the target's error against the truth
is collected. Reported per target: the RMS error before, after the designed runs and after the
grid runs; the ratio of the two reductions of the RMS error; and the RMS of the predicted stderr
(the design's Cramér–Rao prediction at the fitted constants) against the realised RMS error, with
bootstrap 95 % intervals over the campaigns. The runs table is simulated at the table level
(:func:`washfit.design.fisher.synthetic_runs`: Gaussian complex noise of the stated stderr).

End to end (``--end-to-end K``): K campaigns of the tier bench's design simulated as files, read,
demodulated at the fast tier and fitted globally; runs designed for v_c (or as many of the
campaign's own runs repeated) are simulated as files too, analysed and refitted.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks import _page
from washfit.core import atomic
from washfit.design import evidence as ev

__all__ = ["TARGETS", "bench", "end_to_end", "main", "markdown", "one_campaign", "summarize"]

#: The page this study writes (reports/NAME.md, .json, .png).
NAME = "designed_runs_gain"
TITLE = "Designed runs against runs on the paper's grid: error reduction and its prediction"
MODULE = "benchmarks.design"

#: Targets of the study (v_c at PLOW_MASS, and v0).
TARGETS = ("v_c", "v0")
PLOW_MASS = 0.25
#: How the pipeline's fit treats the G runs (not fitted: the region is the H runs').
FIT_METHOD = {"method": {"G_runs_in_fit": False}}
#: The rig's feasible grid the design chooses from (inside the campaign's fitted runs).
VELOCITIES = (0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0)
MASSES = (0.3, 0.58, 1.0, 1.5)


def _constants(runs, tier="accurate"):
    from washfit.laws.fit import fit_campaign

    c = fit_campaign(runs, tier=tier, profile=False).constants
    vals = {n: c[n]["value"] for n in ("B0", "C0", "v0", "P", "chi", "mu", "rho")}
    return vals


def _target(name, vals):
    from washfit.design.optimal import target_value

    if any(vals[n] is None for n in ("B0", "C0", "v0", "P", "chi", "mu")):
        return math.nan
    try:
        return target_value(name, vals, plow_mass=PLOW_MASS)
    except Exception:  # noqa: BLE001 - an unphysical refit counts as a failed campaign
        return math.nan


def _grid_runs(base, n):
    """n runs on the paper's grid: evenly spread over its H rows (groups and frequencies)."""
    h = base[base["scene"] == "imposed_flat"].reset_index(drop=True)
    idx = np.round(np.linspace(0, len(h) - 1, n)).astype(int)
    return h.iloc[idx][["scene", "plowed_mass", "velocity", "omega"]].reset_index(drop=True)


def _add(runs, extra, tag):
    extra = extra.copy()
    extra["run_id"] = [f"{tag}{i:03d}" for i in range(len(extra))]
    return pd.concat([runs, extra], ignore_index=True)


def one_campaign(i, rng, n_runs, truth, base_design, targets=TARGETS, with_grid=True):
    """Errors and predictions of each target on one simulated campaign (a list of dicts).

    Without `with_grid` the grid runs are neither simulated nor fitted (their errors are NaN;
    their predicted stderr is still given).
    """
    from washfit.design import optimal as d
    from washfit.design.fisher import synthetic_runs, truth_P

    runs = synthetic_runs(truth, base_design, seed=rng)
    vals = _constants(runs)
    if any(vals[n] is None for n in d.BASIS):
        return []
    rel = float(np.median(d.relative_noise(runs, vals)))
    chi_se = float(np.nanmedian(runs["chi_stderr"]))
    mu_se = float(np.nanmedian(runs["mu_stderr"]))
    F0, _ = d.campaign_information(runs, vals)
    noise = {"rel_noise": rel, "chi_stderr": chi_se, "mu_stderr": mu_se}
    region = ev.design_region(runs, FIT_METHOD)
    grid = _grid_runs(base_design, n_runs)
    Fg = F0 + d.run_information(grid, vals, rel, chi_se, mu_se).sum(axis=0)
    base_t = {t: _target(t, vals) for t in targets}
    truth_t = {t: _target(t, dict(truth, P=truth_P(truth))) for t in targets}
    g_vals = None
    if with_grid:
        g_vals = _constants(_add(runs, synthetic_runs(truth, grid, seed=rng), "grid"))
    rows = []
    for t in targets:
        try:
            # runs the simulator would refuse (a force channel at the ADC's rails) are not
            # candidates, or are run at a lower amplitude (design.evidence.amplitude_scale)
            p = ev.propose(
                F0,
                vals,
                t,
                n_runs,
                region,
                noise,
                velocities=VELOCITIES,
                masses=MASSES,
                plow_mass=PLOW_MASS,
            )
        except d.DesignError:
            continue
        extra = synthetic_runs(
            truth, p["runs"][["scene", "plowed_mass", "velocity", "omega"]], seed=rng
        )
        d_vals = _constants(_add(runs, extra, "design"))
        grad = p["gradients"][t]
        rows.append(
            {
                **_where(p),
                "n_runs": n_runs,
                "campaign": i,
                "target": t,
                "truth": truth_t[t],
                "error_base": base_t[t] - truth_t[t],
                "error_design": _target(t, d_vals) - truth_t[t],
                "error_grid": _target(t, g_vals) - truth_t[t] if g_vals else math.nan,
                "pred_base": p["targets"][t]["stderr_now"],
                "pred_design": p["targets"][t]["stderr_after"],
                "pred_grid": d.predicted_stderr(Fg, grad),
                "rel_noise": rel,
                "design_support": len(np.unique(p["indices"])),
                "pred_design_precision": p["targets"][t]["stderr_after_precision"],
                "design_runs": "; ".join(
                    f"{r.role} v={r.velocity:g} M={r.plowed_mass:g} "
                    f"w/wc={r.omega_over_omega_c:.2f} {r.region_verdict}"
                    for r in p["runs"].itertuples()
                ),
            }
        )
    return rows


def _where(p):
    """Where a design's runs go: how many are tests, inside the fitted runs, how far outside."""
    runs = p["runs"]
    prec, test = runs[runs["role"] == "precision"], runs[runs["role"] == "test"]
    w = test["omega_factor"].to_numpy(float)
    return {
        "n_test": len(test),
        "precision_inside": int(prec["inside_fitted"].sum()),
        "test_inside": int(test["inside_fitted"].sum()),
        "test_omega_factor_max": float(w.max()) if w.size else math.nan,
        "onset_omega_factor": (
            float(
                p["region"].validity(
                    p["onset"]["v_c"], p["onset"]["omega_star"], p["onset"]["plowed_mass"]
                )["omega"]["factor"]
            )
            if p["onset"]
            else math.nan
        ),
    }


def _rms(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def summarize(df, n_boot=2000, seed=0):
    """Per target: RMS errors, the reduction ratio and predicted/realised, with bootstrap CIs."""
    rng = np.random.default_rng(seed)
    out = {}
    for t, g in df.groupby("target", sort=False):
        g = g[np.isfinite(g[["error_base", "error_design", "error_grid"]]).all(axis=1)]
        e = g[["error_base", "error_design", "error_grid"]].to_numpy(float)
        p = g[["pred_base", "pred_design", "pred_grid"]].to_numpy(float)

        def stats(ix, e=e, p=p):
            rb, rd, rg = np.sqrt(np.mean(e[ix] ** 2, axis=0))
            pb, pd_, pg = np.sqrt(np.mean(p[ix] ** 2, axis=0))
            return np.array(
                [
                    rb,
                    rd,
                    rg,
                    rb - rd,
                    rb - rg,
                    (rb - rd) - 1.5 * (rb - rg),
                    (rb - rd) / (rb - rg),
                    rg / rd,
                    rd / pd_,
                    rg / pg,
                    rb / pb,
                    pb,
                    pd_,
                    pg,
                    (pb - pd_) / (pb - pg),
                ]
            )

        n = len(g)
        est = stats(np.arange(n))
        boot = np.array([stats(rng.integers(0, n, n)) for _ in range(n_boot)])
        lo, hi = np.nanpercentile(boot, [2.5, 97.5], axis=0)
        names = [
            "rms_base",
            "rms_design",
            "rms_grid",
            "reduction_design",
            "reduction_grid",
            "reduction_excess",
            "reduction_ratio",
            "rms_grid_over_design",
            "realised_over_predicted_design",
            "realised_over_predicted_grid",
            "realised_over_predicted_base",
            "pred_base",
            "pred_design",
            "pred_grid",
            "predicted_reduction_ratio",
        ]
        out[t] = {
            "n_campaigns": n,
            "truth": float(g["truth"].iloc[0]),
            **{k: float(v) for k, v in zip(names, est)},
            "ci95": {k: [float(a), float(b)] for k, a, b in zip(names, lo, hi)},
            "median_support_points": float(np.median(g["design_support"])),
            **_where_summary(g),
            "criterion_reduction": bool(lo[names.index("reduction_excess")] > 0),
            "criterion_prediction": bool(
                abs(est[names.index("realised_over_predicted_design")] - 1) <= 0.15
            ),
        }
    return out


def _nanmedian(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def _where_summary(g):
    """Where the designed runs went, over the campaigns (when the table says)."""
    if "n_test" not in g:
        return {}
    prec = (g["precision_inside"].sum(), (g["n_runs"] - g["n_test"]).sum())
    test = (g["test_inside"].sum(), g["n_test"].sum())
    return {
        "where": {
            "n_campaigns": len(g),
            "test_runs_per_design": float(g["n_test"].median()),
            "precision_inside": [int(prec[0]), int(prec[1])],
            "test_inside": [int(test[0]), int(test[1])],
            "onset_omega_factor_median": _nanmedian(g["onset_omega_factor"]),
            "test_omega_factor_max_median": _nanmedian(g["test_omega_factor_max"]),
            "pred_design_precision": float(np.sqrt(np.mean(g["pred_design_precision"] ** 2))),
        }
    }


def bench(n_campaigns=200, n_runs=12, seed=17, progress=None):
    """Run the bench; return (per-campaign DataFrame, summary dict)."""
    from washfit.design.fisher import PAPER_TRUTH, paper_design

    truth = dict(PAPER_TRUTH)
    base_design = paper_design(truth=truth)
    rng = np.random.default_rng(seed)
    rows = []
    t0 = time.perf_counter()
    for i in range(n_campaigns):
        rows += one_campaign(i, rng, n_runs, truth, base_design)
        if progress:
            progress(i + 1, n_campaigns)
    df = pd.DataFrame(rows)
    summ = {
        "n_campaigns": n_campaigns,
        "n_runs_added": n_runs,
        "seed": seed,
        "plow_mass": PLOW_MASS,
        "base_runs": len(base_design),
        "seconds": time.perf_counter() - t0,
        "targets": summarize(df),
        "noise": "per-component stderr 15 % of |H| per run (the simulator's granular scatter); "
        "the design uses each campaign's measured median stderr/|H|",
        "between_run_spread": "the sand's run-to-run spread is not included: the simulated "
        "runs have none beyond their own stderr, and the predicted "
        "stderr is the Cramér–Rao one of the runs' measured stderr",
        "candidates": {
            "velocities": list(VELOCITIES),
            "plowed_masses": list(MASSES),
            "omega_over_omega_c": f"{len(ev.CANDIDATE_RATIOS)} log-spaced over "
            f"{ev.CANDIDATE_RATIOS[0]:g}..{ev.CANDIDATE_RATIOS[-1]:g}, each snapped between lap "
            "harmonics on a whole-lap record",
            "region": "the runs chosen by the criterion: inside the campaign's fitted runs "
            "(the hull of their (ln v, ln omega), the interval of their <M>; no extension); "
            "the onset's v_c and m/mu added to the grid",
            "test_runs": "a quarter of the runs (for v_c) at the onset v_c, <M> = m/mu, "
            "omega = k* v_c and k* x 1.25^-1, 1.25, whether or not the fitted runs reach it",
            "amplitude": "lowered (to no less than "
            f"{ev.MIN_AMPLITUDE_SCALE:g} of it) where the lift would reach the sensors' range",
        },
    }
    return df, summ


def _in_order(targets):
    # TARGETS' order (a stored JSON has its keys sorted), then any other target
    return [t for t in TARGETS if t in targets] + [t for t in targets if t not in TARGETS]


def _pct(s, key):
    return f"{100 * s[key] / s['truth']:.2f} %"


def markdown_table_level(summ):
    """The table-level section of the page (Markdown)."""
    n = summ["n_runs_added"]
    lines = [
        "## Table level (simulated runs tables, global fit)\n",
        (
            f"{summ['n_campaigns']} simulated campaigns of the paper's design "
            f"({summ['base_runs']} runs, the paper's constants, noise 15 % of |H|); to each, {n} "
            f"designed runs or {n} runs on the paper's grid are added and the campaign refitted "
            f"(global fit). v_c at m = {summ['plow_mass']} kg. 95 % bootstrap intervals over the "
            "campaigns in brackets.\n"
        ),
        (
            "| target | RMS error before | after N designed | after N on the grid | "
            "RMS reduction designed / grid (predicted) | ΔRMS_designed − 1.5 ΔRMS_grid | "
            "RMS after grid / after designed | realised RMS / predicted stderr: designed | "
            "grid | before |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for t in _in_order(summ["targets"]):
        s = summ["targets"][t]
        ci = s["ci95"]

        def _ci(k, f=".2f", ci=ci):
            return f"[{ci[k][0]:{f}}, {ci[k][1]:{f}}]"

        ex = 100 * s["reduction_excess"] / s["truth"]
        exci = [100 * x / s["truth"] for x in ci["reduction_excess"]]
        lines.append(
            f"| {t} | {_pct(s, 'rms_base')} | {_pct(s, 'rms_design')} | {_pct(s, 'rms_grid')} | "
            f"{s['reduction_ratio']:.1f} {_ci('reduction_ratio', '.1f')} "
            f"({s['predicted_reduction_ratio']:.2f}) | "
            f"{ex:+.2f} % [{exci[0]:+.2f}, {exci[1]:+.2f}] | "
            f"{s['rms_grid_over_design']:.2f} {_ci('rms_grid_over_design')} | "
            f"{s['realised_over_predicted_design']:.3f} {_ci('realised_over_predicted_design')} | "
            f"{s['realised_over_predicted_grid']:.3f} | {s['realised_over_predicted_base']:.3f} |"
        )
    lines += _where_markdown(summ)
    lines.append(
        "\nThe ratio of the two reductions is a ratio of small differences, so its interval is "
        "wide; the column ΔRMS_designed − 1.5 ΔRMS_grid > 0 is the issue's test of 'at least "
        "1.5x more', in % of the truth."
    )
    lines.append(
        f"\nTime: {summ['seconds']:.0f} s. Predicted variance: {summ['between_run_spread']}."
    )
    return "\n".join(lines) + "\n"


def _f2(x):
    return f"{x:.2f}" if isinstance(x, float) and math.isfinite(x) else "–"


def _where_markdown(summ):
    """The table of where the designed runs went (a stored page without it: nothing)."""
    ts = [t for t in _in_order(summ["targets"]) if "where" in summ["targets"][t]]
    if not ts:
        return []
    lines = [
        (
            "\nWhere the designed runs go: the runs chosen by the criterion among candidates "
            "inside each campaign's fitted runs (no extension), the test runs at the onset of v_c "
            "(v_c, <M> = m/mu, omega near k* v_c), whether or not the fitted runs reach it. "
            "Predicted stderr of the runs chosen alone (without the test runs' information) in the "
            "last column.\n"
        ),
        (
            "| target | test runs a design | runs chosen inside the fitted runs | "
            "test runs inside | onset's omega / highest fitted there (median) | "
            "test runs' largest omega factor (median) | predicted stderr, runs chosen only (RMS) |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for t in ts:
        w, tr = summ["targets"][t]["where"], summ["targets"][t]["truth"]
        lines.append(
            f"| {t} | {w['test_runs_per_design']:g} | {w['precision_inside'][0]} of "
            f"{w['precision_inside'][1]} | {w['test_inside'][0]} of {w['test_inside'][1]} | "
            f"{_f2(w['onset_omega_factor_median'])} | {_f2(w['test_omega_factor_max_median'])} | "
            f"{100 * w['pred_design_precision'] / tr:.2f} % |"
        )
    return lines


def markdown(results):
    """The page's body: the table-level section, then the end-to-end one when it was run."""
    text = markdown_table_level(results["table_level"])
    if results.get("end_to_end"):
        text += "\n" + markdown_e2e(results["end_to_end"])
    return text


def plot(df, summ, path):
    """Realised error against predicted stderr, before / designed / grid, per target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ts = _in_order(summ["targets"])
    fig, axes = plt.subplots(1, len(ts), figsize=(5.2 * len(ts), 4.2), squeeze=False)
    for ax, t in zip(axes[0], ts):
        g = df[df["target"] == t]
        s = summ["targets"][t]
        tr = s["truth"]
        span = float(np.nanmax(np.abs(100 * g[["error_base", "error_design", "error_grid"]] / tr)))
        bins = np.linspace(-span, span, 31)  # one set of bins for the three histograms
        for key, col, lab in (
            ("base", "0.5", "before"),
            ("grid", "tab:blue", "+ N on the paper's grid"),
            ("design", "tab:red", "+ N designed"),
        ):
            ax.hist(
                100 * g[f"error_{key}"] / tr,
                bins=bins,
                histtype="step",
                color=col,
                lw=1.4,
                label=(
                    f"{lab}: RMS {100 * s[f'rms_{key}'] / tr:.1f} % "
                    f"(predicted {100 * s[f'pred_{key}'] / tr:.1f} %)"
                ),
            )
        ax.set_xlabel(f"error of {t} [% of the truth]")
        ax.set_ylabel("campaigns")
        ax.set_title(
            f"{t}: RMS {100 * s['rms_base'] / tr:.1f} % -> {100 * s['rms_design'] / tr:.1f} % "
            f"(designed), {100 * s['rms_grid'] / tr:.1f} % (grid)",
            fontsize=9,
        )
        ax.set_ylim(0, ax.get_ylim()[1] * 1.35)  # room for the legend above the histograms
        ax.legend(fontsize=7, loc="upper left", frameon=False)
    fig.tight_layout()
    with atomic.atomic_path(Path(path), suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)


def _nan_for_null(obj):
    if isinstance(obj, dict):
        return {k: _nan_for_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_for_null(v) for v in obj]
    return math.nan if obj is None else obj


def _data_paths(out):
    # The per-campaign tables beside the page (the PNG is drawn from the first).
    data = Path(out) / _page.DATA
    return data / f"{NAME}_campaigns.csv", data / f"{NAME}_end_to_end.csv"


def main(argv=None):
    """``python -m benchmarks.design``: run the study (or redraw its page); print the page."""
    p = _page.parser(__doc__, "python -m " + MODULE)
    _page.add_output_arguments(p, "3 table-level campaigns and 1 end to end")
    p.add_argument(
        "--campaigns", type=int, default=None, help="table-level campaigns (default 200)"
    )
    p.add_argument("--runs", type=int, default=12, help="runs added to each campaign (default 12)")
    p.add_argument("--seed", type=int, default=17, help="seed of the table-level campaigns")
    p.add_argument(
        "--end-to-end",
        type=int,
        default=None,
        metavar="K",
        help="campaigns through the simulator's files and the lock-in (default 50; 0: none)",
    )
    p.add_argument(
        "--from-json",
        type=Path,
        metavar="FILE",
        help="measure nothing: draw the page again from a JSON this study wrote (and the "
        f"campaigns table in {_page.DATA}/ beside it)",
    )
    args = p.parse_args(argv)
    out = _page.out_folder(args)
    campaigns_csv, e2e_csv = _data_paths(out)
    if args.from_json:
        record = _page.read_record(args.from_json)
        res = record["results"]  # a stored JSON has null for NaN: NaN again for the tables
        res["table_level"]["targets"] = _nan_for_null(res["table_level"]["targets"])
        if res.get("end_to_end"):
            res["end_to_end"] = _nan_for_null(res["end_to_end"])
        df = pd.read_csv(_data_paths(Path(args.from_json).parent)[0])
        if Path(args.from_json).parent.resolve() != out.resolve():
            atomic.write_text(campaigns_csv, df.to_csv(index=False))
    else:

        def progress(i, n):
            if i % 20 == 0 or i == n:
                print(f"  {i}/{n} campaigns", flush=True)

        prov = _page.start(MODULE, argv)
        n = args.campaigns or (3 if args.quick else 200)
        k = args.end_to_end if args.end_to_end is not None else (1 if args.quick else 50)
        df, summ = bench(n, args.runs, args.seed, progress=progress)
        results = {"table_level": summ, "end_to_end": None}
        if k:
            edf, results["end_to_end"] = end_to_end(k, args.runs, progress=progress)
            atomic.write_text(e2e_csv, edf.to_csv(index=False))
        atomic.write_text(campaigns_csv, df.to_csv(index=False))
        record = {"page": NAME, "provenance": _page.finish(prov), "results": results}
    summ = record["results"]["table_level"]
    paths = _page.write_page(
        out,
        NAME,
        TITLE,
        MODULE,
        markdown(record["results"]),
        record,
        figure=(
            lambda path: plot(df, summ, path),
            "error of each target before and after the added runs, over the campaigns",
        ),
    )
    print(paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, [*paths.values(), campaigns_csv, e2e_csv])))
    return 0


# ----------------------------------------------------------------------------- end to end
def _analyse_folder(folder):
    """Every run file of a folder read and demodulated (fast tier): a runs table."""
    from washfit.demod.transfer import analyze_run
    from washfit.io import read_run

    rows = []
    for path in sorted(Path(folder).iterdir()):
        if path.suffix in (".tdms", ".csv"):
            rows.append(analyze_run(read_run(path), tier="fast"))
    return pd.DataFrame(rows)


def _explicit(specs, prefix):
    """RunSpecs (or design rows) as [[run]] tables of a config dict."""
    out = []
    for i, s in enumerate(specs):
        out.append(
            {
                "run_id": f"{prefix}{i + 1:02d}-v{s['velocity']:.2f}-M{s['plowed_mass']:.2f}",
                "scene": s["scene"],
                "velocity": float(s["velocity"]),
                "plowed_mass": float(s["plowed_mass"]),
                "wavenumber": float(s["wavenumber"]),
                "duration": float(s["duration"]),
                "amplitude": 0.002 * float(s.get("amplitude_scale", 1.0)),
            }
        )
    return out


def _confounded(table):
    return int(table["flags"].fillna("").str.contains("confounded_lap_harmonic").sum())


def end_to_end_campaign(i, seed, n_runs, workdir):
    """One campaign through the simulator's files, the lock-in and the fits (a dict)."""
    from dataclasses import asdict

    from washfit.bench.tiers import bench_config
    from washfit.design import optimal as d
    from washfit.design.fisher import PAPER_TRUTH, truth_P
    from washfit.simulate import simulate_campaign
    from washfit.simulate.config import load_config

    base_cfg = bench_config(noise=0.15, seed=seed)
    cfg = load_config(base_cfg)
    folder = Path(workdir) / f"c{i:03d}"
    simulate_campaign(base_cfg, folder / "base")
    runs = _analyse_folder(folder / "base")
    vals = _constants(runs)
    truth = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))
    noise = float(np.median(d.relative_noise(runs, vals)))
    chi_se, mu_se = (float(np.nanmedian(runs[c])) for c in ("chi_stderr", "mu_stderr"))
    F0, _ = d.campaign_information(runs, vals)
    p = ev.propose(
        F0,
        vals,
        "v_c",
        n_runs,
        ev.design_region(runs, FIT_METHOD),
        {"rel_noise": noise, "chi_stderr": chi_se, "mu_stderr": mu_se},
        velocities=VELOCITIES,
        masses=MASSES,
        plow_mass=PLOW_MASS,
        min_duration=10.0,
        lift_limit=d.lift_limit(cfg.rig),
    )
    h_specs = [asdict(r) for r in cfg.runs if r.scene == "imposed_flat"]
    grid = [h_specs[j] for j in np.round(np.linspace(0, len(h_specs) - 1, n_runs)).astype(int)]
    gdf = pd.DataFrame(grid).assign(omega=lambda x: x["velocity"] * x["wavenumber"])
    Fg = F0 + d.run_information(gdf, vals, noise, chi_se, mu_se).sum(axis=0)
    out = {
        "campaign": i,
        "target": "v_c",
        "truth": _target("v_c", truth),
        "rel_noise_base": noise,
        "pred_grid": d.predicted_stderr(Fg, p["gradients"]["v_c"]),
        "design_support": len(np.unique(p["indices"])),
        "confounded_base": _confounded(runs),
        "pred_base": p["targets"]["v_c"]["stderr_now"],
        "pred_design": p["targets"]["v_c"]["stderr_after"],
        "error_base": _target("v_c", vals) - _target("v_c", truth),
        "pred_design_precision": p["targets"]["v_c"]["stderr_after_precision"],
        "n_runs": n_runs,
        **_where(p),
    }
    for key, specs in (("design", p["runs"].to_dict("records")), ("grid", grid)):
        extra_cfg = {k: v for k, v in base_cfg.items() if k != "group"}
        extra_cfg["campaign"] = {"name": f"bench_design_{key}", "seed": int(seed) + 7919}
        extra_cfg["run"] = _explicit(specs, "DZ" if key == "design" else "GR")
        simulate_campaign(extra_cfg, folder / key)
        extra = _analyse_folder(folder / key)
        both = pd.concat([runs, extra], ignore_index=True)
        out[f"error_{key}"] = _target("v_c", _constants(both)) - out["truth"]
        out[f"confounded_{key}"] = _confounded(extra)
        ok = extra[extra["scene"] == "imposed_flat"]
        out[f"rel_noise_{key}"] = float(np.median(d.relative_noise(ok, truth)))
    return out


def end_to_end(n_campaigns=8, n_runs=12, seed=4242, progress=None):
    """K campaigns through the simulator's files and the pipeline; (DataFrame, summary)."""
    import shutil
    import tempfile

    work = Path(tempfile.mkdtemp(prefix="washfit-bench-design-"))
    rows = []
    t0 = time.perf_counter()
    try:
        for i in range(n_campaigns):
            rows.append(end_to_end_campaign(i, seed + i, n_runs, work))
            shutil.rmtree(work / f"c{i:03d}", ignore_errors=True)
            if progress:
                progress(i + 1, n_campaigns)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    df = pd.DataFrame(rows)
    tr = float(df["truth"].iloc[0])
    summ = {
        "n_campaigns": n_campaigns,
        "n_runs_added": n_runs,
        "seed": seed,
        "seconds": time.perf_counter() - t0,
        "target": f"v_c at m = {PLOW_MASS} kg",
        "truth": tr,
        **{f"rms_{k}_pct": 100 * _rms(df[f"error_{k}"]) / tr for k in ("base", "design", "grid")},
        **{f"pred_{k}_pct": 100 * _rms(df[f"pred_{k}"]) / tr for k in ("base", "design")},
        **{
            f"median_rel_noise_{k}": float(df[f"rel_noise_{k}"].median())
            for k in ("base", "design", "grid")
        },
        **{f"confounded_{k}": int(df[f"confounded_{k}"].sum()) for k in ("base", "design", "grid")},
        "runs_base_per_campaign": 36,
        "summary": summarize(df)["v_c"],
    }
    return df, summ


def _where_e2e(sm):
    w = sm.get("where")
    if not w:
        return ""
    return (
        f"\nThe designed runs: {w['precision_inside'][0]} of {w['precision_inside'][1]} chosen "
        f"inside the fitted runs, {w['test_inside'][0]} of {w['test_inside'][1]} test runs at "
        "the onset inside them (the onset's omega at a median "
        f"{w['onset_omega_factor_median']:.2f}x the highest fitted there)."
    )


def markdown_e2e(s):
    """The end-to-end section of the page (Markdown)."""
    n = s["n_runs_added"]
    sm = s["summary"]
    ci = sm["ci95"]
    tr = s["truth"]
    return "\n".join(
        [
            "## End to end (simulator files, fast lock-in, global fit)\n",
            (
                f"{s['n_campaigns']} campaigns of `washfit bench tiers`' design "
                f"({s['runs_base_per_campaign']} runs as TDMS files, noise 15 % of |H|, force "
                "sensors at 3 N/V) analysed as `washfit analyze --tier fast` does per run and "
                f"fitted globally; {n} runs designed for {s['target']} from each campaign's own "
                f"fit, or {n} of its own runs repeated, written as [[run]] configs, simulated with "
                "a new seed, analysed and refitted: the designed runs through the real files and "
                "lock-in, not the table-level noise model.\n"
            ),
            "| | before | + designed | + grid |",
            "|---|---:|---:|---:|",
            (
                f"| RMS error of v_c | {s['rms_base_pct']:.2f} % | {s['rms_design_pct']:.2f} % | "
                f"{s['rms_grid_pct']:.2f} % |"
            ),
            (
                f"| predicted stderr (RMS) | {s['pred_base_pct']:.2f} % | "
                f"{s['pred_design_pct']:.2f} % | |"
            ),
            (
                "| median H_stderr / true abs(H) of the runs | "
                f"{s['median_rel_noise_base']:.3f} (fitted abs(H)) | "
                f"{s['median_rel_noise_design']:.3f} | {s['median_rel_noise_grid']:.3f} |"
            ),
            (
                f"| runs flagged confounded_lap_harmonic | {s['confounded_base']} | "
                f"{s['confounded_design']} | {s['confounded_grid']} |"
            ),
            (
                "\nRealised RMS / predicted stderr after the designed runs: "
                f"{sm['realised_over_predicted_design']:.3f} "
                f"[{ci['realised_over_predicted_design'][0]:.2f}, "
                f"{ci['realised_over_predicted_design'][1]:.2f}]; "
                f"ΔRMS designed − 1.5 ΔRMS grid: {100 * sm['reduction_excess'] / tr:+.2f} % "
                f"[{100 * ci['reduction_excess'][0] / tr:+.2f}, "
                f"{100 * ci['reduction_excess'][1] / tr:+.2f}] (95 % bootstrap)."
            ),
            _where_e2e(sm),
            f"\nTime: {s['seconds']:.0f} s.\n",
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
