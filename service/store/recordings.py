"""Recordings: the stored trace files' rows, looked up and shown.

The upload path that creates them (store, extract, diagnose in one transaction)
is :func:`service.api.ingest.ingest`; here are the queries it and the routes use.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.errors import InvalidInput, NotFound, TraceMissing
from service.schemas import RecordingPublic
from service.store.history import diagnosis_public
from service.store.models import Asset, Diagnosis, Recording, Sensor
from service.store.traces import TraceStore

__all__ = [
    "asset_recordings",
    "find_by_hash",
    "get_recording",
    "read_key",
    "read_options",
    "recording_public",
    "trace_path",
]

def read_key(options: Mapping[str, Any]) -> str:
    """SHA-256 of how a trace's bytes are read: channel, sample rate and format.

    Part of a recording's identity: the same bytes read as another channel or at
    another rate are other data. The file name (a label) is not part of it.
    """
    channel = options.get("channel")
    rate = options.get("sample_rate_hz")
    key = {
        "channel": None if channel is None else str(channel),
        "sample_rate_hz": None if rate is None else float(rate),
        "format": options.get("format"),
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def read_options(recording: Recording) -> dict[str, Any]:
    """The reader options the recording was uploaded with."""
    opts = dict(recording.extraction.get("read_options", {}))
    opts.setdefault("filename", recording.filename or None)
    return opts


def _latest_diagnosis(session: Session, recording_id: int) -> Diagnosis | None:
    """The recording's judgement made at upload (re-analyses are in the history only)."""
    return session.scalars(
        select(Diagnosis)
        .where(Diagnosis.recording_id == recording_id, Diagnosis.job_id.is_(None))
        .order_by(Diagnosis.id.desc())
    ).first()


def recording_public(*, session: Session, recording: Recording) -> RecordingPublic:
    """The public view of a recording with the diagnosis made at its upload.

    A re-analysis against another baseline (:mod:`service.jobs.reanalyse`) adds a
    judgement to the history but does not replace this one.
    """
    asset = session.get(Asset, recording.asset_id)
    sensor = session.get(Sensor, recording.sensor_id)
    assert asset is not None and sensor is not None
    diag = _latest_diagnosis(session, recording.id)
    extraction = {k: v for k, v in recording.extraction.items() if k != "read_options"}
    return RecordingPublic(
        id=recording.id,
        asset=asset.name,
        sensor=sensor.name,
        sha256=recording.sha256,
        size_bytes=recording.size_bytes,
        filename=recording.filename,
        format=recording.format,
        sample_rate_hz=recording.sample_rate_hz,
        channel=recording.channel,
        recorded_at=recording.recorded_at,
        uploaded_at=recording.uploaded_at,
        note=recording.note,
        extraction=extraction,
        diagnosis=None if diag is None else diagnosis_public(session=session, diagnosis=diag),
    )


def get_recording(*, session: Session, recording_id: int) -> Recording:
    """The recording row; 404 if unknown."""
    rec = session.get(Recording, recording_id)
    if rec is None:
        raise NotFound(f"no recording with id {recording_id}")
    return rec


def trace_path(*, store: TraceStore, recording: Recording) -> Path:
    """Path of the recording's raw trace; 410 if the store lost it."""
    path = store.path_for(recording.sha256)
    if not path.is_file():
        raise TraceMissing(f"the trace of recording {recording.id} is missing from the store")
    return path


def find_by_hash(
    *, session: Session, sensor_id: int, sha256: str, read_key: str | None = None
) -> Recording | None:
    """The recording of these bytes (by SHA-256) for this sensor, if uploaded before.

    With ``read_key`` (:func:`read_key`), only one read the same way; without, the
    first one uploaded.
    """
    stmt = select(Recording).where(Recording.sensor_id == sensor_id, Recording.sha256 == sha256)
    if read_key is not None:
        stmt = stmt.where(Recording.read_key == read_key)
    return session.scalars(stmt.order_by(Recording.id)).first()


def asset_recordings(*, session: Session, asset: Asset, recording_ids: list[int],
                     field: str = "recording_ids") -> list[tuple[Recording, Sensor]]:
    """The recordings ``recording_ids`` of ``asset`` with their sensors, in id order.

    Raises
    ------
    InvalidInput
        (422 naming ``field``) An id that does not exist or belongs to another asset.
    """
    ids = sorted(set(recording_ids))
    rows = session.execute(
        select(Recording, Sensor).join(Sensor, Recording.sensor_id == Sensor.id).where(Recording.id.in_(ids))
        .order_by(Recording.id)
    ).all()
    found = {r.Recording.id for r in rows}
    unknown = [i for i in ids if i not in found]
    if unknown:
        raise InvalidInput(f"unknown recording ids: {unknown[:10]}", field=field)
    foreign = [r.Recording.id for r in rows if r.Sensor.asset_id != asset.id]
    if foreign:
        raise InvalidInput(f"recordings {foreign[:10]} are not of asset {asset.name!r}", field=field)
    return [(r.Recording, r.Sensor) for r in rows]
