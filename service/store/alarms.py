"""Alarms: opened by a fault verdict, acknowledged by a person, cleared by normal verdicts.

One alarm per asset, sensor and fault (``misfire``, ``crack``) while the fault
persists: further fault verdicts of the same sensor update the open alarm
(``fault_count``, ``last_fault_recording_id``) instead of opening another. A
``normal`` verdict adds one to the ``normal_streak`` of every open alarm of the
sensor, a fault verdict sets it back to 0 (the run of normal verdicts is broken);
``no-baseline`` and ``baseline-mismatch`` change nothing (no judgement was made: the
baseline does not cover the speed or does not describe the machine). An alarm whose streak
reaches ``clear_after`` (setting ``IASMON_ALARM_CLEAR_AFTER``) is cleared.
A caveated verdict (a run-up, run-down or unsteady record: an order-domain verdict, the
diagnosis' ``caveats``) changes nothing either unless ``IASMON_ALARM_ON_CAVEATED`` is set: its
amplitudes are averages over a speed range, judged against the bands of the mean speed, which is
not the steady-state evidence an alarm should stand on.
Verdicts are taken in the order they are stored (upload order); the judgements of a
re-analysis (:mod:`service.jobs.reanalyse`) are not applied.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from diagnostics import UNJUDGED_VERDICTS
from diagnostics import faults_of as verdict_faults
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas import AlarmPublic
from service.store.assets import find_asset, find_sensor
from service.store.models import ALARM_FAULTS, ALARM_STATES, Alarm, ApiKey, Asset, Recording, Sensor, utcnow

__all__ = ["ALARM_FAULTS", "ALARM_STATES", "OPEN_STATES", "AlarmEvent", "acknowledge_alarm", "alarm_history",
           "alarm_public", "caveat_alarm_sentence", "faults_of", "list_alarms", "open_alarms", "update_alarms"]

OPEN_STATES = ("active", "acknowledged")


@dataclass(frozen=True)
class AlarmEvent:
    """Something that happened to an alarm: ``opened``, ``acknowledged`` or ``cleared``."""

    event: str
    alarm_id: int


def faults_of(verdict: str) -> set[str]:
    """The faults a verdict reports (``misfire+crack`` reports both; a non-fault verdict none).

    Examples
    --------
    >>> sorted(faults_of("misfire+crack")), faults_of("normal"), faults_of("baseline-mismatch")
    (['crack', 'misfire'], set(), set())
    """
    return set(verdict_faults(verdict))


def caveat_alarm_sentence(alarm_on_caveated: bool) -> str:
    """What a caveated verdict does to the alarms under the setting, as the pages say it.

    >>> caveat_alarm_sentence(False)[:38]
    'A caveated verdict opens no alarm and '
    """
    if alarm_on_caveated:
        return ("Alarms open and clear on caveated verdicts as on any other here (IASMON_ALARM_ON_CAVEATED is "
                "true).")
    return ("A caveated verdict opens no alarm and clears none (IASMON_ALARM_ON_CAVEATED is false): judge the "
            "machine on a steady record.")


def update_alarms(
    *, session: Session, asset_id: int, sensor_id: int, recording_id: int, verdict: str, clear_after: int,
    caveated: bool = False, alarm_on_caveated: bool = False,
) -> list[AlarmEvent]:
    """Apply one new verdict of a sensor to its alarms (inside the caller's transaction).

    Parameters
    ----------
    session : Session
        Session of the transaction storing the verdict.
    asset_id, sensor_id : int
        Owner of the verdict.
    recording_id : int
        Recording the verdict is about.
    verdict : str
        The diagnosis verdict.
    clear_after : int
        Consecutive normal verdicts that clear an open alarm.
    caveated : bool
        The diagnosis carries caveats (an order-domain verdict on an unsteady record).
    alarm_on_caveated : bool
        Apply a caveated verdict as any other (``IASMON_ALARM_ON_CAVEATED``); by default it
        changes nothing.

    Returns
    -------
    list of AlarmEvent
        The alarms opened and cleared by this verdict.
    """
    if verdict in UNJUDGED_VERDICTS or (caveated and not alarm_on_caveated):
        return []
    faults = faults_of(verdict)
    now = utcnow()
    events: list[AlarmEvent] = []
    open_rows = list(session.scalars(
        select(Alarm).where(Alarm.sensor_id == sensor_id, Alarm.state.in_(OPEN_STATES)).with_for_update()
    ))
    by_fault = {a.fault: a for a in open_rows}
    for alarm in open_rows:
        if faults:
            alarm.normal_streak = 0
        else:
            alarm.normal_streak += 1
            if alarm.normal_streak >= clear_after:
                alarm.state = "cleared"
                alarm.cleared_at = now
                alarm.cleared_recording_id = recording_id
                events.append(AlarmEvent("cleared", alarm.id))
    for fault in sorted(faults):
        existing = by_fault.get(fault)
        if existing is not None:
            existing.fault_count += 1
            existing.last_fault_recording_id = recording_id
            continue
        alarm = Alarm(asset_id=asset_id, sensor_id=sensor_id, fault=fault, state="active", opened_at=now,
                      opened_recording_id=recording_id, last_fault_recording_id=recording_id, fault_count=1,
                      normal_streak=0, note="")
        session.add(alarm)
        session.flush()
        events.append(AlarmEvent("opened", alarm.id))
    return events


def alarm_public(*, session: Session, alarm: Alarm) -> AlarmPublic:
    """The public view of an alarm."""
    asset = session.get(Asset, alarm.asset_id)
    sensor = session.get(Sensor, alarm.sensor_id)
    assert asset is not None and sensor is not None  # foreign keys
    return AlarmPublic(
        id=alarm.id, asset=asset.name, sensor=sensor.name, fault=alarm.fault,  # type: ignore[arg-type]
        state=alarm.state,  # type: ignore[arg-type]
        opened_at=alarm.opened_at, opened_recorded_at=_recorded_at(session, alarm.opened_recording_id),
        opened_recording_id=alarm.opened_recording_id,
        last_fault_recording_id=alarm.last_fault_recording_id, fault_count=alarm.fault_count,
        normal_streak=alarm.normal_streak, acknowledged_at=alarm.acknowledged_at,
        acknowledged_by=_key_name(session, alarm.acknowledged_by), note=alarm.note,
        cleared_at=alarm.cleared_at, cleared_recorded_at=_recorded_at(session, alarm.cleared_recording_id),
        cleared_recording_id=alarm.cleared_recording_id,
    )


def _recorded_at(session: Session, recording_id: int | None) -> dt.datetime | None:
    """When a recording was recorded (None if there is none)."""
    if recording_id is None:
        return None
    rec = session.get(Recording, recording_id)
    return None if rec is None else rec.recorded_at


def _key_name(session: Session, key_id: int | None) -> str | None:
    """How an API key is shown: its name, or ``key N`` for a key created without one."""
    if key_id is None:
        return None
    key = session.get(ApiKey, key_id)
    return None if key is None else (key.name or f"key {key.id}")


def list_alarms(
    *, session: Session, state: str | None = None, asset_id: int | None = None, fault: str | None = None,
    sensor_id: int | None = None, sensor_name: str | None = None, limit: int = 200
) -> list[Alarm]:
    """Alarms in ``state`` (all states if None) of one asset, sensor (by id, or by name on every asset)
    and fault if given, newest first, at most ``limit``."""
    if state is not None and state not in ALARM_STATES:
        raise InvalidInput(f"state must be one of {', '.join(ALARM_STATES)}", field="state")
    if fault is not None and fault not in ALARM_FAULTS:
        raise InvalidInput(f"fault must be one of {', '.join(ALARM_FAULTS)}", field="fault")
    stmt = select(Alarm)
    if state is not None:
        stmt = stmt.where(Alarm.state == state)
    if asset_id is not None:
        stmt = stmt.where(Alarm.asset_id == asset_id)
    if sensor_id is not None:
        stmt = stmt.where(Alarm.sensor_id == sensor_id)
    if sensor_name is not None:
        stmt = stmt.where(Alarm.sensor_id.in_(select(Sensor.id).where(Sensor.name == sensor_name)))
    if fault is not None:
        stmt = stmt.where(Alarm.fault == fault)
    return list(session.scalars(stmt.order_by(Alarm.opened_at.desc(), Alarm.id.desc()).limit(limit)))


def alarm_history(
    *, session: Session, state: str | None = None, asset: str | None = None, sensor: str | None = None,
    fault: str | None = None, limit: int = 200
) -> list[Alarm]:
    """:func:`list_alarms` by names: 404 for an unknown asset or an unknown sensor of it; a sensor
    without an asset filters the sensors of that name on every asset."""
    asset_id = sensor_id = None
    if asset is not None:
        a = find_asset(session=session, name=asset, field=None)
        asset_id = a.id
        if sensor is not None:
            sensor_id = find_sensor(session=session, asset=a, name=sensor).id
    by_name = sensor if asset is None else None
    return list_alarms(session=session, state=state, asset_id=asset_id, sensor_id=sensor_id, sensor_name=by_name,
                       fault=fault, limit=limit)


def open_alarms(*, session: Session, asset_id: int | None = None) -> list[Alarm]:
    """Active and acknowledged alarms, newest first."""
    stmt = select(Alarm).where(Alarm.state.in_(OPEN_STATES))
    if asset_id is not None:
        stmt = stmt.where(Alarm.asset_id == asset_id)
    return list(session.scalars(stmt.order_by(Alarm.opened_at.desc(), Alarm.id.desc())))


def acknowledge_alarm(*, session: Session, alarm_id: int, key_id: int, note: str) -> tuple[Alarm, AlarmEvent]:
    """Acknowledge an active alarm with a note; 404 if unknown, 409 unless it is active."""
    alarm = session.get(Alarm, alarm_id, with_for_update=True)
    if alarm is None:
        raise NotFound(f"no alarm with id {alarm_id}")
    if alarm.state != "active":
        raise Conflict(f"alarm {alarm_id} is {alarm.state}; only an active alarm can be acknowledged")
    alarm.state = "acknowledged"
    alarm.acknowledged_at = utcnow()
    alarm.acknowledged_by = key_id
    alarm.note = note
    return alarm, AlarmEvent("acknowledged", alarm.id)
