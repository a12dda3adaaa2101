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
share it); ``redis://host:6379/0`` — ``RedisHuey``, reachable from every machine.
The queue's name is generated once per database (table ``instance_secrets``), so
databases sharing a Redis or a queue file (the test suite's schemas) never see each
other's messages, and every host names its database's queue alike whatever URL
spelling it uses.
"""

from __future__ import annotations

from collections.abc import Callable

from huey import Huey, RedisHuey, SqliteHuey
from sqlalchemy.orm import Session, sessionmaker

from service.config import Settings
from service.store.secrets import shared_secret

__all__ = ["JobQueue", "make_huey", "queue_name"]

#: Name of the one Huey task: "run the job of this id".
TASK_NAME = "run_job"


def queue_name(sessions: sessionmaker[Session]) -> str:
    """The database's queue name, ``iasmon-<id>`` (the id generated once per database)."""
    with sessions.begin() as session:
        return "iasmon-" + shared_secret(session=session, name="queue-id", nbytes=6)


def make_huey(settings: Settings, name: str) -> Huey:
    """The Huey instance of ``settings``: ``RedisHuey`` for a ``redis://`` queue URL,
    else ``SqliteHuey`` on :attr:`~service.config.Settings.queue_file`. No results are
    stored (a job's result is its row's)."""
    if settings.queue_url:
        return RedisHuey(name, url=settings.queue_url, results=False, utc=True)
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

    def enqueue(self, job_id: int) -> None:
        """Ask a worker to run job ``job_id`` (call after the row's commit)."""
        self._task(int(job_id))

    def pending_ids(self) -> set[int]:
        """Job ids of the messages waiting in the queue (not yet taken by a worker)."""
        return {int(task.args[0]) for task in self.huey.pending() if task.args}

    def pending_count(self) -> int:
        """Messages waiting in the queue."""
        return int(self.huey.pending_count())

    def close(self) -> None:
        """Close this process's connections to the queue."""
        self.huey.storage.close()
