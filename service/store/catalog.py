"""Recordings as a catalogue: listed (filtered, keyset-paged) and deleted (audited).

The listing filters like the diagnosis history (:mod:`service.store.history`):
asset, sensor, ``since`` (inclusive) and ``until`` (exclusive) on ``recorded_at``,
newest first, a cursor after the last item. Deleting a recording removes its
diagnoses and its row in one transaction with an :class:`~service.store.models.AuditEntry`,
then (the caller, after the commit) its trace file unless another recording (of another
sensor) holds the same bytes.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from sqlalchemy import and_, delete, func, or_, select
from sqlalchemy.orm import Session

from service.errors import InvalidInput
from service.schemas import RecordingDeleted, RecordingList, RecordingSummary
from service.store.assets import find_asset
from service.store.diagnoses import upload_verdicts
from service.store.history import MAX_LIMIT, count_matching, decode_cursor, encode_cursor
from service.store.keys import Caller
from service.store.models import Asset, AuditEntry, Diagnosis, Recording, Sensor
from service.store.recordings import get_recording

__all__ = ["RecordingFilter", "delete_recording", "list_recordings", "matching_recording_ids"]


@dataclass(frozen=True)
class RecordingFilter:
    """Filters of the recordings listing; ``since`` inclusive, ``until`` exclusive."""

    asset: str | None = None
    sensor: str | None = None
    since: dt.datetime | None = None
    until: dt.datetime | None = None


def _conditions(session: Session, filters: RecordingFilter) -> list[Any]:
    if filters.since and filters.until and filters.since >= filters.until:
        raise InvalidInput("since must be earlier than until", field="since")
    conds: list[Any] = []
    if filters.asset is not None:
        asset = find_asset(session=session, name=filters.asset)
        conds.append(Recording.asset_id == asset.id)
        if filters.sensor is not None:
            sensor_id = session.scalar(
                select(Sensor.id).where(Sensor.asset_id == asset.id, Sensor.name == filters.sensor)
            )
            if sensor_id is None:
                raise InvalidInput(f"asset {filters.asset!r} has no sensor {filters.sensor!r}", field="sensor")
            conds.append(Recording.sensor_id == sensor_id)
    elif filters.sensor is not None:
        sensor_ids = list(session.scalars(select(Sensor.id).where(Sensor.name == filters.sensor)))
        if not sensor_ids:
            raise InvalidInput(f"no sensor named {filters.sensor!r}", field="sensor")
        conds.append(Recording.sensor_id.in_(sensor_ids))
    if filters.since is not None:
        conds.append(Recording.recorded_at >= filters.since)
    if filters.until is not None:
        conds.append(Recording.recorded_at < filters.until)
    return conds


def matching_recording_ids(*, session: Session, filters: RecordingFilter, sensor_id: int) -> list[int]:
    """Ids of ``sensor_id``'s recordings matching ``filters``, oldest ``recorded_at`` first.

    Validated like the listing: 404 for an unknown asset, 422 for an unknown sensor or
    ``since`` not before ``until``.
    """
    conds = _conditions(session, filters)
    return list(session.scalars(
        select(Recording.id).where(Recording.sensor_id == sensor_id, *conds)
        .order_by(Recording.recorded_at, Recording.id)
    ))


def list_recordings(
    *, session: Session, filters: RecordingFilter, limit: int = 50, cursor: str | None = None
) -> RecordingList:
    """A page of recordings, newest ``recorded_at`` first (ties: highest id first).

    ``count`` is the number of recordings matching the filters over all pages, as
    counted for the first page (carried in the cursor).
    """
    if not 1 <= limit <= MAX_LIMIT:
        raise InvalidInput(f"limit must be between 1 and {MAX_LIMIT}", field="limit")
    conds = _conditions(session, filters)
    stmt = (
        select(Recording, Asset.name.label("asset"), Sensor.name.label("sensor"))
        .join(Asset, Asset.id == Recording.asset_id)
        .join(Sensor, Sensor.id == Recording.sensor_id)
        .where(*conds)
    )
    if cursor is not None:
        t, i = decode_cursor(cursor)
        stmt = stmt.where(or_(Recording.recorded_at < t, and_(Recording.recorded_at == t, Recording.id < i)))
    rows = session.execute(stmt.order_by(Recording.recorded_at.desc(), Recording.id.desc()).limit(limit + 1)).all()
    page_rows = rows[:limit]
    latest = upload_verdicts(session, recording_ids=[r.Recording.id for r in page_rows]) if page_rows else {}
    page = []
    for r in page_rows:
        rec: Recording = r.Recording
        diag = latest.get(rec.id)
        page.append(RecordingSummary(
            id=rec.id, asset=r.asset, sensor=r.sensor, sha256=rec.sha256, size_bytes=rec.size_bytes,
            filename=rec.filename, format=rec.format, sample_rate_hz=rec.sample_rate_hz, channel=rec.channel,
            recorded_at=rec.recorded_at, uploaded_at=rec.uploaded_at, note=rec.note,
            crank_hz=rec.extraction.get("crank_hz"),
            verdict=None if diag is None else diag[1],  # type: ignore[arg-type]
            diagnosis_id=None if diag is None else diag[0],
        ))
    total = count_matching(session, Recording.id, conds, cursor)
    next_cursor = encode_cursor(page[-1].recorded_at, page[-1].id, total) if len(rows) > limit and page else None
    return RecordingList(data=page, count=total, next_cursor=next_cursor)


def delete_recording(*, session: Session, recording_id: int, key: Caller) -> tuple[RecordingDeleted, bool]:
    """Delete a recording and its diagnoses and write the audit entry (one transaction).

    ``session`` must be inside ``begin()``; the trace file is the caller's to remove
    after the commit (never before: a rolled-back deletion must keep the bytes), and
    only when the second value is True — no other recording holds these bytes.
    ``trace_deleted`` of the result is False until the caller has removed it.
    404 if the recording is unknown.
    """
    rec = get_recording(session=session, recording_id=recording_id)
    sha = rec.sha256
    n_diag = int(session.scalar(select(func.count(Diagnosis.id)).where(Diagnosis.recording_id == rec.id)) or 0)
    session.execute(delete(Diagnosis).where(Diagnosis.recording_id == rec.id))
    shared = bool(session.scalar(
        select(func.count(Recording.id)).where(Recording.sha256 == sha, Recording.id != rec.id)
    ))
    asset = session.get(Asset, rec.asset_id)
    sensor = session.get(Sensor, rec.sensor_id)
    detail = {
        "recording_id": rec.id,
        "asset": None if asset is None else asset.name,
        "sensor": None if sensor is None else sensor.name,
        "sha256": sha,
        "filename": rec.filename,
        "recorded_at": rec.recorded_at.isoformat(),
        "diagnoses_deleted": n_diag,
        "trace_shared": shared,
    }
    session.delete(rec)
    entry = AuditEntry(action="recording.delete", target=f"recording:{rec.id}", key_id=key.id,
                       key_prefix=key.prefix, detail=detail)
    session.add(entry)
    session.flush()
    result = RecordingDeleted(id=recording_id, sha256=sha, diagnoses_deleted=n_diag, trace_deleted=False,
                              audit_id=entry.id)
    return result, not shared
