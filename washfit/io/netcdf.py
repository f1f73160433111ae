"""washfit's own netCDF: the canonical run dataset on disk (written by :func:`write_netcdf`).

netCDF attributes hold only strings and numbers, so the dataset keeps its structures as JSON
strings and its times as ISO strings already; the same schema validates it before writing and after
reading. Reading parses the bytes in memory (one read-only pass, hashed on the way).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import xarray as xr

from washfit.core import lazy_dask
from washfit.core.atomic import atomic_path
from washfit.core.errors import RunFormatError, SchemaError
from washfit.io._files import describe_unknown, read_bytes, refuse_lfs_pointer, sniff
from washfit.io.canonical import attr_value
from washfit.records import schema

lazy_dask.install()  # xarray skips importing dask until dask is imported

__all__ = ["read_netcdf", "write_netcdf"]

_PROVENANCE = ("source_file", "source_sha256", "reader")


def read_netcdf(path):
    """Read a run dataset that washfit wrote as netCDF.

    Parameters
    ----------
    path : str or path-like
        A ``.nc`` file.

    Returns
    -------
    xarray.Dataset
        In memory (the file is closed). ``reader`` is ``"netcdf"``, ``source_file`` and
        ``source_sha256`` name this file; the raw file it was converted from stays in
        ``raw_source_file``, ``raw_source_sha256`` and ``raw_reader``.

    Raises
    ------
    RunFormatError
        When the file is not netCDF.
    SchemaError
        When it is netCDF but not a valid washfit run dataset (every problem listed).
    """
    import netCDF4

    path = Path(path)
    data, digest = read_bytes(path, digest=True)
    refuse_lfs_pointer(path, data, "netCDF")
    kind = sniff(data[:32])
    if kind != "netcdf":
        raise RunFormatError(
            path,
            f"is not a netCDF file, found {describe_unknown(data) if data else 'an empty file'}",
        )
    try:
        nc = netCDF4.Dataset(path.name, mode="r", memory=data)
    except Exception as exc:  # noqa: BLE001  netCDF4/HDF5 raise many types on corrupt input
        raise RunFormatError(
            path, f"cannot be opened as netCDF: {type(exc).__name__}: {exc}"
        ) from None
    try:
        store = xr.backends.NetCDF4DataStore(nc)
        # Closing the xarray dataset closes the store and the in-memory netCDF4 handle.
        with xr.open_dataset(store, decode_times=False, decode_timedelta=False) as ds:
            ds = ds.load()
    except Exception as exc:  # noqa: BLE001  xarray's decoders, likewise: re-raised naming the file
        with contextlib.suppress(Exception):
            nc.close()
        raise RunFormatError(
            path, f"cannot be decoded as a dataset: {type(exc).__name__}: {exc}"
        ) from None
    for name in list(ds.variables):
        ds[name].encoding = {}
    attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in ds.attrs.items()}
    for key in _PROVENANCE:
        if key in attrs and f"raw_{key}" not in attrs:
            attrs[f"raw_{key}"] = attrs[key]
    attrs.update(source_file=path.name, source_sha256=digest, reader="netcdf")
    ds.attrs = attrs
    problems = schema.dataset_problems(ds)
    if problems:
        raise SchemaError(problems, source=str(path))
    return ds


def write_netcdf(ds, path):
    """Write a run dataset as canonical netCDF, atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        A canonical run dataset (validated before anything is written).
    path : str or path-like
        Destination ``.nc``; a previous file there is replaced only once the new one is complete.

    Returns
    -------
    pathlib.Path
        `path`.

    Raises
    ------
    SchemaError
        When `ds` breaks the schema; nothing is written.
    OSError
        When the file cannot be written; a previous file is then intact.
    """
    path = Path(path)
    problems = schema.dataset_problems(ds)
    if problems:
        raise SchemaError(problems, source=f"dataset to write to {path}")
    out = ds.copy()
    out.attrs = {str(k): attr_value(v) for k, v in ds.attrs.items()}
    for key in _PROVENANCE:
        if key in out.attrs and out.attrs.get("reader") != "netcdf":
            out.attrs.setdefault(f"raw_{key}", out.attrs[key])
    encoding = {name: {"zlib": True, "complevel": 1} for name in out.data_vars}
    with atomic_path(path, suffix=".nc") as tmp:
        out.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
    return path
