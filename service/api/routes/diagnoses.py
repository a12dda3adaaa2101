"""Diagnoses: the history, filtered and paged, and each diagnosis with its evidence."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.api.deps import ReaderKeyDep, SessionDep
from service.api.export import CSV_RESPONSES, CsvFormat, csv_response, wants_csv
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.schemas import DiagnosisList, DiagnosisOrigin, DiagnosisPublic, Name, UtcDatetime, Verdict
from service.store.history import MAX_LIMIT, DiagnosisFilter, get_diagnosis, list_diagnoses

router = APIRouter(
    prefix="/diagnoses", tags=["diagnoses"], responses=problem_responses(400, 401, 403, 422)
)


@router.get("", operation_id="list_diagnoses", response_model=DiagnosisList, responses=CSV_RESPONSES)
def list_diagnoses_route(
    request: Request,
    session: SessionDep,
    _key: ReaderKeyDep,
    asset: Annotated[Name | None, Query(description="Asset name")] = None,
    sensor: Annotated[Name | None, Query(description="Sensor name")] = None,
    verdict: Annotated[Verdict | None, Query()] = None,
    since: Annotated[
        UtcDatetime | None, Query(description="Recorded at or after (with zone)")
    ] = None,
    until: Annotated[UtcDatetime | None, Query(description="Recorded before (with zone)")] = None,
    baseline_id: Annotated[
        int | None, Query(ge=1, le=2**31 - 1, description="Only judgements against this baseline")
    ] = None,
    origin: Annotated[
        DiagnosisOrigin | None,
        Query(description="upload: the judgements made at upload; reanalysis: those of re-analysis jobs"),
    ] = None,
    job_id: Annotated[
        int | None, Query(ge=1, le=2**31 - 1, description="Only the judgements of this re-analysis job")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT)] = 50,
    cursor: Annotated[
        str | None, Query(max_length=500, description="next_cursor of the previous page")
    ] = None,
    format: CsvFormat = None,
) -> DiagnosisList | Response:
    """Diagnoses, newest recording first, filtered and paged with a cursor.

    Every judgement is listed: the one made at upload (``origin`` upload) and those of
    re-analyses against other baselines (``origin`` reanalysis, with their ``job_id``);
    each names its ``baseline_id``. With ``?format=csv`` (or ``Accept: text/csv``) the same page
    as CSV (the next page's cursor in ``X-Next-Cursor``).
    """
    filters = DiagnosisFilter(asset=asset, sensor=sensor, verdict=verdict, since=since, until=until,
                              baseline_id=baseline_id, origin=origin, job_id=job_id)
    page = list_diagnoses(session=session, filters=filters, limit=limit, cursor=cursor)
    if not wants_csv(request, format):
        return page
    header = ["id", "recording_id", "asset", "sensor", "recorded_at [UTC]", "created_at [UTC]", "verdict",
              "crank_hz [Hz]", "baseline_id", "origin", "job_id"]
    rows = [(d.id, d.recording_id, d.asset, d.sensor, d.recorded_at, d.created_at, d.verdict, d.crank_hz,
             d.baseline_id, d.origin, d.job_id) for d in page.data]
    return csv_response(header, rows, filename="diagnoses.csv", next_cursor=page.next_cursor)


@router.get("/{diagnosis_id}", operation_id="get_diagnosis", responses=problem_responses(404))
def get_diagnosis_route(
    diagnosis_id: RowId, session: SessionDep, _key: ReaderKeyDep
) -> DiagnosisPublic:
    """One diagnosis with every finding and its evidence."""
    return get_diagnosis(session=session, diagnosis_id=diagnosis_id)
