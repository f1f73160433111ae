"""``washfit analyze``: a campaign folder of raw runs to constants, stability and a report.

Exit status: 0 when no run failed (see ``--fail-on``), 1 when some did or when the environment
stopped the campaign (output folder not writable, disk full), 2 for a usage error (bad option, no
such campaign folder or no runs in it, output folder inside the campaign folder, --executor dask
without dask.distributed installed).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from washfit.campaign.choices import EXECUTORS, FAIL_ON, TIERS
from washfit.campaign.lock import FolderBusy
from washfit.core.docs import fill_doc

log = logging.getLogger("washfit.campaign")


def register(subparsers):
    """Add the ``analyze`` subcommand."""
    parser = subparsers.add_parser(
        "analyze",
        help="analyse a campaign folder: runs.csv, constants, stability, report",
        description=(
            "Analyse every run of a campaign folder (TDMS, CSV + JSON sidecar, netCDF) and write "
            "runs.csv, constants.json, stability.json, summary.json, report.html and report.pdf "
            "into the output folder. Per-run results are cached there: a rerun redoes only the "
            "runs that changed. With no arguments it analyses the shipped example campaign."
        ),
    )
    parser.add_argument(
        "campaign_dir",
        nargs="?",
        metavar="CAMPAIGN_DIR",
        type=Path,
        help="folder of raw runs (default: the shipped example campaign)",
    )
    parser.add_argument(
        "--out", metavar="OUT_DIR", type=Path, help="output folder (default: out/<campaign name>)"
    )
    parser.add_argument(
        "--tier",
        choices=TIERS,
        default="accurate",
        help="fast: boxcar demodulation and closed-form fits; accurate: nuisance-"
        "regressor sine fits and the global lmfit fit (default: accurate)",
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="serial",
        help="where the runs are analysed (default: serial)",
    )
    parser.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="worker processes for processes/dask (default: number of CPUs)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of a running dask scheduler, e.g. tcp://host:8786 (dask only)",
    )
    parser.add_argument("--force", action="store_true", help="redo every run, ignoring the cache")
    parser.add_argument(
        "--no-report",
        dest="report",
        action="store_false",
        help="skip report.html / report.pdf (washfit report OUT_DIR builds them later)",
    )
    parser.add_argument(
        "--fail-on",
        choices=FAIL_ON,
        default="failed",
        help="exit 1 when some run failed (default), failed or warned, or never",
    )
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--quiet", "-q", action="store_true", help="only warnings and errors")
    noise.add_argument("--verbose", "-v", action="store_true", help="debug logging")
    parser.set_defaults(func=run)


def _positive_int(text):
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def run(args):
    """Run ``washfit analyze``; return the exit status."""
    from washfit.campaign.runner import CampaignError, analyze_campaign, default_campaign_dir

    if args.scheduler and args.executor != "dask":
        print("washfit analyze: error: --scheduler needs --executor dask", file=sys.stderr)
        return 2
    campaign_dir = args.campaign_dir if args.campaign_dir is not None else default_campaign_dir()
    out_dir = args.out if args.out is not None else Path("out") / Path(campaign_dir).resolve().name
    if args.workers and args.executor == "serial":
        log.warning("--workers applies to --executor processes or dask; running serially")
    progress = None if not args.quiet else False
    try:
        result = analyze_campaign(
            campaign_dir,
            out_dir,
            tier=args.tier,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            force=args.force,
            progress=progress,
            command=rerun_command(args, campaign_dir, out_dir),
            report=args.report,
        )
    except CampaignError as exc:
        print(f"washfit analyze: error: {exc}", file=sys.stderr)
        return 2
    except FolderBusy as exc:  # another analyze writes this output folder: nothing was touched
        print(f"washfit analyze: error: {exc}", file=sys.stderr)
        return 1
    except ImportError as exc:  # --executor dask without dask.distributed installed
        print(f"washfit analyze: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # The environment's (permission denied, disk full, a folder that vanished): stop, clearly.
        where = f"{exc.filename}: " if exc.filename else ""
        print(
            f"washfit analyze: error: {where}{exc.strerror or exc}. The campaign stopped; nothing "
            f"in the campaign folder was changed. Fix this (the output folder is {out_dir}) and "
            "run again: runs already analysed are cached.",
            file=sys.stderr,
        )
        return 1
    _print_summary(result.summary)
    return result.exit_status(args.fail_on)


def rerun_command(args, campaign_dir, out_dir):
    """The ``washfit analyze`` command line that redoes this analysis from any folder.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options. [-]
    campaign_dir, out_dir : pathlib.Path
        The folders (made absolute). [-]

    Returns
    -------
    list of str
        ``["washfit", "analyze", CAMPAIGN_DIR, "--out", OUT_DIR, "--tier", ...]``; shlex.join
        of it is what summary.json and the report show.
    """
    cmd = [
        "washfit",
        "analyze",
        str(Path(campaign_dir).resolve()),
        "--out",
        str(Path(out_dir).resolve()),
        "--tier",
        args.tier,
    ]
    if args.executor != "serial":
        cmd += ["--executor", args.executor]
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    if args.scheduler:
        cmd += ["--scheduler", args.scheduler]
    cmd += ["--force"] * bool(args.force) + ["--no-report"] * (not args.report)
    if args.fail_on != "failed":
        cmd += ["--fail-on", args.fail_on]
    return cmd


def _print_summary(summary):
    counts = summary.counts
    for r in summary.runs:
        if r["status"] == "failed":
            log.warning("failed: %s: %s", r["path"], r["reason"])
            if r.get("traceback"):
                log.debug("%s", r["traceback"])
        elif r["status"] == "warn":
            log.info("warn: %s: %s", r["path"], r["reason"])
        else:
            log.debug("ok: %s", r["path"])
    for name, stage in summary.stages.items():
        if stage["status"] != "done":
            log.info("stage %s %s: %s", name, stage["status"], stage.get("reason", ""))
    dups = counts.get("duplicates", 0)
    log.info(
        "%d runs: %d ok, %d warn, %d failed (%d analysed, %d from the cache%s) in %.1f s -> %s",
        counts["total"],
        counts["ok"],
        counts["warn"],
        counts["failed"],
        counts["analysed"],
        counts["from_cache"],
        f", {dups} duplicate{'s' if dups != 1 else ''}" if dups else "",
        summary.elapsed_total,
        summary.out_dir,
    )
    for line in headline(summary.out_dir):
        log.info("%s", line)


@fill_doc
def headline(out_dir):
    """The closing lines of ``washfit analyze``: the headline constants and where the report is.

    Parameters
    ----------
    %(out_dir)s

    Returns
    -------
    list of str
        ``B0 = ... ± ... kg m-1 s-1, ...`` (when constants.json exists), then the report's path
        or why there is none.
    """
    from washfit.records.results import Constants

    out_dir = Path(out_dir)
    lines = []
    try:
        est = Constants.read(out_dir / "constants.json").estimates
    except (OSError, ValueError):
        est = {}
    parts = [
        f"{n} = {e.value:.4g} ± {e.stderr:.2g} {e.unit}"
        if e.stderr is not None
        else f"{n} = {e.value:.4g} {e.unit}"
        for n, e in est.items()
        if n in ("B0", "C0", "v0", "chi") and e.value is not None
    ]
    if parts:
        lines.append(
            "constants: " + ", ".join(p.replace(" 1", "") if p.endswith(" 1") else p for p in parts)
        )
    html = out_dir / "report.html"
    lines.append(
        f"report: {html}"
        if html.exists()
        else f"no report (build it with: washfit report {out_dir})"
    )
    return lines
