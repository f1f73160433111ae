"""Reader of MATLAB ``.mat`` files (v5 through v7, via ``scipy.io``).

Two uses. :func:`mat_variables` lists what any .mat file holds (numeric arrays, numbers, text,
struct fields as ``struct.field``): the source of a lab's own layout (:mod:`washfit.io.layout`).
:func:`read_mat` reads a run written in washfit's own layout as a .mat file, the counterpart of
the CSV + JSON export: a ``time`` vector [s] and one vector per channel (volts), a struct
``properties`` of run properties and a struct ``channels`` of each channel's properties (the
JSON sidecar's ``channels``). v7.3 files are HDF5 and are refused with the way out.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from washfit.core.errors import RunFormatError, RunSchemaError
from washfit.io._files import read_bytes, refuse_lfs_pointer
from washfit.io.canonical import build_dataset
from washfit.io.header import ChannelHeader, RawRun
from washfit.records import schema

__all__ = ["mat_variables", "read_mat", "read_mat_raw"]

_HEADER = b"MATLAB 5.0 MAT-file"


def _load(path, data):
    """scipy.io.loadmat of the bytes, structs as dicts; errors name the file."""
    import scipy.io

    refuse_lfs_pointer(path, data, "MATLAB")
    if not data:
        raise RunFormatError(path, "is empty (0 bytes), not a MATLAB .mat file")
    if data[:19] == b"MATLAB 7.3 MAT-file" or data[:8] == b"\x89HDF\r\n\x1a\n":
        raise RunFormatError(
            path,
            "is a MATLAB v7.3 (HDF5) file, which washfit does not read: save it with "
            "save(..., '-v7') in MATLAB",
        )
    try:
        return scipy.io.loadmat(io.BytesIO(data), simplify_cells=True)
    except Exception as exc:  # noqa: BLE001  scipy.io raises many types on corrupt input
        raise RunFormatError(
            path, f"cannot be read as a MATLAB .mat file: {type(exc).__name__}: {exc}"
        ) from None


def _plain(value):
    """A .mat value as numpy array (numeric), number, str, or dict (struct); None otherwise."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, str):
        return value
    arr = np.asarray(value)
    if arr.dtype.kind in "biuf":
        return arr.item() if arr.ndim == 0 else arr.astype(np.float64).ravel()
    if arr.dtype.kind == "U":
        return str(arr.item()) if arr.ndim == 0 else " ".join(map(str, arr.ravel()))
    return None


def mat_variables(path, data=None):
    """The variables of a .mat file, struct fields flattened as ``struct.field``.

    Parameters
    ----------
    path : str or path-like
        The file. [-]
    data : bytes, optional
        Its bytes when already read (:func:`washfit.io._files.read_bytes`). [-]

    Returns
    -------
    dict
        {name: numpy.ndarray (float64, flattened) or float or str}; MATLAB's own entries
        (``__header__``...) and values of other types (cells, objects) left out. [-]

    Raises
    ------
    RunFormatError
        When the file is not a readable .mat file (or a v7.3 one).
    """
    path = Path(path)
    if data is None:
        data = read_bytes(path)
    out = {}

    def put(prefix, value):
        value = _plain(value)
        if isinstance(value, dict):
            for k, v in value.items():
                put(f"{prefix}.{k}", v)
        elif value is not None:
            out[prefix] = value

    for name, value in _load(path, data).items():
        if not name.startswith("__"):
            put(name, value)
    return out


def read_mat_raw(path):
    """Read a run in washfit's .mat layout into a :class:`~washfit.io.header.RawRun`.

    Parameters
    ----------
    path : str or path-like
        The ``.mat`` file. [-]

    Returns
    -------
    RawRun
        Its channels (volts) with their properties, before calibration.

    Raises
    ------
    RunFormatError
        When the file is not a readable .mat v5-v7 file, has no struct ``properties`` or
        ``channels``, no ``time`` vector of at least 2 samples, or channels of other lengths.
    """
    path = Path(path)
    data, digest = read_bytes(path, digest=True)
    raw = _load(path, data)
    props, chans = raw.get("properties"), raw.get("channels")
    for key, value in (("properties", props), ("channels", chans)):
        if not isinstance(value, dict):
            raise RunFormatError(
                path,
                f"expected a struct '{key}' (washfit's .mat layout; a lab's own .mat file is "
                "read with a layout file: washfit inspect FILE --suggest-layout)",
                field=key,
            )
    t = _plain(raw.get("time"))
    if not isinstance(t, np.ndarray) or t.size < 2:
        raise RunFormatError(path, "expected a vector 'time' of at least 2 samples [s]", "time")
    from washfit.io.csvjson import _time_problem

    bad_time = _time_problem(t)
    if bad_time is not None:
        raise RunFormatError(path, bad_time, field="time")
    problems, headers, volts = [], {}, {}
    for name, cprops in chans.items():
        values = _plain(raw.get(name))
        if not isinstance(values, np.ndarray) or values.size != t.size:
            n = values.size if isinstance(values, np.ndarray) else "no"
            problems.append(
                f"channel '{name}': expected a vector of {t.size} samples like 'time', found {n}"
            )
            continue
        header, probs = ChannelHeader.from_properties(name, _plain(cprops), need_timing=False)
        problems.extend(probs)
        if header is not None:
            headers[name], volts[name] = header, values
    properties = {k: _plain(v) for k, v in props.items()}
    if problems and not headers:
        raise RunSchemaError(path, problems + schema.property_problems(properties))
    return RawRun(
        path=path,
        reader="mat",
        properties=properties,
        headers=headers,
        volts=volts,
        time=t,
        sha256=digest,
        problems=problems,
    )


def read_mat(path):
    """Read a run in washfit's .mat layout into the canonical run dataset.

    Parameters
    ----------
    path : str or path-like
        The ``.mat`` file. [-]

    Returns
    -------
    xarray.Dataset
        The canonical run dataset (see ``data_schema/run_dataset.schema.json``).

    Raises
    ------
    RunFormatError
        See :func:`read_mat_raw`.
    RunSchemaError
        Listing every problem of its properties, channel headers and signals.
    """
    return build_dataset(read_mat_raw(path))
