"""Atomic file writes: every file washfit writes goes through here.

A write goes to a temporary file in the destination's folder, is flushed and fsync'ed, then
``os.replace``'d over the destination, so a failed write (full disk, crash, exception in the
producer) leaves the previous file intact and never a half-written one.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path", "jsonable", "write_bytes", "write_json", "write_text"]


@contextlib.contextmanager
def atomic_path(path, suffix=None, durable=True):
    """Yield a temporary path next to `path`; on success move it over `path`.

    Use it for writers that insist on opening the file themselves (netCDF4, matplotlib, npTDMS).

    Parameters
    ----------
    path : str or path-like
        Final destination.
    suffix : str, optional
        Suffix of the temporary file (some writers choose the format from it). Defaults to the
        destination's suffix.
    durable : bool
        Flush the file and its folder entry to disk (fsync) before returning. False for files
        whose loss in a power cut costs only a recomputation (cache entries): the rename stays
        atomic for every reader, and an fsync costs ~10-20 ms on a busy disk, a thousand times
        per campaign.

    Yields
    ------
    pathlib.Path
        Where the producer must write.

    Raises
    ------
    OSError
        When the folder cannot be written; the destination is then untouched. Its
        ``filename`` is the destination when the error itself named no file (a full disk). A
        producer's other error while the disk is full (under 64 KiB free) is raised as the
        OSError ENOSPC it comes from.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.",
        suffix=(suffix if suffix is not None else path.suffix) + ".tmp",
        dir=path.parent,
    )
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the mode a plain open() would have had.
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
        if durable:
            _fsync_dir(path.parent)
    except BaseException as exc:
        full = isinstance(exc, Exception) and not isinstance(exc, OSError) and _disk_full(tmp)
        with contextlib.suppress(OSError):
            tmp.unlink()
        if full:
            # A writer that hides the full disk behind its own error (netCDF4's "HDF error",
            # zlib's "buffer error" from matplotlib's PDF): said as what it is.
            raise OSError(
                errno.ENOSPC, f"No space left on device ({type(exc).__name__}: {exc})", str(path)
            ) from exc
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            # A write that failed (a full disk) names no file: name the destination.
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


#: Free space below which a failed write is taken for a full disk. [B]
_FULL_BELOW = 64 * 1024


def _disk_full(path):
    # Whether the filesystem holding `path` has (almost) no space left for unprivileged writes.
    try:
        st = os.statvfs(path.parent)
    except (OSError, AttributeError):
        return False
    return st.f_bavail * st.f_frsize < _FULL_BELOW


def _read_umask():
    # os.umask can only be read by setting it; do that once, at import, before the campaign runner
    # starts threads: a umask of 0 for a moment would leak into files another thread creates.
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


_UMASK = _read_umask()


def _default_mode():
    return 0o666 & ~_UMASK


def _fsync_dir(folder):
    # The rename is durable only once the directory entry is; not all platforms allow it.
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_bytes(path, data, durable=True):
    """Write `data` to `path` atomically.

    Parameters
    ----------
    path : str or path-like
        Destination.
    data : bytes
        Content.
    durable : bool
        fsync the file and its folder (see :func:`atomic_path`).

    Raises
    ------
    OSError
        When the write fails; the previous file is then intact.
    """
    with atomic_path(path, durable=durable) as tmp, open(tmp, "wb") as fh:
        fh.write(data)


def write_text(path, text, encoding="utf-8", durable=True):
    """Write `text` to `path` atomically (see :func:`write_bytes`).

    Raises
    ------
    OSError
        When the write fails; the previous file is then intact.
    """
    write_bytes(path, text.encode(encoding), durable=durable)


def write_json(path, obj, durable=True, **kwargs):
    """Write `obj` as indented, key-sorted JSON to `path` atomically.

    NaN and infinities are written as ``null`` (JSON has neither), so files stay readable by any
    JSON parser.

    Raises
    ------
    OSError
        When the write fails; the previous file is then intact.
    TypeError
        When `obj` holds something JSON cannot represent; nothing is written.
    """
    kwargs.setdefault("indent", 2)
    kwargs.setdefault("sort_keys", True)
    text = json.dumps(jsonable(obj), allow_nan=False, **kwargs) + "\n"
    write_text(path, text, durable=durable)


def jsonable(obj):
    """Return `obj` as plain JSON values: numpy scalars and arrays as Python ones, NaN and
    infinities as None, paths as str, tuples as lists (dict keys as str).

    Parameters
    ----------
    obj : object
        Nested dicts, lists, numbers, strings, numpy values, paths. [-]

    Returns
    -------
    object
    """
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [jsonable(v) for v in obj.tolist()]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
