"""``washfit bench campaign``: what a campaign analysis costs, against reading its files.

Measures, on a simulated campaign of about 60 runs and 80 MB (or a folder given with
``--campaign``), each in a fresh process so that imports count as a user sees them:

- ``bare read``: a Python process that imports the libraries a tier's ``washfit analyze`` loaded
  (the third-party packages its timed run reported, :data:`IMPORTS_ENV`) and reads every raw
  file (npTDMS for TDMS, pandas + json for CSV + sidecar, netCDF4 for netCDF): each tier is
  compared with the floor of its own imports (the fast tier loads neither lmfit nor scipy.stats,
  the accurate tier both). The bare read with every library washfit may load (numpy, scipy,
  pandas, lmfit, xarray, netCDF4, matplotlib, npTDMS, jsonschema), the baseline of earlier
  versions, is timed too;
- ``washfit analyze --tier fast --no-report`` (serial), which issue 18 expects to be bound by
  reading the files (target: at most 1.5x the bare read; the accurate tier 2.5x);
- the same with ``--executor processes --workers 2`` (target: at least 1.6x faster), and both
  again with ``--tier accurate`` (its extra cost);
- peak resident memory of the fast tier on a quarter of the runs and on all of them (serial), and
  of the main process and largest worker with 2 workers: memory is one run at a time per worker;
- optionally (``--with-report``) the report stage, which is the report issue's cost.

Wall times of the whole command and of its per-run stage (from summary.json) are both reported;
the best of ``--repeat`` runs is kept, with the machine's load average (a shared machine cannot
show a parallel speed-up). Times are printed, never asserted.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from washfit.records.results import Summary

__all__ = ["bare_read_script", "measure", "register", "run"]

# The third-party packages a process imported (top level, and scipy's subpackages, which load
# lazily and cost most of scipy), printed at its end: the bench compares the two processes'.
IMPORTED = r"""
def _imported():
    import sys
    names = set()
    for m in list(sys.modules):
        top = m.split(".")[0]
        if top in sys.stdlib_module_names or top.startswith("_") or top == "washfit":
            continue
        names.add(".".join(m.split(".")[:2]) if top == "scipy" and m.count(".") >= 1 and
                  not m.split(".")[1].startswith("_") else top)
    return " ".join(sorted(names))
"""

#: Environment variable of the bare read: the packages to import (space-separated, as
#: :func:`imported` lists them); unset, :data:`ALL_LIBRARIES`.
IMPORTS_ENV = "WASHFIT_BENCH_IMPORTS"
#: Every library washfit may load: the bare read's imports before it matched each tier's.
ALL_LIBRARIES = "numpy scipy pandas lmfit xarray netCDF4 matplotlib nptdms jsonschema"

BARE_READ = (
    IMPORTED
    + r"""
import importlib, json, os, sys
from pathlib import Path
for _name in os.environ.get("""
    + repr(IMPORTS_ENV)
    + r""", "").split() or """
    + repr(ALL_LIBRARIES.split())
    + r""":
    try:
        importlib.import_module(_name)
    except Exception:  # a package another one vendors, not importable alone: its parent loads it
        pass
total = 0
for name in sys.argv[1:]:
    p = Path(name)
    if p.suffix == ".tdms":
        import nptdms
        f = nptdms.TdmsFile.read(p)
        total += sum(ch[:].size for g in f.groups() for ch in g.channels())
    elif p.suffix == ".csv":
        import pandas
        total += pandas.read_csv(p).size
        side = p.with_suffix(".json")
        if side.exists():
            json.loads(side.read_text())
    elif p.suffix == ".nc":
        import netCDF4
        with netCDF4.Dataset(p) as ds:
            total += sum(v[:].size for v in ds.variables.values())
print(total)
print("IMPORTED", _imported(), file=sys.stderr)
"""
)


# `washfit analyze` in a process that reports its own peak RSS and its largest child's (workers).
PEAK_RSS = (
    IMPORTED
    + r"""
import resource, sys
from washfit.cli import main
code = main(sys.argv[1:])
own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(f"PEAK_RSS_KB {own} {kids}", file=sys.stderr)
print("IMPORTED", _imported(), file=sys.stderr)
sys.exit(code)
"""
)


def imported(proc):
    """The packages a bench process (bare read or :func:`peak_rss`'s) reported importing.

    Parameters
    ----------
    proc : subprocess.CompletedProcess
        The finished process. [-]

    Returns
    -------
    list of str
        Third-party top-level packages and scipy subpackages, sorted; empty when not reported.
    """
    return next(
        (line.split()[1:] for line in proc.stderr.splitlines() if line.startswith("IMPORTED")), []
    )


def peak_rss(folder, out, *extra):
    """Peak resident memory of ``washfit analyze`` on `folder`: (main process, largest worker) [MB].

    Parameters
    ----------
    folder, out : pathlib.Path
        Campaign and output folders. [-]
    *extra : str
        More ``washfit analyze`` options. [-]

    Returns
    -------
    (float, float)
        Peak RSS of the main process and of its largest child process. [MB]

    Raises
    ------
    RuntimeError
        When the command fails.
    """
    return measured_analyze(folder, out, *extra)[1:]


def measured_analyze(folder, out, *extra):
    """One ``washfit analyze --force --no-report`` of `folder` in a fresh process, measured.

    Parameters
    ----------
    folder, out : pathlib.Path
        Campaign and output folders. [-]
    *extra : str
        More ``washfit analyze`` options. [-]

    Returns
    -------
    (float, float, float)
        Wall time [s], peak RSS of the main process and of its largest child process [MB].

    Raises
    ------
    RuntimeError
        When the command fails.
    """
    cmd = [
        sys.executable,
        "-c",
        PEAK_RSS,
        "analyze",
        str(folder),
        "--out",
        str(out),
        "--force",
        "--quiet",
        "--fail-on",
        "never",
        "--no-report",
        *extra,
    ]
    wall, proc = measure(cmd, 1)
    own, kids = next(
        line.split()[1:] for line in proc.stderr.splitlines() if line.startswith("PEAK_RSS_KB")
    )
    return wall, int(own) / 1024, int(kids) / 1024


def _burn(n):
    # Pure-Python CPU work: what the machine's cores give in parallel right now.
    total = 0
    for i in range(n):
        total += i * i
    return total


def machine_speedup(workers=2, n=3_000_000, tasks=8):
    """Speed-up of `workers` processes over one on pure CPU work, as this machine gives it now.

    On a shared machine this, not the core count, bounds any parallel speed-up.

    Parameters
    ----------
    workers : int
        Processes. [-]
    n : int
        Loop length of one task. [-]
    tasks : int
        Number of tasks. [-]

    Returns
    -------
    float
        Serial time over parallel time. [1]
    """
    from concurrent.futures import ProcessPoolExecutor

    t0 = time.perf_counter()
    for _ in range(tasks):
        _burn(n)
    t1 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_burn, [n] * tasks))
    return (t1 - t0) / (time.perf_counter() - t1)


def register(subparsers):
    """Add ``washfit bench campaign``."""
    parser = subparsers.add_parser(
        "campaign",
        help="campaign analysis against reading the files; 2-worker speed-up",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument(
        "--campaign",
        type=Path,
        metavar="DIR",
        help="an existing campaign folder (default: simulate one)",
    )
    parser.add_argument("--runs", type=int, default=60, help="runs to simulate (default 60)")
    parser.add_argument(
        "--megabytes",
        type=float,
        default=80.0,
        help="approximate size of the simulated campaign (default 80)",
    )
    parser.add_argument("--repeat", type=int, default=2, help="best of N (default 2)")
    parser.add_argument(
        "--workers", type=int, default=2, help="workers of the parallel run (default 2)"
    )
    parser.add_argument("--keep", type=Path, metavar="DIR", help="keep the simulated campaign here")
    parser.add_argument(
        "--with-report", action="store_true", help="also time the report stage (HTML + PDF) once"
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    parser.set_defaults(func=run)


def bare_read_script():
    """Return the source of the bare-read process (imports + reading every file)."""
    return BARE_READ


def measure(cmd, repeat, cwd=None, env=None):
    """Run `cmd` `repeat` times; return the best wall time and the last completed process.

    Parameters
    ----------
    cmd : list of str
        Command. [-]
    repeat : int
        Repetitions. [-]
    cwd : path-like, optional
        Working directory. [-]
    env : dict, optional
        Variables added to this process's environment. [-]

    Returns
    -------
    (float, subprocess.CompletedProcess)
        Best wall time [s] and the last run.

    Raises
    ------
    RuntimeError
        When the command fails (exit status other than 0 or 1).
    """
    best, proc = float("inf"), None
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            cwd=cwd,
            check=False,  # 1 is ok
            env=None if env is None else {**os.environ, **env},
        )
        dt = time.perf_counter() - t0
        if proc.returncode not in (0, 1):
            raise RuntimeError(
                f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}"
            )
        best = min(best, dt)
    return best, proc


def _analyze(folder, out, repeat, *extra):
    # Through PEAK_RSS (washfit.cli.main, as `python -m washfit` runs it) to learn its imports.
    cmd = [
        sys.executable,
        "-c",
        PEAK_RSS,
        "analyze",
        str(folder),
        "--out",
        str(out),
        "--force",
        "--quiet",
        "--fail-on",
        "never",
        *extra,
    ]
    best_wall, best_stage, summary = float("inf"), float("inf"), None
    for _ in range(max(repeat, 1)):
        wall, proc = measure(cmd, 1)
        summary = Summary.read(Path(out) / "summary.json")
        best_wall = min(best_wall, wall)
        best_stage = min(best_stage, summary.stages["runs"]["elapsed"])
    return best_wall, best_stage, summary, imported(proc)


def simulate_bench_campaign(folder, n_runs=60, megabytes=80.0, seed=1):
    """Simulate a campaign of about `n_runs` runs and `megabytes` MB into `folder`.

    Parameters
    ----------
    folder : pathlib.Path
        Destination (created). [-]
    n_runs : int
        Number of runs. [-]
    megabytes : float
        Target total size. [MB]
    seed : int
        Simulator seed. [-]

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    ImportError
        When washfit.simulate is not available.
    """
    from washfit.simulate import simulate_campaign

    simulate_campaign(_bench_config(n_runs, megabytes), folder, seed=seed)
    return Path(folder)


def _bench_config(n_runs, megabytes, duration=40.0):
    # Stage scenes only (the free plow's integration would measure the simulator, not the
    # analysis): 4/5 imposed_flat at four omega/omega_c, 1/5 rippled_horizontal, over a grid of
    # plowed masses and velocities; all TDMS. The sample rate sets the size: 6 float32 channels.
    ratios = [0.5, 0.8, 1.25, 2.0]
    n_if_groups = max(1, round(n_runs * 0.8 / len(ratios)))
    n_rh = max(0, n_runs - n_if_groups * len(ratios))
    rate = max(50.0, round(megabytes * 1e6 / (n_runs * duration * 6 * 4)))
    masses = [0.3, 0.45, 0.6, 0.8]
    velocities = [0.2, 0.3, 0.45, 0.6]
    groups = []
    for i in range(n_if_groups):
        groups.append(
            {
                "scene": "imposed_flat",
                "plowed_mass": masses[i % len(masses)],
                "velocity": velocities[(i // len(masses)) % len(velocities)],
                "omega_over_omega_c": ratios,
                "sample_rate": rate,
                "duration": duration,
            }
        )
    if n_rh:
        groups.append(
            {
                "scene": "rippled_horizontal",
                "plowed_mass": 0.6,
                "velocity": 0.3,
                "modes": [20 + 3 * j for j in range(n_rh)],
                "sample_rate": rate,
                "duration": duration,
            }
        )
    # Force sensors at 3 N/V (as in washfit bench tiers): the granular noise of the rippled runs
    # at high omega would clip a 1 N/V channel at the ADC's +-10 V, which the simulator refuses.
    return {
        "campaign": {"name": "bench_campaign", "seed": 1},
        "rig": {"calibrations": {"force_a": {"slope": 3.0}, "force_b": {"slope": 3.0}}},
        "group": groups,
    }


def run(args):
    """Run the benchmark; print the table; return 0."""
    from washfit.io import list_runs

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="washfit-bench-campaign-") as tmp:
        tmp = Path(tmp)
        folder = _campaign_folder(args, tmp)
        files = [str(p) for p in list_runs(folder)]
        size = sum(os.path.getsize(f) for f in files) / 1e6
        largest_mb = max(os.path.getsize(f) for f in files) / 1e6
        print(
            f"campaign: {len(files)} runs, {size:.1f} MB; load average {load_before[0]:.2f} "
            f"on {os.cpu_count()} CPUs",
            flush=True,
        )
        par = ["--executor", "processes", "--workers", str(args.workers)]
        calib = [machine_speedup(args.workers)]
        rows = _time_tiers(folder, tmp, args.repeat, args.workers, par)
        bare = _bare_reads(files, rows, args.repeat)
        rss = _peak_rss_all(folder, files, tmp, args.workers, par)
        report_s = None
        if args.with_report:
            _, _, summary, _ = _analyze(folder, tmp / "report", 1, "--tier", "fast")
            report_s = summary.stages["report"]["elapsed"]
        calib.append(machine_speedup(args.workers))
    load_after = os.getloadavg()
    res = _results(
        rows,
        rss,
        files,
        size,
        largest_mb,
        bare,
        calib,
        report_s,
        args.workers,
        load_before,
        load_after,
    )
    res["imported"] = _imports_compared(bare, rows)
    _print_summary(
        res,
        rows,
        rss,
        len(files),
        size,
        bare,
        calib,
        args.workers,
        load_before,
        load_after,
        report_s,
    )
    if args.json:
        from washfit.core.atomic import write_json

        write_json(args.json, res)
    return 0


def _campaign_folder(args, tmp):
    """The campaign to time: --campaign, or --keep / a simulated one (simulated when empty)."""
    from washfit.io import list_runs

    if args.campaign is not None:
        return args.campaign
    folder = args.keep or tmp / "campaign"
    if not (Path(folder).is_dir() and list_runs(folder)):
        print(
            f"simulating {args.runs} runs (~{args.megabytes:.0f} MB) into {folder} ...", flush=True
        )
        simulate_bench_campaign(folder, args.runs, args.megabytes)
    return folder


def _time_tiers(folder, tmp, repeat, workers, par):
    """Wall and per-run-stage time of each tier, serial and with `workers` processes."""
    rows = {}
    for tier in ("fast", "accurate"):
        for label, extra in (("serial", []), (f"processes x{workers}", par)):
            wall, stage, summary, imports = _analyze(
                folder, tmp / f"{tier}-{len(extra)}", repeat, "--tier", tier, "--no-report", *extra
            )
            rows[(tier, label)] = (wall, stage, summary, imports)
            print(
                f"  {tier:8s} {label:14s} {wall:7.2f} s (per-run stage {stage:.2f} s)", flush=True
            )
    return rows


def _peak_rss_all(folder, files, tmp, workers, par):
    """Peak RSS: a quarter of the campaign against all of it (bounded by one run per worker)."""
    quarter = tmp / "quarter"
    quarter.mkdir()
    for f in files[: max(1, len(files) // 4)]:
        os.symlink(f, quarter / Path(f).name)
    rss = {
        "serial, 1/4 of the runs": peak_rss(quarter, tmp / "rss-q", "--tier", "fast"),
        "serial, all runs": peak_rss(folder, tmp / "rss-a", "--tier", "fast"),
        f"processes x{workers}, all runs": peak_rss(folder, tmp / "rss-p", "--tier", "fast", *par),
    }
    for label, (own, kids) in rss.items():
        print(
            f"  peak RSS, fast {label}: main {own:.0f} MB, largest worker {kids:.0f} MB", flush=True
        )
    return rss


def _bare_reads(files, rows, repeat):
    """The bare read with each serial tier's imports, and with every library.

    Returns ``{label: (seconds, imports)}``.
    """
    out = {}
    for label, imports in (
        ("fast", rows[("fast", "serial")][3]),
        ("accurate", rows[("accurate", "serial")][3]),
        ("all", None),
    ):
        env = None if imports is None else {IMPORTS_ENV: " ".join(imports)}
        wall, proc = measure([sys.executable, "-c", BARE_READ, *files], repeat, env=env)
        out[label] = (wall, imported(proc))
        what = "every library" if imports is None else f"the {label} tier's imports"
        print(f"  bare read, {what:26s} {wall:7.2f} s", flush=True)
    return out


def _imports_compared(bare, rows):
    """What each bare read imported against its serial tier (is the baseline the same imports?)."""
    out = {"bare_read": bare["all"][1]}
    for tier in ("fast", "accurate"):
        got, base = rows[(tier, "serial")][3], bare[tier][1]
        out[tier] = {
            "only_in_analyze": sorted(set(got) - set(base)),
            "only_in_bare_read": sorted(set(base) - set(got)),
        }
    return out


def _results(
    rows, rss, files, size, largest_mb, bare, calib, report_s, workers, load_before, load_after
):
    """The JSON record of the bench (--json)."""
    fs, fp = rows[("fast", "serial")], rows[("fast", f"processes x{workers}")]
    as_, ap = rows[("accurate", "serial")], rows[("accurate", f"processes x{workers}")]
    return {
        "runs": len(files),
        "megabytes": size,
        "cpus": os.cpu_count(),
        "workers": workers,
        "load_average_before": load_before[0],
        "load_average_after": load_after[0],
        "bare_read_s": {k: v[0] for k, v in bare.items()},
        "times_s": {
            f"{t} {l}": {
                "wall": v[0],
                "runs_stage": v[1],
                "stages": {k: s.get("elapsed", 0.0) for k, s in v[2].stages.items()},
            }
            for (t, l), v in rows.items()
        },
        "fast_over_bare_wall": fs[0] / bare["fast"][0],
        "fast_runs_stage_over_bare": fs[1] / bare["fast"][0],
        "accurate_over_bare_wall": as_[0] / bare["accurate"][0],
        "over_bare_all_libraries_wall": {
            "fast": fs[0] / bare["all"][0],
            "accurate": as_[0] / bare["all"][0],
        },
        "speedup_fast_wall": fs[0] / fp[0],
        "speedup_fast_runs_stage": fs[1] / fp[1],
        "speedup_accurate_wall": as_[0] / ap[0],
        "speedup_accurate_runs_stage": as_[1] / ap[1],
        "accurate_over_fast_wall": as_[0] / fs[0],
        "accurate_extra_s": as_[0] - fs[0],
        "report_stage_s": report_s,
        "machine_speedup": calib,
        "peak_rss_mb": {k: {"main": v[0], "largest_worker": v[1]} for k, v in rss.items()},
        # Measured while the campaign existed: a simulated one is gone with the temporary folder.
        "largest_run_mb": largest_mb,
    }


def _print_summary(
    res, rows, rss, n_files, size, bare, calib, workers, load_before, load_after, report_s
):
    """The bench's table and summary lines on stdout."""
    lines = [
        "| measurement | wall [s] | per-run stage [s] |",
        "|---|---:|---:|",
    ]
    for label, key in (
        ("the fast tier's imports", "fast"),
        ("the accurate tier's imports", "accurate"),
        ("every library washfit may load", "all"),
    ):
        lines.append(f"| bare process: {label} + read every file | {bare[key][0]:.2f} | |")
    for (t, l), v in rows.items():
        lines.append(f"| analyze --tier {t} --no-report, {l} | {v[0]:.2f} | {v[1]:.2f} |")
    imp = res["imported"]

    def names(tier, key):
        return " ".join(imp[tier][key]) or "-"

    every = res["over_bare_all_libraries_wall"]
    lines += [
        "",
        (
            f"{n_files} runs, {size:.1f} MB, {os.cpu_count()} CPUs, load average "
            f"{load_before[0]:.2f} before, {load_after[0]:.2f} after"
        ),
        (
            f"fast / bare read with its imports: {res['fast_over_bare_wall']:.2f}x whole command, "
            f"{res['fast_runs_stage_over_bare']:.2f}x per-run stage alone   (target <= 1.5x)"
        ),
        (
            f"accurate / bare read with its imports: {res['accurate_over_bare_wall']:.2f}x whole "
            "command   (target <= 2.5x)"
        ),
        (
            f"against the bare read with every library: fast {every['fast']:.2f}x, accurate "
            f"{every['accurate']:.2f}x"
        ),
        (
            f"imported by analyze and not by its bare read: fast {names('fast', 'only_in_analyze')}"
            f"; accurate {names('accurate', 'only_in_analyze')}; by the bare reads only: fast "
            f"{names('fast', 'only_in_bare_read')}; accurate "
            f"{names('accurate', 'only_in_bare_read')}"
        ),
        (
            f"the machine's own speed-up with {workers} processes on pure CPU work: "
            f"{calib[0]:.2f}x before, {calib[1]:.2f}x after"
        ),
        (
            f"speed-up with {workers} workers: fast {res['speedup_fast_wall']:.2f}x whole command "
            f"({res['speedup_fast_runs_stage']:.2f}x per-run stage); accurate "
            f"{res['speedup_accurate_wall']:.2f}x ({res['speedup_accurate_runs_stage']:.2f}x)   "
            "(target >= 1.6x)"
        ),
        (
            f"accurate tier's extra cost: {res['accurate_extra_s']:.2f} s "
            f"({res['accurate_over_fast_wall']:.2f}x the fast tier), serial"
        ),
        f"peak RSS (fast tier; largest run file {res['largest_run_mb']:.1f} MB): "
        + "; ".join(f"{k}: main {v[0]:.0f} MB, worker {v[1]:.0f} MB" for k, v in rss.items()),
    ]
    if report_s is not None:
        lines.append(f"report stage (HTML + PDF): {report_s:.2f} s")
    print("\n" + "\n".join(lines) + "\n")
