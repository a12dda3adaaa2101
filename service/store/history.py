"""Diagnosis history: filtered, keyset-paged listing (newest first) and detail."""

from __future__ import annotations

import base64
import binascii
import datetime as dt
import json
from dataclasses import dataclass
from typing import Any

from sqlalchemy import and_, func, or_, select
from sqlalchemy.orm import Session

from diagnostics import explain_plain
from service.errors import InvalidInput, NotFound
from service.schemas import DiagnosisList, DiagnosisPublic, DiagnosisSummary
from service.store.assets import find_asset
from service.store.diagnoses import made_at_upload
from service.store.models import Asset, Diagnosis, Sensor

__all__ = [
    "MAX_LIMIT",
    "DiagnosisFilter",
    "count_matching",
    "cursor_total",
    "decode_cursor",
    "diagnosis_public",
    "encode_cursor",
    "get_diagnosis",
    "list_diagnoses",
]

MAX_LIMIT = 500
#: Largest row id: the id columns are 32-bit integers on PostgreSQL.
MAX_ROW_ID = 2**31 - 1


@dataclass(frozen=True)
class DiagnosisFilter:
    """Filters of the history listing; ``since`` inclusive, ``until`` exclusive.

    ``origin`` ``upload`` keeps the judgements made at upload, ``reanalysis`` those of
    re-analysis jobs (``job_id``: of one job); ``baseline_id`` those against one baseline.
    """

    asset: str | None = None
    sensor: str | None = None
    verdict: str | None = None
    since: dt.datetime | None = None
    until: dt.datetime | None = None
    baseline_id: int | None = None
    origin: str | None = None
    job_id: int | None = None


def encode_cursor(recorded_at: dt.datetime, diagnosis_id: int, total: int | None = None) -> str:
    """Opaque cursor after the item (``recorded_at``, ``diagnosis_id``), carrying the listing's total."""
    obj: dict[str, Any] = {"t": recorded_at.astimezone(dt.UTC).isoformat(), "id": diagnosis_id}
    if total is not None:
        obj["n"] = total
    return base64.urlsafe_b64encode(json.dumps(obj).encode()).decode().rstrip("=")


def cursor_total(cursor: str | None) -> int | None:
    """The total a cursor carries (counted on the first page), or None (count again).

    Call after :func:`decode_cursor` accepted the cursor.
    """
    if cursor is None:
        return None
    try:
        n = json.loads(base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))).get("n")
    except (ValueError, TypeError, AttributeError):
        return None
    return n if isinstance(n, int) and not isinstance(n, bool) and 0 <= n < 2**63 else None


def count_matching(session: Session, column: Any, conds: list[Any], cursor: str | None) -> int:
    """How many rows match ``conds``: counted on the first page, then carried in the cursor.

    Counting every page would cost a scan of all matching index entries per page; the
    total of a paged listing is the one seen when its first page was read.
    """
    carried = cursor_total(cursor)
    if carried is not None:
        return carried
    return int(session.scalar(select(func.count(column)).where(*conds)) or 0)


def decode_cursor(cursor: str) -> tuple[dt.datetime, int]:
    """Inverse of :func:`encode_cursor`; 422 naming ``cursor`` if it is not one."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        obj = json.loads(raw)
        t = dt.datetime.fromisoformat(obj["t"])
        if t.tzinfo is not None:
            t = t.astimezone(dt.UTC)
        i = int(obj["id"])
        if t.tzinfo is None or isinstance(obj["id"], bool) or not 0 <= i <= MAX_ROW_ID:
            raise ValueError  # an id no row can have would overflow the column's integer
        return t, i
    except (
        binascii.Error,
        ValueError,
        KeyError,
        TypeError,
        UnicodeDecodeError,
        json.JSONDecodeError,
        OverflowError,
    ) as exc:
        # a cursor this service did not hand out names no page
        raise NotFound("not a valid cursor (pass back next_cursor)", field="cursor", code="invalid-cursor") from exc


def _summary_columns() -> Any:
    return (
        select(
            Diagnosis.id,
            Diagnosis.recording_id,
            Diagnosis.baseline_id,
            Diagnosis.verdict,
            Diagnosis.crank_hz,
            Diagnosis.recorded_at,
            Diagnosis.created_at,
            Diagnosis.job_id,
            Asset.name.label("asset"),
            Sensor.name.label("sensor"),
        )
        .join(Asset, Asset.id == Diagnosis.asset_id)
        .join(Sensor, Sensor.id == Diagnosis.sensor_id)
    )


def _summary(row: Any, asset: str, sensor: str) -> DiagnosisSummary:
    """Summary from a Diagnosis row or a selected row with the same attribute names."""
    return DiagnosisSummary(
        id=row.id,
        recording_id=row.recording_id,
        asset=asset,
        sensor=sensor,
        baseline_id=row.baseline_id,
        verdict=row.verdict,
        crank_hz=row.crank_hz,
        recorded_at=row.recorded_at,
        created_at=row.created_at,
        origin="upload" if row.job_id is None else "reanalysis",
        job_id=row.job_id,
    )


def list_diagnoses(
    *, session: Session, filters: DiagnosisFilter, limit: int = 50, cursor: str | None = None
) -> DiagnosisList:
    """A page of diagnoses, newest ``recorded_at`` first (ties: highest id first).

    ``count`` is the number of diagnoses matching the filters (all pages) when the
    first page was read (later pages carry it in their cursor); the page holds
    ``len(data)`` of them.
    """
    if not 1 <= limit <= MAX_LIMIT:
        raise InvalidInput(f"limit must be between 1 and {MAX_LIMIT}", field="limit")
    # since not before until: an empty window, an empty page (the conditions below match nothing)
    conds: list[Any] = []
    if filters.asset is not None:
        asset = find_asset(session=session, name=filters.asset)
        conds.append(Diagnosis.asset_id == asset.id)
        if filters.sensor is not None:
            sensor_ids = list(
                session.scalars(
                    select(Sensor.id).where(
                        Sensor.asset_id == asset.id, Sensor.name == filters.sensor
                    )
                )
            )
            if not sensor_ids:
                raise NotFound(
                    f"asset {filters.asset!r} has no sensor {filters.sensor!r}", field="sensor"
                )
            conds.append(Diagnosis.sensor_id == sensor_ids[0])
    elif filters.sensor is not None:
        sensor_ids = list(session.scalars(select(Sensor.id).where(Sensor.name == filters.sensor)))
        if not sensor_ids:
            raise NotFound(f"no sensor named {filters.sensor!r}", field="sensor")
        conds.append(Diagnosis.sensor_id.in_(sensor_ids))
    if filters.verdict is not None:
        conds.append(Diagnosis.verdict == filters.verdict)
    if filters.baseline_id is not None:
        conds.append(Diagnosis.baseline_id == filters.baseline_id)
    if filters.origin == "upload":
        conds.append(made_at_upload())
    elif filters.origin == "reanalysis":
        conds.append(Diagnosis.job_id.is_not(None))
    elif filters.origin is not None:
        raise InvalidInput("origin must be upload or reanalysis", field="origin")
    if filters.job_id is not None:
        conds.append(Diagnosis.job_id == filters.job_id)
    if filters.since is not None:
        conds.append(Diagnosis.recorded_at >= filters.since)
    if filters.until is not None:
        conds.append(Diagnosis.recorded_at < filters.until)
    stmt = _summary_columns().where(*conds)
    if cursor is not None:
        t, i = decode_cursor(cursor)
        stmt = stmt.where(
            or_(Diagnosis.recorded_at < t, and_(Diagnosis.recorded_at == t, Diagnosis.id < i))
        )
    stmt = stmt.order_by(Diagnosis.recorded_at.desc(), Diagnosis.id.desc()).limit(limit + 1)
    rows = session.execute(stmt).all()
    page = [_summary(r, r.asset, r.sensor) for r in rows[:limit]]
    total = count_matching(session, Diagnosis.id, conds, cursor)
    next_cursor = (
        encode_cursor(page[-1].recorded_at, page[-1].id, total) if len(rows) > limit and page else None
    )
    return DiagnosisList(data=page, count=total, next_cursor=next_cursor)


def diagnosis_public(*, session: Session, diagnosis: Diagnosis) -> DiagnosisPublic:
    """The full view of a diagnosis row."""
    asset = session.get(Asset, diagnosis.asset_id)
    sensor = session.get(Sensor, diagnosis.sensor_id)
    assert asset is not None and sensor is not None
    s = _summary(diagnosis, asset.name, sensor.name)
    detail = dict(diagnosis.detail or {})
    explanation = explain_plain({**detail, "verdict": diagnosis.verdict, "crank_hz": diagnosis.crank_hz},
                                diagnosis.findings)
    return DiagnosisPublic(**s.model_dump(), findings=diagnosis.findings, detail=diagnosis.detail,
                           caveats=[str(c) for c in detail.get("caveats") or []], explanation=list(explanation))


def get_diagnosis(*, session: Session, diagnosis_id: int) -> DiagnosisPublic:
    """One diagnosis with every finding; 404 if unknown."""
    row = session.get(Diagnosis, diagnosis_id)
    if row is None:
        raise NotFound(f"no diagnosis with id {diagnosis_id}")
    return diagnosis_public(session=session, diagnosis=row)
