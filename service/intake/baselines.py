"""Baseline requests checked against the store and queued as jobs: shared by the API and the pages.

A baseline from simulation (:func:`submit_simulation`) and one from a sensor's stored normal
recordings (:func:`submit_from_recordings`); the latter bands the recordings as commissioning
does (tolerance intervals, speeds with too few recordings refused before any job:
:func:`service.intake.commission.check_speeds`).
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.config import Settings
from service.errors import InvalidInput, NotFound
from service.intake.commission import check_speeds
from service.jobs.runner import submit_job
from service.schemas import MIN_RECORDINGS, BaselineFromRecordings, BaselineSimulate, JobPublic
from service.store.assets import find_asset, find_sensor
from service.store.commissioning import recording_crank_hz
from service.store.jobs import job_public
from service.store.recordings import recording_sensors, recordings_by_id

__all__ = ["FROM_RECORDINGS_KIND", "SIMULATE_KIND", "submit_from_recordings", "submit_simulation"]

#: The job kind that builds a baseline from simulated normal variants.
SIMULATE_KIND = "baseline-simulate"
#: The job kind that builds a baseline from a sensor's stored normal recordings.
FROM_RECORDINGS_KIND = "baseline-from-recordings"


def submit_simulation(*, session: Session, settings: Settings, body: BaselineSimulate) -> JobPublic:
    """Check the asset and sensor and queue the simulation job (inside the caller's transaction).

    422 naming ``asset`` or ``sensor`` when unknown, 503 when too many jobs wait; the caller
    enqueues the job (by the returned view's id) after the commit.
    """
    asset = find_asset(session=session, name=body.asset)
    find_sensor(session=session, asset=asset, name=body.sensor)
    job = submit_job(session=session, kind=SIMULATE_KIND, params=body.model_dump(), bounds=settings.queue_bounds)
    return job_public(job)


def submit_from_recordings(*, session: Session, settings: Settings, body: BaselineFromRecordings) -> JobPublic:
    """Check the recordings (they exist, all of one sensor, enough of them at each grid speed) and queue
    the job building their tolerance-interval baseline (inside the caller's transaction).

    404 naming unknown ids, 422 for too few recordings or several sensors, 422
    ``too-few-recordings`` naming each grid speed with fewer than ``min_per_speed`` of them, 503
    when too many jobs wait; the caller enqueues the job (by the returned view's id) after the commit.
    """
    ids = sorted(set(body.recording_ids))
    if len(ids) < MIN_RECORDINGS:
        raise InvalidInput(f"a baseline needs at least {MIN_RECORDINGS} distinct recordings, got {len(ids)}",
                           field="recording_ids")
    sensors = recording_sensors(session=session, recording_ids=ids)
    if len(sensors) != len(ids):
        unknown = [i for i in ids if i not in sensors][:10]
        raise NotFound(f"unknown recording ids: {unknown}", field="recording_ids")
    if len(set(sensors.values())) != 1:
        raise InvalidInput("the recordings must all be of one sensor", field="recording_ids")
    recordings = recordings_by_id(session=session, recording_ids=ids)
    check_speeds([s for s in map(recording_crank_hz, recordings) if s is not None], body)
    params = {**body.model_dump(mode="json", exclude={"recording_ids"}), "recording_ids": ids}
    job = submit_job(session=session, kind=FROM_RECORDINGS_KIND, params=params, bounds=settings.queue_bounds)
    return job_public(job)
