"""The recordings a commissioning job is built from: chosen by ids or by a recorded_at window."""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.errors import InvalidInput, NotFound
from service.store.models import Recording, Sensor

__all__ = ["MAX_COMMISSIONING_RECORDINGS", "commissioning_recordings", "recording_crank_hz"]

#: Most recordings one commissioning job reads.
MAX_COMMISSIONING_RECORDINGS = 1000


def commissioning_recordings(*, session: Session, sensor: Sensor, recording_ids: Sequence[int] | None,
                             since: dt.datetime | None, until: dt.datetime | None) -> list[Recording]:
    """The sensor's recordings by ``recording_ids``, or recorded in ``[since, until)``, oldest first.

    Raises
    ------
    InvalidInput
        An id that does not exist or is another sensor's (``recording_ids``), more than
        :data:`MAX_COMMISSIONING_RECORDINGS` in the window, or none at all (``no-recordings``).
    """
    if recording_ids is not None:
        ids = sorted(set(recording_ids))
        rows = list(session.scalars(select(Recording).where(Recording.id.in_(ids))))
        found = {r.id for r in rows}
        unknown = [i for i in ids if i not in found]
        if unknown:
            raise NotFound(f"unknown recording ids: {unknown[:10]}", field="recording_ids",
                           code="unknown-recording")
        foreign = sorted(r.id for r in rows if r.sensor_id != sensor.id)
        if foreign:
            raise InvalidInput(f"recordings {foreign[:10]} are not of sensor {sensor.name!r} of this asset",
                               field="recording_ids", code="foreign-recording")
        return sorted(rows, key=lambda r: (r.recorded_at, r.id))
    if since is not None and until is not None and until <= since:
        raise NotFound(f"the window from {since.isoformat()} until {until.isoformat()} holds no recording: "
                       "recorded_until must be after recorded_from", field="recorded_until", code="no-recordings")
    stmt = select(Recording).where(Recording.sensor_id == sensor.id)
    if since is not None:
        stmt = stmt.where(Recording.recorded_at >= since)
    if until is not None:
        stmt = stmt.where(Recording.recorded_at < until)
    rows = list(session.scalars(stmt.order_by(Recording.recorded_at, Recording.id)
                                .limit(MAX_COMMISSIONING_RECORDINGS + 1)))
    if len(rows) > MAX_COMMISSIONING_RECORDINGS:
        raise InvalidInput(f"more than {MAX_COMMISSIONING_RECORDINGS} recordings in the window; narrow it",
                           field="recorded_from", code="too-many-recordings")
    if not rows:
        raise NotFound(f"sensor {sensor.name!r} has no recordings in the window", field="recorded_from",
                       code="no-recordings")
    return rows


def recording_crank_hz(recording: Recording) -> float | None:
    """The crank speed measured at upload, Hz (None if the extraction did not give one)."""
    value = recording.extraction.get("crank_hz") if isinstance(recording.extraction, dict) else None
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None
