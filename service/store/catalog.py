"""Recordings as a catalogue: listed (filtered, keyset-paged) and deleted (audited); assets and
baselines deleted with what hangs on them.

The listing filters like the diagnosis history (:mod:`service.store.history`):
asset, sensor, ``since`` (inclusive) and ``until`` (exclusive) on ``recorded_at``,
newest first, a cursor after the last item. Deleting a recording removes its
diagnoses (upload and re-analysis), their trend features, the cleared alarms resting on it
and its row in one transaction with an :class:`~service.store.models.AuditEntry`, then (the
caller, after the commit) its trace file unless another recording (of another sensor) holds
the same bytes; an open alarm resting on it refuses the deletion (409). Deleting an asset
removes all of its data the same way; deleting a baseline removes the re-analysis judgements
made against it and is refused while it is active or judged uploads.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from sqlalchemy import and_, delete, func, or_, select, update
from sqlalchemy.orm import Session

from service.errors import Conflict, InvalidInput, NotFound
from service.schemas import AssetDeleted, BaselineDeleted, RecordingDeleted, RecordingList, RecordingSummary
from service.store.alarms import OPEN_STATES
from service.store.assets import find_asset
from service.store.baselines import get_baseline
from service.store.diagnoses import upload_verdicts
from service.store.history import MAX_LIMIT, count_matching, decode_cursor, encode_cursor
from service.store.keys import Caller
from service.store.models import (
    Alarm,
    Asset,
    AuditEntry,
    Baseline,
    Diagnosis,
    DiagnosisFeature,
    Recording,
    Sensor,
    WebhookDelivery,
)
from service.store.recordings import get_recording

__all__ = [
    "RecordingFilter",
    "delete_asset",
    "delete_baseline",
    "delete_recording",
    "list_recordings",
    "matching_recording_ids",
    "unreferenced_digests",
]


@dataclass(frozen=True)
class RecordingFilter:
    """Filters of the recordings listing; ``since`` inclusive, ``until`` exclusive."""

    asset: str | None = None
    sensor: str | None = None
    since: dt.datetime | None = None
    until: dt.datetime | None = None


def _conditions(session: Session, filters: RecordingFilter) -> list[Any]:
    # since not before until: an empty window that the conditions below match nothing in
    conds: list[Any] = []
    if filters.asset is not None:
        asset = find_asset(session=session, name=filters.asset)
        conds.append(Recording.asset_id == asset.id)
        if filters.sensor is not None:
            sensor_id = session.scalar(
                select(Sensor.id).where(Sensor.asset_id == asset.id, Sensor.name == filters.sensor)
            )
            if sensor_id is None:
                raise NotFound(f"asset {filters.asset!r} has no sensor {filters.sensor!r}", field="sensor")
            conds.append(Recording.sensor_id == sensor_id)
    elif filters.sensor is not None:
        sensor_ids = list(session.scalars(select(Sensor.id).where(Sensor.name == filters.sensor)))
        if not sensor_ids:
            raise NotFound(f"no sensor named {filters.sensor!r}", field="sensor")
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


class _Purged:
    """Counts of what one purge removed, for the audit entry and the answer."""

    def __init__(self) -> None:
        self.diagnoses = 0
        self.reanalysis_diagnoses = 0
        self.features = 0
        self.alarms = 0
        self.deliveries = 0


def _purge_recordings(session: Session, recording_ids: list[int], alarm_ids: list[int]) -> _Purged:
    """Delete ``recording_ids`` and everything that hangs on them, children first.

    The diagnoses of the recordings (the upload's and every re-analysis's), their trend
    features, the alarms ``alarm_ids`` with their webhook deliveries, then the rows; an
    alarm not deleted that was cleared by one of the recordings forgets that recording.
    """
    out = _Purged()
    if not recording_ids:
        return out
    diag_ids = list(session.scalars(select(Diagnosis.id).where(Diagnosis.recording_id.in_(recording_ids))))
    out.diagnoses = len(diag_ids)
    out.reanalysis_diagnoses = int(session.scalar(
        select(func.count(Diagnosis.id)).where(Diagnosis.recording_id.in_(recording_ids), Diagnosis.job_id.is_not(None))
    ) or 0)
    out.features = int(session.scalar(
        select(func.count()).select_from(DiagnosisFeature).where(DiagnosisFeature.recording_id.in_(recording_ids))
    ) or 0)
    session.execute(delete(DiagnosisFeature).where(DiagnosisFeature.recording_id.in_(recording_ids)))
    if diag_ids:  # a feature row names its diagnosis's recording: none of another recording remains
        session.execute(delete(DiagnosisFeature).where(DiagnosisFeature.diagnosis_id.in_(diag_ids)))
    session.execute(delete(Diagnosis).where(Diagnosis.recording_id.in_(recording_ids)))
    if alarm_ids:
        out.deliveries = int(session.scalar(
            select(func.count(WebhookDelivery.id)).where(WebhookDelivery.alarm_id.in_(alarm_ids))
        ) or 0)
        session.execute(delete(WebhookDelivery).where(WebhookDelivery.alarm_id.in_(alarm_ids)))
        session.execute(delete(Alarm).where(Alarm.id.in_(alarm_ids)))
        out.alarms = len(alarm_ids)
    session.execute(
        update(Alarm).where(Alarm.cleared_recording_id.in_(recording_ids)).values(cleared_recording_id=None)
    )
    session.execute(delete(Recording).where(Recording.id.in_(recording_ids)))
    return out


def _evidence_alarms(session: Session, recording_ids: list[int]) -> list[Alarm]:
    """Alarms that opened on, or last saw their fault in, one of ``recording_ids``."""
    return list(session.scalars(select(Alarm).where(or_(
        Alarm.opened_recording_id.in_(recording_ids), Alarm.last_fault_recording_id.in_(recording_ids)
    )).order_by(Alarm.id)))


def unreferenced_digests(*, session: Session, digests: set[str]) -> set[str]:
    """Those of ``digests`` that no recording row refers to any more (their files may go)."""
    if not digests:
        return set()
    used = set(session.scalars(select(Recording.sha256).where(Recording.sha256.in_(sorted(digests))).distinct()))
    return digests - used


def delete_recording(*, session: Session, recording_id: int, key: Caller) -> tuple[RecordingDeleted, bool]:
    """Delete a recording with everything that hangs on it and write the audit entry (one transaction).

    Deleted with it: its diagnoses (the upload's and every re-analysis's), their trend
    features, and the cleared alarms it is the evidence of (opening or last fault
    recording), with their webhook deliveries. Refused with
    :class:`~service.errors.Conflict` (409, ``recording-in-open-alarm``) while an open
    (active or acknowledged) alarm rests on it: deleting the evidence of a fault that is
    still open would hide it.

    ``session`` must be inside ``begin()``; the trace file is the caller's to remove
    after the commit (never before: a rolled-back deletion must keep the bytes), and
    only when the second value is True — no other recording holds these bytes.
    ``trace_deleted`` of the result is False until the caller has removed it.
    404 if the recording is unknown.
    """
    rec = get_recording(session=session, recording_id=recording_id)
    sha = rec.sha256
    alarms = _evidence_alarms(session, [rec.id])
    still_open = [a for a in alarms if a.state in OPEN_STATES]
    if still_open:
        names = ", ".join(f"{a.id} ({a.fault}, {a.state})" for a in still_open)
        raise Conflict(
            f"recording {rec.id} is the evidence of open alarm(s) {names}: it can be deleted once "
            "the alarm is cleared (normal verdicts of the sensor clear it)",
            code="recording-in-open-alarm",
        )
    asset = session.get(Asset, rec.asset_id)
    sensor = session.get(Sensor, rec.sensor_id)
    detail: dict[str, Any] = {
        "recording_id": rec.id,
        "asset": None if asset is None else asset.name,
        "sensor": None if sensor is None else sensor.name,
        "sha256": sha,
        "filename": rec.filename,
        "recorded_at": rec.recorded_at.isoformat(),
    }
    purged = _purge_recordings(session, [rec.id], [a.id for a in alarms])
    shared = bool(session.scalar(select(func.count(Recording.id)).where(Recording.sha256 == sha)))
    detail.update({
        "diagnoses_deleted": purged.diagnoses,
        "reanalysis_diagnoses_deleted": purged.reanalysis_diagnoses,
        "features_deleted": purged.features,
        "alarms_deleted": purged.alarms,
        "webhook_deliveries_deleted": purged.deliveries,
        "trace_shared": shared,
    })
    entry = AuditEntry(action="recording.delete", target=f"recording:{rec.id}", key_id=key.id,
                       key_prefix=key.prefix, detail=detail)
    session.add(entry)
    session.flush()
    result = RecordingDeleted(id=recording_id, sha256=sha, diagnoses_deleted=purged.diagnoses,
                              alarms_deleted=purged.alarms, trace_deleted=False, audit_id=entry.id)
    return result, not shared


def delete_asset(*, session: Session, name: str, key: Caller) -> tuple[AssetDeleted, set[str]]:
    """Delete an asset with all its data and write the audit entry (one transaction).

    Everything of the asset goes: its recordings with their diagnoses, features, alarms
    (whatever their state: the machine they watched is gone) and webhook deliveries, its
    baselines, its sensors and the asset row. ``session`` must be inside ``begin()``; the
    second value is the digests no recording refers to any more, whose trace files the
    caller removes after the commit. 404 for an unknown asset.
    """
    asset = find_asset(session=session, name=name, field=None)
    rec_rows = session.execute(select(Recording.id, Recording.sha256).where(Recording.asset_id == asset.id)).all()
    rec_ids = [r.id for r in rec_rows]
    alarm_ids = list(session.scalars(select(Alarm.id).where(Alarm.asset_id == asset.id)))
    purged = _purge_recordings(session, rec_ids, alarm_ids)
    # a diagnosis of another asset never names this asset's baselines (a baseline judges its own sensor)
    session.execute(update(Sensor).where(Sensor.asset_id == asset.id).values(active_baseline_id=None))
    n_baselines = int(session.scalar(select(func.count(Baseline.id)).where(Baseline.asset_id == asset.id)) or 0)
    session.execute(delete(Baseline).where(Baseline.asset_id == asset.id))
    n_sensors = int(session.scalar(select(func.count(Sensor.id)).where(Sensor.asset_id == asset.id)) or 0)
    session.execute(delete(Sensor).where(Sensor.asset_id == asset.id))
    session.execute(delete(Asset).where(Asset.id == asset.id))
    unused = unreferenced_digests(session=session, digests={r.sha256 for r in rec_rows})
    detail = {
        "asset": name, "recordings_deleted": len(rec_ids), "diagnoses_deleted": purged.diagnoses,
        "features_deleted": purged.features, "alarms_deleted": purged.alarms,
        "webhook_deliveries_deleted": purged.deliveries, "baselines_deleted": n_baselines,
        "sensors_deleted": n_sensors, "traces_unused": len(unused),
    }
    entry = AuditEntry(action="asset.delete", target=f"asset:{name}", key_id=key.id, key_prefix=key.prefix,
                       detail=detail)
    session.add(entry)
    session.flush()
    result = AssetDeleted(name=name, recordings_deleted=len(rec_ids), diagnoses_deleted=purged.diagnoses,
                          alarms_deleted=purged.alarms, baselines_deleted=n_baselines, traces_deleted=0,
                          audit_id=entry.id)
    return result, unused


def delete_baseline(*, session: Session, baseline_id: int, key: Caller) -> BaselineDeleted:
    """Delete a baseline and the re-analysis judgements made against it, audited (one transaction).

    Refused with :class:`~service.errors.Conflict` (409) when a sensor is judged against
    it (``baseline-active``: activate another one first) or when upload verdicts rest on it
    (``baseline-in-use``: those verdicts are the recordings' own, and the baseline is their
    evidence; delete the recordings first). 404 for an unknown baseline.
    """
    row = get_baseline(session=session, baseline_id=baseline_id)
    active = list(session.scalars(select(Sensor.name).where(Sensor.active_baseline_id == row.id)))
    if active:
        raise Conflict(
            f"baseline {row.id} is the active baseline of sensor {active[0]!r}: activate another one first",
            code="baseline-active",
        )
    n_upload = int(session.scalar(
        select(func.count(Diagnosis.id)).where(Diagnosis.baseline_id == row.id, Diagnosis.job_id.is_(None))
    ) or 0)
    if n_upload:
        raise Conflict(
            f"baseline {row.id} judged {n_upload} upload(s): their verdicts rest on it; delete those "
            "recordings first (re-analysis judgements alone would be deleted with it)",
            code="baseline-in-use",
        )
    diag_ids = list(session.scalars(select(Diagnosis.id).where(Diagnosis.baseline_id == row.id)))
    if diag_ids:
        session.execute(delete(DiagnosisFeature).where(DiagnosisFeature.diagnosis_id.in_(diag_ids)))
        session.execute(delete(Diagnosis).where(Diagnosis.id.in_(diag_ids)))
    sensor = session.get(Sensor, row.sensor_id)
    asset = session.get(Asset, row.asset_id)
    detail = {
        "baseline_id": row.id, "asset": None if asset is None else asset.name,
        "sensor": None if sensor is None else sensor.name, "source": row.source,
        "reanalysis_diagnoses_deleted": len(diag_ids),
    }
    session.delete(row)
    entry = AuditEntry(action="baseline.delete", target=f"baseline:{baseline_id}", key_id=key.id,
                       key_prefix=key.prefix, detail=detail)
    session.add(entry)
    session.flush()
    return BaselineDeleted(id=baseline_id, reanalysis_diagnoses_deleted=len(diag_ids), audit_id=entry.id)
