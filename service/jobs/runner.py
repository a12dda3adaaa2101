"""The job life cycle: kinds, submission, claims, leases, the job process (the row queries: :mod:`service.store.jobs`).

A job *kind* names a top-level function ``fn(ctx: JobContext) -> dict``
(:data:`~service.jobs.context.JobFn`; a spawned process imports it by its
qualified name), registered in :data:`JOB_KINDS` (:func:`register_kind`).
:func:`submit_job` adds a ``queued`` row inside the caller's transaction; after the
commit the caller enqueues its id (:class:`service.jobs.queue.JobQueue`), and a worker
(:mod:`service.jobs.worker`, embedded in ``iasmon serve`` or ``iasmon worker``) claims
it and runs it in its own spawned process (:func:`worker_main`), which marks the row
``running``, reports progress 0–1 through :attr:`JobContext.progress` (written,
throttled, to the row), and stores the result or the error.

Leases (fenced execution). A worker *claims* a queued job in one UPDATE that
sets it ``running`` with a fresh ``lease_token``, its ``lease_owner`` and
``lease_expires_at`` (now + ``settings.job_lease_s``); the job process, and the worker
that started it, renew the lease every third of that time. Every write of the job's state — progress,
result, failure, and the baseline a job stores (:meth:`JobContext.fenced`) —
carries the token in its WHERE clause, in the same transaction, so a worker that
lost its lease can write nothing. A job process dies with its worker (Linux
``PR_SET_PDEATHSIG``, and on every platform a watchdog on the parent's pid), and
:func:`~service.store.jobs.recover_interrupted` fails only ``running`` jobs whose lease expired, never
another live process's jobs, so any number of workers can share one database. A
stalled job (its worker killed) is failed with :data:`~service.store.jobs.INTERRUPTED`, never retried.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import secrets
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.pool import NullPool

from diagnostics import DiagnosticsError
from service.config import UNBOUNDED, QueueBounds, Settings
from service.errors import InvalidInput, ServiceError, ServiceUnavailable
from service.jobs.baselines import commission_job, from_recordings_job, simulate_job
from service.jobs.calibration import calibrate_job
from service.jobs.context import JobContext, JobFn, Lease, LeaseLost
from service.jobs.maintenance import audit_store
from service.store.jobs import (
    JobRow,
    add_job,
    claim_job,
    complete_job,
    completed_by,
    fail_job,
    job_kind_and_params,
    queued_requests,
    renew_lease,
    write_progress,
)
from service.store.traces import TraceStore
from simulator import SimulatorError

__all__ = [
    "EXIT_ORPHANED",
    "JOB_KINDS",
    "JOB_POLICIES",
    "SHUTDOWN",
    "KindPolicy",
    "ProgressWriter",
    "admit",
    "owner_id",
    "priority_of",
    "register_kind",
    "submit_job",
    "worker_main",
]

log = logging.getLogger(__name__)

#: Job kinds → the function that does the work.
JOB_KINDS: dict[str, JobFn] = {
    "store-audit": audit_store,
    "baseline-simulate": simulate_job,
    "baseline-from-recordings": from_recordings_job,
    "baseline-commission": commission_job,
    "asset-calibrate": calibrate_job,
}



@dataclass(frozen=True)
class KindPolicy:
    """How a job kind is admitted and scheduled.

    Attributes
    ----------
    priority : int
        Queue priority (higher is taken first by a worker): maintenance before baselines
        before re-analysis chunks, so a long fan-out never delays other work.
    maintenance : bool
        An admin's maintenance job (the store audit): never refused because other kinds
        fill the shared bound, only by its own per-kind bound.
    parent_key : str or None
        For a fan-out child (a re-analysis chunk), the ``params`` key naming its parent:
        the queued children of one parent count as one request.
    """

    priority: int = 5
    maintenance: bool = False
    parent_key: str | None = None


#: Job kinds → how they are admitted and scheduled (default :class:`KindPolicy`()).
JOB_POLICIES: dict[str, KindPolicy] = {
    "store-audit": KindPolicy(priority=10, maintenance=True),
}

SHUTDOWN = "cancelled: the worker shut down while the job was running"
#: Exit status of a worker that stopped because it lost its lease or its parent.
EXIT_ORPHANED = 75
#: Errors of the job's input (logged at WARNING, without a traceback).
USER_ERRORS = (ServiceError, DiagnosticsError, SimulatorError, ValueError)


def register_kind(kind: str, fn: JobFn, policy: KindPolicy | None = None) -> None:
    """Register (or replace) job ``kind`` → ``fn`` (a top-level function), with its ``policy``."""
    JOB_KINDS[kind] = fn
    if policy is not None:
        JOB_POLICIES[kind] = policy


def priority_of(kind: str | None) -> int:
    """The queue priority of a job ``kind`` (:attr:`KindPolicy.priority`; the default for None)."""
    return JOB_POLICIES.get(kind or "", KindPolicy()).priority


def admit(*, session: Session, kind: str, bounds: QueueBounds) -> None:
    """Refuse (503, ``Retry-After``, code ``job-queue-full``) a job the queue cannot take fairly.

    Requests are counted by :func:`~service.store.jobs.queued_requests` (a fan-out's
    children count once). A job is refused when ``bounds.per_kind`` requests of its kind wait
    already (one kind never takes the whole queue), or — unless it is a maintenance job
    (:attr:`KindPolicy.maintenance`) — when ``bounds.total`` requests of any kind wait.
    """
    max_queued, max_per_kind = bounds.total, bounds.per_kind
    if max_queued is None and max_per_kind is None:
        return
    children = {k: p.parent_key for k, p in JOB_POLICIES.items() if p.parent_key}
    counts = queued_requests(session=session, child_kinds=children)
    total, own = sum(counts.values()), counts.get(kind, 0)
    if max_per_kind is not None and own >= max_per_kind:
        raise ServiceUnavailable(
            f"{own} {kind} jobs are waiting already (the limit per kind is {max_per_kind}); try again later",
            retry_after_s=60, code="job-queue-full",
        )
    if max_queued is not None and total >= max_queued and not JOB_POLICIES.get(kind, KindPolicy()).maintenance:
        raise ServiceUnavailable(
            f"{total} jobs are waiting already (the limit is {max_queued}); try again later",
            retry_after_s=60, code="job-queue-full",
        )


class ProgressWriter:
    """Progress callback writing a job's fraction done (0–1) to its row.

    Values are clipped to [0, 1] and only increases are kept; a write happens when
    the value has grown by ``min_step`` or ``min_interval_s`` has passed.

    Parameters
    ----------
    sessions : sessionmaker
        Sessions on the job database.
    job_id : int
        The job's row.
    min_step : float
        Smallest increase worth a write.
    min_interval_s : float
        Smallest time between writes, s (unless the increase reaches ``min_step``).
    token : str, optional
        The worker's lease token: a write happens only while it holds the job.

    Notes
    -----
    Each quarter passed (25, 50, 75, 100 %) is logged at INFO.
    """

    def __init__(
        self,
        sessions: sessionmaker[Session],
        job_id: int,
        *,
        token: str | None = None,
        min_step: float = 0.01,
        min_interval_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.sessions = sessions
        self.job_id = job_id
        self.token = token
        self.min_step = min_step
        self.min_interval_s = min_interval_s
        self.clock = clock
        self.value = 0.0
        self.written = 0.0
        self.writes = 0
        self._last_t = clock()

    def __call__(self, fraction: float) -> None:
        f = float(fraction)
        if not math.isfinite(f):
            raise ValueError(f"progress must be a finite fraction, got {fraction!r}")
        f = min(1.0, max(0.0, f))
        if f <= self.value:
            return
        self.value = f
        now = self.clock()
        if f - self.written < self.min_step and now - self._last_t < self.min_interval_s:
            return
        crossed = int(f * 4) > int(self.written * 4)
        with self.sessions.begin() as session:
            write_progress(session=session, job_id=self.job_id, fraction=f, token=self.token)
        if crossed:
            log.info("job %s: %d %% done", self.job_id, int(f * 100))
        self.written = f
        self.writes += 1
        self._last_t = now


def submit_job(
    *, session: Session, kind: str, params: dict[str, Any], bounds: QueueBounds = UNBOUNDED,
) -> JobRow:
    """Create a queued job row of a registered kind, admitted fairly against ``bounds`` (:func:`admit`;
    callers pass :attr:`Settings.queue_bounds <service.config.Settings.queue_bounds>`)."""
    if kind not in JOB_KINDS:
        raise InvalidInput(f"unknown job kind {kind!r}", field="kind")
    admit(session=session, kind=kind, bounds=bounds)
    return add_job(session=session, kind=kind, params=params)


def _die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to kill this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        return
    if os.getppid() != parent_pid:  # the parent died before the prctl
        os._exit(EXIT_ORPHANED)


def _completed_by(sessions: sessionmaker[Session], lease: Lease) -> bool:
    """True if the job succeeded under this lease (no renewal is needed any more)."""
    try:
        with sessions() as session:
            return completed_by(session=session, job_id=lease.job_id, token=lease.token)
    except Exception:  # pragma: no cover - database away: treat as lost
        return False


def _watchdog(lease: Lease, sessions: sessionmaker[Session], parent_pid: int,
              stop: threading.Event) -> None:
    """Renew the lease every third of its time; exit the process once it is lost.

    Also exits when the parent process is gone (where ``PR_SET_PDEATHSIG`` is not
    available): a job never outlives the service that started it.
    """
    period = max(0.05, min(lease.ttl_s / 3.0, 1.0))
    last_renew = time.monotonic()
    while not stop.wait(period):
        if os.getppid() != parent_pid:
            log.warning("job %s: the service process is gone; stopping the worker", lease.job_id)
            os._exit(EXIT_ORPHANED)
        if time.monotonic() - last_renew < lease.ttl_s / 3.0:
            continue
        try:
            with sessions.begin() as session:
                held = renew_lease(session=session, job_id=lease.job_id, token=lease.token,
                                   ttl_s=lease.ttl_s)
        except Exception:  # the database is away: the fence protects the result; retry
            log.warning("job %s: could not renew the lease", lease.job_id, exc_info=True)
            continue
        last_renew = time.monotonic()
        if not held and not stop.is_set():
            if _completed_by(sessions, lease):  # the job stored its own end (a fenced completion)
                return
            log.warning("job %s: lease lost; stopping the worker", lease.job_id)
            os._exit(EXIT_ORPHANED)


def worker_main(settings: Settings, job_id: int, fn: JobFn, token: str | None = None,
                parent_pid: int | None = None) -> None:
    """Entry point of a worker process: run job ``job_id`` with ``fn`` under lease ``token``.

    Without a token (a job run by hand) the worker claims the job itself.
    """
    from service.store.db import make_engine, make_session_factory

    if parent_pid is not None:
        _die_with_parent(parent_pid)
        # Started daemonic (the worker's exit ends it), which multiprocessing takes to forbid
        # children; it dies with its parent anyway (above), and the worker processes of its
        # simulations die with it (service.pipeline.pool): let it start them.
        multiprocessing.current_process().daemon = False
    logging.basicConfig(level=logging.INFO)
    engine = make_engine(settings.database_url, poolclass=NullPool)
    sessions = make_session_factory(engine)
    stop = threading.Event()
    try:
        with sessions.begin() as session:
            if token is None:
                token = claim_job(session=session, job_id=job_id, owner=owner_id(),
                                  ttl_s=settings.job_lease_s)
                if token is None:
                    return
            elif not renew_lease(session=session, job_id=job_id, token=token,
                                 ttl_s=settings.job_lease_s):
                return
            kind, params = job_kind_and_params(session=session, job_id=job_id)
        lease = Lease(job_id=job_id, token=token, ttl_s=settings.job_lease_s)
        threading.Thread(
            target=_watchdog,
            args=(lease, sessions, os.getppid() if parent_pid is None else parent_pid, stop),
            name=f"iasmon-lease-{job_id}",
            daemon=True,
        ).start()
        ctx = JobContext(
            job_id=job_id,
            params=params,
            settings=settings,
            sessions=sessions,
            store=TraceStore(settings.trace_dir),
            progress=ProgressWriter(sessions, job_id, token=token),
            lease=lease,
        )
        log.info("job %s (%s) started", job_id, kind)
        t0 = time.monotonic()
        try:
            result = fn(ctx)
        except LeaseLost:
            log.warning("job %s: lease lost; its result was not stored", job_id)
            return
        except USER_ERRORS as exc:
            log.warning("job %s (%s) failed: %s: %s", job_id, kind, exc.__class__.__name__, exc)
            fail_job(sessions, job_id, f"{exc.__class__.__name__}: {exc}", token)
            return
        except Exception as exc:
            log.exception("job %s (%s) failed", job_id, kind)
            fail_job(sessions, job_id, f"{exc.__class__.__name__}: {exc}", token)
            return
        with sessions.begin() as session:
            done = complete_job(session=session, job_id=job_id, result=result, token=token)
        if done or ctx.completed:
            log.info("job %s (%s) succeeded in %.1f s", job_id, kind, time.monotonic() - t0)
        else:
            log.warning("job %s: lease lost before its result was stored", job_id)
    finally:
        stop.set()
        engine.dispose()


def owner_id() -> str:
    """A lease owner id: ``host:pid:nonce``."""
    return f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(4)}"
