"""A commissioning request checked against the store and queued as a job: shared by the API and the pages."""

from __future__ import annotations

from sqlalchemy.orm import Session

from diagnostics import count_by_grid_speed
from service.config import Settings
from service.errors import InvalidInput
from service.jobs.runner import submit_job
from service.schemas import AssetCommission, JobPublic, ToleranceBandRequest
from service.store.assets import find_asset, find_sensor
from service.store.commissioning import commissioning_recordings, recording_crank_hz
from service.store.jobs import job_public

__all__ = ["COMMISSION_KIND", "check_speeds", "submit_commission"]

#: The job kind that commissions a baseline.
COMMISSION_KIND = "baseline-commission"


def check_speeds(speeds: list[float], body: ToleranceBandRequest) -> None:
    """Refuse, before any job, the grid speeds the recordings' measured ``speeds`` (Hz) leave too sparse.

    Every grid speed asked for (``grid_hz``) needs ``min_per_speed`` recordings within
    ``tolerance_hz``; without a grid, at least one speed of the recordings' own must have them
    (the sparse ones are left out of the baseline and stated in its coverage). 422
    ``too-few-recordings`` naming each sparse speed and its count.
    """
    counts = count_by_grid_speed(speeds, grid_hz=body.grid_hz, tolerance_hz=body.tolerance_hz)
    sparse = {g: c for g, c in counts.items() if c < body.min_per_speed}
    if (body.grid_hz is not None and sparse) or (counts and len(sparse) == len(counts)):
        listed = ", ".join(f"{g:.3g} Hz: {c}" for g, c in sparse.items())
        raise InvalidInput(f"too few recordings per speed (need {body.min_per_speed} within {body.tolerance_hz:g} Hz "
                           f"of each grid speed): {listed}", field="grid_hz" if body.grid_hz else "recording_ids",
                           code="too-few-recordings")


def submit_commission(*, session: Session, settings: Settings, asset: str, body: AssetCommission) -> JobPublic:
    """Check a commissioning request against the store and queue its job (inside the caller's transaction).

    The recordings are resolved to ids now, so the job reads exactly those. Raises the
    route's 404 / 422 problems; the caller enqueues the job (by the returned view's id) after
    the commit.
    """
    row = find_asset(session=session, name=asset, field=None)
    sensor = find_sensor(session=session, asset=row, name=body.sensor)
    recordings = commissioning_recordings(session=session, sensor=sensor, recording_ids=body.recording_ids,
                                          since=body.recorded_from, until=body.recorded_until)
    check_speeds([s for s in map(recording_crank_hz, recordings) if s is not None], body)
    params = {**body.model_dump(mode="json", exclude={"recording_ids", "recorded_from", "recorded_until"}),
              "asset": asset, "recording_ids": [r.id for r in recordings],
              "recorded_from": None if body.recorded_from is None else body.recorded_from.isoformat(),
              "recorded_until": None if body.recorded_until is None else body.recorded_until.isoformat()}
    job = submit_job(session=session, kind=COMMISSION_KIND, params=params, bounds=settings.queue_bounds)
    return job_public(job)
