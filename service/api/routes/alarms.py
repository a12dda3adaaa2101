"""Alarms: list by state, acknowledge with a note (writer); webhooks on every event."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request

from service.api.deps import ReaderKeyDep, SessionDep, SettingsDep, WriterKeyDep, notifier
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.schemas import AlarmAcknowledge, AlarmList, AlarmPublic
from service.store.alarms import acknowledge_alarm, alarm_public, list_alarms
from service.store.webhooks import record_deliveries

router = APIRouter(prefix="/alarms", tags=["alarms"], responses=problem_responses(400, 401, 403, 422))


@router.get("", operation_id="list_alarms")
def list_alarms_route(
    session: SessionDep,
    _key: ReaderKeyDep,
    state: Annotated[Literal["active", "acknowledged", "cleared"] | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> AlarmList:
    """Alarms in ``state`` (every state when omitted), newest first."""
    rows = list_alarms(session=session, state=state, limit=limit)
    data = [alarm_public(session=session, alarm=a) for a in rows]
    return AlarmList(data=data, count=len(data))


@router.post(
    "/{alarm_id}/acknowledge", operation_id="acknowledge_alarm", responses=problem_responses(404, 409)
)
def acknowledge_alarm_route(
    alarm_id: RowId,
    body: AlarmAcknowledge,
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    key: WriterKeyDep,
) -> AlarmPublic:
    """Acknowledge an active alarm with a note; it stays open until normal verdicts clear it."""
    with session.begin():
        alarm, event = acknowledge_alarm(session=session, alarm_id=alarm_id, key_id=key.id, note=body.note)
        deliveries = record_deliveries(session=session, events=[event], urls=settings.webhook_url_list)
        out = alarm_public(session=session, alarm=alarm)
    notifier(request).dispatch(deliveries)
    return out
