"""Alarms: list by state, acknowledge with a note (writer); webhooks on every event."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.api.deps import ReaderKeyDep, SessionDep, SettingsDep, WriterKeyDep, notifier
from service.api.export import CSV_RESPONSES, CsvFormat, csv_response, wants_csv
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.schemas import AlarmAcknowledge, AlarmList, AlarmPublic, Name
from service.store.alarms import acknowledge_alarm, alarm_history, alarm_public
from service.store.webhooks import record_deliveries

router = APIRouter(prefix="/alarms", tags=["alarms"], responses=problem_responses(400, 401, 403, 422))


#: The columns of the alarm history's CSV (times in UTC).
ALARM_CSV_HEADER = ("id", "asset", "sensor", "fault", "state", "opened_recorded_at [UTC]", "opened_at [UTC]",
                    "opened_recording_id", "last_fault_recording_id", "fault_count", "normal_streak",
                    "acknowledged_at [UTC]", "acknowledged_by", "note", "cleared_recorded_at [UTC]",
                    "cleared_at [UTC]", "cleared_recording_id")


def alarm_csv_row(a: AlarmPublic) -> tuple[object, ...]:
    """One alarm as a row under :data:`ALARM_CSV_HEADER`."""
    return (a.id, a.asset, a.sensor, a.fault, a.state, a.opened_recorded_at, a.opened_at, a.opened_recording_id,
            a.last_fault_recording_id, a.fault_count, a.normal_streak, a.acknowledged_at, a.acknowledged_by,
            a.note, a.cleared_recorded_at, a.cleared_at, a.cleared_recording_id)


@router.get("", operation_id="list_alarms", response_model=AlarmList,
            responses={**CSV_RESPONSES, **problem_responses(404)})
def list_alarms_route(
    request: Request,
    session: SessionDep,
    _key: ReaderKeyDep,
    state: Annotated[Literal["active", "acknowledged", "cleared"] | None, Query()] = None,
    asset: Annotated[Name | None, Query(description="Only this asset's alarms")] = None,
    sensor: Annotated[Name | None, Query(
        description="Only this sensor's (of the asset; without one, every asset's sensor of that name)")] = None,
    fault: Annotated[Literal["misfire", "crack"] | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    format: CsvFormat = None,
) -> AlarmList | Response:
    """Alarms in ``state`` (every state when omitted: the history, cleared ones included), newest first.

    ``asset``, ``sensor`` and ``fault`` narrow them (404 for an unknown asset or a sensor the asset
    does not have; a sensor without an asset means that sensor name on every asset). With ``?format=csv`` (or ``Accept:
    text/csv``) the same alarms as CSV.
    """
    rows = alarm_history(session=session, state=state, asset=asset, sensor=sensor, fault=fault, limit=limit)
    data = [alarm_public(session=session, alarm=a) for a in rows]
    if wants_csv(request, format):
        return csv_response(ALARM_CSV_HEADER, [alarm_csv_row(a) for a in data], filename="alarms.csv")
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
