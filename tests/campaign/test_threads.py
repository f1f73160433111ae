"""The executors' workers run with one native (BLAS/OpenMP) thread each.

With N workers on N cores, OpenBLAS's default of one thread per core in every worker gave N x N
spinning threads, and 2 workers ran slower than one process. These tests read the thread count
back from the OpenBLAS libraries loaded inside the workers.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np
import pytest
import scipy.linalg  # noqa: F401  (scipy loads its own OpenBLAS: the workers must limit both)

from washfit.campaign.executors import Task, _loaded_openblas, limit_native_threads, run_tasks

_GETTERS = (
    "scipy_openblas_get_num_threads64_",
    "scipy_openblas_get_num_threads",
    "openblas_get_num_threads64_",
    "openblas_get_num_threads",
)


def blas_threads():
    """{library file name: its current thread count} of every OpenBLAS loaded in this process.
    [-]"""
    out = {}
    for path in _loaded_openblas():
        lib = ctypes.CDLL(path)
        for name in _GETTERS:
            getter = getattr(lib, name, None)
            if getter is not None:
                getter.restype = ctypes.c_int
                out[os.path.basename(path)] = getter()
                break
    return out


def probe(i):
    """What a worker sees: its pid, the thread env variables, its OpenBLAS thread counts, a
    result."""
    a = np.arange(16.0).reshape(4, 4) + np.eye(4) * i
    return {
        "pid": os.getpid(),
        "env": {
            k: os.environ.get(k)
            for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
        },
        "blas": blas_threads(),
        "trace": float(np.trace(a @ a)),
    }


def _expected_trace(i):
    a = np.arange(16.0).reshape(4, 4) + np.eye(4) * i
    return float(np.trace(a @ a))


@pytest.mark.skipif(not _loaded_openblas(), reason="numpy here is not linked to OpenBLAS")
def test_process_workers_run_one_blas_thread_each_and_keep_results():
    tasks = [Task(f"probe-{i}", (i,)) for i in range(6)]
    results = run_tasks(probe, tasks, executor="processes", workers=2)
    assert [r["trace"] for r in results] == [_expected_trace(i) for i in range(6)]
    assert all(r["pid"] != os.getpid() for r in results)
    for r in results:
        assert r["env"] == {
            "OPENBLAS_NUM_THREADS": "1",
            "OMP_NUM_THREADS": "1",
            "MKL_NUM_THREADS": "1",
        }
        # numpy's and scipy's copies, both loaded before the fork, both resized.
        assert len(r["blas"]) == len(blas_threads()) >= 1
        assert set(r["blas"].values()) == {1}


@pytest.mark.skipif(not _loaded_openblas(), reason="numpy here is not linked to OpenBLAS")
def test_limit_native_threads_resizes_every_loaded_openblas():
    # In a worker of its own, so that this test process keeps its thread pools.
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as pool:
        resized, after = pool.submit(_limit_in_worker, 1).result()
    assert resized == len(blas_threads()) == len(after) >= 1
    assert set(after.values()) == {1}


def _limit_in_worker(n):
    resized = limit_native_threads(n)
    return resized, blas_threads()


def _slow_square(i):
    import time

    time.sleep(0.05)
    return i * i


def test_background_runs_in_a_thread_of_this_process_while_workers_work_and_results_unchanged():
    import threading

    seen = []

    def background():
        seen.append((os.getpid(), threading.current_thread() is threading.main_thread()))

    tasks = [Task(f"sq-{i}", (i,)) for i in range(8)]
    assert run_tasks(
        _slow_square, tasks, executor="processes", workers=2, background=background
    ) == [i * i for i in range(8)]
    assert seen == [(os.getpid(), False)]  # once, in this process, not in the main thread
    seen.clear()
    assert run_tasks(_slow_square, tasks[:2], executor="serial", background=background) == [0, 1]
    assert seen == []  # serial: nothing runs beside the runs


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_results_consumed_by_on_result_are_not_kept_twice(executor):
    # keep=False (the campaign runner's): every result reaches on_result once, none is held after
    got = {}
    tasks = [Task(f"sq-{i}", (i,)) for i in range(5)]
    out = run_tasks(
        _slow_square, tasks, executor=executor, workers=2, on_result=got.__setitem__, keep=False
    )
    assert out == [None] * 5 and got == {i: i * i for i in range(5)}


def test_localcluster_workers_one_blas_thread_and_glibc_malloc_left_alone():
    # distributed's default MALLOC_TRIM_THRESHOLD_ made the per-run analysis 2-3x slower
    tasks = [Task("blas", ("OPENBLAS_NUM_THREADS",)), Task("trim", ("MALLOC_TRIM_THRESHOLD_",))]
    assert run_tasks(os.getenv, tasks, executor="dask", workers=1) == ["1", None]


def test_dask_keeps_a_bounded_window_of_tasks_and_the_task_order(monkeypatch):
    # 9 tasks through a window of 4 (one worker thread): each result in its task's place
    from washfit.campaign import executors

    monkeypatch.setattr(executors, "DASK_WINDOW", 1)
    names = ["OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS"] * 3
    tasks = [Task(f"env-{i}", (n,)) for i, n in enumerate(names)]
    seen = []
    out = run_tasks(
        os.getenv, tasks, executor="dask", workers=1, on_result=lambda i, r: seen.append(i)
    )
    assert out == ["1", None, "1"] * 3 and sorted(seen) == list(range(9))


def test_a_bug_in_the_background_work_is_said_and_never_fatal(caplog):
    def buggy():
        raise AttributeError("'tuple' object has no attribute 'get'")

    def missing():
        raise ImportError("no module named lmfit")

    tasks = [Task(f"sq-{i}", (i,)) for i in range(4)]
    with caplog.at_level("DEBUG", logger="washfit"):
        assert run_tasks(
            _slow_square, tasks, executor="processes", workers=2, background=buggy
        ) == [0, 1, 4, 9]
        assert run_tasks(
            _slow_square, tasks, executor="processes", workers=2, background=missing
        ) == [0, 1, 4, 9]
    levels = {r.levelname for r in caplog.records if "background" in r.getMessage()}
    warned = [r for r in caplog.records if r.levelname == "WARNING"]
    assert levels == {"WARNING", "DEBUG"} and len(warned) == 1
    assert "a washfit bug" in warned[0].getMessage() and "tuple" in warned[0].exc_text
