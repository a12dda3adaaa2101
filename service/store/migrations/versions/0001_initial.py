"""Initial schema: assets, sensors, baselines, recordings, diagnoses, jobs, API keys.

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from service.store.migrations.frozen_types import UTCDateTime

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "assets",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("pinion_teeth", sa.Integer(), nullable=False),
        sa.Column("gear_teeth", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_assets"),
        sa.UniqueConstraint("name", name="uq_assets_name"),
    )
    op.create_table(
        "jobs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(50), nullable=False),
        sa.Column("status", sa.String(20), nullable=False),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("started_at", UTCDateTime(), nullable=True),
        sa.Column("finished_at", UTCDateTime(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_jobs"),
        sa.CheckConstraint(
            "status IN ('queued', 'running', 'succeeded', 'failed')", name="ck_jobs_status"
        ),
        sa.CheckConstraint("progress >= 0 AND progress <= 1", name="ck_jobs_progress_range"),
    )
    op.create_index("ix_jobs_status", "jobs", ["status"])
    op.create_table(
        "api_keys",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("role", sa.String(10), nullable=False),
        sa.Column("prefix", sa.String(20), nullable=False),
        sa.Column("key_hash", sa.String(64), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("revoked_at", UTCDateTime(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_api_keys"),
        sa.UniqueConstraint("key_hash", name="uq_api_keys_key_hash"),
        sa.CheckConstraint("role IN ('reader', 'writer', 'admin')", name="ck_api_keys_role"),
    )
    op.create_table(
        "sensors",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("asset_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("preset", sa.String(100), nullable=False),
        sa.Column("location", sa.String(100), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("pulses_per_rev", sa.Integer(), nullable=False),
        sa.Column("threshold_v", sa.Float(), nullable=True),
        sa.Column("hysteresis_v", sa.Float(), nullable=True),
        sa.Column("crank_ratio", sa.Float(), nullable=False),
        sa.Column("active_baseline_id", sa.Integer(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_sensors"),
        sa.ForeignKeyConstraint(["asset_id"], ["assets.id"], name="fk_sensors_asset_id_assets"),
        sa.UniqueConstraint("asset_id", "name", name="uq_sensors_asset_id_name"),
        sa.CheckConstraint("pulses_per_rev > 0", name="ck_sensors_pulses_positive"),
        sa.CheckConstraint("crank_ratio > 0", name="ck_sensors_crank_ratio_positive"),
    )
    op.create_table(
        "baselines",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("asset_id", sa.Integer(), nullable=False),
        sa.Column("sensor_id", sa.Integer(), nullable=False),
        sa.Column("source", sa.String(20), nullable=False),
        sa.Column("data", sa.JSON(), nullable=False),
        sa.Column("provenance", sa.JSON(), nullable=False),
        sa.Column("job_id", sa.Integer(), nullable=True),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_baselines"),
        sa.ForeignKeyConstraint(["asset_id"], ["assets.id"], name="fk_baselines_asset_id_assets"),
        sa.ForeignKeyConstraint(
            ["sensor_id"], ["sensors.id"], name="fk_baselines_sensor_id_sensors"
        ),
        sa.ForeignKeyConstraint(["job_id"], ["jobs.id"], name="fk_baselines_job_id_jobs"),
        sa.CheckConstraint("source IN ('simulation', 'recordings')", name="ck_baselines_source"),
    )
    op.create_index("ix_baselines_sensor_id", "baselines", ["sensor_id"])
    # sensors <-> baselines reference each other: the second key is added afterwards
    # (batch mode recreates the table on SQLite, a plain ALTER on PostgreSQL).
    with op.batch_alter_table("sensors") as batch:
        batch.create_foreign_key(
            "fk_sensors_active_baseline_id_baselines",
            "baselines",
            ["active_baseline_id"],
            ["id"],
        )
    op.create_table(
        "recordings",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("asset_id", sa.Integer(), nullable=False),
        sa.Column("sensor_id", sa.Integer(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("size_bytes", sa.Integer(), nullable=False),
        sa.Column("filename", sa.String(255), nullable=False),
        sa.Column("format", sa.String(20), nullable=False),
        sa.Column("sample_rate_hz", sa.Float(), nullable=False),
        sa.Column("channel", sa.String(100), nullable=True),
        sa.Column("recorded_at", UTCDateTime(), nullable=False),
        sa.Column("uploaded_at", UTCDateTime(), nullable=False),
        sa.Column("note", sa.Text(), nullable=False),
        sa.Column("extraction", sa.JSON(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_recordings"),
        sa.ForeignKeyConstraint(["asset_id"], ["assets.id"], name="fk_recordings_asset_id_assets"),
        sa.ForeignKeyConstraint(
            ["sensor_id"], ["sensors.id"], name="fk_recordings_sensor_id_sensors"
        ),
        sa.UniqueConstraint("sensor_id", "sha256", name="uq_recordings_sensor_id_sha256"),
    )
    op.create_index("ix_recordings_sha256", "recordings", ["sha256"])
    op.create_table(
        "diagnoses",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("recording_id", sa.Integer(), nullable=False),
        sa.Column("asset_id", sa.Integer(), nullable=False),
        sa.Column("sensor_id", sa.Integer(), nullable=False),
        sa.Column("baseline_id", sa.Integer(), nullable=True),
        sa.Column("verdict", sa.String(20), nullable=False),
        sa.Column("crank_hz", sa.Float(), nullable=True),
        sa.Column("findings", sa.JSON(), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
        sa.Column("recorded_at", UTCDateTime(), nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_diagnoses"),
        sa.ForeignKeyConstraint(
            ["recording_id"], ["recordings.id"], name="fk_diagnoses_recording_id_recordings"
        ),
        sa.ForeignKeyConstraint(["asset_id"], ["assets.id"], name="fk_diagnoses_asset_id_assets"),
        sa.ForeignKeyConstraint(
            ["sensor_id"], ["sensors.id"], name="fk_diagnoses_sensor_id_sensors"
        ),
        sa.ForeignKeyConstraint(
            ["baseline_id"], ["baselines.id"], name="fk_diagnoses_baseline_id_baselines"
        ),
        sa.CheckConstraint(
            "verdict IN ('normal', 'misfire', 'crack', 'misfire+crack', 'no-baseline')",
            name="ck_diagnoses_verdict",
        ),
    )
    op.create_index("ix_diagnoses_recording_id", "diagnoses", ["recording_id"])
    op.create_index("ix_diagnoses_recorded_at_id", "diagnoses", ["recorded_at", "id"])
    op.create_index(
        "ix_diagnoses_asset_sensor_recorded",
        "diagnoses",
        ["asset_id", "sensor_id", "recorded_at", "id"],
    )
    op.create_index("ix_diagnoses_verdict_recorded", "diagnoses", ["verdict", "recorded_at", "id"])


def downgrade() -> None:
    op.drop_table("diagnoses")
    op.drop_table("recordings")
    with op.batch_alter_table("sensors") as batch:
        batch.drop_constraint("fk_sensors_active_baseline_id_baselines", type_="foreignkey")
    op.drop_table("baselines")
    op.drop_table("sensors")
    op.drop_table("api_keys")
    op.drop_table("jobs")
    op.drop_table("assets")
