"""Assets: engine + gearbox installations and their sensors."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Request, Response

from service.api.deps import (
    AdminKeyDep,
    JobsDep,
    ReaderKeyDep,
    SessionDep,
    SessionsDep,
    SettingsDep,
    StoreDep,
    WriterKeyDep,
)
from service.api.export import CSV_RESPONSES, CsvFormat, csv_response, wants_csv
from service.api.problems import problem_responses
from service.api.routes.jobs import accepted
from service.jobs.runner import submit_job
from service.schemas import (
    AssetCalibrate,
    AssetCreate,
    AssetDeleted,
    AssetList,
    AssetPublic,
    AssetUpdate,
    JobPublic,
    TrendList,
    UtcDatetime,
)
from service.store.assets import asset_public, create_asset, find_asset, list_assets, update_asset
from service.store.catalog import delete_asset
from service.store.jobs import job_public
from service.store.recordings import asset_recordings
from service.store.trends import FEATURE_PATTERN, MAX_TREND_LIMIT, list_trend

router = APIRouter(
    prefix="/assets", tags=["assets"], responses=problem_responses(400, 401, 403, 422)
)

AssetName = Annotated[
    str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
]


@router.get("", operation_id="list_assets")
def list_assets_route(session: SessionDep, _key: ReaderKeyDep) -> AssetList:
    """Every asset with its sensors."""
    data = [asset_public(session=session, asset=a) for a in list_assets(session=session)]
    return AssetList(data=data, count=len(data))


@router.get("/{name}", operation_id="get_asset", responses=problem_responses(404))
def get_asset_route(name: AssetName, session: SessionDep, _key: ReaderKeyDep) -> AssetPublic:
    """One asset by name."""
    return asset_public(session=session, asset=find_asset(session=session, name=name, field=None))


@router.post("", status_code=201, operation_id="create_asset", responses=problem_responses(409))
def create_asset_route(body: AssetCreate, session: SessionDep, _key: WriterKeyDep) -> AssetPublic:
    """Register an installation with its sensors."""
    with session.begin():
        asset = create_asset(session=session, data=body)
    return asset_public(session=session, asset=asset)


@router.delete("/{name}", operation_id="delete_asset", responses=problem_responses(404))
def delete_asset_route(name: AssetName, sessions: SessionsDep, store: StoreDep, key: AdminKeyDep) -> AssetDeleted:
    """Delete an asset with all of its data (admin), audited.

    Its recordings with their diagnoses (upload and re-analysis), trend features, alarms
    (whatever their state) and webhook deliveries, its baselines and sensors go in one
    transaction; then the trace files no other asset's recording uses. The audit log keeps
    the counts (action ``asset.delete``).
    """
    with store.exclusive():
        with sessions.begin() as session:
            result, unused = delete_asset(session=session, name=name, key=key)
        result.traces_deleted = sum(store.remove(sha) for sha in sorted(unused))
    return result


@router.patch("/{name}", operation_id="update_asset", responses=problem_responses(404))
def update_asset_route(name: AssetName, body: AssetUpdate, session: SessionDep, _key: WriterKeyDep) -> AssetPublic:
    """Change an asset's description and its sensors' pulses per revolution, threshold and hysteresis.

    Only the fields given change; a sensor is named by ``name`` (422 naming it if the asset has
    none such, and then nothing changes). Recordings already judged keep their verdicts.
    """
    with session.begin():
        asset = update_asset(session=session, name=name, data=body)
    return asset_public(session=session, asset=asset)


@router.get("/{name}/trends", operation_id="get_asset_trends", response_model=TrendList,
            responses={**CSV_RESPONSES, **problem_responses(404)})
def get_asset_trends(
    name: AssetName,
    request: Request,
    session: SessionDep,
    _key: ReaderKeyDep,
    sensor: Annotated[str, Query(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")],
    feature: Annotated[
        str, Query(min_length=1, max_length=60, pattern=FEATURE_PATTERN, description="0.5x, 1x, 5fd, ripple_index…")
    ],
    since: Annotated[UtcDatetime | None, Query(description="Inclusive, with time zone")] = None,
    until: Annotated[UtcDatetime | None, Query(description="Exclusive, with time zone")] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_TREND_LIMIT)] = 1000,
    cursor: Annotated[str | None, Query(max_length=500)] = None,
    format: CsvFormat = None,
) -> TrendList | Response:
    """One feature of one sensor over time with its bands and thresholds, oldest first (keyset-paged).

    With ``?format=csv`` (or ``Accept: text/csv``) the same points as CSV, one row each, with the
    crank speed and value ÷ threshold (the margin the pages plot).
    """
    page = list_trend(session=session, asset=name, sensor=sensor, feature=feature, since=since, until=until,
                      limit=limit, cursor=cursor)
    if not wants_csv(request, format):
        return page
    u = page.unit
    header = ["recorded_at [UTC]", "uploaded_at [UTC]", "recording_id", "verdict", "crank_hz [Hz]",
              f"value [{u}]", f"band_min [{u}]", f"band_max [{u}]", f"threshold [{u}]", "to_threshold [1]"]
    rows = [(p.recorded_at, p.uploaded_at, p.recording_id, p.verdict, p.crank_hz, p.value,
             None if p.band is None else p.band.min, None if p.band is None else p.band.max, p.threshold,
             p.to_threshold) for p in page.points]
    return csv_response(header, rows, filename=f"{name}-{sensor}-{feature}-trend.csv", next_cursor=page.next_cursor)


@router.post("/{name}/calibrate", status_code=202, operation_id="calibrate_asset",
             responses=problem_responses(404, 503))
def calibrate_asset_route(
    name: AssetName,
    body: AssetCalibrate,
    session: SessionDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: WriterKeyDep,
) -> JobPublic:
    """Start a job fitting the asset's drivetrain model to its stored healthy recordings.

    On success the fitted parameter file becomes the asset's ``params.parameters`` (its
    simulated baselines and fault signatures then come from the calibrated model) and
    ``params.calibration`` holds the fitted values, their uncertainty and the residuals'
    RMS; the job's result holds the same. 404 for an unknown asset, 422 naming
    ``recording_ids`` for ids that do not exist or are another asset's, 503 with
    ``Retry-After`` when too many jobs wait.
    """
    with session.begin():
        asset = find_asset(session=session, name=name, field=None)
        pairs = asset_recordings(session=session, asset=asset, recording_ids=body.recording_ids)
        job = submit_job(
            session=session,
            kind="asset-calibrate",
            params={"asset": name, "recording_ids": [r.id for r, _ in pairs], "parameters": body.parameters,
                    "rounds": body.rounds},
            bounds=settings.queue_bounds,
        )
    return accepted(job_public(job), jobs, response)
