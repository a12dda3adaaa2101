"""The job queue: Huey, with SQLite embedded by default and Redis for a fleet.

A message carries one job id; the ``jobs`` row is what the user sees and the only
truth about the job (status, progress, result, error, lease). The message only says
"there is work": a worker that takes it *claims* the row
(:func:`~service.store.jobs.claim_job`, an UPDATE ... WHERE status='queued'), so a
duplicate message is harmless, and a lost one (the API died between its commit and
the enqueue, or a worker died holding it: Huey has no acknowledgements) is put back
by the workers' sweep (:class:`~service.jobs.worker.Sweeper`) for every row still
``queued`` after ``IASMON_JOB_REQUEUE_S`` whose id is in no pending message.

Queue storage (``IASMON_QUEUE_URL``): empty — ``SqliteHuey`` in
:attr:`Settings.queue_file <service.config.Settings.queue_file>` (no server; the
embedded worker of ``iasmon serve`` and any ``iasmon worker`` on the same machine
share it); ``redis://host:6379/0`` — ``PriorityRedisHuey`` (a sorted set, Redis ≥ 5),
reachable from every machine. Messages carry their kind's priority
(:func:`~service.jobs.runner.priority_of`): a worker takes maintenance jobs first and
re-analysis chunks last, so a long re-analysis never holds up an audit or a baseline.

The queue down (Redis unreachable): :meth:`JobQueue.check` refuses a submission before
anything is written (503 ``queue-unavailable`` with ``Retry-After``); a message that
cannot be sent after the row's commit is logged and left to the sweep, which enqueues
the row (still ``queued``) once the queue answers again — a submission answers 503 and
saves nothing, or 202 with a job that will run, never 500 with a saved job.
The queue's name is generated once per database (table ``instance_secrets``), so
databases sharing a Redis or a queue file (the test suite's schemas) never see each
other's messages, and every host names its database's queue alike whatever URL
spelling it uses.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from huey import Huey, PriorityRedisHuey, SqliteHuey
from sqlalchemy.orm import Session, sessionmaker

from service.config import Settings
from service.errors import ServiceUnavailable
from service.jobs.runner import priority_of
from service.store.secrets import shared_secret

__all__ = ["JobQueue", "make_huey", "queue_name"]

log = logging.getLogger(__name__)

#: Name of the one Huey task: "run the job of this id".
TASK_NAME = "run_job"
#: Suffix of the Redis queue's name: the priority queue is a sorted set, a key of its own beside
#: a list an earlier version may have left (whose jobs the sweep enqueues again here).
PRIORITY_SUFFIX = "-p"
#: ``Retry-After`` of a submission refused because the queue is down, s.
QUEUE_RETRY_AFTER_S = 30


def queue_name(sessions: sessionmaker[Session]) -> str:
    """The database's queue name, ``iasmon-<id>`` (the id generated once per database)."""
    with sessions.begin() as session:
        return "iasmon-" + shared_secret(session=session, name="queue-id", nbytes=6)


def make_huey(settings: Settings, name: str) -> Huey:
    """The Huey instance of ``settings``: ``PriorityRedisHuey`` for a ``redis://`` queue URL,
    else ``SqliteHuey`` on :attr:`~service.config.Settings.queue_file`. No results are
    stored (a job's result is its row's)."""
    if settings.queue_url:
        return PriorityRedisHuey(name + PRIORITY_SUFFIX, url=settings.queue_url, results=False, utc=True)
    path = settings.queue_file
    path.parent.mkdir(parents=True, exist_ok=True)
    return SqliteHuey(name, filename=str(path), results=False, utc=True, timeout=30)


class JobQueue:
    """Enqueue job ids (the producer side, in every API process and worker).

    Parameters
    ----------
    settings : Settings
        Queue URL or the embedded queue's file.
    sessions : sessionmaker
        Sessions of the job database (for the queue's name).

    Attributes
    ----------
    huey : huey.Huey
        The queue; a worker consumes it (:class:`~service.jobs.worker.Worker`).
    handler : callable or None
        What runs a job id taken from the queue, set by the worker of this process.
    """

    def __init__(self, settings: Settings, sessions: sessionmaker[Session]):
        self.settings = settings
        self.name = queue_name(sessions)
        self.huey = make_huey(settings, self.name)
        self.handler: Callable[[int], None] | None = None
        self._task = self.huey.task(name=TASK_NAME)(self._run)

    def _run(self, job_id: int) -> None:
        if self.handler is None:  # pragma: no cover - only a consumer dequeues
            raise RuntimeError("no worker in this process runs jobs")
        self.handler(int(job_id))

    def check(self) -> None:
        """Raise :class:`~service.errors.ServiceUnavailable` (503, ``queue-unavailable``) if the
        queue cannot take a message now (Redis unreachable); call before writing a job row."""
        if not self.settings.queue_url:
            return  # the embedded queue is a local file: no server to lose
        try:
            self.huey.storage.conn.ping()
        except Exception as exc:  # redis.ConnectionError, TimeoutError, an auth error
            log.warning("the job queue %s is unreachable: %s", self.settings.queue_display, exc)
            raise ServiceUnavailable(
                "the job queue is unreachable; nothing was saved, try again later",
                retry_after_s=QUEUE_RETRY_AFTER_S, code="queue-unavailable",
            ) from None

    def enqueue(self, job_id: int, kind: str | None = None) -> bool:
        """Ask a worker to run job ``job_id`` of ``kind`` (call after the row's commit).

        Returns False when the queue could not take the message: the row stays ``queued``
        and the workers' sweep enqueues it once the queue is back (so the job runs).
        """
        try:
            self._task(int(job_id), priority=priority_of(kind))
        except Exception as exc:  # the queue's server went away between the check and now
            log.warning("job %s: not enqueued (%s); the sweep enqueues it when the queue is back", job_id, exc)
            return False
        return True

    def pending_ids(self) -> set[int]:
        """Job ids of the messages waiting in the queue (not yet taken by a worker)."""
        return {int(task.args[0]) for task in self.huey.pending() if task.args}

    def pending_count(self) -> int:
        """Messages waiting in the queue."""
        return int(self.huey.pending_count())

    def close(self) -> None:
        """Close this process's connections to the queue."""
        self.huey.storage.close()
