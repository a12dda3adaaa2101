"""Worker processes of the simulated builds: one process pool for their independent runs.

Why processes
    A simulated run is the integrator (compiled, GIL released), the sensor's voltage
    synthesis (compiled, GIL released) and the diagnostics chain; the last holds the GIL
    for about a tenth of a run's CPU time, enough that two worker *threads* ran at 0.41x of
    one under load. Processes share nothing, so the runs of a baseline, its severity tables
    and an evaluation's held-out recordings (:func:`service.pipeline.simulated.simulate_features`)
    spread over the cores. The pool is :class:`concurrent.futures.ProcessPoolExecutor`.
Start method
    ``spawn``: a fresh interpreter per worker. ``fork`` copies a process that may hold
    threads (the job process's lease watchdog, tqdm's monitor, numba's thread pool) and
    database connections; ``forkserver`` would leave its server process behind the build.
    A spawned worker costs ~0.85 s of CPU before its first task (interpreter, imports),
    measured at a load average of 18 on 2 cores (``benchmarks/bench_baseline_cores.py``);
    its first run adds ~0.03 s at load 8 (0.40 s when the encoder's kernel came from numba's
    cache): the integrator and the encoder's kernel both come from the ahead-of-time compiled
    modules (:mod:`simulator._aot`; a task runs in the worker's main thread, where they are
    used), so a worker imports no numba. A build of several parts shares one pool
    (:func:`shared_pool`), so it pays this once per worker.
Tasks
    Small and picklable (a run's specification), answered with the features only (not
    the time histories); yielded in the order given, so a build is the same as the serial
    one.
No orphans
    Each worker asks the kernel to kill it when its parent dies (Linux ``PR_SET_PDEATHSIG``,
    which follows the thread that started it: the build's own, which outlives the pool) and a
    thread of it watches its parent's pid (everywhere): a job process terminated on cancellation,
    or one that lost its lease, takes its workers with it. A build that stops early (an
    error, a consumer that stops iterating) cancels the queued runs and joins the workers.
    Workers ignore SIGINT: Ctrl-C stops the caller, which shuts the pool down.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import TypeVar

__all__ = [
    "MIN_TASKS_PER_WORKER",
    "START_METHOD",
    "PoolError",
    "can_start_processes",
    "ordered_results",
    "pool_size",
    "shared_pool",
    "usable_cores",
]

#: Start method of the worker processes (see the module's notes).
START_METHOD = "spawn"
#: Fewest runs per worker process by default: a worker's start-up (~1.7 s of CPU at a load of 18,
#: about what 8 of a baseline's runs take) is then a small part of its work, and a build this size
#: on the serial path (the integrator on numba threads) is no slower.
MIN_TASKS_PER_WORKER = 20
#: How often a worker checks that its parent lives, s (where the kernel cannot be asked).
PARENT_POLL_S = 1.0

T = TypeVar("T")
R = TypeVar("R")


class PoolError(RuntimeError):
    """A worker process died before answering (killed, out of memory, or a script without the
    ``if __name__ == "__main__":`` guard: a spawned worker imports the main module again)."""


def usable_cores() -> int:
    """Cores this process may run on (its affinity where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def can_start_processes() -> bool:
    """False inside a daemonic process (``multiprocessing`` refuses it children)."""
    return not multiprocessing.current_process().daemon


def pool_size(requested: int | None, tasks: int) -> int:
    """Worker processes for ``tasks`` runs: ``requested``, at most one per task; by default the
    usable cores, as many as get :data:`MIN_TASKS_PER_WORKER` runs each (a smaller build runs in
    this process); 1 where this process may not start any (:func:`can_start_processes`)."""
    if not can_start_processes():
        return 1
    if requested is None:
        return max(1, min(usable_cores(), tasks // MIN_TASKS_PER_WORKER))
    return max(1, min(int(requested), tasks))


def _die_with_parent(parent_pid: int) -> None:
    """Kill this worker when ``parent_pid`` is gone: by the kernel on Linux, else by a watching thread."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - not glibc
            pass

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(PARENT_POLL_S)

    if os.getppid() != parent_pid:  # the parent died before the request
        os._exit(1)
    threading.Thread(target=watch, name="iasmon-parent-watch", daemon=True).start()


def _worker_start(parent_pid: int, initializer: Callable[[], None] | None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    if initializer is not None:
        initializer()


def _new_pool(workers: int, initializer: Callable[[], None] | None) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=max(1, int(workers)),
                               mp_context=multiprocessing.get_context(START_METHOD),
                               initializer=_worker_start, initargs=(os.getpid(), initializer))


_shared = threading.local()


@contextmanager
def shared_pool(workers: int, *, initializer: Callable[[], None] | None = None) -> Iterator[None]:
    """Keep one pool of ``workers`` processes open for the :func:`ordered_results` calls of this
    thread inside the block (with the same count and initializer): a build of several parts
    (a baseline's variants, then its severity tables) pays one start-up. Nothing with 1 worker."""
    if workers <= 1 or not can_start_processes():
        yield
        return
    previous = getattr(_shared, "pool", None)
    pool = _new_pool(workers, initializer)
    _shared.pool = (pool, workers, initializer)
    try:
        yield
    finally:
        _shared.pool = previous
        pool.shutdown(wait=True, cancel_futures=True)


def ordered_results(fn: Callable[[T], R], tasks: Sequence[T], workers: int, *,
                    initializer: Callable[[], None] | None = None) -> Iterator[R]:
    """Yield ``fn(task)`` for every task, in order, computed in ``workers`` spawned processes.

    Parameters
    ----------
    fn : callable
        A module-level function (a spawned worker imports it by name).
    tasks : sequence
        Picklable arguments, one run each.
    workers : int
        Worker processes (>= 1; see :func:`pool_size`).
    initializer : callable, optional
        A module-level function each worker runs once before its first task.

    Raises
    ------
    Exception
        The first failing task's own exception (re-raised here, its worker's traceback as
        its cause); the queued tasks are cancelled.
    PoolError
        A worker process died (killed, out of memory).
    """
    active = getattr(_shared, "pool", None)
    own = active is None or active[1:] != (workers, initializer)
    pool = _new_pool(workers, initializer) if own or active is None else active[0]
    futures: list[Future[R]] = []
    try:
        futures = [pool.submit(fn, task) for task in tasks]
        for future in futures:
            try:
                result = future.result()
            except BrokenProcessPool as exc:
                raise PoolError(f"a worker process of the build died before answering ({exc}): killed, out "
                                "of memory (fewer worker processes hold less), or a script that builds "
                                "without the 'if __name__ == \"__main__\":' guard its spawned workers "
                                "import it under") from exc
            yield result
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
        else:
            for future in futures:
                future.cancel()
