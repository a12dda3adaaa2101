"""Baselines: build from simulation or recordings (jobs), list, fetch, activate."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from service.api.deps import AdminKeyDep, JobsDep, ReaderKeyDep, SessionDep, SettingsDep, WriterKeyDep
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.api.routes.jobs import accepted
from service.intake.baselines import submit_from_recordings, submit_simulation
from service.schemas import (
    BaselineDeleted,
    BaselineFromRecordings,
    BaselineList,
    BaselinePublic,
    BaselineSimulate,
    BaselineSummary,
    JobPublic,
    Name,
)
from service.store.baselines import (
    activate_baseline,
    baseline_public,
    baseline_summary,
    get_baseline,
    list_baselines,
)
from service.store.catalog import delete_baseline

router = APIRouter(
    prefix="/baselines", tags=["baselines"], responses=problem_responses(400, 401, 403, 422)
)


@router.post(
    "/simulate",
    status_code=202,
    operation_id="simulate_baseline",
    responses=problem_responses(503),
)
def simulate_baseline_route(
    body: BaselineSimulate,
    session: SessionDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: WriterKeyDep,
) -> JobPublic:
    """Start a job simulating normal variants; it stores a candidate baseline.

    The baseline becomes active only with ``"activate": true`` (and if it covers the
    speed range of the active one, or ``"force": true``) or by ``POST
    /baselines/{id}/activate``. 503 with ``Retry-After`` when too many jobs wait.
    """
    with session.begin():
        job = submit_simulation(session=session, settings=settings, body=body)
    return accepted(job, jobs, response)


@router.post(
    "/from-recordings",
    status_code=202,
    operation_id="baseline_from_recordings",
    responses=problem_responses(503),
)
def baseline_from_recordings_route(
    body: BaselineFromRecordings,
    session: SessionDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: WriterKeyDep,
) -> JobPublic:
    """Start a job building a baseline from uploaded normal recordings of one sensor.

    The bands are tolerance intervals at the grid speeds (``coverage``, ``confidence``), built as
    ``POST /assets/{asset}/commission`` builds them; a grid speed with fewer than
    ``min_per_speed`` recordings is refused (422 ``too-few-recordings``). It stores a candidate
    baseline, active only with ``"activate": true`` or by ``POST /baselines/{id}/activate``.
    """
    with session.begin():
        job = submit_from_recordings(session=session, settings=settings, body=body)
    return accepted(job, jobs, response)


@router.get("", operation_id="list_baselines")
def list_baselines_route(
    session: SessionDep,
    _key: ReaderKeyDep,
    asset: Annotated[Name | None, Query()] = None,
    sensor: Annotated[Name | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
) -> BaselineList:
    """Baselines, newest first."""
    rows = list_baselines(session=session, asset=asset, sensor=sensor, limit=limit)
    data = [baseline_summary(session=session, row=r) for r in rows]
    return BaselineList(data=data, count=len(data))


@router.get("/{baseline_id}", operation_id="get_baseline", responses=problem_responses(404))
def get_baseline_route(
    baseline_id: RowId, session: SessionDep, _key: ReaderKeyDep
) -> BaselinePublic:
    """One baseline with its bands and provenance."""
    return baseline_public(
        session=session, row=get_baseline(session=session, baseline_id=baseline_id)
    )


@router.post(
    "/{baseline_id}/activate",
    operation_id="activate_baseline",
    responses=problem_responses(404, 409),
)
def activate_baseline_route(
    baseline_id: RowId,
    session: SessionDep,
    _key: WriterKeyDep,
    force: Annotated[
        bool, Query(description="Activate even if it covers less of the speed range")
    ] = False,
) -> BaselineSummary:
    """Make this baseline the one its sensor's new recordings are judged against.

    409 (``baseline-coverage``) when it covers less of the crank-speed range than the
    active baseline it replaces, unless ``force``.
    """
    with session.begin():
        row = activate_baseline(session=session, baseline_id=baseline_id, force=force)
    return baseline_summary(session=session, row=row)


@router.delete("/{baseline_id}", operation_id="delete_baseline", responses=problem_responses(404, 409))
def delete_baseline_route(baseline_id: RowId, session: SessionDep, key: AdminKeyDep) -> BaselineDeleted:
    """Delete a baseline (admin) with the re-analysis judgements made against it, audited.

    409 ``baseline-active`` while a sensor is judged against it (activate another first);
    409 ``baseline-in-use`` while upload verdicts rest on it (they are the recordings' own
    verdicts and the baseline is their evidence: delete those recordings first).
    """
    with session.begin():
        return delete_baseline(session=session, baseline_id=baseline_id, key=key)
