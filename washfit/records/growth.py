"""A campaign's per-window data of its free runs as one xarray Dataset: ``growth.nc``.

A free run's analysis (:func:`washfit.free.freeplow.analyze_free_run`) gives, besides one value
per run, lists along the run: the analysed mode's amplitude per two-lap window, the same from the
arm angle, the pattern band's rms per bed. They are kept on dimensions here, not in runs.csv:
``growth`` has dims ``run_id`` × ``window`` (coordinate: the window's centre, the rotation n =
bed index of its first bed + 1/2, shared by every run; NaN where a run has no such window) and
``run_id`` × ``bed`` (coordinate: the bed index n of h_n). ``in_fit`` marks each run's linear
window (``growth_window_first`` to ``growth_window_last`` of runs.csv).

:data:`FIELDS` is the one registry of these per-window fields: adding a list that the free stage
writes into its row is one line there (the Dataset, growth.nc, the data dictionary and runs.csv's
columns follow from it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FIELDS",
    "POSITIONS",
    "WindowField",
    "growth_dataset",
    "list_fields",
    "read_growth_nc",
    "write_growth_nc",
]


@dataclass(frozen=True)
class WindowField:
    """One per-window (or per-bed) list of a free run's row.

    Attributes
    ----------
    name : str
        The key of the list in the row, and the variable's name in the Dataset.
    dim : str
        ``"window"`` (one value per two-lap window) or ``"bed"`` (one per bed).
    units : str
        UDUNITS string ("1" dimensionless).
    long_name : str
        CF long_name.
    at : str or None
        The row's list of each value's position on `dim` (window centre or bed index); None:
        the dim's own (:data:`POSITIONS`), the telemeters' windows or the pattern's beds.
    """

    name: str
    dim: str
    units: str
    long_name: str
    at: str | None = None

    @property
    def positions(self):
        """The row key of this field's positions on its dim."""
        return self.at or POSITIONS[self.dim][0]


#: The per-window fields of a free run's row, one line each: (row key, dim, units, long_name[,
#: row key of its positions]). A new per-window list of the free stage (say the analysed mode's
#: phase per window, ``row["phase"]`` on the telemeters' windows) is one more line:
#: ``WindowField("phase", "window", "rad", "phase of the analysed mode")``; growth.nc, the data
#: dictionary and runs.csv (which then leaves the list out) follow.
FIELDS = (
    WindowField("amplitude", "window", "m", "|Z| of the analysed mode"),
    WindowField("amplitude_angle", "window", "m", "|Z| from the arm angle", "amplitude_angle_bed"),
    WindowField("rms", "bed", "m", "pattern band's rms height"),
    WindowField("amplitude_phase", "window", "rad", "arg Z of the analysed mode"),
    WindowField(
        "window_wavelength",
        "bed",
        "m",
        "dominant wavelength (periodogram peak in the pattern band)",
        "window_wavelength_bed",
    ),
    WindowField(
        "window_wavelength_centroid",
        "bed",
        "m",
        "centroid wavelength of the band (weights |A_j|^4, both telemeters averaged)",
        "window_wavelength_bed",
    ),
)

#: Per dim: the row's list of each value's position on it, and the coordinate's attributes.
POSITIONS = {
    "window": (
        "amplitude_bed",
        {
            "units": "1",
            "long_name": "rotation n",
            "comment": "centre of the two-lap window: the bed index of its first bed + 1/2",
        },
    ),
    "bed": ("rms_bed", {"units": "1", "long_name": "bed index n", "comment": "of the bed h_n"}),
}


def list_fields():
    """The row keys that are lists (the fields and their positions): not columns of runs.csv.

    Returns
    -------
    tuple of str
    """
    at = [f.positions for f in FIELDS] + [p for p, _ in POSITIONS.values()]
    return tuple(f.name for f in FIELDS) + tuple(dict.fromkeys(at))


def _as_list(value):
    # A row's list: as the free stage wrote it, or as its JSON text (the cache's, runs.csv's).
    if value is None or (isinstance(value, float) and math.isnan(value)) or value == "":
        return []
    if isinstance(value, str):
        value = json.loads(value)
    return [math.nan if v is None else float(v) for v in value]


def _grid(rows, dim):
    # The sorted union of the runs' positions on one dim (of every field on it).
    keys = {POSITIONS[dim][0]} | {f.positions for f in FIELDS if f.dim == dim}
    pos = sorted({p for r in rows for k in keys for p in _as_list(r.get(k))})
    return np.array(pos, dtype=float)


def _place(grid, pos, values, source):
    out = np.full(grid.size, np.nan)
    if values:
        if len(values) != len(pos):
            raise ValueError(f"{source}: {len(values)} values for {len(pos)} positions")
        out[np.searchsorted(grid, pos)] = values
    return out


def growth_dataset(rows, run_ids):
    """The growth Dataset of a campaign's runs (see the module docstring).

    Parameters
    ----------
    rows : list of dict
        The runs' rows (their lists as lists or as JSON text), in the order of `run_ids`. [-]
    run_ids : list of str
        The runs' index in runs.nc (:func:`washfit.records.results_xarray.runs_dataset`). [-]

    Returns
    -------
    xarray.Dataset
        Dims ``run_id``, ``window``, ``bed``; the variables of :data:`FIELDS`, ``amplitude_bed``
        (the run's bed index of each window's centre, NaN where it has none) and ``in_fit``
        (bool: the window is in the run's linear growth fit). Runs without lists (stage runs)
        are kept, all NaN, so that ``growth`` and ``runs`` share their ``run_id``.

    Raises
    ------
    ValueError
        When a row's list has another length than its positions (the run and the field named).
    """
    import xarray as xr

    grids = {d: _grid(rows, d) for d in POSITIONS}
    data = {}
    for f in FIELDS:
        arr = _stack(rows, run_ids, grids[f.dim], f.positions, f.name)
        data[f.name] = (("run_id", f.dim), arr, {"units": f.units, "long_name": f.long_name})
    key = POSITIONS["window"][0]
    bed = _stack(rows, run_ids, grids["window"], key, key)
    data["amplitude_bed"] = (
        ("run_id", "window"),
        bed,
        {"units": "1", "long_name": "the run's window centre", "comment": "NaN: no such window"},
    )
    lo = np.array([_number(r.get("growth_window_first")) for r in rows]).reshape(-1, 1)
    hi = np.array([_number(r.get("growth_window_last")) for r in rows]).reshape(-1, 1)
    with np.errstate(invalid="ignore"):
        fit = (bed >= lo - 1e-9) & (bed <= hi + 1e-9)
    data["in_fit"] = (
        ("run_id", "window"),
        fit,
        {
            "long_name": "window in the growth fit",
            "comment": "the run's linear window, growth_window_first..last of runs.nc",
        },
    )
    coords = {
        "run_id": (
            "run_id",
            np.array(run_ids, dtype=object),
            {"long_name": "run identifier (runs.nc's run_id)"},
        ),
        **{d: (d, grids[d], POSITIONS[d][1]) for d in POSITIONS},
    }
    return xr.Dataset(
        data,
        coords=coords,
        attrs={"title": "washfit growth.nc: free runs per window", "Conventions": "CF-1.10"},
    )


def _stack(rows, run_ids, grid, at, name):
    # (run, position) array of one field, NaN where a run has no value there.
    cols = [
        _place(grid, _as_list(r.get(at)), _as_list(r.get(name)), f"run {rid}: {name}")
        for r, rid in zip(rows, run_ids, strict=True)
    ]
    return np.vstack(cols) if cols else np.zeros((0, grid.size))


def _number(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def write_growth_nc(path, ds):
    """Write the growth Dataset atomically.

    Parameters
    ----------
    path : pathlib.Path
        Destination (``growth.nc``). [-]
    ds : xarray.Dataset
        From :func:`growth_dataset`. [-]

    Returns
    -------
    xarray.Dataset
        `ds`.

    Raises
    ------
    OSError
        When the file cannot be written; a previous growth.nc is then intact.
    """
    from washfit.core.atomic import atomic_path

    out = ds.copy()
    out["in_fit"] = out["in_fit"].astype("i1")  # netCDF has no bool; flag_values says which
    out["in_fit"].attrs.update(flag_values=np.array([0, 1], "i1"), flag_meanings="outside inside")
    with atomic_path(path, suffix=".nc") as tmp:
        out.to_netcdf(tmp, engine="netcdf4", format="NETCDF4")
    return ds


def read_growth_nc(path):
    """Open growth.nc (loaded into memory, the file closed), ``in_fit`` as bool.

    Parameters
    ----------
    path : pathlib.Path
        The file. [-]

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    OSError
        When the file cannot be read.
    """
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        ds = ds.load()
    ds["in_fit"] = ds["in_fit"].astype(bool)
    for k in ("flag_values", "flag_meanings"):
        ds["in_fit"].attrs.pop(k, None)
    return ds
