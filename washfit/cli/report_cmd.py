"""``washfit report OUT_DIR``: rebuild report.html and report.pdf from saved results.

OUT_DIR is a folder of ``washfit analyze`` or of ``washfit profiles`` (profiles.json and no
summary.json): each gets its own report.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

__all__ = ["register", "run"]

log = logging.getLogger("washfit.report")


def register(subparsers):
    """Add the ``report`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    p = subparsers.add_parser(
        "report",
        help="rebuild report.html and report.pdf from a results folder (no recomputation)",
        description="Rebuild report.html and report.pdf in OUT_DIR from the results `washfit "
        "analyze` saved there (runs.csv, groups.csv, gcheck.csv, constants.json, stability.json, "
        "summary.json), or the results of `washfit profiles` (scans.csv, series.csv, "
        "profiles.json). Missing files leave their figures and tables out, with the reason.",
    )
    p.add_argument("out_dir", metavar="OUT_DIR", help="results folder written by `washfit analyze`")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    p.set_defaults(func=run)


def run(args):
    """Build the reports; print their paths.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``out_dir``).

    Returns
    -------
    int
        0 on success, 2 when OUT_DIR holds no washfit results or is a campaign folder (nothing is
        then written). A ``washfit profiles`` folder gets the profiles report.

    Raises
    ------
    washfit.report.ReportInputError
        When OUT_DIR is not a folder (the CLI prints it and exits 1).
    """
    from washfit.report import build_report, load_results

    folder = Path(args.out_dir)
    if (folder / "profiles.json").is_file() and not (folder / "summary.json").is_file():
        from washfit.report.profiles import build_profiles_report

        for path in build_profiles_report(folder):
            print(path)
        return 0
    refusal = results_folder_problem(args.out_dir)
    if refusal:
        print(f"washfit report: error: {refusal}", file=sys.stderr)
        return 2
    res = load_results(args.out_dir)
    for name, why in sorted(res.problems.items()):
        log.warning("%s", why)
    html_path, pdf_path = build_report(args.out_dir)
    print(html_path)
    print(pdf_path)
    return 0


def results_folder_problem(out_dir):
    """Why `out_dir` is not a folder of washfit results to report on, or None when it is one.

    A folder holding raw runs is a campaign folder, never written into; one holding neither
    runs.csv nor summary.json holds no washfit results.

    Parameters
    ----------
    out_dir : str or path-like
        The folder given to ``washfit report``. [-]

    Returns
    -------
    str or None
    """
    from washfit import io

    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return None  # load_results names it
    missing = [n for n in ("runs.csv", "summary.json") if not (out_dir / n).is_file()]
    if not missing:
        return None
    ours = {"runs.csv", "groups.csv", "gcheck.csv", "runs.nc", "scans.csv", "series.csv"}
    raw = [p for p in io.list_runs(out_dir) if p.name not in ours]
    if raw:
        return (
            f"{out_dir} is a campaign folder ({len(raw)} raw run file(s), e.g. "
            f"{raw[0].name}) and holds no {' or '.join(missing)}; washfit never writes into "
            f"a campaign folder. Analyse it with washfit analyze {out_dir} --out OUT_DIR"
        )
    return (
        f"{out_dir} holds no washfit results: {' and '.join(missing)} "
        f"{'is' if len(missing) == 1 else 'are'} missing (give the output folder of "
        "washfit analyze)"
    )
