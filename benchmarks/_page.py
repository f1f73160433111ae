"""The page a study writes: ``reports/<name>.md``, its numbers (``.json``) and figure (``.png``).

Every page opens with where and when its numbers were measured: the command, the date (UTC),
the git commit (and whether tracked files outside ``reports/`` differed from it), the machine
(CPUs, CPU model, platform, Python and library versions), the load average at the start and at
the end, and the duration. The JSON holds the same provenance beside the results, so a page can
be drawn again from its JSON without measuring anything (the studies' ``--from-json``); it then
keeps the provenance of the measurement.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = [
    "DATA",
    "REPORTS",
    "ROOT",
    "add_output_arguments",
    "coverage",
    "date_text",
    "finish",
    "git_state",
    "header",
    "num",
    "out_folder",
    "parser",
    "read_record",
    "start",
    "study_main",
    "write_page",
]

#: The repository's root and its reports/ folder, where the pages are kept.
ROOT = Path(__file__).resolve().parents[1]
REPORTS = ROOT / "reports"
#: Subfolder of a page's folder holding the per-campaign tables a page is drawn from.
DATA = "data"
#: Folder of the pages of ``--quick`` runs when no ``--out`` is given (never reports/).
QUICK_FOLDER = Path(tempfile.gettempdir()) / "washfit-benchmarks-quick"


def add_output_arguments(parser, quick_help):
    """Add ``--quick`` and ``--out`` to a study's parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The study's parser. [-]
    quick_help : str
        What ``--quick`` runs. [-]
    """
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"folder of the page (default reports/; with --quick {QUICK_FOLDER})",
    )


def out_folder(args):
    """The folder a study writes to: ``--out``, else reports/ (a temporary folder with --quick).

    Parameters
    ----------
    args : argparse.Namespace
        With ``out`` and ``quick``. [-]

    Returns
    -------
    pathlib.Path
    """
    if args.out is not None:
        return Path(args.out)
    return QUICK_FOLDER if args.quick else REPORTS


def git_state(root=ROOT):
    """The commit checked out at `root` and whether tracked files outside reports/ differ from it.

    Parameters
    ----------
    root : pathlib.Path
        A folder inside the git work tree. [-]

    Returns
    -------
    dict
        ``commit`` (full hash), ``dirty`` (bool) and ``changed_files`` (tracked files outside
        reports/ that differ from the commit); all None outside a git work tree.
    """

    def git(*args):
        try:
            proc = subprocess.run(
                ["git", "-C", str(root), *args], capture_output=True, text=True, check=False
            )
        except OSError:  # no git on this machine
            return None
        return proc.stdout if proc.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if not commit:
        return {"commit": None, "dirty": None, "changed_files": None}
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reports")
    changed = None if status is None else len(status.splitlines())
    return {
        "commit": commit.strip(),
        "dirty": None if changed is None else changed > 0,
        "changed_files": changed,
    }


def _load():
    return [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None


def _machine():
    from washfit.bench.tiers import machine_info

    machine = machine_info()
    machine.pop("load_average", None)  # recorded at the start and at the end instead
    return machine


def start(module, argv=None):
    """The provenance of a measurement about to start (pass it to :func:`finish` at its end).

    Parameters
    ----------
    module : str
        The study's module, e.g. ``benchmarks.growth``. [-]
    argv : list of str, optional
        Its arguments (default ``sys.argv[1:]``). [-]

    Returns
    -------
    dict
        ``command``, ``date`` (UTC, ISO 8601), ``commit``, ``dirty``, ``changed_files``,
        ``machine``, ``load_start`` (1, 5 and 15 min load averages), and the start time.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    now = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    return {
        "command": " ".join(["python -m", module, shlex.join(argv)]).strip(),
        "date": now.isoformat(),
        **git_state(),
        "machine": _machine(),
        "load_start": _load(),
        "_t0": time.perf_counter(),
    }


def finish(provenance):
    """The provenance of a finished measurement: :func:`start`'s, with the end's load and the time.

    Parameters
    ----------
    provenance : dict
        From :func:`start`. [-]

    Returns
    -------
    dict
        A copy with ``load_end`` and ``seconds`` (the duration) added. [s]
    """
    out = {k: v for k, v in provenance.items() if k != "_t0"}
    out["load_end"] = _load()
    out["seconds"] = round(time.perf_counter() - provenance["_t0"], 1)
    return out


def num(x, spec=".3g", missing="–"):
    """`x` formatted with `spec`; `missing` for None and NaN (a stored JSON has null for NaN)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return missing
    return format(x, spec)


def _machine_line(m):
    if not m:
        return "not recorded"
    if m.get("nproc") is not None:
        cpus = f"{m['nproc']} usable CPUs of {m.get('cpu_count', '?')}"
    else:
        cpus = f"{m.get('cpu_count', '?')} CPUs"
    names = {"python": "Python", "numpy": "numpy", "scipy": "scipy", "lmfit": "lmfit"}
    names["washfit"] = "washfit"
    versions = ", ".join(f"{label} {m[k]}" for k, label in names.items() if m.get(k))
    return "; ".join(x for x in (cpus, m.get("cpu_model"), m.get("platform"), versions) if x)


def _commit_line(p):
    if not p.get("commit"):
        return "not recorded"
    if p.get("dirty") is None:
        return f"`{p['commit']}`"
    if not p["dirty"]:
        return f"`{p['commit']}` (no tracked file outside reports/ changed)"
    return f"`{p['commit']}` with {p['changed_files']} tracked file(s) changed (uncommitted)"


def date_text(iso):
    """An ISO 8601 date as the pages show it: ``2026-12-24 22:37:15 UTC``."""
    if not iso:
        return "not recorded"
    return iso.replace("T", " ").replace("+00:00", " UTC")


def _load_line(p):
    def one(x):
        return " / ".join(f"{v:.2f}" for v in x) if x else "not recorded"

    return f"{one(p.get('load_start'))} at the start, {one(p.get('load_end'))} at the end"


def header(title, module, name, provenance):
    """The opening of a page: its title, how to regenerate it, and where it was measured.

    Parameters
    ----------
    title : str
        What the page measures. [-]
    module : str
        The study's module (``benchmarks.growth``). [-]
    name : str
        The page's name (its files are ``name.md``, ``name.json``). [-]
    provenance : dict
        From :func:`finish` (or a stored JSON's). [-]

    Returns
    -------
    str
        Markdown, ending with a blank line.
    """
    p = provenance or {}
    rows = [
        ("command", f"`{p['command']}`" if p.get("command") else "not recorded"),
        ("date", date_text(p.get("date"))),
        ("commit", _commit_line(p)),
        ("machine", _machine_line(p.get("machine"))),
        ("load average (1 / 5 / 15 min)", _load_line(p)),
        ("duration", f"{p['seconds']:.0f} s" if p.get("seconds") is not None else "not recorded"),
    ]
    if p.get("note"):
        rows.append(("note", p["note"]))
    lines = [
        f"# {title}",
        "",
        (
            f"Generated by `python -m {module}` (run from the repository's root; `--help` lists "
            f"its settings). The numbers are in [`{name}.json`]({name}.json)."
        ),
        "",
        "| measured | |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in rows),
        "",
    ]
    return "\n".join(lines) + "\n"


def read_record(path):
    """A page's stored JSON: ``page``, ``provenance``, ``results``.

    Raises
    ------
    SystemExit
        When the file holds no ``results`` (not a page's JSON).
    OSError
        When it cannot be read.
    """
    record = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(record, dict) or "results" not in record:
        raise SystemExit(f"{path}: not a page's JSON (no 'results')")
    return record


def write_page(out, name, title, module, body, record, figure=None):
    """Write ``name.json`` (the record), ``name.png`` (when given) and ``name.md`` into `out`.

    Parameters
    ----------
    out : pathlib.Path
        Folder (created). [-]
    name, title, module : str
        As :func:`header` takes them. [-]
    body : str
        The page's Markdown after its header. [-]
    record : dict
        ``page``, ``provenance``, ``results`` (written as JSON; NaN as null). [-]
    figure : (callable, str), optional
        ``draw(path)`` writing the PNG, and its caption. [-]

    Returns
    -------
    dict
        The paths written, by kind (``md``, ``json``, ``png``).

    Raises
    ------
    OSError
        When a file cannot be written (the previous one is then intact).
    """
    from washfit.core.atomic import write_json, write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / f"{name}.md", "json": out / f"{name}.json"}
    write_json(paths["json"], record)
    text = header(title, module, name, record.get("provenance")) + body.rstrip("\n") + "\n"
    if figure is not None:
        draw, caption = figure
        paths["png"] = out / f"{name}.png"
        draw(paths["png"])
        text += f"\n![{caption}]({name}.png)\n"
    write_text(paths["md"], text)
    return paths


def parser(module_doc, prog):
    """An argument parser whose description is the first paragraph of `module_doc`."""
    return argparse.ArgumentParser(prog=prog, description=module_doc.split("\n\n")[0])


def study_main(
    argv, doc, module, name, title, quick_help, count, seed, measure, markdown, figure=None
):
    """A study's command line: measure (or redraw from a JSON), write its page, print it.

    Parameters
    ----------
    argv : list of str or None
        The arguments (None: sys.argv). [-]
    doc, module, name, title : str
        The study's module docstring, module (``benchmarks.NAME``), page name and title. [-]
    quick_help : str
        What ``--quick`` runs. [-]
    count : (str, str, int, int)
        The size option: its flag (``--runs``), its help, its default and its ``--quick`` value. [-]
    seed : int
        Default of ``--seed``. [-]
    measure : callable
        ``measure(n, seed, quick) -> results`` (JSON-able). [-]
    markdown : callable
        ``markdown(results) -> str``, the page's body. [-]
    figure : callable, optional
        ``figure(results) -> (draw(path), caption)``, the page's figure. [-]

    Returns
    -------
    int
        0.
    """
    flag, what, default, quick = count
    p = parser(doc, "python -m " + module)
    add_output_arguments(p, quick_help)
    p.add_argument(flag, type=int, default=None, help=f"{what} (default {default})")
    p.add_argument("--seed", type=int, default=seed, help=f"seed (default {seed})")
    p.add_argument(
        "--from-json",
        type=Path,
        metavar="FILE",
        help="measure nothing: draw the page again from a JSON this study wrote",
    )
    args = p.parse_args(argv)
    if args.from_json:
        record = read_record(args.from_json)
    else:
        prov = start(module, argv)
        n = getattr(args, flag.lstrip("-").replace("-", "_")) or (quick if args.quick else default)
        results = measure(n, args.seed, args.quick)
        record = {"page": name, "provenance": finish(prov), "results": results}
    res = record["results"]
    paths = write_page(
        out_folder(args),
        name,
        title,
        module,
        markdown(res),
        record,
        figure=None if figure is None else figure(res),
    )
    print(paths["md"].read_text(encoding="utf-8"))
    print("written: " + ", ".join(map(str, paths.values())))
    return 0


def coverage(z):
    """A study's score of z = error / stderr: how often |z| <= 1, its binomial error, RMS z.

    Parameters
    ----------
    z : array_like
        Errors over their standard errors. [1]

    Returns
    -------
    dict
        ``n``, ``coverage_1sigma``, ``coverage_binomial_stderr``, ``rms_z`` (NaN without z). [1]
    """
    import numpy as np

    z = np.asarray(z, dtype=float)
    n = int(z.size)
    cov = float(np.mean(np.abs(z) <= 1)) if n else float("nan")
    return {
        "n": n,
        "coverage_1sigma": cov,
        "coverage_binomial_stderr": math.sqrt(cov * (1 - cov) / n) if n else float("nan"),
        "rms_z": float(np.sqrt(np.mean(z**2))) if n else float("nan"),
    }
