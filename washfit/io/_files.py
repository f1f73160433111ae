"""Reading a raw file once, read-only: its bytes, its sha256, and what kind of file it is."""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import threading
from pathlib import Path

from washfit.core.errors import RunFormatError

__all__ = ["read_bytes", "recording_reads", "sha256", "sniff"]

_READS = threading.local()


@contextlib.contextmanager
def recording_reads():
    """Record the sha256 of every file :func:`read_bytes` reads in this thread during the block.

    The readers parse the bytes :func:`read_bytes` returned; the digests recorded are of those
    very bytes, so a result can be keyed by what produced it even when the file changes on disk
    between a hash taken earlier and the read (``washfit analyze``'s cache).

    Yields
    ------
    dict
        Absolute path (str) -> sha256 of the bytes read, filled as files are read. [-]
    """
    previous = getattr(_READS, "log", None)
    _READS.log = log = {}
    try:
        yield log
    finally:
        _READS.log = previous


_LFS = b"version https://git-lfs"


def read_bytes(path, digest=False):
    """All bytes of `path`, opened read-only.

    Parameters
    ----------
    path : str or path-like
        File to read.
    digest : bool
        Also return the sha256 of the bytes (computed once, shared with
        :func:`recording_reads`).

    Returns
    -------
    bytes, or (bytes, str) with `digest`

    Raises
    ------
    RunFormatError
        When the file does not exist, is a folder, or cannot be read.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise RunFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise RunFormatError(path, "is a folder, not a run file") from None
    except PermissionError as exc:
        raise RunFormatError(path, f"cannot be read: {exc.strerror}") from None
    log = getattr(_READS, "log", None)
    if not digest and log is None:
        return data
    hexdigest = hashlib.sha256(data).hexdigest()
    if log is not None:
        log[os.path.abspath(path)] = hexdigest
    return (data, hexdigest) if digest else data


def sha256(path):
    """Hex sha256 digest of a file, read in blocks.

    Parameters
    ----------
    path : str or path-like
        File.

    Returns
    -------
    str
        64 lower-case hex digits.

    Raises
    ------
    OSError
        When the file cannot be read.
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sniff(head):
    """What a file's first bytes say it is: tdms, netcdf, mat, lfs, empty or unknown.

    Parameters
    ----------
    head : bytes
        The file's first bytes (at least 32).

    Returns
    -------
    str
    """
    if not head:
        return "empty"
    if head.startswith(b"TDSm"):
        return "tdms"
    if head.startswith(_LFS):
        return "lfs"
    if head.startswith((b"\x89HDF\r\n\x1a\n", b"CDF")):
        return "netcdf"
    if head.startswith(b"MATLAB 5.0 MAT-file"):
        return "mat"
    return "unknown"


def refuse_lfs_pointer(path, data, what):
    """Raise when a file holds a Git LFS pointer instead of its data.

    Parameters
    ----------
    path : pathlib.Path
        The file (named in the message).
    data : bytes
        Its bytes (or at least the first 32).
    what : str
        The format expected, e.g. "TDMS".

    Raises
    ------
    RunFormatError
        When `data` is a Git LFS pointer file.
    """
    if data.startswith(_LFS):
        raise RunFormatError(
            path, f"is a Git LFS pointer, not the {what} data: fetch it with `git lfs pull`"
        )


def describe_unknown(head):
    """A short, printable description of a file's first bytes for error messages."""
    text = head[:16]
    if all(32 <= b < 127 for b in text):
        return repr(text.decode("ascii"))
    return text.hex(" ")


def is_manifest(path):
    """Whether `path` is a scan manifest (a CSV whose header has ``file`` and ``lap``).

    Parameters
    ----------
    path : path-like
        A file of the campaign folder. [-]

    Returns
    -------
    bool

    Raises
    ------
    None
        An unreadable file is not a manifest (False).
    """
    path = Path(path)
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            head = fh.readline()
    except OSError:
        return False
    cells = {c.strip().strip('"').lower() for c in re.split(r"[,;\t]", head)}
    return {"file", "lap"} <= cells
