"""Lab profile scans' mode spectra as one xarray Dataset: ``spectra.nc`` (``washfit profiles``).

Dims ``scan`` (coordinates: its file, series and lap) × ``mode`` (the track mode j, k_j = 2π j /
L): the wavenumber k, the amplitude |A_j| and phase arg A_j of every usable scan, and each scan's
noise floor. profiles_spectra.json keeps the report's first and last profile of each series; this
Dataset holds every scan's whole spectrum.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["VARIABLES", "read_spectra_nc", "spectra_dataset", "write_spectra_nc"]

#: The Dataset's variables: name -> (units, long_name).
VARIABLES = {
    "k": ("m-1", "wavenumber of the track mode, k_j = 2 pi j / L"),
    "amplitude": ("m", "mode amplitude |A_j|"),
    "phase": ("rad", "mode phase arg A_j"),
    "noise_floor": ("m", "per-component noise floor of the scan's mode amplitudes"),
}


def spectra_dataset(scans):
    """The spectra Dataset of analysed scans.

    Parameters
    ----------
    scans : list of tuple
        Per usable scan: (file, series, lap, track_length [m], k [m-1], A (complex) [m],
        noise_floor [m]). [-]

    Returns
    -------
    xarray.Dataset
        Dims ``scan`` × ``mode`` (j = 1 up to the largest of any scan); NaN where a scan has no
        such mode.

    Raises
    ------
    ValueError
        When a scan's k and A differ in length (the file named).
    """
    import xarray as xr

    modes = []
    for file, _s, _lap, L, k, A, _n in scans:
        if len(k) != len(A):
            raise ValueError(f"{file}: {len(k)} wavenumbers for {len(A)} mode amplitudes")
        modes.append(np.rint(np.asarray(k, float) * L / (2 * math.pi)).astype(int))
    top = max((int(j.max()) for j in modes if j.size), default=0)
    shape = (len(scans), top)
    k_, amp, ph = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    for i, ((_f, _s, _l, _L, k, A, _n), j) in enumerate(zip(scans, modes, strict=True)):
        keep = j >= 1
        col = j[keep] - 1
        k_[i, col] = np.asarray(k, float)[keep]
        amp[i, col] = np.abs(np.asarray(A)[keep])
        ph[i, col] = np.angle(np.asarray(A)[keep])
    values = {"k": k_, "amplitude": amp, "phase": ph}
    data = {
        n: (("scan", "mode"), v, dict(zip(("units", "long_name"), VARIABLES[n], strict=True)))
        for n, v in values.items()
    }
    floor = np.array([float(s[6]) for s in scans], dtype=float)
    data["noise_floor"] = (
        ("scan",),
        floor,
        dict(zip(("units", "long_name"), VARIABLES["noise_floor"], strict=True)),
    )
    coords = {
        "mode": ("mode", np.arange(1, top + 1), {"units": "1", "long_name": "track mode j"}),
        "file": (
            "scan",
            np.array([str(s[0]) for s in scans], dtype=object),
            _text("scan file (as the manifest names it)"),
        ),
        "series": (
            "scan",
            np.array([str(s[1]) for s in scans], dtype=object),
            _text("series (one experiment) of the scan"),
        ),
        "lap": (
            "scan",
            np.array([int(s[2]) for s in scans], dtype=np.int64),
            {"units": "1", "long_name": "lap number of the scan"},
        ),
    }
    return xr.Dataset(
        data,
        coords=coords,
        attrs={
            "title": "washfit spectra.nc: mode spectra of profile scans",
            "Conventions": "CF-1.10",
        },
    )


def _text(name):
    return {"long_name": name}


def write_spectra_nc(path, ds):
    """Write the spectra Dataset atomically.

    Parameters
    ----------
    path : pathlib.Path
        Destination (``spectra.nc``). [-]
    ds : xarray.Dataset
        From :func:`spectra_dataset`. [-]

    Returns
    -------
    xarray.Dataset
        `ds`.

    Raises
    ------
    OSError
        When the file cannot be written; a previous spectra.nc is then intact.
    """
    from washfit.core.atomic import atomic_path

    with atomic_path(path, suffix=".nc") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4")
    return ds


def read_spectra_nc(path):
    """Open spectra.nc, loaded into memory (the file closed).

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
        return ds.load()
