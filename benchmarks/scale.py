"""Scale sweep: a campaign of a thousand runs and several GB, analysed on one and two workers.

Run from the repository's root: ``python -m benchmarks.scale`` (``--quick``: 10 runs of 50 kB,
sizes 5 and 10, a real LocalCluster). Writes ``reports/scale_sweep.{md,json}``.

Simulates one campaign of ``--runs`` runs (default 1000, about ``--megabytes-per-run`` 3 MB each:
3 GB of TDMS) into a temporary folder (its free space is checked first; the data are deleted at
the end), and analyses the first N runs of it (``--sizes``, default 125 250 500 1000: the same
design at every size, the campaign is built of 5-run blocks) with ``washfit analyze --tier fast
--no-report`` in a fresh process each time, on process workers (``--executor processes``) and on
a dask ``LocalCluster`` (``--executor dask``), measuring:

- time against data size: wall time of the command and of its per-run stage, their log-log
  slope against the campaign's bytes (target 0.9-1.1), and an affine fit t = a + b * size (a:
  the fixed cost of a command, b: the cost per GB);
- peak resident memory (RSS) of the main process against the number of runs (target: flat; the
  main process keeps one small record per run, the workers one run each);
- the serial part of a 2-worker run: wall time outside the per-run stage (start-up, discovery,
  hashing, runs.csv, laws, stability, summary), as a fraction of the wall time (target < 15 %),
  stage by stage;
- the speed-up of 2 workers against 1 on the largest size, beside the speed-up this machine
  gives on pure CPU work at that moment (a shared machine caps any speed-up).

Every run of one size must give the same runs.csv on every executor and worker count (its sha256
is recorded and compared). The report stage is not timed (``washfit bench campaign
--with-report`` times it). Times are written down, never asserted.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import _page
from washfit.bench.campaign import machine_speedup, measured_analyze

__all__ = ["bench_scale", "fit_slope", "main", "scale_config", "simulate_scale_campaign"]

#: The page this study writes (reports/NAME.md and .json).
NAME = "scale_sweep"
TITLE = "Scale sweep: time and memory of washfit analyze against the campaign's size"
MODULE = "benchmarks.scale"

#: Runs of one block of the design: imposed_flat at four omega / omega_c, one rippled_horizontal.
BLOCK = 5
_RATIOS = (0.5, 0.8, 1.25, 2.0)
_MASSES = (0.3, 0.45, 0.6, 0.8)
_VELOCITIES = (0.2, 0.3, 0.45, 0.6)
_MODES = (20, 23, 26, 29, 32, 35, 38)
_BYTES_PER_SECOND = 6 * 4  # 6 float32 channels per sample (TDMS)
_DURATION = 36.0  # [s] typical record of the blocks' runs (whole laps, >= 30 s)

QUICK = {"runs": 10, "sizes": (5, 10), "megabytes_per_run": 0.05}


def scale_config(n_runs, megabytes_per_run=3.0):
    """The simulator config of a scale campaign of `n_runs` runs (rounded up to whole blocks).

    Block b (prefix ``S{b:04d}``) holds the four imposed_flat runs of one (<M>, v) of a 4 x 4 grid
    (cycled over the blocks) and one rippled_horizontal run (its track mode cycled), so that the
    first N runs in name order are N / 5 whole blocks: the same design at every size.

    Parameters
    ----------
    n_runs : int
        Runs. [-]
    megabytes_per_run : float
        Approximate size of one run file; sets the sample rate. [MB]

    Returns
    -------
    dict
        The config (:func:`washfit.simulate.simulate_campaign` takes it as it is).

    Raises
    ------
    ValueError
        When `n_runs` < 1 or `megabytes_per_run` <= 0.
    """
    if n_runs < 1 or not megabytes_per_run > 0:
        raise ValueError(
            f"n_runs must be >= 1 and megabytes_per_run > 0, got {n_runs}, {megabytes_per_run}"
        )
    rate = max(50.0, round(megabytes_per_run * 1e6 / (_DURATION * _BYTES_PER_SECOND)))
    groups = []
    for b in range(math.ceil(n_runs / BLOCK)):
        cell = b % (len(_MASSES) * len(_VELOCITIES))
        groups.append(
            {
                "scene": "imposed_flat",
                "prefix": f"S{b:04d}-IF",
                "plowed_mass": _MASSES[cell % len(_MASSES)],
                "velocity": _VELOCITIES[cell // len(_MASSES)],
                "omega_over_omega_c": list(_RATIOS),
                "sample_rate": rate,
            }
        )
        groups.append(
            {
                "scene": "rippled_horizontal",
                "prefix": f"S{b:04d}-RH",
                "plowed_mass": 0.6,
                "velocity": 0.3,
                "modes": [_MODES[b % len(_MODES)]],
                "sample_rate": rate,
            }
        )
    # Force sensors at 3 N/V, as washfit bench campaign: the rippled runs' granular noise would
    # clip a 1 N/V channel at the ADC's +-10 V.
    return {
        "campaign": {"name": "bench_scale", "seed": 18},
        "rig": {"calibrations": {"force_a": {"slope": 3.0}, "force_b": {"slope": 3.0}}},
        "group": groups,
    }


def simulate_scale_campaign(folder, n_runs, megabytes_per_run=3.0, progress=None):
    """Simulate a scale campaign (:func:`scale_config`) into `folder`; return its run files.

    Parameters
    ----------
    folder : pathlib.Path
        Destination (created). [-]
    n_runs : int
        Runs. [-]
    megabytes_per_run : float
        Approximate size of a run file. [MB]
    progress : callable, optional
        ``progress(i, n, run_id)`` after each run. [-]

    Returns
    -------
    list of pathlib.Path
        The run files in name order (block order).

    Raises
    ------
    ValueError
        For bad sizes (see :func:`scale_config`).
    OSError
        When the folder cannot be written (disk full).
    """
    from washfit.io import list_runs
    from washfit.simulate import simulate_campaign

    simulate_campaign(scale_config(n_runs, megabytes_per_run), folder, progress=progress)
    return list_runs(folder)[:n_runs]


def fit_slope(x, y):
    """Least-squares slope of log(y) against log(x).

    Parameters
    ----------
    x, y : sequence of float
        Positive values (at least two distinct x). [any]

    Returns
    -------
    float
        d log y / d log x. [1]

    Raises
    ------
    ValueError
        With fewer than two distinct x or a value <= 0.
    """
    if len(set(x)) < 2 or min(x) <= 0 or min(y) <= 0:
        raise ValueError(
            f"a log-log slope needs two distinct positive x and positive y, got {x}, {y}"
        )
    lx, ly = [math.log(v) for v in x], [math.log(v) for v in y]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)


def _affine(x, y):
    # Least-squares t = a + b x: (a, b).
    mx, my = sum(x) / len(x), sum(y) / len(y)
    b = sum((u - mx) * (v - my) for u, v in zip(x, y)) / sum((u - mx) ** 2 for u in x)
    return my - b * mx, b


def _check_space(tmp, n_runs, megabytes_per_run):
    """Refuse (SystemExit 2 with the numbers) when `tmp` cannot hold the campaign with a margin."""
    need = n_runs * megabytes_per_run * 1e6 * 1.2 + 1e9  # + the outputs and the others' work
    free = shutil.disk_usage(tmp).free
    if free < need:
        raise SystemExit(
            f"benchmarks.scale: {tmp} has {free / 1e9:.1f} GB free; "
            f"{n_runs} runs of {megabytes_per_run} MB need {need / 1e9:.1f} GB "
            "(use --tmp DIR, fewer --runs or a smaller --megabytes-per-run)"
        )
    return free


def _subset(files, n, folder):
    """A folder of symlinks to the first `n` run files (n / 5 whole blocks); its size [bytes]."""
    folder.mkdir()
    for f in files[:n]:
        os.symlink(f, folder / Path(f).name)
    return sum(os.path.getsize(f) for f in files[:n])


def _analyze(folder, out, executor, workers):
    """One ``washfit analyze`` in a fresh process: wall, peak RSS, stages, runs.csv digest."""
    from washfit.records.results import Summary

    load = os.getloadavg()[0]
    wall, own, kids = measured_analyze(
        folder, out, "--tier", "fast", "--executor", executor, "--workers", str(workers)
    )
    summary = Summary.read(Path(out) / "summary.json")
    stages = {k: float(s.get("elapsed", 0.0)) for k, s in summary.stages.items()}
    runs_stage = stages["runs"]
    rec = {
        "executor": executor,
        "workers": workers,
        "wall_s": wall,
        "runs_stage_s": runs_stage,
        "serial_s": wall - runs_stage,
        "serial_fraction": (wall - runs_stage) / wall,
        "stages_s": stages,
        "outside_stages_s": wall - sum(stages.values()),
        "peak_rss_main_mb": own,
        "peak_rss_largest_child_mb": kids,
        "counts": dict(summary.counts),
        "load_before": load,
        "load_after": os.getloadavg()[0],
        "runs_csv_sha256": hashlib.sha256((Path(out) / "runs.csv").read_bytes()).hexdigest(),
    }
    shutil.rmtree(out)
    return rec


def _print_measure(n, rec):
    print(
        f"  {n:5d} runs  {rec['executor']:9s} x{rec['workers']}  wall {rec['wall_s']:7.2f} s  "
        f"per-run stage {rec['runs_stage_s']:7.2f} s  "
        f"serial {100 * rec['serial_fraction']:4.1f} %  "
        f"main RSS {rec['peak_rss_main_mb']:5.0f} MB  load {rec['load_before']:.1f}",
        flush=True,
    )


def bench_scale(files, tmp, sizes, executors=("processes", "dask"), workers=2, calibrate=3_000_000):
    """Analyse the first N of `files` for every N of `sizes` on each executor, then 1 worker.

    Parameters
    ----------
    files : list of pathlib.Path
        The campaign's run files in block order. [-]
    tmp : pathlib.Path
        Scratch folder (subset folders and outputs, removed as it goes). [-]
    sizes : sequence of int
        Campaign sizes [runs], each at most ``len(files)``. [-]
    executors : sequence of str
        ``processes`` and / or ``dask``. [-]
    workers : int
        Workers of the parallel runs; the largest size is also run with 1. [-]
    calibrate : int
        Loop length of the machine's speed-up measurement (:func:`machine_speedup`). [-]

    Returns
    -------
    dict
        ``sizes`` (per size: runs, bytes, and a measurement per executor), ``one_worker`` (per
        executor, on the largest size), ``machine_speedup`` (before, after) and the derived
        ``summary`` (:func:`summarize`).

    Raises
    ------
    ValueError
        When a size exceeds the campaign.
    RuntimeError
        When an analysis fails.
    """
    if max(sizes) > len(files):
        raise ValueError(f"size {max(sizes)} exceeds the campaign's {len(files)} runs")
    calib = [machine_speedup(workers, n=calibrate)]
    per_size, folders = [], {}
    for n in sorted(sizes):  # sizes interleaved with the executors: the load drifts evenly
        folders[n] = tmp / f"runs-{n}"
        size = _subset(files, n, folders[n])
        entry = {"runs": n, "bytes": size, "measurements": {}}
        for ex in executors:
            rec = _analyze(folders[n], tmp / f"out-{n}-{ex}", ex, workers)
            entry["measurements"][ex] = rec
            _print_measure(n, rec)
        per_size.append(entry)
    largest = max(sizes)
    one = {}
    for ex in executors:
        one[ex] = _analyze(folders[largest], tmp / f"out-{largest}-{ex}-1", ex, 1)
        _print_measure(largest, one[ex])
    calib.append(machine_speedup(workers, n=calibrate))
    res = {
        "workers": workers,
        "executors": list(executors),
        "sizes": per_size,
        "one_worker": one,
        "machine_speedup": calib,
    }
    res["summary"] = summarize(res)
    return res


def summarize(res):
    """Slopes, affine fits, memory growth, serial fractions, speed-ups and checks of a bench.

    Parameters
    ----------
    res : dict
        What :func:`bench_scale` measured (``sizes``, ``one_worker``, ``workers``). [-]

    Returns
    -------
    dict
        Per executor: ``slope_wall``, ``slope_runs_stage`` (against bytes) and
        ``slope_wall_upper`` (the wall time's, all sizes but the smallest; None with < 3) [1],
        ``fixed_s`` and ``s_per_gb`` of the affine fit of the wall time, ``rss_main_mb`` per size,
        ``rss_growth_mb_per_1000_runs``, ``serial_fraction`` per size, ``speedup_wall`` and
        ``speedup_runs_stage`` (1 worker over ``workers``, largest size); and
        ``runs_csv_identical`` (every executor and worker count gave the same runs.csv per size).
    """
    sizes = res["sizes"]
    gb = [s["bytes"] / 1e9 for s in sizes]
    runs = [s["runs"] for s in sizes]
    out = {"executors": {}}
    for ex in res["executors"]:
        m = [s["measurements"][ex] for s in sizes]
        wall = [r["wall_s"] for r in m]
        stage = [r["runs_stage_s"] for r in m]
        rss = [r["peak_rss_main_mb"] for r in m]
        fixed, per_gb = _affine(gb, wall)
        one, par = res["one_worker"][ex], m[-1]
        out["executors"][ex] = {
            "slope_wall": fit_slope(gb, wall),
            "slope_runs_stage": fit_slope(gb, stage),
            # without the smallest size, where the fixed cost weighs most (None: < 3 sizes)
            "slope_wall_upper": fit_slope(gb[1:], wall[1:]) if len(gb) > 2 else None,
            "fixed_s": fixed,
            "s_per_gb": per_gb,
            "rss_main_mb": rss,
            "rss_growth_mb_per_1000_runs": 1000 * _affine(runs, rss)[1],
            "serial_fraction": [r["serial_fraction"] for r in m],
            "speedup_wall": one["wall_s"] / par["wall_s"],
            "speedup_runs_stage": one["runs_stage_s"] / par["runs_stage_s"],
        }
    digests = [{r["runs_csv_sha256"] for r in s["measurements"].values()} for s in sizes]
    digests[-1] |= {r["runs_csv_sha256"] for r in res["one_worker"].values()}
    out["runs_csv_identical"] = all(len(d) == 1 for d in digests)
    return out


def markdown(res, meta):
    """The page's body: a row per size and executor, then slopes, fits, memory and speed-ups.

    Parameters
    ----------
    res : dict
        :func:`bench_scale`'s result. [-]
    meta : dict
        The campaign: ``runs``, ``bytes``, ``megabytes_per_run``, ``simulate_s``, ``cpus``. [-]

    Returns
    -------
    str
    """
    sm, w = res["summary"], res["workers"]
    lines = [
        (
            f"A simulated campaign of {meta['runs']} runs, {meta['bytes'] / 1e9:.2f} GB of TDMS "
            f"(~{meta['megabytes_per_run']} MB a run; {_origin(meta)}), analysed with `washfit "
            "analyze --tier fast --no-report` in a fresh process per measurement, on "
            f"{meta['cpus']} CPUs (load average beside each row). Serial = wall time outside the "
            "per-run stage."
        ),
        "",
        (
            "| runs | GB | executor | workers | wall [s] | per-run stage [s] | serial [s] | "
            "serial [%] | main peak RSS [MB] | largest worker [MB] | load |"
        ),
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    exs = res["executors"]  # in the order measured (the JSON's keys are sorted)
    rows = [(s, s["measurements"][ex]) for s in res["sizes"] for ex in exs]
    rows += [(res["sizes"][-1], res["one_worker"][ex]) for ex in exs]
    for s, r in rows:
        lines.append(
            f"| {s['runs']} | {s['bytes'] / 1e9:.2f} | {r['executor']} | {r['workers']} | "
            f"{r['wall_s']:.1f} | {r['runs_stage_s']:.1f} | {r['serial_s']:.1f} | "
            f"{100 * r['serial_fraction']:.1f} | {r['peak_rss_main_mb']:.0f} | "
            f"{r['peak_rss_largest_child_mb']:.0f} | {r['load_before']:.1f}-{r['load_after']:.1f} |"
        )
    lines += [
        "",
        (
            "| executor | log-log slope, wall (target 0.9-1.1) | slope, wall, all but the "
            "smallest size | slope, per-run stage | "
            "affine fit of the wall time | main RSS growth per 1000 runs | serial part, "
            f"largest size (target < 15 %) | speed-up 1 -> {w} workers, wall (per-run stage) |"
        ),
        "|---|---:|---:|---:|---|---:|---:|---|",
    ]
    for ex in exs:
        e = sm["executors"][ex]
        upper = "-" if e.get("slope_wall_upper") is None else f"{e['slope_wall_upper']:.3f}"
        lines.append(
            f"| {ex} | {e['slope_wall']:.3f} | {upper} | {e['slope_runs_stage']:.3f} | "
            f"{e['fixed_s']:.1f} s + {e['s_per_gb']:.1f} s/GB | "
            f"{e['rss_growth_mb_per_1000_runs']:+.0f} MB | "
            f"{100 * e['serial_fraction'][-1]:.1f} % | "
            f"{e['speedup_wall']:.2f}x ({e['speedup_runs_stage']:.2f}x) |"
        )
    calib = res["machine_speedup"]
    lines += [
        "",
        (
            f"The machine's own speed-up with {w} processes on pure CPU work: "
            f"{calib[0]:.2f}x before, {calib[1]:.2f}x after."
        ),
        (
            "runs.csv identical across executors and worker counts at every size: "
            f"{'yes' if sm['runs_csv_identical'] else 'NO'}."
        ),
        "",
        "Serial stages of the largest size (seconds): " + _stage_line(res),
        "",
    ]
    return "\n".join(lines)


def _origin(meta):
    # Older JSONs (no "simulated"): simulated by the bench into its temporary folder.
    how = (
        "simulated beforehand into the --keep folder, found there"
        if not meta.get("simulated", True)
        else f"simulated in {meta['simulate_s']:.0f} s"
    )
    return how + (", kept" if meta.get("kept") else ", deleted after")


def _stage_line(res):
    parts = []
    for ex in res["executors"]:
        r = res["sizes"][-1]["measurements"][ex]
        st = {k: v for k, v in r["stages_s"].items() if k != "runs"}
        st["start-up and summary (outside the stages)"] = r["outside_stages_s"]
        parts.append(f"{ex}: " + ", ".join(f"{k} {v:.2f}" for k, v in st.items() if v >= 0.005))
    return "; ".join(parts)


def _parser():
    p = _page.parser(__doc__, "python -m " + MODULE)
    _page.add_output_arguments(p, "10 runs of 50 kB, sizes 5 and 10")
    p.add_argument("--runs", type=int, default=None, help="runs to simulate (default 1000)")
    p.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=None,
        metavar="N",
        help="campaign sizes analysed (default 125 250 500 1000)",
    )
    p.add_argument(
        "--megabytes-per-run",
        type=float,
        default=None,
        metavar="MB",
        help="approximate size of one run (default 3)",
    )
    p.add_argument(
        "--workers", type=int, default=2, help="workers of the parallel runs (default 2)"
    )
    p.add_argument(
        "--executors",
        nargs="+",
        default=["processes", "dask"],
        choices=["processes", "dask"],
        help="executors (default both)",
    )
    p.add_argument(
        "--tmp",
        type=Path,
        default=None,
        metavar="DIR",
        help="where the campaign is simulated (default the system's temporary folder)",
    )
    p.add_argument(
        "--keep",
        type=Path,
        default=None,
        metavar="DIR",
        help="simulate the campaign into DIR and keep it (reused when it holds runs)",
    )
    p.add_argument(
        "--from-json",
        type=Path,
        default=None,
        metavar="FILE",
        help="measure nothing: recompute the summary and draw the page again from a JSON this "
        "study wrote",
    )
    return p


def _settings(args):
    q = args.quick
    runs = args.runs or (QUICK["runs"] if q else 1000)
    sizes = tuple(args.sizes or (QUICK["sizes"] if q else (125, 250, 500, 1000)))
    mb = args.megabytes_per_run or (QUICK["megabytes_per_run"] if q else 3.0)
    if max(sizes) > runs or min(sizes) < 1 or len(set(sizes)) < 2:
        raise SystemExit(
            f"benchmarks.scale: --sizes {sizes} must be two or more distinct "
            f"sizes between 1 and --runs {runs}"
        )
    return runs, sizes, mb


def main(argv=None):
    """``python -m benchmarks.scale``: run the sweep (or redraw its page); print the page."""
    args = _parser().parse_args(argv)
    if args.from_json is not None:
        record = _page.read_record(args.from_json)
        record["results"]["summary"] = summarize(record["results"])
    else:
        runs, sizes, mb = _settings(args)
        prov = _page.start(MODULE, argv)
        base = args.tmp or Path(tempfile.gettempdir())
        with tempfile.TemporaryDirectory(prefix="washfit-benchmarks-scale-", dir=base) as tmp:
            tmp = Path(tmp)
            files, meta = _campaign(args.keep or tmp / "campaign", runs, mb, kept=bool(args.keep))
            res = bench_scale(
                files,
                tmp,
                sizes,
                tuple(args.executors),
                args.workers,
                calibrate=300_000 if args.quick else 3_000_000,
            )
        res["campaign"] = meta
        record = {"page": NAME, "provenance": _page.finish(prov), "results": res}
    res = record["results"]
    paths = _page.write_page(
        _page.out_folder(args), NAME, TITLE, MODULE, markdown(res, res["campaign"]), record
    )
    print("\n" + paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, paths.values())))
    return 0


def _campaign(folder, runs, mb, kept=False):
    """The run files of the scale campaign in `folder` (simulated unless it already holds them)."""
    from washfit.io import list_runs

    t0 = time.perf_counter()
    files = list_runs(folder)[:runs] if Path(folder).is_dir() else []
    simulated = len(files) < runs
    if simulated:
        free = _check_space(Path(folder).parent, runs, mb)
        print(
            f"{Path(folder).parent}: {free / 1e9:.0f} GB free; simulating {runs} runs of "
            f"~{mb} MB ...",
            flush=True,
        )
        files = simulate_scale_campaign(folder, runs, mb, progress=_sim_progress)
    meta = {
        "runs": len(files),
        "bytes": sum(os.path.getsize(f) for f in files),
        "megabytes_per_run": mb,
        "simulate_s": time.perf_counter() - t0,
        "simulated": simulated,
        "kept": kept,
        "cpus": os.cpu_count(),
    }
    print(
        f"campaign: {len(files)} runs, {meta['bytes'] / 1e9:.2f} GB ({meta['simulate_s']:.0f} s "
        "to simulate or find)",
        flush=True,
    )
    return files, meta


def _sim_progress(i, n, run_id):
    if i % 100 == 0 or i == n:
        print(f"  simulated {i}/{n} ({run_id})", flush=True)


if __name__ == "__main__":
    sys.exit(main())
