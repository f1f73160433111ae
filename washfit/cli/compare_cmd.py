"""``washfit compare OUT_A OUT_B …``: outputs side by side, each difference tested.

Campaign outputs (``washfit analyze``): the constants and v_c(m); profile outputs (``washfit
profiles``): growth and wavelength of the series, grouped by a manifest column (``--by``).
Writes compare.json, compare.html and compare.pdf into ``--out`` (:mod:`washfit.report.compare`,
:mod:`washfit.report.compare_page`).
"""

from __future__ import annotations

__all__ = ["register", "run"]


def register(subparsers):
    """Add the ``compare`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    p = subparsers.add_parser(
        "compare",
        help="compare outputs (two sands, two rigs): constants, v_c(m), σ(λ), profile series",
        description=(
            "Compare washfit outputs side by side: for `washfit analyze` outputs the constants "
            "(B0, C0, v0, chi, mu, rho, P) and v_c(m), each difference with its error and a z or "
            "Welch t test, Holm-adjusted over all the tests made; for `washfit profiles` outputs "
            "the series' growth rate and wavelength at matched conditions, grouped by a manifest "
            "column (--by) or by output. Writes compare.json, compare.html and compare.pdf into "
            "--out. Nothing is refitted."
        ),
    )
    p.add_argument("outputs", nargs="+", metavar="OUT", help="output folders, all of one kind")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the comparison")
    p.add_argument(
        "--by",
        default=None,
        metavar="COLUMN",
        help="profiles: the series.csv (manifest) column whose values are compared, e.g. sand "
        "(default: each output folder is a group)",
    )
    p.add_argument(
        "--label",
        nargs="+",
        default=None,
        metavar="NAME",
        help="a name per output, in order (default: the folder names)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    p.set_defaults(func=run)


def run(args):
    """Compare; print the files written and one line of what was found.

    Parameters
    ----------
    args : argparse.Namespace
        ``outputs``, ``out``, ``by``, ``label``, ``quiet``.

    Returns
    -------
    int
        0 (a difference found is a result, not a failure).

    Raises
    ------
    washfit.report.compare.CompareInputError
        When the outputs cannot be compared (the CLI prints it and exits 1).
    """
    from washfit.report.compare_page import build_compare

    r = build_compare(args.outputs, args.out, by=args.by, labels=args.label)
    t = r["tests"]
    for path in r["paths"]:
        print(path)
    if not args.quiet:
        print(
            f"{t['n']} tests, {t['n_found']} difference(s) found at {t['alpha']:.0%} "
            f"(Holm): " + ("; ".join(t["found"]) if t["found"] else "none")
        )
    return 0
