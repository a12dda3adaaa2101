"""Commissioning: a baseline of one asset's sensor from its own stored healthy recordings (a job)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Response
from sqlalchemy.orm import Session

from diagnostics.baseline import count_by_grid_speed
from service.api.deps import JobsDep, SessionDep, SettingsDep, WriterKeyDep
from service.api.problems import problem_responses
from service.api.routes.jobs import job_public
from service.config import Settings
from service.errors import InvalidInput
from service.jobs.runner import submit_job
from service.schemas import AssetCommission, JobPublic
from service.store.assets import find_asset, find_sensor
from service.store.commissioning import commissioning_recordings, recording_crank_hz
from service.store.models import Job

router = APIRouter(prefix="/assets", tags=["assets"], responses=problem_responses(400, 401, 403, 422))

AssetName = Annotated[str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]

#: The job kind that commissions a baseline.
COMMISSION_KIND = "baseline-commission"


def _check_speeds(speeds: list[float], body: AssetCommission) -> None:
    """Refuse, before any job, the grid speeds the recordings' measured speeds leave too sparse."""
    counts = count_by_grid_speed(speeds, grid_hz=body.grid_hz, tolerance_hz=body.tolerance_hz)
    sparse = {g: c for g, c in counts.items() if c < body.min_per_speed}
    if (body.grid_hz is not None and sparse) or (counts and len(sparse) == len(counts)):
        listed = ", ".join(f"{g:.3g} Hz: {c}" for g, c in sparse.items())
        raise InvalidInput(f"too few recordings per speed (need {body.min_per_speed} within {body.tolerance_hz:g} Hz "
                           f"of each grid speed): {listed}", field="grid_hz" if body.grid_hz else "recording_ids",
                           code="too-few-recordings")


def submit_commission(*, session: Session, settings: Settings, asset: str, body: AssetCommission) -> Job:
    """Check a commissioning request against the store and queue its job (inside the caller's transaction).

    The recordings are resolved to ids now, so the job reads exactly those. Raises the
    route's 404 / 422 problems; the caller enqueues the job after the commit.
    """
    row = find_asset(session=session, name=asset, field=None)
    sensor = find_sensor(session=session, asset=row, name=body.sensor)
    recordings = commissioning_recordings(session=session, sensor=sensor, recording_ids=body.recording_ids,
                                          since=body.recorded_from, until=body.recorded_until)
    _check_speeds([s for s in map(recording_crank_hz, recordings) if s is not None], body)
    params = {**body.model_dump(mode="json", exclude={"recording_ids", "recorded_from", "recorded_until"}),
              "asset": asset, "recording_ids": [r.id for r in recordings],
              "recorded_from": None if body.recorded_from is None else body.recorded_from.isoformat(),
              "recorded_until": None if body.recorded_until is None else body.recorded_until.isoformat()}
    return submit_job(session=session, kind=COMMISSION_KIND, params=params, max_queued=settings.max_queued_jobs)


@router.post("/{name}/commission", status_code=202, operation_id="commission_baseline",
             responses=problem_responses(404, 503))
def commission_route(
    name: AssetName,
    body: AssetCommission,
    session: SessionDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: WriterKeyDep,
) -> JobPublic:
    """Start a job commissioning a baseline of the sensor from the asset's own healthy recordings.

    Bands are tolerance intervals for the number of recordings at each speed (``coverage``,
    ``confidence``); the encoder's hole spacing is estimated from the same recordings and
    applied to every recording later judged against the baseline. The baseline is stored as a
    candidate: it becomes active only with ``"activate": true`` or by ``POST
    /baselines/{id}/activate``. 404 for an unknown asset; 422 for an unknown sensor, no
    recordings, or too few per speed (measured at upload). 503 with ``Retry-After`` when too
    many jobs wait.
    """
    with session.begin():
        job = submit_commission(session=session, settings=settings, asset=name, body=body)
    jobs.enqueue(job.id)
    response.headers["Location"] = f"/api/v1/jobs/{job.id}"
    return job_public(job)
