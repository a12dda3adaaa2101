"""Recordings: the stored trace files' rows, looked up and shown.

The upload path that creates them (store, extract, diagnose in one transaction)
is :func:`service.intake.ingest.ingest`; here are the queries it and the routes use.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeAlias

from sqlalchemy import bindparam, func, select
from sqlalchemy.orm import Session

from service.errors import InvalidInput, NotFound, TraceMissing
from service.schemas import RecordingPublic
from service.store.diagnoses import latest_upload_diagnosis, made_at_upload
from service.store.history import diagnosis_public
from service.store.models import Asset, Diagnosis, Recording, Sensor
from service.store.traces import TraceStore

__all__ = [
    "RecordingRow",
    "add_recording",
    "asset_recordings",
    "existing_recording_ids",
    "find_by_hash",
    "find_by_names",
    "get_recording",
    "read_key",
    "read_options",
    "recording_place",
    "recording_public",
    "recording_sensors",
    "recording_view",
    "recordings_by_id",
    "referenced_digests",
    "stored_digests",
    "trace_path",
]

#: A stored recording as these queries return it (the callers outside ``store`` name its type by this,
#: never by the ORM module).
RecordingRow: TypeAlias = Recording


def read_key(options: Mapping[str, Any]) -> str:
    """SHA-256 of how a trace's bytes are read: channel, sample rate, format and scale (volts at full scale).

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
    scale = options.get("scale_v")
    if scale is not None:  # only when given, so the keys of recordings read without one stay as they were
        key["scale_v"] = float(scale)
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def read_options(recording: Recording) -> dict[str, Any]:
    """The reader options the recording was uploaded with."""
    opts = dict(recording.extraction.get("read_options", {}))
    opts.setdefault("filename", recording.filename or None)
    return opts


def add_recording(*, session: Session, **values: Any) -> Recording:
    """Add (and flush) a recording row with these column values; the row, with its id."""
    rec = Recording(**values)
    session.add(rec)
    session.flush()
    return rec


def recording_place(*, session: Session, recording: Recording) -> tuple[Asset, Sensor]:
    """The asset and the sensor a recording is of."""
    asset = session.get(Asset, recording.asset_id)
    sensor = session.get(Sensor, recording.sensor_id)
    assert asset is not None and sensor is not None  # foreign keys
    return asset, sensor


def recording_public(*, session: Session, recording: Recording) -> RecordingPublic:
    """The public view of a recording with the diagnosis made at its upload.

    A re-analysis against another baseline (:mod:`service.jobs.reanalyse`) adds a
    judgement to the history but does not replace this one.
    """
    return recording_view(session=session, recording=recording,
                          diagnosis=latest_upload_diagnosis(session, recording_id=recording.id))


def recording_view(*, session: Session, recording: Recording, diagnosis: Diagnosis | None) -> RecordingPublic:
    """:func:`recording_public` of a recording whose judgement made at upload, ``diagnosis``, was read
    with it (:func:`find_by_names`); the asset and sensor come from the session's identity map when
    loaded in it already (no query)."""
    asset, sensor = recording_place(session=session, recording=recording)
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
        diagnosis=None if diagnosis is None else diagnosis_public(session=session, diagnosis=diagnosis),
    )


def recording_sensors(*, session: Session, recording_ids: list[int]) -> dict[int, int]:
    """Recording id → sensor id of those of ``recording_ids`` that exist."""
    rows = session.execute(select(Recording.id, Recording.sensor_id).where(Recording.id.in_(recording_ids))).all()
    return {r.id: r.sensor_id for r in rows}


def stored_digests(*, session: Session) -> list[str]:
    """Every SHA-256 digest a recording refers to, sorted, once each."""
    return sorted(set(session.scalars(select(Recording.sha256))))


def recordings_by_id(*, session: Session, recording_ids: list[int]) -> list[Recording]:
    """The recordings of ``recording_ids`` that exist, by id."""
    return list(session.scalars(select(Recording).where(Recording.id.in_(recording_ids)).order_by(Recording.id)))


def existing_recording_ids(*, session: Session, recording_ids: list[int]) -> set[int]:
    """Which of ``recording_ids`` still exist."""
    return set(session.scalars(select(Recording.id).where(Recording.id.in_(recording_ids))))


def referenced_digests(*, session: Session, digests: list[str]) -> set[str]:
    """Which of these SHA-256 digests a recording refers to (asked 500 at a time)."""
    found: set[str] = set()
    for i in range(0, len(digests), 500):
        chunk = digests[i : i + 500]
        found.update(session.scalars(select(Recording.sha256).where(Recording.sha256.in_(chunk))))
    return found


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


#: The id of a recording's judgement made at upload (the latest, as :func:`latest_upload_diagnosis`'s),
#: correlated with the recording of the enclosing query.
_UPLOAD_DIAGNOSIS_ID = (
    select(func.max(Diagnosis.id)).where(Diagnosis.recording_id == Recording.id, made_at_upload())
    .correlate(Recording).scalar_subquery()
)
#: :func:`find_by_names`'s query, built once: a statement built per call costs more than SQLite's answer
#: (its construction and cache key, ~0.4 ms; a module-level statement memoizes both). The recording's
#: upload judgement is outer-joined: the view of a re-sent file needs no second query (on PostgreSQL a
#: round trip fewer).
_BY_NAMES = (
    select(Asset, Sensor, Recording, Diagnosis)
    .select_from(Recording)
    .join(Sensor, Recording.sensor_id == Sensor.id)
    .join(Asset, Sensor.asset_id == Asset.id)
    .outerjoin(Diagnosis, Diagnosis.id == _UPLOAD_DIAGNOSIS_ID)
    .where(Asset.name == bindparam("asset_name"), Sensor.name == bindparam("sensor_name"),
           Recording.sha256 == bindparam("sha256"), Recording.read_key == bindparam("read_key"))
    .order_by(Recording.id)
    .limit(1)
)


def find_by_names(
    *, session: Session, asset_name: str, sensor_name: str, sha256: str, read_key: str
) -> tuple[Asset, Sensor, Recording, Diagnosis | None] | None:
    """The asset ``asset_name``, its sensor ``sensor_name``, the recording of these bytes (by SHA-256)
    read this way for that sensor and its judgement made at upload (None if it has none), in one
    query; None when there is no such recording, or no such asset or sensor (:func:`find_by_hash`
    after looking both up tells which, one query each).

    The same recording as :func:`find_by_hash` for that sensor (asset names and sensor names within an
    asset are unique): the first one uploaded; the same judgement as :func:`latest_upload_diagnosis`.
    """
    row = session.execute(_BY_NAMES, {"asset_name": asset_name, "sensor_name": sensor_name, "sha256": sha256,
                                      "read_key": read_key}).first()
    return None if row is None else (row[0], row[1], row[2], row[3])


def asset_recordings(*, session: Session, asset: Asset, recording_ids: list[int],
                     field: str = "recording_ids") -> list[tuple[Recording, Sensor]]:
    """The recordings ``recording_ids`` of ``asset`` with their sensors, in id order.

    Raises
    ------
    InvalidInput
        (404 naming ``field``) An id that does not exist; (422) one that belongs to another asset.
    """
    ids = sorted(set(recording_ids))
    rows = session.execute(
        select(Recording, Sensor).join(Sensor, Recording.sensor_id == Sensor.id).where(Recording.id.in_(ids))
        .order_by(Recording.id)
    ).all()
    found = {r.Recording.id for r in rows}
    unknown = [i for i in ids if i not in found]
    if unknown:
        raise NotFound(f"unknown recording ids: {unknown[:10]}", field=field)
    foreign = [r.Recording.id for r in rows if r.Sensor.asset_id != asset.id]
    if foreign:
        raise InvalidInput(f"recordings {foreign[:10]} are not of asset {asset.name!r}", field=field)
    return [(r.Recording, r.Sensor) for r in rows]
