"""Job workers: Huey consumer threads that run each job in a spawned process.

A :class:`Worker` consumes the database's queue (:class:`~service.jobs.queue.JobQueue`)
with ``concurrency`` Huey worker threads; each thread takes a job id, claims the
row, starts :func:`~service.jobs.runner.worker_main` in a spawned process (numba's
threads, a crash or the OOM killer stay there), renews the lease while the process
lives and, if it exits without finishing, fails the row with its exit code. So a
worker runs at most ``concurrency`` jobs at once (default ``IASMON_WORKERS`` = 1: a
baseline build already uses every core through numba); scale by processes.

The same class runs embedded in ``iasmon serve`` (``IASMON_EMBEDDED_WORKER``) and as
``iasmon worker`` (:func:`run_worker`). Every worker also sweeps
(:class:`Sweeper`) every few seconds: it fails ``running`` jobs whose lease expired
(their worker was killed: stalled jobs are **failed**, never retried, see
``docs/deployment.md``), enqueues again ``queued`` jobs that have no message, and sends
the webhook deliveries a dead process left ``pending``
(:data:`~service.store.webhooks.RESEND_AFTER_S`); every ``IASMON_ORPHAN_SWEEP_S`` it also
removes the trace-store files no recording refers to once they are ``IASMON_ORPHAN_GRACE_S``
old (:meth:`Worker.sweep_store`: a process killed between placing an upload and its commit,
or an upload whose commit's outcome was lost with its database connection).

A worker that stops (SIGTERM, SIGINT, the service shutting down) terminates its job
processes and fails their rows with :data:`~service.jobs.runner.SHUTDOWN`.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from typing import Any

from huey.consumer import Consumer
from sqlalchemy.orm import Session, sessionmaker

from service.config import Settings
from service.jobs.maintenance import sweep_orphans
from service.jobs.queue import JobQueue
from service.jobs.runner import EXIT_ORPHANED, JOB_KINDS, SHUTDOWN, owner_id, worker_main
from service.jobs.webhooks import Notifier
from service.store.jobs import claim_job, fail_job, job_kind, recover_interrupted, renew_lease, stale_queued_jobs
from service.store.traces import TraceStore
from service.store.webhooks import RESEND_AFTER_S, stale_deliveries

__all__ = ["JobExecutor", "SweepResult", "Sweeper", "Worker", "run_worker"]

log = logging.getLogger(__name__)


class JobExecutor:
    """Runs one job at a time per calling thread, each in its own spawned process.

    Parameters
    ----------
    settings : Settings
        Passed to the job processes (database URL, trace directory, lease time).
    sessions : sessionmaker
        Sessions of the worker process.

    Attributes
    ----------
    owner : str
        Lease owner id of this worker (``host:pid:nonce``).
    """

    def __init__(self, settings: Settings, sessions: sessionmaker[Session]):
        self.settings = settings
        self.sessions = sessions
        self.owner = owner_id()
        self._ctx = multiprocessing.get_context("spawn")
        self._procs: dict[int, tuple[BaseProcess, str]] = {}
        self._lock = threading.Lock()
        self._stopping = threading.Event()

    def run(self, job_id: int) -> None:
        """Claim job ``job_id`` and run it to its end (blocking); nothing if it is not queued."""
        if self._stopping.is_set():
            return  # the row stays queued; the next worker's sweep enqueues it again
        with self.sessions() as session:
            kind = job_kind(session=session, job_id=job_id)
        if kind is None:
            return
        fn = JOB_KINDS.get(kind)
        if fn is None:
            fail_job(self.sessions, job_id, f"unknown job kind {kind!r}")
            return
        with self.sessions.begin() as session:
            token = claim_job(session=session, job_id=job_id, owner=self.owner,
                              ttl_s=self.settings.job_lease_s)
        if token is None:  # a duplicate message, or taken by another worker
            return
        try:
            proc = self._ctx.Process(
                target=worker_main,
                args=(self.settings, job_id, fn, token, os.getpid()),
                name=f"iasmon-job-{job_id}",
                daemon=True,
            )
            with self._lock:
                if self._stopping.is_set():
                    raise RuntimeError("the worker is shutting down")
                proc.start()
                self._procs[job_id] = (proc, token)
        except Exception as exc:
            log.exception("could not start job %s", job_id)
            fail_job(self.sessions, job_id, f"could not start a job process: {exc}", token)
            return
        self._watch(job_id, proc, token)

    def _watch(self, job_id: int, proc: BaseProcess, token: str) -> None:
        try:
            # The worker renews its job processes' leases too (a spawned process takes a
            # while to start its own renewals); both stop when the worker dies.
            period = self.settings.job_lease_s / 3.0
            while proc.is_alive():
                proc.join(period)
                if not proc.is_alive() or self._stopping.is_set():
                    break
                try:
                    with self.sessions.begin() as session:
                        renew_lease(session=session, job_id=job_id, token=token,
                                    ttl_s=self.settings.job_lease_s)
                except Exception:  # pragma: no cover - database away; the fence holds
                    log.warning("job %s: could not renew the lease", job_id, exc_info=True)
            proc.join()
            if proc.exitcode == EXIT_ORPHANED:
                reason = "the job process lost its lease and stopped"
            elif self._stopping.is_set():
                reason = SHUTDOWN
            else:
                reason = f"the worker process exited with code {proc.exitcode} before finishing"
            if fail_job(self.sessions, job_id, reason, token):
                log.error("job %s: %s", job_id, reason)
        finally:
            with self._lock:
                self._procs.pop(job_id, None)

    def running(self) -> list[int]:
        """Ids of the jobs whose process is alive."""
        with self._lock:
            return [j for j, (p, _) in self._procs.items() if p.is_alive()]

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Start no more jobs; terminate the running ones and mark them failed (:data:`SHUTDOWN`)."""
        with self._lock:
            self._stopping.set()
            procs = dict(self._procs)
        for proc, _ in procs.values():
            if proc.is_alive():
                proc.terminate()
        for job_id, (proc, token) in procs.items():
            proc.join(timeout_s)
            fail_job(self.sessions, job_id, SHUTDOWN, token)


@dataclass(frozen=True)
class SweepResult:
    """What one sweep did: stalled jobs failed, lost messages enqueued again."""

    failed: int
    requeued: list[int]


class Sweeper:
    """Fails jobs whose lease expired and enqueues again queued jobs without a message.

    Parameters
    ----------
    sessions : sessionmaker
        Sessions on the job database.
    queue : JobQueue
        The database's queue.
    requeue_after_s : float
        A ``queued`` row younger than this, s, is left alone (its submitter is about
        to enqueue it).
    """

    def __init__(self, sessions: sessionmaker[Session], queue: JobQueue, requeue_after_s: float):
        self.sessions = sessions
        self.queue = queue
        self.requeue_after_s = requeue_after_s

    def sweep(self, requeue_after_s: float | None = None) -> SweepResult:
        """One pass (see the class); ``requeue_after_s`` overrides the age threshold."""
        age = self.requeue_after_s if requeue_after_s is None else requeue_after_s
        with self.sessions.begin() as session:
            failed = recover_interrupted(session=session)
        if failed:
            log.warning("%d job(s) whose lease expired marked failed (their worker stopped)", failed)
        with self.sessions() as session:
            queued = stale_queued_jobs(session=session, older_than_s=age)
        requeued: list[int] = []
        if queued:
            pending = self.queue.pending_ids()
            for job_id, kind in queued:
                if job_id not in pending and self.queue.enqueue(job_id, kind):
                    requeued.append(job_id)
        if requeued:
            log.info("enqueued again %d queued job(s) without a message: %s", len(requeued), requeued)
        return SweepResult(failed=failed, requeued=requeued)


class _Consumer(Consumer):
    """Huey's consumer without its signal handlers (the host process owns the signals)."""

    def _set_signal_handlers(self) -> None:
        pass


class Worker:
    """A job worker: Huey consumer threads, the job executor and the sweep.

    Parameters
    ----------
    settings : Settings
        Lease time, requeue age.
    sessions : sessionmaker
        Sessions of this process.
    queue : JobQueue
        The database's queue (its handler is set to this worker's executor).
    concurrency : int, optional
        Jobs at once (default ``settings.workers``).
    """

    def __init__(self, settings: Settings, sessions: sessionmaker[Session], queue: JobQueue,
                 concurrency: int | None = None):
        self.settings = settings
        self.queue = queue
        self.concurrency = concurrency or settings.workers
        self.executor = JobExecutor(settings, sessions)
        self.sweeper = Sweeper(sessions, queue, settings.job_requeue_s)
        self.sweep_period_s = max(0.2, min(settings.job_lease_s / 2.0, 5.0))
        self.notifier = Notifier(sessions, settings.webhook_secret, timeout_s=settings.webhook_timeout_s)
        self.resend_after_s = RESEND_AFTER_S
        self.store = TraceStore(settings.trace_dir)
        self._next_store_sweep = time.monotonic() + settings.orphan_sweep_s
        self._sessions = sessions
        self._resent: set[int] = set()
        self._stop = threading.Event()
        self._consumer: Any = None
        self._sweep_thread: threading.Thread | None = None

    def start(self) -> SweepResult:
        """Sweep once (every queued job enqueued again if it has no message), then
        consume and sweep in background threads; the first sweep's result."""
        first = self.sweeper.sweep(requeue_after_s=0.0)
        self.resend_webhooks()
        self.queue.handler = self.executor.run
        self._consumer = _Consumer(
            self.queue.huey, workers=self.concurrency, periodic=False, initial_delay=0.05,
            backoff=1.3, max_delay=0.5, worker_type="thread", check_worker_health=False,
        )
        self._consumer.start()
        self._sweep_thread = threading.Thread(target=self._sweep_loop, name="iasmon-sweep", daemon=True)
        self._sweep_thread.start()
        return first

    def resend_webhooks(self) -> list[int]:
        """Send the webhook deliveries left ``pending`` by a process that died; their ids."""
        with self._sessions() as session:
            ids = [i for i in stale_deliveries(session=session, older_than_s=self.resend_after_s)
                   if i not in self._resent]
        if ids:
            log.warning("sending %d webhook delivery(ies) left pending by a stopped process", len(ids))
            self._resent.update(ids)
            self.notifier.dispatch(ids)
        return ids

    def sweep_store(self) -> list[str]:
        """Remove the store files no recording refers to, older than ``IASMON_ORPHAN_GRACE_S``; their digests."""
        removed = sweep_orphans(store=self.store, sessions=self._sessions, grace_s=self.settings.orphan_grace_s)
        if removed:
            log.warning("removed %d store file(s) no recording refers to", len(removed))
        return removed

    def _sweep_loop(self) -> None:
        while not self._stop.wait(self.sweep_period_s):
            try:
                self.sweeper.sweep()
                self.resend_webhooks()
                if time.monotonic() >= self._next_store_sweep:
                    self._next_store_sweep = time.monotonic() + self.settings.orphan_sweep_s
                    self.sweep_store()
            except Exception:  # the database or the queue is away: try again later
                log.warning("the job sweep failed", exc_info=True)

    def check_health(self) -> None:
        """Restart Huey worker threads that died (an unexpected error)."""
        if self._consumer is not None:
            self._consumer.check_worker_health()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop taking jobs, cancel the running ones (:data:`SHUTDOWN`), stop the threads."""
        self._stop.set()
        self.executor.shutdown(timeout_s)
        if self._consumer is not None:
            self._consumer.shutdown_timeout = timeout_s
            self._consumer.stop(graceful=True)
        if self._sweep_thread is not None:
            self._sweep_thread.join(timeout_s)
        self.notifier.close()
        self.queue.handler = None


def run_worker(settings: Settings, concurrency: int | None = None) -> int:
    """``iasmon worker``: migrate if asked, run a :class:`Worker` until SIGTERM or SIGINT.

    Returns the exit status (0).
    """
    from service.store.db import make_engine, make_session_factory, migrate

    engine = make_engine(settings.database_url)
    if settings.migrate_on_start:
        migrate(engine)
    sessions = make_session_factory(engine)
    queue = JobQueue(settings, sessions)
    worker = Worker(settings, sessions, queue, concurrency)
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        log.info("received %s; stopping the worker", signal.Signals(signum).name)
        stop.set()

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, on_signal)
    first = worker.start()
    log.info(
        "worker %s: %d job(s) at once on queue %s (%s); %d stalled job(s) failed, %d enqueued again",
        worker.executor.owner, worker.concurrency, queue.name,
        settings.queue_display, first.failed, len(first.requeued),
    )
    try:
        while not stop.wait(1.0):
            worker.check_health()
    finally:
        t0 = time.monotonic()
        worker.close()
        queue.close()
        engine.dispose()
        log.info("worker stopped in %.1f s", time.monotonic() - t0)
    return 0
