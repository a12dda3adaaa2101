"""Webhook delivery rows: recorded with the event that caused them, read and updated by the sender.

:func:`record_deliveries` adds one ``pending`` row per alarm event and URL inside
the transaction that caused the event; :class:`service.jobs.webhooks.Notifier`
sends them and records each attempt (:func:`record_attempt`).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from service.schemas import WebhookDeliveryList, WebhookDeliveryPublic
from service.store.alarms import AlarmEvent, alarm_public
from service.store.models import Alarm, WebhookDelivery, utcnow

__all__ = [
    "RESEND_AFTER_S",
    "delivery_urls",
    "list_deliveries",
    "pending_delivery",
    "record_attempt",
    "record_deliveries",
    "stale_deliveries",
]

#: A delivery still ``pending`` this long after it was recorded, s, was left by a process that
#: died before sending it (a live one ends its attempts within ~35 s): the job workers' sweep
#: sends it (at least once: receivers drop duplicates by ``X-Iasmon-Delivery``).
RESEND_AFTER_S = 120.0


def record_deliveries(*, session: Session, events: Sequence[AlarmEvent], urls: Sequence[str]) -> list[int]:
    """Add a pending delivery per event and URL (inside the caller's transaction); their ids."""
    ids: list[int] = []
    if not urls:
        return ids
    for ev in events:
        alarm = session.get(Alarm, ev.alarm_id)
        assert alarm is not None
        session.flush()
        payload = {"event": ev.event, "alarm": alarm_public(session=session, alarm=alarm).model_dump(mode="json")}
        for url in urls:
            row = WebhookDelivery(alarm_id=alarm.id, event=ev.event, url=url, payload=payload, status="pending",
                                  attempts=0, created_at=utcnow())
            session.add(row)
            session.flush()
            ids.append(row.id)
    return ids


def stale_deliveries(*, session: Session, older_than_s: float = RESEND_AFTER_S, limit: int = 500) -> list[int]:
    """Ids of the deliveries still ``pending`` ``older_than_s`` after they were recorded (oldest first)."""
    cutoff = utcnow() - dt.timedelta(seconds=older_than_s)
    return list(session.scalars(
        select(WebhookDelivery.id)
        .where(WebhookDelivery.status == "pending", WebhookDelivery.created_at < cutoff)
        .order_by(WebhookDelivery.id)
        .limit(limit)
    ))


def delivery_urls(*, session: Session, delivery_ids: list[int]) -> dict[int, str]:
    """The URL of each delivery (by id); unknown ids are left out."""
    if not delivery_ids:
        return {}
    rows = session.execute(select(WebhookDelivery.id, WebhookDelivery.url).where(WebhookDelivery.id.in_(delivery_ids)))
    return {int(r.id): str(r.url) for r in rows}


def list_deliveries(
    *, session: Session, status: str | None = None, alarm_id: int | None = None, limit: int = 100,
    before_id: int | None = None,
) -> WebhookDeliveryList:
    """The delivery log, newest first: ``limit`` rows with an id below ``before_id`` (the next page)."""
    conds: list[Any] = []
    if status is not None:
        conds.append(WebhookDelivery.status == status)
    if alarm_id is not None:
        conds.append(WebhookDelivery.alarm_id == alarm_id)
    count = int(session.scalar(select(func.count()).select_from(WebhookDelivery).where(*conds)) or 0)
    if before_id is not None:
        conds.append(WebhookDelivery.id < before_id)
    rows = list(session.scalars(select(WebhookDelivery).where(*conds).order_by(WebhookDelivery.id.desc())
                                .limit(limit + 1)))
    page = rows[:limit]
    data = [WebhookDeliveryPublic(
        id=r.id, alarm_id=r.alarm_id, event=r.event, url=r.url, status=r.status,  # type: ignore[arg-type]
        attempts=r.attempts, last_status_code=r.last_status_code, last_error=r.last_error,
        created_at=r.created_at, delivered_at=r.delivered_at,
    ) for r in page]
    next_before = page[-1].id if len(rows) > limit and page else None
    return WebhookDeliveryList(data=data, count=count, next_before_id=next_before)


def pending_delivery(*, session: Session, delivery_id: int) -> tuple[str, dict[str, Any], str] | None:
    """(url, payload, event) of a delivery still ``pending``; None if it is gone or done."""
    row = session.get(WebhookDelivery, delivery_id)
    if row is None or row.status != "pending":
        return None
    return row.url, row.payload, row.event


def record_attempt(*, session: Session, delivery_id: int, attempt: int, code: int | None, error: str | None,
                   ok: bool, final: bool) -> None:
    """Record one attempt of a delivery: ``delivered`` on success, ``failed`` after the last one."""
    values: dict[str, Any] = {"attempts": attempt, "last_status_code": code, "last_error": error}
    if ok:
        values.update(status="delivered", delivered_at=utcnow())
    elif final:
        values["status"] = "failed"
    row = session.get(WebhookDelivery, delivery_id)
    if row is not None:
        for k, v in values.items():
            setattr(row, k, v)
