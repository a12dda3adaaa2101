"""What a job function is given and what it is: :class:`JobContext` and :data:`JobFn`.

A job that stores something besides its result (a baseline) does it inside
:meth:`JobContext.fenced`: a transaction that first proves the worker still holds
the job's lease and, with :meth:`JobContext.complete`, marks the job succeeded in
the same commit — so a worker that lost its lease (its service was restarted, the
job failed meanwhile) can store nothing, and a stored baseline always has a
succeeded job.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError
from sqlalchemy.orm import Session, sessionmaker

from service.config import Settings
from service.errors import InvalidInput
from service.store.jobs import complete_job, hold_lease
from service.store.traces import TraceStore

__all__ = ["JobContext", "JobFn", "Lease", "LeaseLost", "job_params"]

P = TypeVar("P", bound=BaseModel)


def job_params(schema: type[P], params: dict[str, Any]) -> P:
    """A job row's stored ``params`` validated by ``schema``.

    Raises
    ------
    service.errors.InvalidInput
        Naming the first bad parameter: the job then fails with that message.
    """
    try:
        # Stored as JSON (datetimes as strings): read back laxly, the request was checked strictly.
        return schema.model_validate(params, strict=False)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "params"
        raise InvalidInput(f"the job's stored parameters are not valid: {where}: {first['msg']} "
                           f"({exc.error_count()} error(s) in all)", field=where) from None


class LeaseLost(RuntimeError):
    """The worker no longer holds its job (the lease expired or was taken over)."""


@dataclass(frozen=True)
class Lease:
    """A worker's hold on a running job.

    Attributes
    ----------
    job_id : int
        The job's row.
    token : str
        The lease token written when the job was claimed.
    ttl_s : float
        Lease time, s: it expires unless renewed within this time.
    """

    job_id: int
    token: str
    ttl_s: float


@dataclass
class JobContext:
    """What a job function gets: its parameters, progress, the database and the store."""

    job_id: int
    params: dict[str, Any]
    settings: Settings
    sessions: sessionmaker[Session]
    store: TraceStore
    progress: Callable[[float], None] = field(repr=False)
    lease: Lease | None = None
    #: True once :meth:`complete` has committed the job's result.
    completed: bool = False
    _pending: dict[str, Any] | None = field(default=None, repr=False)

    @contextmanager
    def fenced(self) -> Iterator[Session]:
        """A transaction that commits only while this worker holds the job.

        The lease is checked (and renewed) by the first statement of the
        transaction, which also locks the job row until the commit.

        Raises
        ------
        LeaseLost
            The job is no longer this worker's; nothing of the block is committed.
        """
        with self.sessions.begin() as session:
            if self.lease is not None:
                held = hold_lease(session=session, job_id=self.job_id, token=self.lease.token,
                                  ttl_s=self.lease.ttl_s)
                if not held:
                    raise LeaseLost(f"job {self.job_id} is no longer held by this worker")
            yield session
            if self._pending is not None:
                complete_job(session=session, job_id=self.job_id, result=self._pending)
        if self._pending is not None:
            self.completed = True

    def parsed(self, schema: type[P]) -> P:
        """This job's parameters validated by its kind's schema (:func:`job_params`)."""
        return job_params(schema, self.params)

    def complete(self, result: dict[str, Any]) -> None:
        """Inside :meth:`fenced`: mark the job succeeded with ``result`` in the same commit."""
        self._pending = result


#: A job function: a top-level function (so that a spawned worker process can import it
#: by its qualified name) taking the context and returning the plain-JSON result.
JobFn = Callable[[JobContext], dict[str, Any]]
