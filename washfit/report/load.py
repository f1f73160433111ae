"""A campaign's results for the report: the records of :mod:`washfit.records.results`, the tables.

``washfit analyze`` hands the report its records from memory (:class:`Results` built by the
runner); ``washfit report`` reads them from disk with :func:`load_results`, through the same
readers. Every file is optional: a missing or unreadable one becomes ``None`` and a one-line
reason in :attr:`Results.problems`, so that the report can leave out what depends on it and say
why. Nothing here recomputes an analysis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from washfit.core.docs import fill_doc
from washfit.core.errors import WashfitError
from washfit.core.generation import manifest
from washfit.records.growth import read_growth_nc
from washfit.records.results import Constants, StabilityReport, Summary, read_runs

__all__ = [
    "FILES",
    "Results",
    "as_results",
    "constant_stderr",
    "constant_value",
    "correlation_matrix",
    "load_results",
    "to_float",
]

#: The result files the report reads, by attribute of :class:`Results`.
FILES = {
    "runs": "runs.csv",
    "groups": "groups.csv",
    "gcheck": "gcheck.csv",
    "constants": "constants.json",
    "stability": "stability.json",
    "summary": "summary.json",
    "growth": "growth.nc",
}


@dataclass
class Results:
    """A campaign's saved results, as loaded tables.

    Attributes
    ----------
    out_dir : pathlib.Path or None
        The results folder they came from.
    runs, groups, gcheck : pandas.DataFrame or None
        ``runs.csv``, ``groups.csv``, ``gcheck.csv``.
    constants : washfit.records.results.Constants or None
        ``constants.json``.
    stability : washfit.records.results.StabilityReport or None
        ``stability.json``.
    summary : washfit.records.results.Summary or None
        ``summary.json``.
    growth : xarray.Dataset or None
        ``growth.nc``: the free runs per window (:mod:`washfit.records.growth`).
    scans : washfit.report.profiles.ProfilesResults or None
        The lab profile scans (``scans.csv``, ``series.csv``, ``profiles.json``), when the
        campaign folder held a scan manifest.
    problems : dict
        File name -> one-line reason, for every file that is missing or unreadable.
    generation : str or None
        The id of the generation of outputs these results are (``generation.json``); None when
        unknown.
    """

    out_dir: Path | None = None
    runs: pd.DataFrame | None = None
    groups: pd.DataFrame | None = None
    gcheck: pd.DataFrame | None = None
    constants: Constants | None = None
    stability: StabilityReport | None = None
    summary: Summary | None = None
    growth: object = None
    scans: object = None
    problems: dict = field(default_factory=dict)
    generation: str | None = None

    def why_missing(self, attr):
        """One-line reason why table `attr` (e.g. ``"groups"``) is not available.

        Parameters
        ----------
        attr : str
            Attribute name, a key of :data:`FILES`.

        Returns
        -------
        str
        """
        name = FILES[attr]
        return self.problems.get(name, f"{name} is empty")


#: The reader of each file (the results layer's; the three tables share read_runs' dtypes).
_READERS = {
    "runs": read_runs,
    "groups": read_runs,
    "gcheck": read_runs,
    "constants": Constants.read,
    "stability": StabilityReport.read,
    "summary": Summary.read,
    "growth": read_growth_nc,
}


def load_results(out_dir):
    """Load every result file of `out_dir` that exists and can be read.

    Parameters
    ----------
    out_dir : str or path-like
        A results folder written by ``washfit analyze``.

    Returns
    -------
    Results

    Raises
    ------
    washfit.core.errors.WashfitError
        When `out_dir` is not a folder. Missing or unreadable files inside it do not raise; they
        are listed in ``Results.problems``.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ReportInputError(
            f"{out_dir}: not a results folder (it does not exist or is not a directory)"
        )
    res = Results(out_dir=out_dir)
    for attr, name in FILES.items():
        path = out_dir / name
        if not path.exists():
            res.problems[name] = f"{name} not found in the results folder"
            continue
        try:
            value = _READERS[attr](path)
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            res.problems[name] = f"{name} could not be read: {first}"
            continue
        if isinstance(value, pd.DataFrame) and value.empty:
            res.problems[name] = f"{name} has no rows"
            value = None
        setattr(res, attr, value)
    res.scans = load_scans(out_dir, res.problems)
    man = manifest(out_dir)
    res.generation = None if man is None else str(man.get("generation"))
    return res


def load_scans(out_dir, problems=None):
    """The lab profile scans of a results folder, or None when it has none.

    Parameters
    ----------
    out_dir : pathlib.Path
        A results folder. [-]
    problems : dict, optional
        Where an unreadable scans file is recorded (file name -> reason). [-]

    Returns
    -------
    washfit.report.profiles.ProfilesResults or None
    """
    if not (Path(out_dir) / "scans.csv").is_file():
        return None
    from washfit.report.profiles import load_profiles

    try:
        return load_profiles(out_dir)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        if problems is not None:
            problems["scans.csv"] = f"the scans could not be read: {str(exc).splitlines()[0]}"
        return None


class ReportInputError(WashfitError, ValueError):
    """The folder given to the report is not a results folder."""


@fill_doc
def as_results(results):
    """Return `results` as :class:`Results`, loading it when it is a folder.

    Parameters
    ----------
    %(results)s

    Returns
    -------
    Results

    %(results_raises)s
    """
    if isinstance(results, Results):
        return results
    return load_results(results)


def to_float(x):
    """`x` as a float, NaN when it is not a number.

    Parameters
    ----------
    x : object
        A cell or JSON value. [-]

    Returns
    -------
    float
    """
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


@fill_doc
def constant_value(constants, name):
    """Value of constant `name`, None when absent, undetermined, or `constants` is None.

    Parameters
    ----------
    %(constant_lookup)s

    Returns
    -------
    value : float or None
        [unit of the constant]
    """
    return None if constants is None else constants.value(name)


@fill_doc
def constant_stderr(constants, name):
    """Standard error of constant `name`, None when absent or `constants` is None.

    Parameters
    ----------
    %(constant_lookup)s

    Returns
    -------
    stderr : float or None
        [unit of the constant]
    """
    return None if constants is None else constants.stderr(name)


@fill_doc
def estimated_spread(constants, name):
    """The run-to-run spread of constant `name` as estimated, 0 included; None when not estimated.

    Parameters
    ----------
    %(constant_lookup)s

    Returns
    -------
    spread : float or None
        The between-run standard deviation. [unit of the constant]
    """
    e = None if constants is None else constants.estimates.get(name)
    sp = None if e is None else e.spread
    return None if sp is None else sp.value


def constant_spread(constants, name):
    """The sand's run-to-run spread of constant `name` (its ``spread``), None when absent or 0.

    Parameters and return as :func:`estimated_spread`, which also gives an estimated 0.
    """
    sp = estimated_spread(constants, name)
    return sp if sp is not None and sp > 0 else None


@fill_doc
def correlation_matrix(constants):
    """The correlation matrix of the fitted constants as a square DataFrame, or None.

    Parameters
    ----------
    %(constants_or_none)s

    Returns
    -------
    pandas.DataFrame or None
        Symmetric, ones on the diagonal; None when the constants hold no correlation.
    """
    if constants is None or constants.correlation is None:
        return None
    return constants.correlation.frame()
