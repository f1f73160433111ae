"""One washfit writer at a time per output folder: an advisory lock on ``OUT_DIR/.washfit.lock``.

``washfit analyze`` and ``washfit report`` take it. The lock is ``fcntl.flock`` on a file that
also names its holder (process id, host, command, start time), so a second process is refused
with a message naming the first; the operating system releases it when the last descriptor of
the locked open file closes, which is when the holder exits, even when it is killed, so a stale
lock never blocks a folder. Only the process that took it holds it: the descriptor is opened
close-on-exec (a spawned or exec'ed child never has it) and every forked child closes its copy
at once (``os.register_at_fork``), so a worker process that outlives a killed main process (an
orphan under PID 1) does not keep the folder locked. flock is advisory: a process that ignores
the file (an editor, another tool) is not stopped, and on some network filesystems flock is not
shared between hosts.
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

#: Descriptors of the locks this process holds: a forked child closes its copies.
_HELD = set()


def _close_held_in_child():
    # In a forked child: its copies of the lock descriptors are closed, so that only the
    # process that took a lock holds it (flock is shared by every copy of the descriptor).
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_in_child)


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
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
    _HELD.add(fd)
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
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(holder).encode(), 0)
        except OSError:  # a full disk: the lock holds all the same, unnamed
            pass
        yield path
    finally:
        _HELD.discard(fd)
        os.close(fd)  # releases the lock


def _busy_message(path):
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        holder = {}
    if not isinstance(holder, dict):
        holder = {}
    who = (
        f"process {holder.get('pid', '?')} on {holder.get('host', '?')}, started "
        f"{holder.get('started', '?')}: {holder.get('command') or 'washfit analyze'}"
    )
    return (
        f"{path.parent}: another {_tool(holder.get('command'))} is writing this output folder "
        f"({who}); "
        "wait for it to finish or choose another --out"
    )


def _tool(command):
    # "washfit analyze" or "washfit report", from the holder's command line.
    words = str(command or "").split()
    if len(words) >= 2 and words[0] == "washfit":
        return f"washfit {words[1]}"
    return "washfit analyze"
