"""Jobs: status and progress of long work; the trace-store audit."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from service.api.deps import AdminKeyDep, JobsDep, ReaderKeyDep, SessionDep, SessionsDep, SettingsDep
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.jobs.reanalyse import PARENT_KIND, refresh_parent
from service.jobs.runner import submit_job
from service.schemas import JobList, JobPublic
from service.store.jobs import get_job, job_public, jobs_by_id, list_jobs

router = APIRouter(prefix="/jobs", tags=["jobs"], responses=problem_responses(400, 401, 403, 422))


def accepted(job: JobPublic, jobs: JobsDep, response: Response) -> JobPublic:
    """A job committed by a route: queued for a worker, its URL in ``Location``, its view the 202 body."""
    jobs.enqueue(job.id, job.kind)
    response.headers["Location"] = f"/api/v1/jobs/{job.id}"
    return job


@router.get("", operation_id="list_jobs")
def list_jobs_route(
    session: SessionDep,
    sessions: SessionsDep,
    _key: ReaderKeyDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> JobList:
    """Recent jobs, newest first."""
    rows = list_jobs(session=session, limit=limit)
    parents = [j.id for j in rows if j.kind == PARENT_KIND and j.status == "running"]
    if parents:
        _refresh(sessions, parents)
        session.rollback()  # a fresh snapshot (SQLite keeps one per read transaction)
        rows = list_jobs(session=session, limit=limit)
    return JobList(data=[job_public(j) for j in rows], count=len(rows))


def _refresh(sessions: SessionsDep, job_ids: list[int]) -> None:
    """Bring running re-analysis parents up to date with their chunks (see ``refresh_parent``)."""
    with sessions.begin() as s:
        for job in jobs_by_id(session=s, job_ids=job_ids):
            refresh_parent(session=s, job=job)


@router.get("/{job_id}", operation_id="get_job", responses=problem_responses(404))
def get_job_route(job_id: RowId, session: SessionDep, sessions: SessionsDep, _key: ReaderKeyDep) -> JobPublic:
    """Status (queued, running, succeeded, failed), progress 0–1, result or error.

    A re-analysis (kind ``recordings-reanalyse``) is the aggregate of its chunk jobs
    (``params.children``): progress is the fraction of its recordings whose chunk has
    finished; it succeeds when every chunk has, and fails (the other chunks' diagnoses
    kept) when one failed.
    """
    job = get_job(session=session, job_id=job_id)
    if job.kind == PARENT_KIND and job.status == "running":
        _refresh(sessions, [job_id])
        session.rollback()  # a fresh snapshot (SQLite keeps one per read transaction)
        job = get_job(session=session, job_id=job_id)
    return job_public(job)


@router.post(
    "/store-audit", status_code=202, operation_id="audit_store", responses=problem_responses(503)
)
def audit_store_route(
    session: SessionDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: AdminKeyDep,
) -> JobPublic:
    """Start a job re-hashing every stored trace (missing, corrupt, orphan files)."""
    with session.begin():
        job = submit_job(
            session=session, kind="store-audit", params={}, bounds=settings.queue_bounds,
        )
    return accepted(job_public(job), jobs, response)
