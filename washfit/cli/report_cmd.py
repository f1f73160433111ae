"""``washfit report OUT_DIR``: rebuild report.html and report.pdf from saved results."""

from __future__ import annotations

import logging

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
        description="Rebuild report.html and report.pdf in OUT_DIR from the results `washfit analyze` "
                    "saved there (runs.csv, groups.csv, gcheck.csv, constants.json, stability.json, "
                    "summary.json). Missing files leave their figures and tables out, with the reason.",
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
        0 on success.

    Raises
    ------
    washfit.report.ReportInputError
        When OUT_DIR is not a folder (the CLI prints it and exits 1).
    """
    from washfit.report import build_report, load_results

    res = load_results(args.out_dir)
    for name, why in sorted(res.problems.items()):
        log.warning("%s", why)
    html_path, pdf_path = build_report(args.out_dir)
    print(html_path)
    print(pdf_path)
    return 0
