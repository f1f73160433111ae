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
from washfit.core.errors import printable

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
            "runs that changed. With no arguments it analyses the shipped example campaign. "
            "A lab's own files: washfit analyze LOGBOOK.csv --layout LAYOUT.toml (the logbook "
            "lists the runs, files relative to it; see the manual's 'bring your own rig')."
        ),
    )
    parser.add_argument(
        "campaign_dir",
        nargs="?",
        metavar="CAMPAIGN_DIR",
        type=Path,
        help="folder of raw runs (default: the shipped example campaign), or with --layout "
        "the logbook (CSV) listing the runs",
    )
    parser.add_argument(
        "--layout",
        metavar="LAYOUT",
        type=Path,
        help="layout file (TOML) mapping a lab's own TDMS/CSV/.mat files onto washfit's run; "
        "CAMPAIGN_DIR is then the logbook",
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
    layout = getattr(args, "layout", None)
    if layout is not None and args.campaign_dir is None:
        print("washfit analyze: error: --layout needs the logbook: LOGBOOK.csv", file=sys.stderr)
        return 2
    if layout is None and Path(campaign_dir).is_file():
        print(
            f"washfit analyze: error: {campaign_dir} is a file: give a campaign folder, or a "
            "logbook with --layout LAYOUT.toml",
            file=sys.stderr,
        )
        return 2
    name = Path(campaign_dir).resolve()
    name = name.parent.name if layout is not None else name.name
    out_dir = args.out if args.out is not None else Path("out") / name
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
            layout=layout,
        )
    except CampaignError as exc:
        print(f"washfit analyze: error: {printable(exc)}", file=sys.stderr)
        return 2
    except FolderBusy as exc:  # another analyze writes this output folder: nothing was touched
        print(f"washfit analyze: error: {printable(exc)}", file=sys.stderr)
        return 1
    except ImportError as exc:  # --executor dask without dask.distributed installed
        print(f"washfit analyze: error: {printable(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        # The environment's (permission denied, disk full, a folder that vanished): stop, clearly.
        where = f"{exc.filename}: " if exc.filename else ""
        print(
            printable(
                f"washfit analyze: error: {where}{exc.strerror or exc}. The campaign stopped; "
                "nothing in the campaign folder was changed, and the outputs in the output folder "
                f"{out_dir} are those of its previous analysis, as they were. Fix this and run "
                "again: runs already analysed are cached."
            ),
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
    if getattr(args, "layout", None) is not None:
        cmd += ["--layout", str(Path(args.layout).resolve())]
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
        estimate_text(n, e.value, e.stderr, e.unit, e.spread.value if e.spread else None)
        for n, e in est.items()
        if n in ("B0", "C0", "v0", "chi") and e.value is not None
    ]
    if parts:
        lines.append("constants: " + ", ".join(parts))
    html = out_dir / "report.html"
    lines.append(
        f"report: {html}"
        if html.exists()
        else f"no report (build it with: washfit report {out_dir})"
    )
    return lines


def estimate_text(name, value, stderr=None, unit="", spread=None):
    """``name = value ± error unit``, value and error rounded together, the spread beside.

    The error keeps two significant digits when its first three are 100-354 and one from 355
    to 949 (950-999 round up to two digits of the next decade), and the value the same
    decimals: ``chi = 0.899993 ± 0.000009``, ``C0 = 0.076 ± 0.011 m2 kg-1``, ``130 ± 140``.
    Very small or large numbers share one power of ten: ``(3.20 ± 0.11)e-08``.

    Parameters
    ----------
    name : str
        The constant's name. [-]
    value : float
        Its value. [unit]
    stderr : float, optional
        Its standard error; None, 0 or not finite: the value alone, to 4 significant digits. [unit]
    unit : str
        UDUNITS string; ``"1"`` (dimensionless) is not printed. [-]
    spread : float, optional
        The run-to-run spread; printed beside the error when it is not zero. [unit]

    Returns
    -------
    str
    """
    import math

    unit = "" if unit in (None, "", "1") else f" {unit}"
    if stderr is None or not math.isfinite(stderr) or stderr <= 0 or not math.isfinite(value):
        text = f"{name} = {value:.4g}{unit}"
    else:
        text = f"{name} = {_rounded_together(value, stderr)}{unit}"
    if spread is not None and math.isfinite(spread) and spread > 0:
        text += f" (run-to-run spread {spread:.2g})"
    return text


def _rounded_together(value, err):
    # "value ± err" with the error to 1-2 significant digits and the value to the same place.
    import math

    exp = math.floor(math.log10(err))
    lead = round(err / 10 ** (exp - 2))  # its first three digits, 100-1000
    if lead >= 1000:
        exp, lead = exp + 1, 100
    if lead <= 354:
        digits = 2
    elif lead <= 949:
        digits = 1
    else:  # 0.0096 -> 0.010
        exp, digits = exp + 1, 2
    decimals = digits - 1 - exp
    big = max(abs(value), err)
    if decimals > 6 or big >= 1e6:
        # One power of ten for both, the value's (the error's when the value rounds to 0).
        p = math.floor(math.log10(abs(value))) if abs(value) >= 10 ** (exp + digits - 1) else exp
        d = max(decimals + p, 0)
        return f"({value / 10**p:.{d}f} ± {err / 10**p:.{d}f})e{p:+03d}"
    if decimals >= 0:
        return f"{value:.{decimals}f} ± {err:.{decimals}f}"
    q = 10**-decimals
    return f"{round(value / q) * q:d} ± {round(err / q) * q:d}"
