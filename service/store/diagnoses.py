"""Diagnoses: the verdicts written (at upload and by re-analysis) and the judgement of an upload read back.

A diagnosis row is written from an analysis result in one place (:func:`add_diagnosis`,
:func:`add_diagnoses` for a chunk of them): the verdict, the crank speed, the findings and
the rest of the diagnosis document as ``detail``. The judgement made at upload is the one
with no job (``job_id`` null, :func:`made_at_upload`); a re-analysis adds judgements
against other baselines that are shown beside it, never instead.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

from sqlalchemy import ColumnElement, bindparam, insert, select
from sqlalchemy.orm import Session

from service.store.models import Diagnosis, Sensor

__all__ = [
    "Judgement",
    "add_diagnoses",
    "add_diagnosis",
    "diagnosis_values",
    "judged_recordings",
    "latest_sensor_diagnosis",
    "latest_upload_diagnosis",
    "made_at_upload",
    "recent_upload_diagnoses",
    "recent_upload_findings",
    "rejudgements",
    "upload_verdicts",
]


class Judgement(Protocol):
    """What of an analysis result a diagnosis row keeps (``service.pipeline.analysis.AnalysisResult``)."""

    @property
    def verdict(self) -> str: ...

    @property
    def crank_hz(self) -> float | None: ...

    @property
    def findings(self) -> list[Any]: ...

    @property
    def diagnosis(self) -> Mapping[str, Any]: ...


def made_at_upload() -> ColumnElement[bool]:
    """The condition of a judgement made at upload (not by a re-analysis job)."""
    return Diagnosis.job_id.is_(None)


def diagnosis_values(result: Judgement, *, recording_id: int, asset_id: int, sensor_id: int,
                     baseline_id: int | None, recorded_at: dt.datetime, created_at: dt.datetime,
                     job_id: int | None = None) -> dict[str, Any]:
    """The column values of the diagnosis row of ``result``."""
    return {
        "recording_id": recording_id, "asset_id": asset_id, "sensor_id": sensor_id, "baseline_id": baseline_id,
        "verdict": result.verdict, "crank_hz": result.crank_hz, "findings": result.findings,
        "detail": {k: v for k, v in result.diagnosis.items() if k != "findings"},
        "recorded_at": recorded_at, "created_at": created_at, "job_id": job_id,
    }


def add_diagnosis(session: Session, result: Judgement, job_id: int | None = None, *, recording_id: int,
                  asset_id: int, sensor_id: int, baseline_id: int | None, recorded_at: dt.datetime,
                  created_at: dt.datetime) -> Diagnosis:
    """Add (and flush) the diagnosis row of ``result``; ``job_id`` None for the judgement of an upload."""
    row = Diagnosis(**diagnosis_values(result, recording_id=recording_id, asset_id=asset_id, sensor_id=sensor_id,
                                       baseline_id=baseline_id, recorded_at=recorded_at, created_at=created_at,
                                       job_id=job_id))
    session.add(row)
    session.flush()
    return row


def add_diagnoses(session: Session, rows: Sequence[Mapping[str, Any]]) -> list[int]:
    """Insert many diagnosis rows (:func:`diagnosis_values`) in one statement; their ids in order."""
    if not rows:
        return []
    return list(session.scalars(insert(Diagnosis).returning(Diagnosis.id), list(rows)))


def judged_recordings(session: Session, *, baseline_id: int, recording_ids: Sequence[int]) -> set[int]:
    """Which of ``recording_ids`` already have a judgement against ``baseline_id``."""
    return set(session.scalars(
        select(Diagnosis.recording_id).where(Diagnosis.baseline_id == baseline_id,
                                             Diagnosis.recording_id.in_(recording_ids))
    ))


#: :func:`latest_upload_diagnosis`'s query (every recording view's), built once.
_UPLOAD_DIAGNOSIS = (
    select(Diagnosis).where(Diagnosis.recording_id == bindparam("recording_id"), made_at_upload())
    .order_by(Diagnosis.id.desc()).limit(1)
)


def latest_upload_diagnosis(session: Session, *, recording_id: int) -> Diagnosis | None:
    """The recording's judgement made at upload (re-analyses are in the history only)."""
    return session.scalars(_UPLOAD_DIAGNOSIS, {"recording_id": recording_id}).first()


def latest_sensor_diagnosis(session: Session, *, sensor_id: int) -> Diagnosis | None:
    """The upload judgement of the sensor's most recently recorded trace."""
    return session.scalars(
        select(Diagnosis).where(Diagnosis.sensor_id == sensor_id, made_at_upload())
        .order_by(Diagnosis.recorded_at.desc(), Diagnosis.id.desc()).limit(1)
    ).first()


def upload_verdicts(session: Session, *, recording_ids: Sequence[int]) -> dict[int, tuple[int, str]]:
    """Recording id → (diagnosis id, verdict) of the judgement made at its upload."""
    latest: dict[int, tuple[int, str]] = {}
    for diag_id, rec_id, verdict in session.execute(
        select(Diagnosis.id, Diagnosis.recording_id, Diagnosis.verdict)
        .where(Diagnosis.recording_id.in_(recording_ids), made_at_upload())
        .order_by(Diagnosis.id)
    ):
        latest[rec_id] = (diag_id, verdict)  # ascending ids: the last one wins
    return latest


def rejudgements(session: Session, *, recording_id: int, limit: int = 20) -> list[Diagnosis]:
    """The judgements of re-analyses of a recording against other baselines, newest first."""
    return list(session.scalars(
        select(Diagnosis).where(Diagnosis.recording_id == recording_id, Diagnosis.job_id.is_not(None))
        .order_by(Diagnosis.id.desc()).limit(limit)
    ))


def recent_upload_diagnoses(session: Session, *, asset_id: int, limit: int = 20) -> list[Any]:
    """The asset's latest upload judgements: rows of (recording_id, verdict, recorded_at, sensor name,
    created_at: when it was judged, at the upload)."""
    return list(session.execute(
        select(Diagnosis.recording_id, Diagnosis.verdict, Diagnosis.recorded_at, Sensor.name, Diagnosis.created_at)
        .join(Sensor, Sensor.id == Diagnosis.sensor_id)
        .where(Diagnosis.asset_id == asset_id, made_at_upload())
        .order_by(Diagnosis.recorded_at.desc(), Diagnosis.id.desc()).limit(limit)).all())


def recent_upload_findings(session: Session, *, asset_id: int, sensor: str, limit: int = 20) -> list[list[Any]]:
    """The findings of the latest upload judgements of one sensor (by name) of an asset."""
    return [r for (r,) in session.execute(
        select(Diagnosis.findings).join(Sensor, Sensor.id == Diagnosis.sensor_id)
        .where(Diagnosis.asset_id == asset_id, Sensor.name == sensor, made_at_upload())
        .order_by(Diagnosis.recorded_at.desc(), Diagnosis.id.desc()).limit(limit)).all()]
