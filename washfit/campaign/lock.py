"""One ``washfit analyze`` at a time per output folder: an advisory lock, ``OUT_DIR/.washfit.lock``.

The lock is ``fcntl.flock`` on a file that also names its holder (process id, host, command, start
time), so a second process is refused with a message naming the first; the operating system
releases it when the holder exits, even when it is killed, so a stale lock never blocks a folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from pathlib import Path

from washfit.core.errors import WashfitError

__all__ = ["LOCK_NAME", "FolderBusy", "output_lock"]

#: The lock file inside the output folder.
LOCK_NAME = ".washfit.lock"


class FolderBusy(WashfitError, RuntimeError):
    """Another washfit process holds the output folder's lock."""


@contextlib.contextmanager
def output_lock(out_dir, command=None):
    """Hold the lock of `out_dir` for the duration of the ``with`` block.

    Parameters
    ----------
    out_dir : str or path-like
        An existing output folder. [-]
    command : list of str, optional
        The holder's command line, shown to a process that is refused. [-]

    Yields
    ------
    pathlib.Path
        The lock file.

    Raises
    ------
    FolderBusy
        When another process holds the lock (its pid, host, command and start are named).
    OSError
        When the lock file cannot be created (the folder is not writable).
    """
    import fcntl

    path = Path(out_dir) / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderBusy(_busy_message(path)) from None
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": " ".join(command or []),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(holder).encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock


def _busy_message(path):
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        holder = {}
    who = (
        f"process {holder.get('pid', '?')} on {holder.get('host', '?')}, started "
        f"{holder.get('started', '?')}: {holder.get('command') or 'washfit analyze'}"
    )
    return (
        f"{path.parent}: another washfit analyze is writing this output folder ({who}); "
        "wait for it to finish or choose another --out"
    )
