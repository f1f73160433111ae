"""Where a campaign's per-run tasks run: in this process, in local worker processes, or on dask.

Every executor takes the same list of tasks (an explicit key and the arguments of one call of the
per-run function) and gives back the same results in the same order, so that all executors write
identical ``runs.csv`` files. The per-run function catches its own errors (a bad run is a result
with ``status = "failed"``, never an exception), so anything an executor sees failing is a fault of
the infrastructure: a worker process that died (killed, out of memory, a crash in a C library).
Only those are retried, a bounded number of times; a run that kills its worker every time comes
back as an :class:`InfrastructureFailure` and the campaign carries on with the others.

Memory: each worker holds one run at a time; results are small dicts gathered as they finish
(the campaign runner keeps only its own normalized copy of each: ``keep=False``).

Threads: numpy's and scipy's OpenBLAS start one thread per core in every process that loads
them. With N workers on N cores that is N x N threads, and OpenBLAS's threads spin while they
wait, so the workers would compete for the cores with each other's threads. Every worker
therefore runs with one native thread (:func:`limit_native_threads`): the parallelism is across
runs, not inside them. dask's workers started by a nanny (a ``LocalCluster``'s, ``dask
worker``'s) get the same from distributed's default ``nanny.pre-spawn-environ``
(OPENBLAS/OMP/MKL_NUM_THREADS = 1). That default also sets ``MALLOC_TRIM_THRESHOLD_=65536``, which
slows the per-run analysis down (see :func:`_run_dask`); the ``LocalCluster`` washfit starts goes
without it (docs/guide/campaigns.md: a cluster of your own).
"""

from __future__ import annotations

import ctypes
import logging
import os
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from washfit.campaign.choices import EXECUTORS
from washfit.core.errors import WashfitError

__all__ = [
    "EXECUTORS",
    "MAX_ATTEMPTS",
    "ExecutorError",
    "InfrastructureFailure",
    "Task",
    "limit_native_threads",
    "run_tasks",
]

log = logging.getLogger(__name__)


#: Attempts per task when its worker dies (the first one included).
MAX_ATTEMPTS = 3


#: Environment variables through which the native thread pools (OpenMP, OpenBLAS, MKL, BLIS,
#: Apple Accelerate, numexpr) read their size when they are loaded.
THREAD_ENV = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)

# Setters of the OpenBLAS builds numpy and scipy ship (scipy-openblas, 64- and 32-bit
# integer interfaces) and of a plain system OpenBLAS.
_OPENBLAS_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def limit_native_threads(n=1):
    """Limit the native thread pools of this process to `n` threads.

    Sets :data:`THREAD_ENV` (read by libraries loaded from now on, and inherited by child
    processes) and resizes every OpenBLAS already loaded in this process (numpy and scipy each
    load their own copy, which read the environment only when they were loaded). Used as the
    initializer of the ``processes`` executor's workers: forked workers inherit numpy already
    loaded, so the environment alone would come too late.

    Parameters
    ----------
    n : int
        Threads per pool. [-]

    Returns
    -------
    int
        How many loaded OpenBLAS libraries were resized. [-]
    """
    for name in THREAD_ENV:
        os.environ[name] = str(int(n))
    resized = 0
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _OPENBLAS_SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter.argtypes, setter.restype = [ctypes.c_int], None
                setter(int(n))
                resized += 1
                break
    return resized


def _loaded_openblas():
    # The shared libraries mapped into this process (Linux); elsewhere only the environment acts.
    try:
        with open("/proc/self/maps") as fh:
            fields = [line.split(None, 5) for line in fh]
    except OSError:
        return []
    paths = {f[5].strip() for f in fields if len(f) == 6}
    return sorted(p for p in paths if "openblas" in os.path.basename(p).lower() and ".so" in p)


class ExecutorError(WashfitError):
    """The executor itself cannot run (its worker processes die before running anything)."""


@dataclass(frozen=True)
class Task:
    """One call of the per-run function.

    Attributes
    ----------
    key : str
        Explicit, stable task key (derived from the run's sha256 and the settings). [-]
    args : tuple
        Positional arguments (plain, picklable values). [-]
    """

    key: str
    args: tuple


@dataclass(frozen=True)
class InfrastructureFailure:
    """The result of a task whose worker kept dying.

    Attributes
    ----------
    reason : str
        What happened, for the summary. [-]
    """

    reason: str


def run_tasks(
    fn,
    tasks,
    executor="serial",
    workers=None,
    scheduler=None,
    on_result=None,
    background=None,
    keep=True,
):
    """Run ``fn(*task.args)`` for every task and return the results in task order.

    Parameters
    ----------
    fn : callable
        Module-level (picklable) function; must not raise for data problems. [-]
    tasks : list of Task
        The work. [-]
    executor : {"serial", "processes", "dask"}
        Where to run. [-]
    workers : int, optional
        Worker processes (processes, dask LocalCluster); default: the number of CPUs. [-]
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``); dask only. [-]
    on_result : callable, optional
        Called as ``on_result(index, result)`` in this process as each task finishes (in
        completion order), e.g. to cache the result and advance a progress bar. [-]
    background : callable, optional
        Called without arguments in a thread of this process while the workers run
        (``processes``, ``dask``; ignored by ``serial``), e.g. to import the modules of the
        stages that follow instead of importing them after the workers are done. Started once
        the local workers are forked (a fork while it holds an import lock would deadlock the
        child) and joined before any new pool is forked and before returning; its exceptions
        are not raised: an ImportError is logged at debug level (the stage that needs the import
        meets the error itself), any other at warning level (a bug). [-]
    keep : bool
        Return the results. False: `on_result` consumes each one and the list holds None, so
        that a campaign's results are not held twice (the caller keeps its own small records). [-]

    Returns
    -------
    list
        ``fn``'s return values, or :class:`InfrastructureFailure` for tasks that could not run
        (None everywhere when not `keep`).

    Raises
    ------
    ValueError
        For an unknown executor or a scheduler given with another executor.
    ImportError
        For ``dask`` when dask.distributed is not installed (with the install hint).
    ExecutorError
        When local worker processes keep dying before running any task.
    OSError
        When the dask scheduler at `scheduler` cannot be reached.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    if scheduler and executor != "dask":
        raise ValueError("--scheduler only applies to --executor dask")
    on_result = on_result or (lambda i, r: None)
    if not tasks:
        return []
    if executor == "serial":
        return _run_serial(fn, tasks, _consume(on_result, keep))
    if executor == "processes":
        return _run_processes(fn, tasks, workers or _cpus(), _consume(on_result, keep), background)
    return _run_dask(
        fn, tasks, workers or _cpus(), scheduler, _consume(on_result, keep), background
    )


def _consume(on_result, keep):
    # on_result returning what the executor stores: the result, or None once consumed.
    if keep:

        def call(i, result):
            on_result(i, result)
            return result
    else:

        def call(i, result):
            on_result(i, result)

    return call


def _cpus():
    import os

    return max(
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 1
    )


def _run_serial(fn, tasks, on_result):
    results = []
    for i, task in enumerate(tasks):
        results.append(on_result(i, fn(*task.args)))
    return results


class _Background:
    """`fn` in a daemon thread, started at most once; exceptions logged at debug level."""

    def __init__(self, fn):
        self.fn, self.thread = fn, None

    def start(self):
        if self.fn is not None and self.thread is None:
            self.thread = threading.Thread(target=self._run, name="washfit-background", daemon=True)
            self.thread.start()

    def _run(self):
        try:
            self.fn()
        except ImportError:  # the stage that needs the module meets the error itself
            log.debug("background import failed", exc_info=True)
        except Exception:  # a bug in the background work: said, never fatal
            log.warning(
                "background work failed (a washfit bug; the results are not affected)",
                exc_info=True,
            )

    def join(self):
        if self.thread is not None:
            self.thread.join()


def _new_pool(workers):
    return ProcessPoolExecutor(
        max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),)
    )


def _init_worker(parent_pid):
    # Each worker: one native thread, and no life after this process (a kill -9 of the main
    # process left its forked workers waiting forever under PID 1, holding the inherited fds).
    from washfit.core.workers import die_with_parent

    die_with_parent(parent_pid)
    limit_native_threads(1)


def _run_processes(fn, tasks, workers, on_result, background=None):
    # At most 2 x `workers` tasks are in flight: a task is only its arguments (a path) until a
    # worker runs it, so memory stays at one run per worker, and a worker that finishes finds
    # its next task already queued instead of idling while this process collects the result
    # and submits another. When a worker dies the pool breaks and every task in flight dies
    # with it, so which one killed it is unknown: those tasks become suspects and are rerun one
    # at a time in a fresh pool. A suspect that kills its worker while alone is charged; after
    # MAX_ATTEMPTS - 1 such deaths it is given up as an InfrastructureFailure, and innocent
    # neighbours are never charged.
    results = [None] * len(tasks)
    deaths = [0] * len(tasks)  # deaths while running alone: surely this task's
    killed = [0] * len(tasks)  # all deaths of a pool while this task was in it
    queue = list(range(len(tasks)))[::-1]  # a stack: pop() gives task order
    suspects = []
    idle_breaks = 0
    pool = _new_pool(workers)
    background = _Background(background)
    running = {}
    try:
        while queue or suspects or running:
            source, limit = (suspects, 1) if suspects else (queue, 2 * workers)
            broken = False
            while source and len(running) < limit:
                i = source.pop()
                try:
                    running[pool.submit(fn, *tasks[i].args)] = i
                except BrokenProcessPool:  # a worker died since the last wait: never started
                    source.append(i)
                    broken = True
                    break
            if running:  # the pool's workers are forked at its first submit
                background.start()
            if not broken:
                wait(running, return_when=FIRST_COMPLETED)
            dead = []
            for fut in [f for f in running if f.done()]:
                i = running.pop(fut)
                try:
                    results[i] = fut.result()
                except BrokenProcessPool:
                    dead.append(i)
                    continue
                results[i] = on_result(i, results[i])
            if not (broken or dead):
                continue
            # Every task still in flight died with the pool.
            dead += list(running.values())
            running.clear()
            idle_breaks = 0 if dead else idle_breaks + 1
            if idle_breaks > MAX_ATTEMPTS:
                raise ExecutorError(
                    "the worker processes keep dying before they run anything; "
                    "try --executor serial"
                )
            pool.shutdown(wait=True, cancel_futures=True)
            for i in dead:
                killed[i] += 1
                if len(dead) == 1:
                    deaths[i] += 1
                if deaths[i] >= MAX_ATTEMPTS - 1:
                    results[i] = InfrastructureFailure(
                        f"the worker process died each time it analysed this run ({killed[i]} "
                        "times: killed, out of memory, or a crash in a library); it was not "
                        "analysed"
                    )
                    results[i] = on_result(i, results[i])
                elif i not in suspects:
                    suspects.insert(0, i)
            log.warning("a worker process died; retrying the runs it may have been analysing")
            background.join()  # no fork while it may hold an import lock
            pool = _new_pool(workers)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        background.join()
    return results


def _quiet_dask_logs():
    # distributed configures its loggers at INFO when imported (cluster start-up, every
    # connection); a campaign's user wants warnings only, unless asked for debug output.
    if logging.getLogger().getEffectiveLevel() <= logging.DEBUG:
        return
    for name in list(logging.root.manager.loggerDict):
        if name.split(".")[0] in ("distributed", "dask", "tornado", "bokeh"):
            logging.getLogger(name).setLevel(logging.WARNING)


#: Fewest dask tasks kept in flight (see :func:`_dask_window`).
DASK_WINDOW = 64


def _dask_window(client):
    # Tasks in flight at a time: 4 per worker thread the cluster has now, at least DASK_WINDOW
    # (a cluster that grows later still finds work queued). Submitting every run at once would
    # make the main process, which holds a LocalCluster's scheduler, grow with the number of
    # runs while they are analysed.
    try:
        threads = sum(client.nthreads().values())
    except Exception:  # noqa: BLE001  a scheduler that cannot say: the floor
        threads = 0
    return max(DASK_WINDOW, 4 * threads)


def _run_dask(fn, tasks, workers, scheduler, on_result, background=None):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "--executor dask needs dask.distributed: pip install 'washfit[dask]'"
        ) from exc

    _quiet_dask_logs()
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        import dask

        # distributed's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which turns
        # off glibc's dynamic mmap threshold: every numpy temporary above 128 kB is then mapped
        # and page-faulted afresh, which slows the per-run analysis down severalfold. Our own
        # cluster does without it (a value set in the environment wins).
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,
            )
        client = Client(cluster)
    _quiet_dask_logs()
    results = [None] * len(tasks)
    background = _Background(background)  # dask's local workers are spawned, not forked
    try:
        # The per-run function never raises for data problems, so `retries` (and the scheduler's
        # own rescheduling of tasks whose worker died, up to distributed.scheduler.allowed-failures)
        # only ever act on faults of the infrastructure.
        window = _dask_window(client)
        queue = list(range(len(tasks)))[::-1]  # a stack: pop() gives task order
        index = {}

        def submit():
            i = queue.pop()
            fut = client.submit(
                fn, *tasks[i].args, key=tasks[i].key, retries=MAX_ATTEMPTS - 1, pure=False
            )
            index[fut.key] = i
            return fut

        pending = as_completed([submit() for _ in range(min(window, len(queue)))])
        background.start()
        for fut in pending:
            i = index.pop(fut.key)
            if queue:  # the next task before this result is handled: no worker idles meanwhile
                pending.add(submit())
            try:
                # If the worker holding a finished result died before we gathered it, the
                # scheduler recomputes the task and result() waits for it.
                results[i] = fut.result()
            except Exception as exc:  # noqa: BLE001  KilledWorker, CancelledError, a lost scheduler: fn itself never raises
                results[i] = InfrastructureFailure(
                    f"dask could not run this run's task ({type(exc).__name__}: {exc}); "
                    "it was not analysed"
                )
                log.warning("%s: %s", tasks[i].key, results[i].reason)
            fut.release()
            results[i] = on_result(i, results[i])
    finally:
        background.join()
        client.close()
        if cluster is not None:
            cluster.close()
    return results
