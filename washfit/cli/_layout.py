"""``--layout`` for inspect, validate and convert: a lab's own files read with a layout file.

A logbook among the paths stands for its runs (files relative to it, every mismatch between the
logbook and the folder refused at once); any other file is read with the layout alone (the
properties it takes from a logbook are then missing, and said so).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["add_layout_option", "runs_to_read"]


def add_layout_option(parser):
    """Add ``--layout LAYOUT`` to a subcommand's parser."""
    parser.add_argument(
        "--layout",
        metavar="LAYOUT",
        type=Path,
        help="layout file (TOML) for a lab's own TDMS/CSV/.mat files; a logbook (CSV) among "
        "the paths stands for the runs it lists",
    )
    parser.add_argument(
        "--logbook",
        metavar="LOGBOOK",
        type=Path,
        help="the logbook (CSV) holding the conditions of the run files given one by one",
    )


def runs_to_read(paths, layout, logbook=None):
    """[(path, read)] for the paths given; `read()` returns the run's dataset.

    Parameters
    ----------
    paths : list of str
        As given on the command line. [-]
    layout : pathlib.Path or None
        The layout file (None: washfit's own layouts, read_run). [-]
    logbook : pathlib.Path, optional
        The logbook of the files given one by one. [-]

    Returns
    -------
    list of (pathlib.Path, callable)

    Raises
    ------
    LayoutError
        When the layout, or a logbook given, is wrong or disagrees with its folder.
    """
    import functools

    from washfit.io import read_run

    if layout is None:
        return [(Path(p), functools.partial(read_run, p)) for p in paths]
    from washfit.io.layout import load_layout, read_mapped
    from washfit.io.logbook import campaign_files, is_logbook, load_logbook

    lay = load_layout(layout)
    book = load_logbook(logbook, lay) if logbook is not None else None
    out = []
    for p in map(Path, paths):
        if is_logbook(p, lay):
            book, files = campaign_files(p, lay)
            out += [(f, functools.partial(read_mapped, f, lay, book)) for f in files]
        else:
            out.append((p, functools.partial(read_mapped, p, lay, book)))
    return out
