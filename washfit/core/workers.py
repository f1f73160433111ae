"""Worker processes that do not outlive the process that forked them.

A worker of a ``ProcessPoolExecutor`` whose parent is killed (kill -9, the OOM killer) is
re-parented to PID 1 and waits forever on its call queue, holding what it inherited: memory, the
files its parent had open. :func:`die_with_parent`, run first in each worker (the pool's
initializer), asks the kernel to kill it when its parent dies (Linux ``PR_SET_PDEATHSIG``);
elsewhere a daemon thread polls the parent's pid once a second.
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["die_with_parent"]

#: prctl option: the signal sent to this process when its parent (the forking thread) dies.
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid=None):
    """End this process when its parent dies.

    Parameters
    ----------
    parent_pid : int, optional
        The parent's pid as the parent knew it (``os.getpid()`` before the fork): when the
        parent already died (this process was re-parented before it got here), it exits now. [-]

    Returns
    -------
    str
        How: ``"pdeathsig"`` (the kernel's SIGKILL), ``"thread"`` (a watcher thread). [-]
    """
    how = "thread"
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                how = "pdeathsig"
        except (OSError, AttributeError):  # no prctl: the thread
            pass
    parent = parent_pid if parent_pid is not None else os.getppid()
    if os.getppid() != parent:
        os._exit(1)
    if how == "thread":
        threading.Thread(
            target=_watch, args=(parent,), name="washfit-watch-parent", daemon=True
        ).start()
    return how


def _watch(parent):
    import time

    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)
