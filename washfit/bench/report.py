"""``washfit bench report``: what the report stage costs, against the analysis, on the example.

Each repeat is a fresh process (imports count as a user sees them) that runs, on the shipped
example campaign (or ``--campaign``):

1. ``washfit analyze --force --no-report``: the analysis (scan, hash, runs, laws, stability),
   wall and CPU time, and its stages' times from summary.json;
2. the report stage as ``washfit analyze`` runs it: the imports it adds, then
   :func:`washfit.report.build_report` on the results just written with one worker process,
   and again with none (the order of the two alternates between repeats; the default picks a
   worker only when the load average leaves a CPU idle, and is recorded),
   wall time and CPU time of this process and of its workers; the report stage's time is the
   imports' plus the build's;
3. once, where the report's time goes: drawing the figures, their PNGs (which lay them out),
   the PDF's text and figure pages and the fonts' embedding (text laid out and fonts subset as
   the report's PDF does), with TrueType (Type 42) fonts as the report has them and with Type 3
   fonts.

The reports built with and without workers are checked to be the same bytes. The medians over
``--repeat`` are reported with the machine's load average; on a shared machine wall times depend
on the load, CPU times less so. Times are printed, never asserted.

``--load N`` (default: one per CPU) starts N processes that burn a CPU each for the whole
measurement, as another user's job would: the analysis and the report then compete with them
for every core, and the ratio report / analysis of each repeat is reported (median and range),
for the report without workers, with one, and as :func:`washfit.report.build_report` chooses
by default. ``--load 0`` measures on the machine as it is.

Results: ``reports/bench_report.json`` and ``reports/bench_report.md``.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["bench", "markdown", "register", "run"]

EXAMPLE = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign"

# One repeat, in a fresh process: analysis, then the report with and without workers.
_DRIVER = r"""
import hashlib, json, os, sys, time
from pathlib import Path

def clock():
    t = os.times()
    return time.perf_counter(), t.user + t.system, t.children_user + t.children_system

def since(start):
    now = clock()
    return {"wall": now[0] - start[0], "cpu": now[1] - start[1], "workers_cpu": now[2] - start[2]}

campaign, out, order = sys.argv[1], Path(sys.argv[2]), json.loads(sys.argv[3])
from washfit.cli import main
start = clock()
code = main(["analyze", campaign, "--out", str(out), "--force", "--quiet", "--no-report",
             "--fail-on", "never"])
rec = {"code": code, "analysis": since(start)}
rec["stages"] = {k: v.get("elapsed") for k, v in
                 json.loads((out / "summary.json").read_text())["stages"].items()}
start = clock()
# What the report stage imports (matplotlib, the figures, the design section's simulator).
import washfit.design.campaign, washfit.simulate
from washfit.report import build_report, figures, html, pdf, render, tables
rec["report_imports"] = since(start)
rec["default_workers"] = render.default_workers()
workers = {"worker": 1, "serial": 0, "default": None}
for name in order:
    start = clock()
    build_report(out, workers=workers[name])
    rec[name] = since(start)
    rec[name]["sha256"] = hashlib.sha256((out / "report.pdf").read_bytes()
                                         + (out / "report.html").read_bytes()).hexdigest()
print("BENCH_JSON " + json.dumps(rec))
"""

# Where the report's time goes (one process, serial): CPU and wall of each part.
_PARTS = r"""
import json, os, sys, time
import matplotlib
from matplotlib.backends.backend_pdf import PdfPages
from washfit.report import pdf as P
from washfit.report.figures import all_figures
from washfit.report.load import load_results
from washfit.report.render import render_png
from washfit.report.tables import build_sections, Section

def timed(fn, *a):
    t0, c0 = time.perf_counter(), time.process_time()
    r = fn(*a)
    return r, {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0}

out = sys.argv[1]
import washfit.report.figures  # imports are not a part
res = load_results(out)
rec = {}
figs, rec["draw the figures"] = timed(all_figures, res)
figs = [f for f in figs if f.ok]
sections, rec["build the text"] = timed(build_sections, res)
_, rec["PNGs (lays each figure out)"] = timed(lambda: [render_png(f.figure) for f in figs])
pages = [pg for s in sections.values() for pg in P._paginate(P._section_lines(s))]
for fonttype in (42, 3):
    if fonttype != 42:  # the figures again, as the report has them before its PDF
        figs = [f for f in all_figures(res) if f.ok]
        [render_png(f.figure) for f in figs]
    # As the report writes its PDF: text laid out without outlines, fonts subset lean.
    with matplotlib.rc_context({"pdf.fonttype": fonttype}), P._lean_text_layout(), \
            P._lean_font_subsets():
        pdf = PdfPages(os.path.join(out, f"parts_{fonttype}.pdf"))
        _, rec[f"PDF text pages, Type {fonttype}"] = timed(
            lambda: [pdf.savefig(P._draw_text_page(pg)) for pg in pages])
        _, rec[f"PDF figure pages, Type {fonttype}"] = timed(
            lambda: [pdf.savefig(P._place_figure(f)) for f in figs])
        _, rec[f"PDF fonts embedded, Type {fonttype}"] = timed(pdf.close)
rec["_counts"] = {"figures": len(figs), "text_pages": len(pages),
                  "text_lines": sum(len(pg) for pg in pages)}
print("BENCH_JSON " + json.dumps(rec))
"""


def register(subparsers):
    """Add ``washfit bench report``."""
    p = subparsers.add_parser(
        "report",
        help="the report stage against the analysis on the example campaign",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--campaign",
        type=Path,
        default=EXAMPLE,
        metavar="DIR",
        help="campaign folder (default: the shipped example campaign)",
    )
    p.add_argument(
        "--repeat", type=int, default=3, help="repeats, each a fresh process (default 3)"
    )
    p.add_argument(
        "--load",
        type=int,
        default=None,
        metavar="N",
        help="CPU-burning processes run during the measurement (default: one per CPU; 0: none)",
    )
    p.add_argument("--out", default="reports", help="folder of the results (default reports/)")
    p.set_defaults(func=run)


# One busy CPU: another user's job, as far as the scheduler can tell.
_BURN = "while True:\n    pass\n"


@contextlib.contextmanager
def cpu_load(n):
    """`n` processes that each keep one CPU busy while the block runs (stopped on leaving it).

    Parameters
    ----------
    n : int
        Processes. [1]

    Yields
    ------
    list of subprocess.Popen
        The processes.
    """
    procs = []
    try:
        for _ in range(int(n)):
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", _BURN],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        time.sleep(0.5 if procs else 0)  # let them start burning
        yield procs
    finally:
        for proc in procs:  # only these processes, by their handles
            proc.kill()
        for proc in procs:
            proc.wait()


def _child(script, *args):
    # A fresh Python running `script`, its one BENCH_JSON line parsed.
    proc = subprocess.run(
        [sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True, check=False
    )
    lines = [x for x in proc.stdout.splitlines() if x.startswith("BENCH_JSON ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"bench report: the child process failed:\n{proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("BENCH_JSON ") :])


#: The report builds of each repeat: one worker process, none, and build_report's default.
_BUILDS = ("worker", "serial", "default")


def _median(recs, key, field):
    return float(np.median([r[key][field] for r in recs]))


def bench(campaign=EXAMPLE, repeat=3, load=None):
    """Measure the analysis and the report stage on `campaign`, `repeat` times.

    Parameters
    ----------
    campaign : path-like
        A campaign folder. [-]
    repeat : int
        Repeats, each in a fresh process. [1]
    load : int, optional
        CPU-burning processes running during the measurement (:func:`cpu_load`); default one per
        CPU. [1]

    Returns
    -------
    dict
        Per repeat and as medians: wall and CPU times [s] of the analysis and of the report with
        one worker process, with none and with the default; the ratio report / analysis per
        repeat [1]; the report's parts [s]; the load average before and after; whether every
        report was the same bytes.

    Raises
    ------
    RuntimeError
        When a child process fails.
    """
    campaign = Path(campaign).resolve()
    load = os.cpu_count() if load is None else int(load)
    load0 = os.getloadavg()
    recs = []
    with tempfile.TemporaryDirectory(prefix="washfit-bench-report-") as tmp:
        out = Path(tmp) / "out"
        with cpu_load(load):
            for i in range(int(repeat)):
                order = ["worker", "serial", "default"]
                order = order if i % 2 == 0 else order[::-1]
                recs.append(_child(_DRIVER, campaign, out, json.dumps(order)))
                last = recs[-1]
                print(
                    f"repeat {i + 1}: analysis {last['analysis']['wall']:.1f} s, report "
                    f"imports {last['report_imports']['wall']:.1f} s + build "
                    f"{last['serial']['wall']:.1f} s without a worker, "
                    f"{last['worker']['wall']:.1f} s with one, {last['default']['wall']:.1f} s "
                    "by default",
                    file=sys.stderr,
                )
            parts = _child(_PARTS, out)
            load1 = os.getloadavg()
    # Within a repeat (the same results) the reports must be the same bytes; across
    # repeats summary.json's times differ, and so do the reports.
    same = all(r[k]["sha256"] == r["serial"]["sha256"] for r in recs for k in _BUILDS)
    for rec in recs:  # the report stage: its imports, then the build
        for key in _BUILDS:
            rec[f"{key}_stage"] = {
                f: rec["report_imports"][f] + rec[key][f] for f in ("wall", "cpu", "workers_cpu")
            }
            rec[f"{key}_over_analysis_wall"] = rec[f"{key}_stage"]["wall"] / rec["analysis"]["wall"]
    med = {
        key: {f: _median(recs, key, f) for f in ("wall", "cpu", "workers_cpu")}
        for key in ("analysis", "report_imports", *(f"{k}_stage" for k in _BUILDS))
    }
    ratios = {key: [r[f"{key}_over_analysis_wall"] for r in recs] for key in _BUILDS}
    return {
        "campaign": str(campaign),
        "repeat": int(repeat),
        "cpus": os.cpu_count(),
        "load_processes": load,
        "default_workers": [r["default_workers"] for r in recs],
        "load_before": list(load0),
        "load_after": list(load1),
        "median": med,
        "report_over_analysis_wall_per_repeat": ratios,
        "report_over_analysis_wall_median": {k: float(np.median(v)) for k, v in ratios.items()},
        "worker_report_over_analysis_wall": med["worker_stage"]["wall"] / med["analysis"]["wall"],
        "worker_report_over_analysis_cpu": med["worker_stage"]["cpu"] / med["analysis"]["cpu"],
        "serial_report_over_analysis_wall": med["serial_stage"]["wall"] / med["analysis"]["wall"],
        "serial_report_over_analysis_cpu": med["serial_stage"]["cpu"] / med["analysis"]["cpu"],
        "same_bytes": same,
        "repeats": recs,
        "parts": parts,
    }


def markdown(r):
    """The results as Markdown.

    Parameters
    ----------
    r : dict
        From :func:`bench`.

    Returns
    -------
    str
    """
    m = r["median"]

    def row(name, key):
        x = m[key]
        extra = f"{x['workers_cpu']:.2f}" if key in ("worker_stage", "default_stage") else "–"
        return f"| {name} | {x['wall']:.2f} | {x['cpu']:.2f} | {extra} |"

    load = (
        ", ".join(f"{x:.1f}" for x in r["load_before"])
        + " → "
        + ", ".join(f"{x:.1f}" for x in r["load_after"])
    )
    ratio = r["report_over_analysis_wall_per_repeat"]

    def spread(key):
        v = ratio[key]
        return f"{np.median(v):.2f}× (repeats {', '.join(f'{x:.2f}' for x in v)})"

    busy = (
        f"with {r['load_processes']} CPU-burning process(es) running throughout (another "
        "user's jobs, one per CPU by default)"
        if r["load_processes"]
        else "with no load added"
    )
    lines = [
        "# washfit bench report",
        "",
        (
            f"The report stage against the analysis on `{Path(r['campaign']).name}`, medians of "
            f"{r['repeat']} fresh processes ({r['cpus']} CPUs; {busy}; load average {load})."
        ),
        "",
        "| stage | wall [s] | CPU of this process [s] | CPU of the workers [s] |",
        "|---|---|---|---|",
        row("analysis (`washfit analyze --no-report`)", "analysis"),
        row("report stage, no worker", "serial_stage"),
        row("report stage, one worker process", "worker_stage"),
        row("report stage, as build_report chooses", "default_stage"),
        row("of which the report's imports", "report_imports"),
        "",
        (
            "The report stage is its imports (matplotlib, the report's modules) plus the build "
            "(`washfit.report.build_report`)."
        ),
        "",
        (
            "Report over analysis (wall, per repeat, each against its own analysis): no worker "
            f"{spread('serial')}; one worker {spread('worker')}; as build_report chooses "
            f"{spread('default')}. The default started "
            f"{', '.join(map(str, r['default_workers']))} worker(s) in the repeats (one on two "
            "CPUs or more, more only while the load average leaves CPUs idle). Wall times on a "
            "machine that others load too vary with their load: compare the ratios of one "
            "repeat. "
            f"The reports of a repeat were the same bytes: {'yes' if r['same_bytes'] else 'NO'}."
        ),
        "",
        "## Where the report's time goes (one process, no worker)",
        "",
        "| part | wall [s] | CPU [s] |",
        "|---|---|---|",
    ]
    for name, x in r["parts"].items():
        if not name.startswith("_"):
            lines.append(f"| {name} | {x['wall']:.2f} | {x['cpu']:.2f} |")
    c = r["parts"]["_counts"]
    lines += [
        "",
        (
            f"{c['figures']} figures, {c['text_pages']} text pages ({c['text_lines']} lines). "
            "No figure is saved with a tight bounding box (constrained layout places them)."
        ),
    ]
    return "\n".join(lines) + "\n"


def run(args):
    """Run the bench and write ``bench_report.json`` and ``bench_report.md`` into ``args.out``.

    Parameters
    ----------
    args : argparse.Namespace
        ``campaign``, ``repeat``, ``load``, ``out``.

    Returns
    -------
    int
        0.

    Raises
    ------
    RuntimeError
        When a child process fails.
    """
    from washfit.core.atomic import write_json, write_text

    r = bench(args.campaign, args.repeat, getattr(args, "load", None))
    text = markdown(r)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "bench_report.json", r)
    write_text(out / "bench_report.md", text)
    print(text)
    return 0
