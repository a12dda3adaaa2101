"""Recordings: upload a trace (stored, extracted, diagnosed), list, read back, delete; IAS and spectrum."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, cast

from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from diagnostics import DEG_PER_S
from service.api.deps import (
    AdminKeyDep,
    JobsDep,
    KeyCheck,
    ReaderKeyDep,
    SessionDep,
    SessionsDep,
    SettingsDep,
    StoreDep,
    WriterKeyCheckDep,
    WriterKeyDep,
    notifier,
)
from service.api.export import CSV_RESPONSES, CsvFormat, csv_response, wants_csv
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.errors import InvalidInput
from service.intake.admission import admitted_trace, analysis_gate
from service.intake.digest import declared_sha256s
from service.intake.ingest import Ingested, ingest, parse_form, stored_answer, upload_analyser
from service.intake.upload import RAW_MEDIA_TYPE, UploadForm, parse_upload, query_fields, read_raw_upload
from service.jobs.reanalyse import CHUNK_KIND, submit_reanalysis
from service.pipeline import analysis
from service.schemas import (
    IasSeries,
    JobPublic,
    Name,
    ReanalyseRequest,
    RecordingDeleted,
    RecordingForm,
    RecordingList,
    RecordingPublic,
    Spectrum,
    UtcDatetime,
)
from service.store.catalog import RecordingFilter, delete_recording, list_recordings
from service.store.db import retry_transient
from service.store.history import MAX_LIMIT
from service.store.jobs import job_public
from service.store.recordings import get_recording, read_options, recording_place, recording_public, trace_path
from service.store.traces import TraceStore

router = APIRouter(prefix="/recordings", tags=["recordings"], responses=problem_responses(400, 401, 403, 422))

def form_schema(form: type[BaseModel], file_field: str = "file") -> dict[str, Any]:
    """The ``multipart/form-data`` schema of an upload: the text fields of ``form`` and the file part.

    A field that may be absent is documented by its present type (a form field is absent, never null).
    """
    schema = form.model_json_schema()
    properties: dict[str, Any] = {file_field: {"type": "string", "format": "binary", "minLength": 1,
                                           "description": "The trace file (not empty)"}}
    for name, prop in schema["properties"].items():
        prop = dict(prop)
        present = [b for b in prop.pop("anyOf", []) if b.get("type") != "null"]
        if present:
            prop.update(present[0])
        prop.pop("title", None)
        prop.pop("default", None)
        properties[name] = prop
    return {"type": "object", "required": [file_field, *schema.get("required", [])], "properties": properties,
            "additionalProperties": False}


_UPLOAD_SCHEMA = form_schema(RecordingForm)
_RAW_NOTE = " (raw uploads only: a multipart upload's fields go in its body)"


def _raw_parameters() -> list[dict[str, Any]]:
    """The OpenAPI query and header parameters of a raw upload: the form's fields, the file name and the
    RFC 9530 digest fields. The check of unknown query parameters (:mod:`service.api.deps`) takes these
    query names as the operation's; they are read and validated as the form's fields by
    :func:`~service.intake.upload.query_fields` and ``parse_form`` (not by FastAPI, per request)."""
    props = _UPLOAD_SCHEMA["properties"]
    params = [{"name": name, "in": "query", "required": False, "schema": prop,
               "description": prop.get("description", name.replace("_", " ").capitalize()) + _RAW_NOTE}
              for name, prop in props.items() if name != "file"]
    params.append({"name": "filename", "in": "query", "required": False,
                   "schema": {"type": "string", "maxLength": 255},
                   "description": "The file's name: a label and a format hint, never a path" + _RAW_NOTE})
    digest = {"type": "string", "pattern": "^sha-256=:[A-Za-z0-9+/]{43}=:$"}
    params.append({
        "name": "Content-Digest", "in": "header", "required": False, "schema": digest,
        "description": "RFC 9530 digest of the request content, `sha-256=:<base64>:` (raw uploads: the trace's "
        "bytes). With `Expect: 100-continue`, a file already stored for this sensor and read the same way "
        "is answered (200) before its body is read; any other is checked against it as it streams in "
        "(400 `digest-mismatch`: nothing stored). Unparsable: 400 `bad-digest`. Other algorithms are "
        "ignored; on a multipart upload the field is not read (it would name the whole multipart body)."})
    params.append({"name": "Repr-Digest", "in": "header", "required": False, "schema": digest,
                   "description": "RFC 9530 representation digest; a raw upload takes no content coding, so it "
                   "names the same bytes: looked up when Content-Digest is absent, and checked as it is."})
    return params


@router.post(
    "",
    status_code=201,
    operation_id="create_recording",
    openapi_extra={
        "parameters": _raw_parameters(),
        "requestBody": {
            "required": True,
            "content": {
                "multipart/form-data": {"schema": _UPLOAD_SCHEMA},
                RAW_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary", "minLength": 1,
                                            "description": "The trace file itself (not empty); the text "
                                            "fields are query parameters"}},
            },
        },
    },
    responses={
        200: {"model": RecordingPublic, "description": "These bytes were uploaded before"},
        **problem_responses(400, 413, 415, 503, 507),
    },
)
async def create_recording(
    request: Request,
    response: Response,
    settings: SettingsDep,
    store: StoreDep,
    sessions: SessionsDep,
    key: WriterKeyCheckDep,
) -> RecordingPublic:
    """Upload a trace; answers 201 with the recording and its diagnosis.

    The raw bytes are stored under their SHA-256; the same bytes uploaded again for
    the same sensor and read the same way (channel, sample rate, format) return the
    existing recording and diagnosis with 200, with a ``notice`` if the upload's
    ``recorded_at`` or note was not kept. ``recorded_at`` may not lie in the future
    (beyond ``IASMON_RECORDED_AT_SKEW_S``). The body must end with its closing
    boundary. 507 when the trace store cannot take the file; 503 with ``Retry-After`` when
    the analyses running take this process's memory budget (``analysis-busy``) or the
    database is away (``database-unavailable``; nothing is stored, and the same upload again
    is safe: its bytes identify it); 413 ``trace-exceeds-memory-budget`` for a trace whose
    analysis alone needs more than the whole budget.

    The body is a ``multipart/form-data`` form (text fields and the ``file`` part), or the trace
    itself (``application/octet-stream``) with the same fields, and ``filename``, as query
    parameters. A raw upload may declare its SHA-256 in ``Content-Digest`` (RFC 9530): with
    ``Expect: 100-continue``, bytes already stored for this sensor and read the same way are
    answered (200, ``Connection: close``) before the body is read; any other body is checked
    against the digest as it streams in (400 ``digest-mismatch``, nothing stored).
    """
    media_type = request.headers.get("content-type", "").partition(";")[0].strip().lower()
    if media_type == RAW_MEDIA_TYPE:
        raw = await _raw_upload(request, response, settings, store, sessions, key)
        if isinstance(raw, Ingested):
            return raw.recording
        upload = raw
    else:
        await run_in_threadpool(key.alone, sessions)
        if request.query_params:
            name = next(iter(request.query_params))[:60]
            raise InvalidInput(f"query parameter {name!r}: the text fields of a multipart upload go in its body "
                               f"(query parameters are those of a raw {RAW_MEDIA_TYPE} upload)", field=name)
        upload = await parse_upload(request, store=store, max_bytes=settings.max_upload_bytes)
    try:
        form = parse_form(upload.fields, recorded_at_skew_s=settings.recorded_at_skew_s)
        if upload.file is None:
            raise InvalidInput("a trace file is required in the 'file' part", field="file")
    except BaseException:
        if upload.file is not None:
            upload.file.discard()
        raise
    done = await run_in_threadpool(
        ingest,
        sessions=sessions,
        store=store,
        pending=upload.file,
        form=form,
        filename=upload.filename,
        analyser=upload_analyser(settings),
        alarm_clear_after=settings.alarm_clear_after,
        webhook_urls=tuple(settings.webhook_url_list),
        alarm_on_caveated=settings.alarm_on_caveated,
    )
    notifier(request).dispatch(done.deliveries)
    if not done.created:
        response.status_code = 200
    return done.recording


async def _raw_upload(
    request: Request, response: Response, settings: SettingsDep, store: StoreDep, sessions: SessionsDep,
    key: KeyCheck,
) -> Ingested | UploadForm:
    """A raw upload: the stored recording if its declared digest names one (the body unread), else its
    streamed-in bytes (checked against the declared digest) and its query fields.

    The key is checked first, then the fields and the digest fields, then the digest looked up: all in one
    trip to a worker thread (a re-sent file's whole answer but the response itself)."""

    def first_steps() -> tuple[dict[str, str], str, tuple[str, ...], Ingested | None]:
        # one session for the key check and the look-up (reads only, so retried whole on a lost connection)
        with sessions() as session:
            key(session)
            fields, filename = query_fields(request)
            form = parse_form(fields, recorded_at_skew_s=settings.recorded_at_skew_s)  # bad fields: refused unread
            declared = declared_sha256s(request.headers)
            found = stored_answer(session, digest=declared[0], form=form, filename=filename) if declared else None
            return fields, filename, declared, found

    fields, filename, declared, found = await run_in_threadpool(retry_transient, first_steps)
    if found is not None:
        # Answered before the content was read (no ``100 Continue`` was sent); the answer closes the
        # connection (service.api.limits.BodyLimit), since the client may or may not send it now.
        response.status_code = 200
        return found
    pending = await read_raw_upload(request, store=store, max_bytes=settings.max_upload_bytes,
                                    declared_sha256s=declared)
    return UploadForm(fields=fields, file=pending, filename=filename)


@router.get("", operation_id="list_recordings")
def list_recordings_route(
    session: SessionDep,
    _key: ReaderKeyDep,
    asset: Annotated[Name | None, Query(description="Asset name")] = None,
    sensor: Annotated[Name | None, Query(description="Sensor name")] = None,
    since: Annotated[UtcDatetime | None, Query(description="Recorded at or after (with zone)")] = None,
    until: Annotated[UtcDatetime | None, Query(description="Recorded before (with zone)")] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT)] = 50,
    cursor: Annotated[str | None, Query(max_length=500, description="next_cursor of the previous page")] = None,
) -> RecordingList:
    """Recordings, newest first, filtered like the diagnosis history and paged with a cursor.

    ``count`` is the number matching the filters over all pages.
    """
    filters = RecordingFilter(asset=asset, sensor=sensor, since=since, until=until)
    return list_recordings(session=session, filters=filters, limit=limit, cursor=cursor)


@router.post(
    "/reanalyse",
    status_code=202,
    operation_id="reanalyse_recordings",
    responses=problem_responses(404, 503),
)
def reanalyse_recordings_route(
    body: ReanalyseRequest,
    sessions: SessionsDep,
    settings: SettingsDep,
    jobs: JobsDep,
    response: Response,
    _key: WriterKeyDep,
) -> JobPublic:
    """Judge stored recordings again against a baseline, as a job fanned out over the workers.

    The recordings are the baseline's sensor's, narrowed by ``asset``, ``sensor``,
    ``since`` (inclusive) and ``until`` (exclusive) on ``recorded_at``; they are split
    into chunk jobs of ``IASMON_REANALYSE_CHUNK`` recordings. Answers 202 with the
    parent job (poll ``GET /jobs/{id}``: progress 0–1, the counts in ``result``). Each
    judgement is a new diagnosis naming the baseline and the job (``origin``
    ``reanalysis``); earlier ones are kept, a recording already judged against the
    baseline is skipped. Alarms, trends and the verdict a recording shows are left as
    they are. 404 for an unknown baseline, 422 when no recording matches (code
    ``empty-selection``) or the filters name another sensor than the baseline's.
    """
    with sessions.begin() as session:
        parent, children = submit_reanalysis(
            session=session,
            baseline_id=body.baseline_id,
            filters=RecordingFilter(asset=body.asset, sensor=body.sensor, since=body.since, until=body.until),
            chunk_size=settings.reanalyse_chunk,
            bounds=settings.queue_bounds,
        )
        view = job_public(parent)
        child_ids = [c.id for c in children]
    for job_id in child_ids:
        jobs.enqueue(job_id, CHUNK_KIND)
    response.headers["Location"] = f"/api/v1/jobs/{view.id}"
    return view


@router.delete("/{recording_id}", operation_id="delete_recording", responses=problem_responses(404, 409))
def delete_recording_route(
    recording_id: RowId, sessions: SessionsDep, store: StoreDep, key: AdminKeyDep
) -> RecordingDeleted:
    """Delete a recording (admin) with everything that hangs on it, audited.

    Its diagnoses (the upload's and every re-analysis's), their trend features and the
    cleared alarms it is the evidence of (with their webhook deliveries) go with the row in
    one transaction; then its trace file, unless another sensor's recording holds the same
    bytes (``trace_deleted`` false). 409 ``recording-in-open-alarm`` while an open (active or
    acknowledged) alarm rests on it: the evidence of a fault still open is kept. Baselines
    built from the recording keep their bands.
    """
    with store.exclusive():
        with sessions.begin() as session:
            result, unused = delete_recording(session=session, recording_id=recording_id, key=key)
        if unused:
            result.trace_deleted = store.remove(result.sha256)
    return result


@router.get("/{recording_id}", operation_id="get_recording", responses=problem_responses(404))
def get_recording_route(recording_id: RowId, session: SessionDep, _key: ReaderKeyDep) -> RecordingPublic:
    """One recording with its extraction and latest diagnosis."""
    rec = get_recording(session=session, recording_id=recording_id)
    return recording_public(session=session, recording=rec)


def _trace_args(
    session: Session, store: TraceStore, recording_id: int
) -> tuple[Path, analysis.SensorSpec, analysis.ReadOptions]:
    rec = get_recording(session=session, recording_id=recording_id)
    asset, sensor = recording_place(session=session, recording=rec)
    # the options were stored from the ReadOptions the upload was read with (ingest)
    opts = cast(analysis.ReadOptions, read_options(rec))
    return trace_path(store=store, recording=rec), analysis.sensor_spec(sensor, asset), opts


@router.get(
    "/{recording_id}/ias",
    operation_id="get_recording_ias",
    response_model=IasSeries,
    responses={**CSV_RESPONSES, **problem_responses(404, 410, 503)},
)
def get_recording_ias(
    recording_id: RowId,
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    store: StoreDep,
    _key: ReaderKeyDep,
    max_points: Annotated[int, Query(ge=10, le=100_000)] = 4000,
    format: CsvFormat = None,
) -> IasSeries | Response:
    """The recording's uniformly resampled IAS in deg/s, decimated to ``max_points``.

    With ``?format=csv`` (or ``Accept: text/csv``) the same points as CSV: ``time [s]``,
    ``ias [deg/s]``. 503 with ``Retry-After`` (``analysis-busy``) while the analyses running
    take the memory budget.
    """
    path, spec, opts = _trace_args(session, store, recording_id)
    with admitted_trace(analysis_gate(settings), path, f"recording {recording_id}") as admit:
        series = analysis.ias_series(path, spec=spec, max_points=max_points, options=opts, admit=admit)
    out = IasSeries(recording_id=recording_id, **series)
    if not wants_csv(request, format):
        return out
    return csv_response(["time [s]", f"ias [{DEG_PER_S}]"], zip(out.time_s, out.ias_deg_s, strict=True),
                        filename=f"recording-{recording_id}-ias.csv")


@router.get(
    "/{recording_id}/spectrum",
    operation_id="get_recording_spectrum",
    response_model=Spectrum,
    responses={**CSV_RESPONSES, **problem_responses(404, 410, 503)},
)
def get_recording_spectrum(
    recording_id: RowId,
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    store: StoreDep,
    _key: ReaderKeyDep,
    max_hz: Annotated[float, Query(gt=0, le=1e6)] = 500.0,
    max_points: Annotated[int, Query(ge=10, le=100_000)] = 8000,
    format: CsvFormat = None,
) -> Spectrum | Response:
    """Amplitude spectrum (deg/s) of the recording's IAS up to ``max_hz``.

    With ``?format=csv`` (or ``Accept: text/csv``) the same bins as CSV: ``frequency [Hz]``,
    ``order [1]`` (frequency ÷ crank speed; empty without one) and ``amplitude [deg/s]``.
    503 with ``Retry-After`` (``analysis-busy``) while the analyses running take the memory budget.
    """
    path, spec, opts = _trace_args(session, store, recording_id)
    with admitted_trace(analysis_gate(settings), path, f"recording {recording_id}") as admit:
        spec_data = analysis.ias_spectrum(path, spec=spec, max_hz=max_hz, max_points=max_points, options=opts,
                                          admit=admit)
    out = Spectrum(recording_id=recording_id, **spec_data)
    if not wants_csv(request, format):
        return out
    crank = out.crank_hz

    def order(f: float | None) -> float | None:
        return None if f is None or not crank else f / crank

    rows = [(f, order(f), a) for f, a in zip(out.freqs_hz, out.amps_deg_s, strict=True)]
    return csv_response(["frequency [Hz]", "order [1]", f"amplitude [{DEG_PER_S}]"], rows,
                        filename=f"recording-{recording_id}-spectrum.csv")
