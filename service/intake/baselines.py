"""A baseline-from-simulation request checked against the store and queued as a job: shared by the API
and the pages."""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.config import Settings
from service.jobs.runner import submit_job
from service.schemas import BaselineSimulate, JobPublic
from service.store.assets import find_asset, find_sensor
from service.store.jobs import job_public

__all__ = ["SIMULATE_KIND", "submit_simulation"]

#: The job kind that builds a baseline from simulated normal variants.
SIMULATE_KIND = "baseline-simulate"


def submit_simulation(*, session: Session, settings: Settings, body: BaselineSimulate) -> JobPublic:
    """Check the asset and sensor and queue the simulation job (inside the caller's transaction).

    422 naming ``asset`` or ``sensor`` when unknown, 503 when too many jobs wait; the caller
    enqueues the job (by the returned view's id) after the commit.
    """
    asset = find_asset(session=session, name=body.asset)
    find_sensor(session=session, asset=asset, name=body.sensor)
    job = submit_job(session=session, kind=SIMULATE_KIND, params=body.model_dump(), bounds=settings.queue_bounds)
    return job_public(job)
