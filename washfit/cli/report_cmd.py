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

    The folder's lock is held while the report is built (:mod:`washfit.campaign.lock`: a
    ``washfit analyze`` writing the folder refuses this, and this it), the outputs must be one
    complete generation (:func:`washfit.core.generation.check`), and the new report joins that
    generation as :mod:`washfit.core.generation` moves files into place.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``out_dir``).

    Returns
    -------
    int
        0 on success; 1 when another washfit process writes the folder, its files are not one
        generation, or the report cannot be written (a read-only folder, a full disk: nothing is
        then changed); 2 when OUT_DIR holds no washfit results or is a campaign folder (nothing
        is then written). A ``washfit profiles`` folder gets the profiles report.

    Raises
    ------
    washfit.report.ReportInputError
        When OUT_DIR is not a folder (the CLI prints it and exits 1).
    """
    from washfit.campaign.lock import FolderBusy, output_lock
    from washfit.core.errors import printable

    folder = Path(args.out_dir)
    if not folder.is_dir():
        from washfit.report import ReportInputError

        raise ReportInputError(
            f"{folder}: not a results folder (it does not exist or is not a directory)"
        )
    command = ["washfit", "report", str(folder.resolve())]
    try:
        if (folder / "profiles.json").is_file() and not (folder / "summary.json").is_file():
            from washfit.report.profiles import build_profiles_report

            with output_lock(folder, command):
                paths = build_profiles_report(folder)
            for path in paths:
                print(path)
            return 0
        refusal = results_folder_problem(args.out_dir)
        if refusal:
            print(f"washfit report: error: {printable(refusal)}", file=sys.stderr)
            return 2
        with output_lock(folder, command):
            return _report_locked(folder, command)
    except FolderBusy as exc:
        print(f"washfit report: error: {printable(exc)}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(
            printable(
                f"washfit report: error: {where}{exc.strerror or exc}. The report was not "
                f"written; the files in {folder} are as they were. washfit report writes "
                "report.html and report.pdf into the results folder: make it writable (or copy "
                "it elsewhere and report there) and run again."
            ),
            file=sys.stderr,
        )
        return 1


def _report_locked(folder, command):
    # With the lock held: refuse a folder that is not one generation, else build the report
    # aside as that generation with the new report, and move it into place.
    import shlex

    from washfit.core.errors import printable
    from washfit.core.generation import Generation, check
    from washfit.report import build_report, load_results

    gen_id, problems = check(folder)
    if problems:
        which = f" of generation {gen_id}" if gen_id else ""
        print(
            printable(
                f"washfit report: error: {folder}: its files are not one complete set of "
                f"washfit analyze's outputs{which}: " + "; ".join(problems) + ". Run washfit "
                "analyze again to write a complete set; no report was written."
            ),
            file=sys.stderr,
        )
        return 1
    gen = Generation(folder, generation=gen_id)
    for line in gen.begin():
        log.info("%s: %s", folder, line)
    try:
        kept = gen.previous["files"] if gen.previous else _outputs(folder)
        for rel in kept:
            if rel not in ("report.html", "report.pdf"):
                gen.adopt(rel)
        res = load_results(gen.dir)
        # The report names the generation it shows, when the folder had one (a folder written
        # before generations gets its first manifest now, and a report as before).
        res.out_dir, res.generation = folder, gen_id
        for name, why in sorted(res.problems.items()):
            log.warning("%s", why)
        build_report(gen.dir, results=res)
        gen.commit(command=shlex.join(command))
    except OSError as exc:
        gen.abort()
        name = exc.filename
        if name and exc.errno is not None and str(name).startswith(str(gen.dir) + "/"):
            name = str(folder / Path(name).relative_to(gen.dir))
            raise OSError(exc.errno, exc.strerror, name) from None
        raise
    except BaseException:
        gen.abort()
        raise
    log.info("%s: report of generation %s", folder, gen.id)
    print(folder / "report.html")
    print(folder / "report.pdf")
    return 0


def _outputs(folder):
    # A folder without generation.json (written before generations): its outputs as they are.
    from washfit.core.generation import OUTPUTS

    found = [n for n in OUTPUTS if (folder / n).is_file()]
    if (folder / "fits").is_dir():
        found += [f"fits/{p.name}" for p in sorted((folder / "fits").glob("*.json"))]
    return found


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
    raw = io.raw_runs(out_dir)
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
