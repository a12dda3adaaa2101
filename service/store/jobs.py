"""Job rows: submission, claims, leases, progress, completion and failure, as plain queries.

The life cycle and the process that runs a job are :mod:`service.jobs.runner`'s; here
is every read and write of the ``jobs`` table it, the workers and the routes make.
Every write of a running job's state carries its ``lease_token`` in the WHERE clause,
so a worker that lost its lease writes nothing.
"""

from __future__ import annotations

import datetime as dt
import secrets
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any, TypeAlias

from sqlalchemy import func, or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from service.errors import NotFound
from service.schemas import JobPublic
from service.store.models import Job, utcnow

__all__ = [
    "INTERRUPTED",
    "JobRow",
    "add_held_job",
    "add_job",
    "claim_job",
    "complete_job",
    "completed_by",
    "fail_job",
    "get_job",
    "hold_lease",
    "job_kind",
    "job_kind_and_params",
    "job_public",
    "jobs_by_id",
    "list_jobs",
    "lock_job",
    "lock_running_job",
    "pending_params",
    "queued_requests",
    "recover_interrupted",
    "renew_lease",
    "stale_queued_ids",
    "stale_queued_jobs",
    "update_running_job",
    "write_progress",
]

#: A job row as these queries return it (the callers outside ``store`` name its type by this, never by
#: the ORM module).
JobRow: TypeAlias = Job

INTERRUPTED = "interrupted: the process running the job stopped (its lease expired)"


def queued_requests(*, session: Session, child_kinds: Mapping[str, str] | None = None) -> Counter[str]:
    """Requests waiting, by kind: each ``queued`` job counts one, children one per parent.

    Parameters
    ----------
    child_kinds : mapping, optional
        Kind of a fan-out child → the ``params`` key naming its parent. The queued children
        of one parent count as one request of the child's kind (a re-analysis of 220 chunk
        jobs is one request), so a fan-out never fills the queue bound by itself.
    """
    children = dict(child_kinds or {})
    counts: Counter[str] = Counter()
    rows = session.execute(
        select(Job.kind, func.count()).where(Job.status == "queued", Job.kind.not_in(list(children)))
        .group_by(Job.kind)
    ).all()
    counts.update({str(kind): int(n) for kind, n in rows})
    for kind, key in children.items():
        parents = {(p or {}).get(key) for p in session.scalars(
            select(Job.params).where(Job.status == "queued", Job.kind == kind))}
        if parents:
            counts[kind] = len(parents)
    return counts


def add_job(*, session: Session, kind: str, params: dict[str, Any]) -> Job:
    """Add (and flush) a ``queued`` job row inside the caller's transaction.

    The admission (the queue bounds) is the caller's: :func:`service.jobs.runner.admit`.
    """
    job = Job(kind=kind, status="queued", progress=0.0, params=params)
    session.add(job)
    session.flush()
    return job


def add_held_job(*, session: Session, kind: str, params: dict[str, Any], owner: str, lease: dt.timedelta) -> Job:
    """Add (and flush) a ``running`` job held by ``owner`` for ``lease``, never queued (a parent of other jobs)."""
    now = utcnow()
    job = Job(kind=kind, status="running", progress=0.0, params=params, created_at=now, started_at=now,
              lease_owner=owner, lease_expires_at=now + lease)
    session.add(job)
    session.flush()
    return job


def lock_job(*, session: Session, job_id: int) -> None:
    """Lock a job's row until the end of the transaction (``SELECT … FOR UPDATE``)."""
    session.execute(select(Job.id).where(Job.id == job_id).with_for_update())


def lock_running_job(*, session: Session, job_id: int, kind: str) -> Job | None:
    """The running job ``job_id`` of ``kind``, its row locked until the end of the transaction; None otherwise."""
    return session.scalars(
        select(Job).where(Job.id == job_id, Job.kind == kind, Job.status == "running").with_for_update()
    ).one_or_none()


def update_running_job(*, session: Session, job_id: int, values: dict[str, Any]) -> None:
    """Write column ``values`` to a job while it is running."""
    session.execute(update(Job).where(Job.id == job_id, Job.status == "running").values(**values))


def claim_job(*, session: Session, job_id: int, owner: str, ttl_s: float) -> str | None:
    """Take a queued job: ``running`` with a new lease; its token, or None if not queued."""
    token = secrets.token_hex(16)
    now = utcnow()
    result = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == "queued")
        .values(
            status="running",
            started_at=now,
            progress=0.0,
            lease_owner=owner[:100],
            lease_token=token,
            lease_expires_at=now + dt.timedelta(seconds=ttl_s),
        )
    )
    return token if getattr(result, "rowcount", 0) else None


def renew_lease(*, session: Session, job_id: int, token: str, ttl_s: float) -> bool:
    """Extend the lease of ``token`` on a running job; False if it is no longer held."""
    result = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == "running", Job.lease_token == token)
        .values(lease_expires_at=utcnow() + dt.timedelta(seconds=ttl_s))
    )
    return bool(getattr(result, "rowcount", 0))


#: The fenced check of :meth:`service.jobs.context.JobContext.fenced` is a renewal.
hold_lease = renew_lease


def recover_interrupted(*, session: Session) -> int:
    """Fail every ``running`` job whose lease expired (or that has none); how many.

    A job another live process runs keeps renewing its lease and is left alone.
    """
    now = utcnow()
    result = session.execute(
        update(Job)
        .where(
            Job.status == "running",
            or_(Job.lease_expires_at.is_(None), Job.lease_expires_at < now),
        )
        .values(status="failed", error=INTERRUPTED, finished_at=now, lease_token=None)
    )
    return int(getattr(result, "rowcount", 0) or 0)


def fail_job(sessions: sessionmaker[Session], job_id: int, reason: str, token: str | None = None) -> bool:
    """Mark a queued job, or a running one held by ``token``, failed with ``reason``; True if it was."""
    where = [Job.id == job_id, Job.status.in_(("queued", "running"))]
    if token is not None:
        where.append(or_(Job.status == "queued", Job.lease_token == token))
    with sessions.begin() as session:
        result = session.execute(
            update(Job)
            .where(*where)
            .values(status="failed", error=reason[:4000], finished_at=utcnow())
        )
        return bool(getattr(result, "rowcount", 0))


def write_progress(*, session: Session, job_id: int, fraction: float, token: str | None = None) -> None:
    """Write a running job's fraction done (only while ``token``, if given, holds it)."""
    where = [Job.id == job_id, Job.status == "running"]
    if token is not None:
        where.append(Job.lease_token == token)
    session.execute(update(Job).where(*where).values(progress=fraction))


def complete_job(*, session: Session, job_id: int, result: dict[str, Any], token: str | None = None) -> bool:
    """Mark a running job succeeded with ``result`` (while ``token``, if given, holds it); True if it was."""
    where = [Job.id == job_id]
    if token is not None:
        where += [Job.status == "running", Job.lease_token == token]
    done = session.execute(
        update(Job).where(*where).values(status="succeeded", progress=1.0, result=result, finished_at=utcnow())
    )
    return bool(getattr(done, "rowcount", 0))


def completed_by(*, session: Session, job_id: int, token: str) -> bool:
    """True if the job succeeded under the lease ``token``."""
    row = session.execute(select(Job.status, Job.lease_token).where(Job.id == job_id)).one_or_none()
    return row is not None and row.status == "succeeded" and row.lease_token == token


def job_kind(*, session: Session, job_id: int) -> str | None:
    """The kind of a job, None if there is no such row."""
    return session.scalar(select(Job.kind).where(Job.id == job_id))


def job_kind_and_params(*, session: Session, job_id: int) -> tuple[str, dict[str, Any]]:
    """The kind and (a copy of) the parameters of an existing job."""
    row = session.execute(select(Job.kind, Job.params).where(Job.id == job_id)).one()
    return row.kind, dict(row.params)


def stale_queued_ids(*, session: Session, older_than_s: float) -> list[int]:
    """Ids of ``queued`` jobs created at least ``older_than_s`` ago, oldest first."""
    return [job_id for job_id, _ in stale_queued_jobs(session=session, older_than_s=older_than_s)]


def stale_queued_jobs(*, session: Session, older_than_s: float) -> list[tuple[int, str]]:
    """(id, kind) of ``queued`` jobs created at least ``older_than_s`` ago, oldest first."""
    cutoff = utcnow() - dt.timedelta(seconds=older_than_s)
    return [(int(i), str(k)) for i, k in session.execute(
        select(Job.id, Job.kind).where(Job.status == "queued", Job.created_at <= cutoff).order_by(Job.id)
    ).all()]


def pending_params(*, session: Session, kind: str) -> list[dict[str, Any]]:
    """The parameters of every queued or running job of ``kind``."""
    return [dict(j.params) for j in session.scalars(
        select(Job).where(Job.kind == kind, Job.status.in_(("queued", "running")))
    )]


def get_job(*, session: Session, job_id: int) -> Job:
    """The job row; 404 if unknown."""
    job = session.get(Job, job_id)
    if job is None:
        raise NotFound(f"no job with id {job_id}")
    return job


def list_jobs(*, session: Session, limit: int = 50) -> list[Job]:
    """The latest job rows, newest first."""
    return list(session.scalars(select(Job).order_by(Job.id.desc()).limit(limit)))


def jobs_by_id(*, session: Session, job_ids: Sequence[int]) -> list[Job]:
    """The job rows of ``job_ids`` (those that exist), by id."""
    return list(session.scalars(select(Job).where(Job.id.in_(list(job_ids))).order_by(Job.id)))


def job_public(job: Job) -> JobPublic:
    """The public view of a job row."""
    baseline_id = (job.result or {}).get("baseline_id")
    return JobPublic(
        id=job.id,
        kind=job.kind,
        status=job.status,  # type: ignore[arg-type]
        progress=job.progress,
        params=job.params,
        result=job.result,
        error=job.error,
        created_at=job.created_at,
        started_at=job.started_at,
        finished_at=job.finished_at,
        baseline_id=baseline_id if isinstance(baseline_id, int) else None,
        lease_owner=job.lease_owner if job.status == "running" else None,
        lease_expires_at=job.lease_expires_at if job.status == "running" else None,
    )
