"""A campaign's results as a scientist opens them: ``washfit.open_results(OUT_DIR)``.

``runs`` is an xarray Dataset indexed by ``run_id`` with CF-style ``units`` and ``long_name`` on
every variable (from the data dictionary, ``data_schema/columns.json``); the constants, stability
and summary are the results layer's records (:mod:`washfit.records.results`). The same Dataset is
written as ``runs.nc`` beside runs.csv by ``washfit analyze`` (:func:`write_runs_nc`), so it also
opens with ``xarray.open_dataset`` alone.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from washfit.core import lazy_dask
from washfit.core.atomic import atomic_path
from washfit.core.docs import fill_doc
from washfit.core.generation import GenerationWarning
from washfit.core.generation import check as check_generation
from washfit.records.datadict import columns
from washfit.records.display import html_table, text_table
from washfit.records.growth import read_growth_nc
from washfit.records.results import Constants, ResultsError, StabilityReport, Summary, read_runs
from washfit.records.spectra import read_spectra_nc

lazy_dask.install()  # xarray skips importing dask until dask is imported

__all__ = [
    "CampaignResults",
    "open_results",
    "run_index",
    "runs_dataset",
    "table_dataset",
    "write_runs_nc",
]


@dataclass
class CampaignResults:
    """The results of one ``washfit analyze`` output folder.

    Attributes
    ----------
    out_dir : pathlib.Path
        The folder.
    runs : xarray.Dataset or None
        runs.csv indexed by ``run_id`` (a file's name when its run_id is empty or taken twice);
        None for the output of ``washfit profiles`` (scans only).
    growth : xarray.Dataset or None
        growth.nc: the free runs per two-lap window and per bed, on the same ``run_id``
        (:mod:`washfit.records.growth`); e.g. ``growth.amplitude.sel(run_id=r).plot()`` draws
        the run's amplitude per rotation (Fig. 8). None when absent.
    spectra : xarray.Dataset or None
        spectra.nc: every profile scan's mode spectrum, dims ``scan`` × ``mode``
        (:mod:`washfit.records.spectra`); None when the folder holds no scans.
    groups, gcheck : xarray.Dataset or None
        groups.csv (dim ``group``) and gcheck.csv (dim ``row``), None when absent.
    constants : washfit.records.results.Constants or None
    stability : washfit.records.results.StabilityReport or None
    summary : washfit.records.results.Summary or None
    generation : str or None
        The id of the generation of outputs in the folder (``generation.json``); None when the
        folder has none.
    problems : list of str
        Why the files are not one complete generation (each also warned about when opened,
        :class:`washfit.core.generation.GenerationWarning`); empty when they are.
    """

    out_dir: Path
    runs: xr.Dataset | None
    growth: xr.Dataset | None = None
    spectra: xr.Dataset | None = None
    groups: xr.Dataset | None = None
    gcheck: xr.Dataset | None = None
    constants: Constants | None = None
    stability: StabilityReport | None = None
    summary: Summary | None = None
    generation: str | None = None
    problems: list = dataclasses.field(default_factory=list)

    def _table(self):
        rows = []
        if self.runs is not None:
            status = pd.Series(self.runs["status"].values).value_counts()
            counts = ", ".join(f"{status.get(k, 0)} {k}" for k in ("ok", "warn", "failed"))
            rows.append(("runs", "runs.nc", f"{self.runs.sizes['run_id']} runs: {counts}"))
        for name, ds, file in (
            ("growth", self.growth, "growth.nc"),
            ("spectra", self.spectra, "spectra.nc"),
            ("groups", self.groups, "groups.csv"),
            ("gcheck", self.gcheck, "gcheck.csv"),
        ):
            if ds is not None:
                rows.append((name, file, " × ".join(f"{d}: {n}" for d, n in ds.sizes.items())))
        if self.constants is not None:
            n = sum(e.value is not None for e in self.constants.estimates.values())
            rows.append(("constants", "constants.json", f"{n} constants determined (below)"))
        if self.stability is not None:
            n = len(self.stability.critical_velocity)
            rows.append(("stability", "stability.json", f"v_c and k* of {n} plow masses (below)"))
        title = f"washfit CampaignResults: {self.out_dir}" + (
            f" (generation {self.generation})" if self.generation else ""
        )
        notes = [f"not one complete generation: {p}" for p in self.problems]
        return title, ("attribute", "file", "holds"), rows, notes

    def _records(self):
        return [r for r in (self.constants, self.stability) if r is not None]

    def __repr__(self):
        return "\n".join([text_table(*self._table()), *map(repr, self._records())])

    def _repr_html_(self):
        return "\n".join([html_table(*self._table()), *(r._repr_html_() for r in self._records())])


def _variable(values, entry):
    kind, unit = entry["kind"], entry["unit"]
    if kind == "number":
        data = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(dtype=np.float64)
    else:  # text and JSON lists stay text ("" when missing)
        data = np.array(
            [
                "" if (v is None or (isinstance(v, float) and np.isnan(v))) else str(v)
                for v in values
            ],
            dtype=object,
        )
    attrs = {"long_name": entry["long_name"], "units": unit if kind == "number" else ""}
    if kind == "list":
        attrs["comment"] = f"a JSON list per run, elements in [{unit}]"
    return data, attrs


def table_dataset(table, file, dim):
    """Turn one washfit CSV table into an xarray Dataset with units and long names.

    Parameters
    ----------
    table : pandas.DataFrame
        The table (as read by :func:`washfit.records.results.read_runs`). [-]
    file : str
        Its file name, a key of the data dictionary (``"runs.csv"``, ``"groups.csv"``, ...). [-]
    dim : str
        Name of the row dimension. [-]

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    washfit.records.results.ResultsError
        When a column is not in the data dictionary (the file and the column are named).
    """
    known = columns()[file]
    unknown = [c for c in table.columns if c not in known]
    if unknown:
        raise ResultsError(
            f"{file}: column(s) {', '.join(unknown)} not in data_schema/columns.json"
        )
    data_vars = {}
    for col in table.columns:
        values, attrs = _variable(table[col].tolist(), known[col])
        data_vars[col] = ((dim,), values, attrs)
    return xr.Dataset(data_vars, attrs={"title": f"washfit {file}", "Conventions": "CF-1.10"})


def run_index(table):
    """The index of runs.nc and growth.nc: each row's run_id, or its file where that is not usable.

    Parameters
    ----------
    table : pandas.DataFrame
        The runs table (columns ``run_id`` and ``file``). [-]

    Returns
    -------
    list of str
        One per row: its run_id; its file's name when the run_id is empty (a file that could
        not be read) or not unique, so that no row is dropped.
    """
    ids = ["" if pd.isna(r) else str(r) for r in table["run_id"]]
    files = [str(f) for f in table["file"]] if "file" in table else ids
    taken = pd.Series(ids).duplicated(keep=False).to_numpy()
    return [f if (not r or dup) else r for r, f, dup in zip(ids, files, taken, strict=True)]


def runs_dataset(table):
    """runs.csv as an xarray Dataset indexed by ``run_id``.

    Parameters
    ----------
    table : pandas.DataFrame
        The runs table. [-]

    Returns
    -------
    xarray.Dataset
        Dim and coordinate ``run_id``; a row whose run_id is empty (a file that could not be
        read) or not unique is indexed by its file name instead, so that no row is dropped.

    Raises
    ------
    washfit.records.results.ResultsError
        When a column is not in the data dictionary.
    """
    index = run_index(table)
    ds = table_dataset(table.drop(columns="run_id"), "runs.csv", "run_id")
    attrs = {**columns()["runs.csv"]["run_id"], "units": ""}
    attrs = {
        "long_name": attrs["long_name"] + "; the file's name where it is empty or not unique",
        "units": "",
    }
    return ds.assign_coords(run_id=("run_id", np.array(index, dtype=object), attrs))


def write_runs_nc(path, table):
    """Write runs.nc (the runs Dataset) atomically.

    Parameters
    ----------
    path : pathlib.Path
        Destination. [-]
    table : pandas.DataFrame
        The runs table. [-]

    Returns
    -------
    xarray.Dataset
        What was written.

    Raises
    ------
    OSError
        When the file cannot be written; a previous runs.nc is then intact.
    washfit.records.results.ResultsError
        When a column is not in the data dictionary.
    """
    ds = runs_dataset(table)
    with atomic_path(path, suffix=".nc") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4")
    return ds


def _optional(reader, path):
    return reader(path) if Path(path).is_file() else None


@fill_doc
def open_results(out_dir):
    """Open the results of a ``washfit analyze`` output folder.

    Parameters
    ----------
    %(out_dir)s

    Returns
    -------
    CampaignResults

    Raises
    ------
    washfit.records.results.ResultsError
        When the folder holds neither runs.csv nor spectra.nc, or a file does not have its
        record's form (the file and the field are named).

    Warns
    -----
    washfit.core.generation.GenerationWarning
        When the folder's files are not one complete generation of ``washfit analyze``'s outputs
        (a file changed or left from another analysis, an interrupted commit); each problem is
        named, and listed in ``problems``.
    """
    out_dir = Path(out_dir)
    runs_csv = out_dir / "runs.csv"
    if not runs_csv.is_file() and not (out_dir / "spectra.nc").is_file():
        raise ResultsError(
            f"{out_dir}: no runs.csv (nor spectra.nc) here; give the output folder of washfit "
            "analyze or washfit profiles"
        )
    generation, problems = check_generation(out_dir)
    if problems:
        warnings.warn(
            GenerationWarning(
                f"{out_dir}: its files are not one complete set of washfit analyze's outputs"
                + (f" (generation {generation})" if generation else "")
                + ": "
                + "; ".join(problems)
                + ". The results below may mix two analyses: run washfit analyze again."
            ),
            stacklevel=2,
        )
    table = _optional(read_runs, runs_csv)
    tables = {n: _optional(read_runs, out_dir / f"{n}.csv") for n in ("groups", "gcheck")}
    return CampaignResults(
        out_dir=out_dir,
        runs=None if table is None else runs_dataset(table),
        growth=_optional(read_growth_nc, out_dir / "growth.nc"),
        spectra=_optional(read_spectra_nc, out_dir / "spectra.nc"),
        groups=None
        if tables["groups"] is None
        else table_dataset(tables["groups"], "groups.csv", "group"),
        gcheck=None
        if tables["gcheck"] is None
        else table_dataset(tables["gcheck"], "gcheck.csv", "row"),
        constants=_optional(Constants.read, out_dir / "constants.json"),
        stability=_optional(StabilityReport.read, out_dir / "stability.json"),
        summary=_optional(Summary.read, out_dir / "summary.json"),
        generation=generation,
        problems=problems,
    )
