"""Commissioning: a baseline of one asset's sensor from its own stored healthy recordings (a job)."""

from __future__ import annotations

from fastapi import APIRouter, Response

from service.api.deps import JobsDep, SessionDep, SettingsDep, WriterKeyDep
from service.api.problems import problem_responses
from service.api.routes.assets import AssetName
from service.api.routes.jobs import accepted
from service.intake.commission import submit_commission
from service.schemas import AssetCommission, JobPublic

router = APIRouter(prefix="/assets", tags=["assets"], responses=problem_responses(400, 401, 403, 422))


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
    return accepted(job, jobs, response)
