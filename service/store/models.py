"""ORM models of the service (SQLAlchemy 2 declarative, typed).

The schema itself is created and changed only by the alembic history in
:mod:`service.store.migrations`; these classes mirror it (a test compares the two).
Every timestamp is timezone-aware UTC (:class:`UTCDateTime`), on SQLite too.
"""

from __future__ import annotations

import datetime as dt
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    CheckConstraint,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from diagnostics import VERDICTS

# One definition of the timestamp column for the models and the revisions (which import no live code).
from service.store.migrations.frozen_types import UTCDateTime

__all__ = [
    "ALARM_FAULTS",
    "ALARM_STATES",
    "JOB_STATUSES",
    "ROLES",
    "VERDICTS",
    "Alarm",
    "ApiKey",
    "Asset",
    "AuditEntry",
    "Base",
    "Baseline",
    "Diagnosis",
    "DiagnosisFeature",
    "InstanceSecret",
    "Job",
    "LoginFailure",
    "Recording",
    "Sensor",
    "UTCDateTime",
    "WebSession",
    "WebhookDelivery",
    "utcnow",
]

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

JOB_STATUSES = ("queued", "running", "succeeded", "failed")
ROLES = ("reader", "writer", "admin")
ALARM_STATES = ("active", "acknowledged", "cleared")
#: The faults an alarm is about (one alarm per asset, sensor and fault).
ALARM_FAULTS = ("misfire", "crack")


def utcnow() -> dt.datetime:
    """The current time, timezone-aware UTC."""
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    """Declarative base with a naming convention for every constraint and index."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map: ClassVar[dict[Any, Any]] = {
        dt.datetime: UTCDateTime(),
        dict[str, Any]: JSON(),
    }


class Asset(Base):
    """An engine + gearbox installation."""

    __tablename__ = "assets"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    pinion_teeth: Mapped[int] = mapped_column(Integer)
    gear_teeth: Mapped[int] = mapped_column(Integer)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Sensor(Base):
    """A pulse sensor of an asset, and the baseline it is currently judged against."""

    __tablename__ = "sensors"
    __table_args__ = (
        UniqueConstraint("asset_id", "name", name="uq_sensors_asset_id_name"),
        CheckConstraint("pulses_per_rev > 0", name="pulses_positive"),
        CheckConstraint("crank_ratio > 0", name="crank_ratio_positive"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    asset_id: Mapped[int] = mapped_column(ForeignKey("assets.id"))
    name: Mapped[str] = mapped_column(String(100))
    preset: Mapped[str] = mapped_column(String(100))
    location: Mapped[str] = mapped_column(String(100))
    description: Mapped[str] = mapped_column(Text, default="")
    pulses_per_rev: Mapped[int] = mapped_column(Integer)
    threshold_v: Mapped[float | None] = mapped_column(Float, nullable=True)
    hysteresis_v: Mapped[float | None] = mapped_column(Float, nullable=True)
    crank_ratio: Mapped[float] = mapped_column(Float)
    active_baseline_id: Mapped[int | None] = mapped_column(
        ForeignKey("baselines.id", use_alter=True), nullable=True
    )


class Baseline(Base):
    """Normal-condition bands of one asset's sensor (plain JSON data + provenance)."""

    __tablename__ = "baselines"
    __table_args__ = (CheckConstraint("source IN ('simulation', 'recordings')", name="source"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    asset_id: Mapped[int] = mapped_column(ForeignKey("assets.id"))
    sensor_id: Mapped[int] = mapped_column(ForeignKey("sensors.id"), index=True)
    source: Mapped[str] = mapped_column(String(20))
    data: Mapped[dict[str, Any]] = mapped_column(JSON)
    provenance: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Recording(Base):
    """An uploaded trace: its bytes live in the trace store under ``sha256``."""

    __tablename__ = "recordings"
    __table_args__ = (
        UniqueConstraint(
            "sensor_id", "sha256", "read_key", name="uq_recordings_sensor_id_sha256_read_key"
        ),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    asset_id: Mapped[int] = mapped_column(ForeignKey("assets.id"))
    sensor_id: Mapped[int] = mapped_column(ForeignKey("sensors.id"))
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    #: SHA-256 of how the bytes are read (channel, sample rate, format): part of the dedup key.
    read_key: Mapped[str] = mapped_column(String(64), default="", server_default="")
    size_bytes: Mapped[int] = mapped_column(Integer)
    filename: Mapped[str] = mapped_column(String(255), default="")
    format: Mapped[str] = mapped_column(String(20))
    sample_rate_hz: Mapped[float] = mapped_column(Float)
    channel: Mapped[str | None] = mapped_column(String(100), nullable=True)
    recorded_at: Mapped[dt.datetime] = mapped_column()
    uploaded_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    note: Mapped[str] = mapped_column(Text, default="")
    extraction: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class Diagnosis(Base):
    """The verdict on one recording against one baseline.

    ``job_id`` is null for the judgement made at upload (against the sensor's active
    baseline then) and the re-analysis job's id for a judgement made later against
    another baseline (:mod:`service.jobs.reanalyse`). A recording is judged at most
    once against each baseline (unique index; ``no-baseline`` rows have no baseline).
    """

    __tablename__ = "diagnoses"
    __table_args__ = (
        CheckConstraint(f"verdict IN ({', '.join(repr(v) for v in VERDICTS)})", name="verdict"),
        Index("ix_diagnoses_recorded_at_id", "recorded_at", "id"),
        Index("ix_diagnoses_asset_sensor_recorded", "asset_id", "sensor_id", "recorded_at", "id"),
        Index("ix_diagnoses_verdict_recorded", "verdict", "recorded_at", "id"),
        Index("ix_diagnoses_asset_recorded", "asset_id", "recorded_at", "id"),
        Index("ix_diagnoses_recording_baseline", "recording_id", "baseline_id", unique=True),
        Index("ix_diagnoses_baseline_recorded", "baseline_id", "recorded_at", "id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id"), index=True)
    asset_id: Mapped[int] = mapped_column(ForeignKey("assets.id"))
    sensor_id: Mapped[int] = mapped_column(ForeignKey("sensors.id"))
    baseline_id: Mapped[int | None] = mapped_column(ForeignKey("baselines.id"), nullable=True)
    verdict: Mapped[str] = mapped_column(String(20))
    crank_hz: Mapped[float | None] = mapped_column(Float, nullable=True)
    findings: Mapped[list[Any]] = mapped_column(JSON, default=list)
    detail: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    recorded_at: Mapped[dt.datetime] = mapped_column()
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    #: The re-analysis job that made this judgement; null for the judgement made at upload.
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id"), nullable=True)


class Job(Base):
    """A long piece of work run in a worker process; survives restarts as a row."""

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed')", name="status"),
        CheckConstraint("progress >= 0 AND progress <= 1", name="progress_range"),
        Index("ix_jobs_status", "status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(50))
    status: Mapped[str] = mapped_column(String(20), default="queued")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    started_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    #: The process holding the job (``host:pid:nonce``) while it runs.
    lease_owner: Mapped[str | None] = mapped_column(String(100), nullable=True)
    #: Token of the current holder: only a write carrying it may store the job's result.
    lease_token: Mapped[str | None] = mapped_column(String(64), nullable=True)
    #: The lease ends here unless renewed by the running worker.
    lease_expires_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)


class ApiKey(Base):
    """An API key: only its SHA-256 is stored, with its role."""

    __tablename__ = "api_keys"
    __table_args__ = (CheckConstraint("role IN ('reader', 'writer', 'admin')", name="role"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), default="")
    role: Mapped[str] = mapped_column(String(10))
    prefix: Mapped[str] = mapped_column(String(20))
    key_hash: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)


class AuditEntry(Base):
    """One administrative act (e.g. a recording deleted): when, which key, on what."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[dt.datetime] = mapped_column(default=utcnow, index=True)
    action: Mapped[str] = mapped_column(String(50))
    target: Mapped[str] = mapped_column(String(100))
    key_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    key_prefix: Mapped[str] = mapped_column(String(20), default="")
    detail: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class Alarm(Base):
    """An open (or past) fault of one sensor: one row while the fault persists, not one per recording."""

    __tablename__ = "alarms"
    __table_args__ = (
        CheckConstraint("state IN ('active', 'acknowledged', 'cleared')", name="state"),
        CheckConstraint("fault IN ('misfire', 'crack')", name="fault"),
        Index("ix_alarms_state_opened", "state", "opened_at", "id"),
        Index("ix_alarms_sensor_fault_state", "sensor_id", "fault", "state"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    asset_id: Mapped[int] = mapped_column(ForeignKey("assets.id"))
    sensor_id: Mapped[int] = mapped_column(ForeignKey("sensors.id"))
    fault: Mapped[str] = mapped_column(String(20))
    state: Mapped[str] = mapped_column(String(20), default="active")
    opened_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    opened_recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id"))
    last_fault_recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id"))
    fault_count: Mapped[int] = mapped_column(Integer, default=1)
    normal_streak: Mapped[int] = mapped_column(Integer, default=0)
    acknowledged_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    acknowledged_by: Mapped[int | None] = mapped_column(ForeignKey("api_keys.id"), nullable=True)
    note: Mapped[str] = mapped_column(Text, default="")
    cleared_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    cleared_recording_id: Mapped[int | None] = mapped_column(ForeignKey("recordings.id"), nullable=True)


class WebhookDelivery(Base):
    """One webhook notification to one URL: its payload, attempts and outcome."""

    __tablename__ = "webhook_deliveries"
    __table_args__ = (
        CheckConstraint("status IN ('pending', 'delivered', 'failed')", name="status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    alarm_id: Mapped[int] = mapped_column(ForeignKey("alarms.id"), index=True)
    event: Mapped[str] = mapped_column(String(20))
    url: Mapped[str] = mapped_column(Text)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    status: Mapped[str] = mapped_column(String(20), default="pending")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    last_status_code: Mapped[int | None] = mapped_column(Integer, nullable=True)
    last_error: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    delivered_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)


class DiagnosisFeature(Base):
    """One feature of one diagnosis, narrow and indexed for trends (written with an upload's diagnosis).

    ``value`` is the rule finding's value when a rule judged the feature, else the recording's
    component amplitude (°/s) or index; ``band_min``/``band_max``/``threshold`` are the finding's
    (null when no rule judged it). ``verdict`` and ``recording_id`` are copied from the diagnosis
    so that a trend page is read from this table alone.
    """

    __tablename__ = "diagnosis_features"
    __table_args__ = (
        Index("ix_diagnosis_features_sensor_feature_recorded", "sensor_id", "feature", "recorded_at",
              "diagnosis_id"),
    )

    diagnosis_id: Mapped[int] = mapped_column(ForeignKey("diagnoses.id"), primary_key=True)
    feature: Mapped[str] = mapped_column(String(60), primary_key=True)
    sensor_id: Mapped[int] = mapped_column(ForeignKey("sensors.id"))
    recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id"))
    verdict: Mapped[str] = mapped_column(String(20))
    recorded_at: Mapped[dt.datetime] = mapped_column()
    value: Mapped[float | None] = mapped_column(Float, nullable=True)
    band_min: Mapped[float | None] = mapped_column(Float, nullable=True)
    band_max: Mapped[float | None] = mapped_column(Float, nullable=True)
    threshold: Mapped[float | None] = mapped_column(Float, nullable=True)


class InstanceSecret(Base):
    """A secret generated once per database and shared by every process on it (the UI's
    session-signing key when ``IASMON_SESSION_SECRET`` is unset)."""

    __tablename__ = "instance_secrets"

    name: Mapped[str] = mapped_column(String(50), primary_key=True)
    value: Mapped[str] = mapped_column(Text)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class WebSession(Base):
    """A signed-in web session: the signed cookie names this row (revision 0010).

    It opens pages until ``expires_at``, unless ended (sign-out or the key revoked: ``ended_at``).
    """

    __tablename__ = "ui_sessions"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    key_id: Mapped[int] = mapped_column(ForeignKey("api_keys.id"), index=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[dt.datetime] = mapped_column()
    ended_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)


class LoginFailure(Base):
    """One refused sign-in, counted by the sign-in rate limit per client address and per key prefix."""

    __tablename__ = "login_failures"
    __table_args__ = (
        Index("ix_login_failures_client_at", "client", "at"),
        Index("ix_login_failures_key_prefix_at", "key_prefix", "at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    client: Mapped[str] = mapped_column(String(100))
    key_prefix: Mapped[str] = mapped_column(String(20))
