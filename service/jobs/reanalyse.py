"""Re-analysis: stored recordings judged again against another baseline, as chunk jobs.

A request (:func:`submit_reanalysis`) selects the recordings of the baseline's
sensor (narrowed by asset, sensor and a ``recorded_at`` window), splits them into
chunks of ``settings.reanalyse_chunk`` and, in one transaction, writes a *parent*
job row and one *chunk* job per chunk (:func:`submit_job`), each with its own
recording ids. Chunks are ordinary jobs: each runs on whichever worker takes it,
so a re-analysis spreads over the workers, and no job waits for another (a
parent that waited for its children would deadlock a single worker).

The parent is the user's view and is never run itself: it is written ``running``
(``lease_owner`` :data:`PARENT_OWNER`, a lease long enough that no recovery of
expired leases takes it) and its status, progress and result are the aggregate of
its children (:func:`aggregate`). Each chunk writes that aggregate when it
finishes, inside its own fenced transaction (:meth:`JobContext.fenced`), which
also stores its diagnoses and marks it succeeded — so a chunk that lost its lease
stores nothing and changes no aggregate. That transaction locks the chunk's row,
then the parent's, before it writes anything: the chunks' writes are serialised on
the parent row (short: the analysis runs before, outside any transaction). A chunk that fails, or is failed by the
runner without running any code of its own (its process was killed), is counted
by :func:`refresh_parent`, which the job routes call when they read a parent that
is still running: the aggregate is always recomputed from the children's rows.
Progress is the fraction of the selected recordings whose chunk has finished.

Idempotence: a recording is judged at most once against a baseline (the unique
index on ``diagnoses (recording_id, baseline_id)``). A chunk skips the recordings
already judged against its baseline — before analysing (no work) and again inside
its fenced transaction (a retried or concurrent chunk writes no duplicate) — and
counts them as ``skipped``; the judgement made at upload counts too.

What a re-analysis changes: new ``diagnoses`` rows with the baseline used and
``job_id`` = the parent job; earlier judgements are kept. It feeds **no alarms**
(alarms follow the verdicts of new recordings in upload order; replaying the past
against another, possibly candidate, baseline would open and clear alarms — and
send webhooks — about old events), **no trends** (the trend rows are the upload's
judgements, one point per recording) and does not change the verdict a recording
or the fleet shows (the upload's). Its judgements are in the history:
``GET /diagnoses?origin=reanalysis&baseline_id=…`` or ``?job_id=…``.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections import Counter
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from diagnostics import DiagnosticsError
from service.config import UNBOUNDED, QueueBounds
from service.errors import InvalidInput, NotFound, ServiceError
from service.jobs.context import JobContext, job_params
from service.jobs.runner import KindPolicy, admit, register_kind, submit_job
from service.pipeline import analysis
from service.schemas import ReanalysisChunkParams, ReanalysisParams
from service.store.assets import find_asset
from service.store.baselines import baseline_place
from service.store.catalog import RecordingFilter, matching_recording_ids
from service.store.diagnoses import add_diagnoses, diagnosis_values, judged_recordings
from service.store.jobs import JobRow, add_held_job, jobs_by_id, lock_job, lock_running_job, update_running_job
from service.store.recordings import existing_recording_ids, read_options, recordings_by_id

__all__ = [
    "CHUNK_KIND",
    "PARENT_KIND",
    "PARENT_OWNER",
    "aggregate",
    "reanalyse_chunk_job",
    "refresh_parent",
    "submit_reanalysis",
]

log = logging.getLogger(__name__)

#: Kind of the parent row (never dispatched) and of the chunk jobs (run by the workers).
PARENT_KIND = "recordings-reanalyse"
CHUNK_KIND = "recordings-reanalyse-chunk"
#: ``lease_owner`` of a parent row: it is held by its children, not by a process.
PARENT_OWNER = "reanalyse:children"
#: Lease of a parent row: no recovery of expired leases may fail it while its chunks wait.
PARENT_LEASE = dt.timedelta(days=365)
#: Most per-recording errors kept in a result.
MAX_ERRORS = 100
#: Errors of one recording's analysis: recorded in the chunk's result, the chunk goes on.
RECORDING_ERRORS = (DiagnosticsError, ServiceError, ValueError, OSError)


def _selected_recordings(*, session: Session, baseline_id: int, filters: RecordingFilter, sensor: Any,
                         asset: Any) -> list[int]:
    """Ids of the recordings of the baseline's ``sensor`` of ``asset`` that ``filters`` select.

    422 when the filters name another asset or sensor than the baseline's; 404 (code
    ``empty-selection``) when none matches.
    """
    if filters.asset is not None and find_asset(session=session, name=filters.asset).id != asset.id:
        raise InvalidInput(
            f"baseline {baseline_id} is of asset {asset.name!r}, not {filters.asset!r}: "
            "a baseline judges only its own sensor's recordings",
            field="asset",
        )
    if filters.sensor is not None and filters.sensor != sensor.name:
        raise InvalidInput(
            f"baseline {baseline_id} is of sensor {sensor.name!r} of {asset.name!r}, not {filters.sensor!r}: "
            "a baseline judges only its own sensor's recordings",
            field="sensor",
        )
    ids = matching_recording_ids(
        session=session,
        filters=RecordingFilter(asset=asset.name, sensor=sensor.name, since=filters.since, until=filters.until),
        sensor_id=sensor.id,
    )
    if not ids:  # a selection that names no recording (an empty window too): 404
        raise NotFound(
            f"no recording of {asset.name}/{sensor.name} matches"
            + (f" since {filters.since.isoformat()}" if filters.since else "")
            + (f" until {filters.until.isoformat()}" if filters.until else "")
            + ": nothing to re-analyse",
            code="empty-selection",
        )
    return ids


def submit_reanalysis(
    *,
    session: Session,
    baseline_id: int,
    filters: RecordingFilter,
    chunk_size: int,
    bounds: QueueBounds = UNBOUNDED,
) -> tuple[JobRow, list[JobRow]]:
    """Validate a re-analysis request and write its parent and chunk jobs (caller's transaction).

    Parameters
    ----------
    session : Session
        Inside the caller's ``begin()``: the parent and every chunk commit together.
    baseline_id : int
        The baseline to judge against; 404 (field ``baseline_id``) if unknown.
    filters : RecordingFilter
        Asset, sensor, ``since`` (inclusive) and ``until`` (exclusive) on ``recorded_at``.
        An asset or sensor other than the baseline's is refused (422): a baseline's bands
        hold for its own sensor only.
    chunk_size : int
        Recordings per chunk job.
    bounds : QueueBounds, optional
        Refuse (503) when this many jobs (of any kind, or re-analyses) wait already
        (:func:`~service.jobs.runner.admit`); the re-analysis counts as one, now and while
        its chunks wait, so it never takes the whole queue bound.

    Returns
    -------
    (Job, list of Job)
        The parent row and its chunk jobs (flushed, not committed).

    Raises
    ------
    service.errors.InvalidInput
        422: bad filters; :class:`~service.errors.NotFound` (404) when no recording matches
        (code ``empty-selection``; ``since`` not before ``until`` matches none).
    """
    if chunk_size < 1:
        raise ValueError("chunk_size must be at least 1")
    found = baseline_place(session=session, baseline_id=baseline_id)
    if found is None:
        raise NotFound(f"no baseline with id {baseline_id}", field="baseline_id")
    _, sensor, asset = found
    ids = _selected_recordings(session=session, baseline_id=baseline_id, filters=filters, sensor=sensor, asset=asset)
    params = ReanalysisParams(
        baseline_id=baseline_id,
        asset=asset.name,
        sensor=sensor.name,
        since=None if filters.since is None else filters.since.isoformat(),
        until=None if filters.until is None else filters.until.isoformat(),
        recordings=len(ids),
        chunk_size=chunk_size,
    )
    chunks = [ids[i:i + chunk_size] for i in range(0, len(ids), chunk_size)]
    # The queue bounds are checked once, for the whole re-analysis (a refusal rolls all back).
    admit(session=session, kind=CHUNK_KIND, bounds=bounds)
    # Not submitted: the parent is no work for a worker, only the view of its chunks.
    parent = add_held_job(session=session, kind=PARENT_KIND, params=params.model_dump(exclude={"children"}),
                          owner=PARENT_OWNER, lease=PARENT_LEASE)
    children = [
        submit_job(session=session, kind=CHUNK_KIND,
                   params=ReanalysisChunkParams(parent_id=parent.id, baseline_id=baseline_id,
                                                recording_ids=chunk).model_dump())
        for chunk in chunks
    ]
    parent.params = params.model_copy(update={"children": [c.id for c in children]}).model_dump()
    session.flush()
    return parent, children


def aggregate(parent: JobRow, children: list[JobRow], override: dict[int, tuple[str, dict[str, Any] | None]]
              ) -> dict[str, Any]:
    """The parent's status, progress, result and error from its children's rows.

    Parameters
    ----------
    parent : Job
        The parent row (its ``params`` name the children and the recording count).
    children : list of Job
        The chunk rows.
    override : dict
        Child id → (status, result) to use instead of the row's (the chunk committing now).

    Returns
    -------
    dict
        Column values for the parent row: ``progress`` always; ``status``, ``result``,
        ``error`` and ``finished_at`` once every chunk has finished.
    """
    own = job_params(ReanalysisParams, parent.params)
    total = own.recordings
    done_recs = 0
    finished = 0
    failed: list[str] = []
    counts: Counter[str] = Counter()
    verdicts: Counter[str] = Counter()
    errors: list[Any] = []
    for child in children:
        status, result = override.get(child.id, (child.status, child.result))
        if status not in ("succeeded", "failed"):
            continue
        finished += 1
        chunk_recordings = len(job_params(ReanalysisChunkParams, child.params).recording_ids)
        done_recs += chunk_recordings
        if status == "failed":
            failed.append(f"job {child.id}: {child.error or 'failed'}")
            counts["failed_chunk_recordings"] += chunk_recordings
            continue
        r = result or {}
        for key in ("diagnosed", "skipped"):
            counts[key] += int(r.get(key) or 0)
        verdicts.update({k: int(v) for k, v in (r.get("verdicts") or {}).items()})
        errors.extend(r.get("errors") or [])
    values: dict[str, Any] = {"progress": min(1.0, done_recs / total) if total else 1.0}
    if finished < len(children):
        return values
    result = {
        "baseline_id": own.baseline_id,
        "recordings": total,
        "chunks": len(children),
        "diagnosed": counts["diagnosed"],
        "skipped": counts["skipped"],
        "failed": len(errors) + counts["failed_chunk_recordings"],
        "verdicts": dict(sorted(verdicts.items())),
        "errors": errors[:MAX_ERRORS],
    }
    values.update(status="failed" if failed else "succeeded", result=result, finished_at=dt.datetime.now(dt.UTC),
                  progress=1.0, lease_expires_at=None)
    if failed:
        values["error"] = (f"{len(failed)} of {len(children)} chunks failed (the other chunks' "
                           f"diagnoses are stored): " + "; ".join(failed))[:4000]
    return values


def _write_aggregate(session: Session, parent_id: int,
                     override: dict[int, tuple[str, dict[str, Any] | None]]) -> bool:
    """Lock the parent row (if it still runs) and write its aggregate; False if it has finished."""
    parent = lock_running_job(session=session, job_id=parent_id, kind=PARENT_KIND)
    if parent is None:
        return False
    child_ids = job_params(ReanalysisParams, parent.params).children
    children = jobs_by_id(session=session, job_ids=child_ids)
    values = aggregate(parent, children, override)
    update_running_job(session=session, job_id=parent_id, values=values)
    return True


def refresh_parent(*, session: Session, job: JobRow) -> None:
    """Recompute a running parent's aggregate from its children's rows (inside ``begin()``).

    Catches the chunks that ended without writing it: failed by the runner (killed,
    lease lost, service stopped). Does nothing for any other job.
    """
    if job.kind != PARENT_KIND or job.status != "running":
        return
    try:
        _write_aggregate(session, job.id, {})
    except InvalidInput as exc:  # a row whose params are not a re-analysis's: shown as it is stored
        log.warning("re-analysis %s: %s", job.id, exc)


def _analyse(ctx: JobContext, rec: dict[str, Any], spec: analysis.SensorSpec,
             baseline: dict[str, Any]) -> analysis.AnalysisResult:
    path = ctx.store.path_for(rec["sha256"])
    if not path.is_file():
        raise FileNotFoundError(f"the trace of recording {rec['id']} is missing from the store")
    opts = rec["options"]
    return analysis.analyse_trace(
        path, spec=spec, baseline=baseline, filename=opts.get("filename"),
        sample_rate_hz=opts.get("sample_rate_hz"), channel=opts.get("channel"), format=opts.get("format"),
        cycle_reference_s=opts.get("cycle_reference_s"), rules=ctx.settings.rules,
        max_decoded_bytes=ctx.settings.decoded_limit_bytes,
    )


def reanalyse_chunk_job(ctx: JobContext) -> dict[str, Any]:
    """Judge one chunk of recordings against the baseline and store the diagnoses (fenced).

    ``ctx.params``: ``parent_id``, ``baseline_id``, ``recording_ids``. A recording that
    cannot be analysed (trace missing or unreadable) is listed in ``errors`` and the
    chunk goes on; one deleted meanwhile is listed as gone.

    Returns
    -------
    dict
        ``diagnosed``, ``skipped`` (already judged against the baseline), ``verdicts``
        (count by verdict), ``errors`` (``recording_id``, ``error``), ``diagnosis_ids``.
    """
    p = ctx.parsed(ReanalysisChunkParams)
    parent_id, baseline_id = p.parent_id, p.baseline_id
    ids = list(p.recording_ids)
    with ctx.sessions() as session:
        place = baseline_place(session=session, baseline_id=baseline_id)
        if place is None:
            raise InvalidInput(f"baseline {baseline_id} no longer exists", field="baseline_id")
        baseline, sensor, asset = place
        spec, data, sensor_id, asset_id = analysis.sensor_spec(sensor, asset), baseline.data, sensor.id, asset.id
        judged = judged_recordings(session, baseline_id=baseline_id, recording_ids=ids)
        recs = [
            {"id": r.id, "sha256": r.sha256, "recorded_at": r.recorded_at, "options": read_options(r),
             "sensor_id": r.sensor_id}
            for r in recordings_by_id(session=session, recording_ids=ids)
        ]
    errors: list[dict[str, Any]] = []
    found = {r["id"] for r in recs}
    errors.extend({"recording_id": i, "error": "the recording was deleted"} for i in ids if i not in found)
    analysed: list[tuple[dict[str, Any], analysis.AnalysisResult]] = []
    todo = [r for r in recs if r["id"] not in judged]
    for n, rec in enumerate(todo, start=1):
        if rec["sensor_id"] != sensor_id:  # cannot come from submit_reanalysis; refuse, do not judge
            errors.append({"recording_id": rec["id"], "error": "not a recording of the baseline's sensor"})
            continue
        try:
            analysed.append((rec, _analyse(ctx, rec, spec, data)))
        except RECORDING_ERRORS as exc:
            log.warning("re-analysis job %s: recording %s: %s", ctx.job_id, rec["id"], exc)
            errors.append({"recording_id": rec["id"], "error": f"{exc.__class__.__name__}: {exc}"[:500]})
        ctx.progress(n / len(todo))
    for attempt in (1, 2):
        try:
            return _store(ctx, parent_id, baseline_id, asset_id, sensor_id, ids, analysed, errors)
        except IntegrityError:
            # A concurrent re-analysis against the same baseline committed some of these
            # recordings (the unique index refused the duplicate) or one was deleted: check again.
            if attempt == 2:
                raise
            log.info("re-analysis job %s: a concurrent write; storing again", ctx.job_id)
    raise AssertionError("unreachable")  # pragma: no cover


def _store(ctx: JobContext, parent_id: int, baseline_id: int, asset_id: int, sensor_id: int, ids: list[int],
           analysed: list[tuple[dict[str, Any], analysis.AnalysisResult]],
           errors: list[dict[str, Any]]) -> dict[str, Any]:
    """Write the chunk's diagnoses, its result and the parent's aggregate in one fenced commit."""
    now = dt.datetime.now(dt.UTC)
    with ctx.fenced() as session:
        # The parent row first: the diagnoses inserted below reference it (PostgreSQL takes a key-share
        # lock on it per insert), so two chunks that inserted before asking for it would deadlock.
        lock_job(session=session, job_id=parent_id)
        judged = judged_recordings(session, baseline_id=baseline_id, recording_ids=ids)
        alive = existing_recording_ids(session=session, recording_ids=ids)
        rows = []
        gone = []
        for rec, res in analysed:
            if rec["id"] in judged:
                continue
            if rec["id"] not in alive:
                gone.append({"recording_id": rec["id"], "error": "the recording was deleted"})
                continue
            rows.append(diagnosis_values(res, recording_id=rec["id"], asset_id=asset_id, sensor_id=sensor_id,
                                         baseline_id=baseline_id, recorded_at=rec["recorded_at"], created_at=now,
                                         job_id=parent_id))
        diagnosis_ids = add_diagnoses(session, rows)
        result: dict[str, Any] = {
            "baseline_id": baseline_id,
            "diagnosed": len(rows),
            "skipped": len(judged & set(ids)),
            "verdicts": dict(sorted(Counter(r["verdict"] for r in rows).items())),
            "errors": (errors + gone)[:MAX_ERRORS],
            "diagnosis_ids": diagnosis_ids,
        }
        _write_aggregate(session, parent_id, {ctx.job_id: ("succeeded", result)})
        ctx.complete(result)
    return result


# Chunks run after every other kind of job, and one re-analysis's queued chunks count as one request.
register_kind(CHUNK_KIND, reanalyse_chunk_job, KindPolicy(priority=0, parent_key="parent_id"))
