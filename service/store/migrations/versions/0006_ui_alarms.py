"""Alarms (one per asset, sensor and fault while it persists), webhook deliveries, trend rows.

``diagnosis_features`` holds one narrow row per diagnosis and feature for the trends
endpoint; the upgrade fills it from the diagnoses already stored.

Revision ID: 0004_ui
Revises: 0004_newuser
Create Date: 2026-12-15
"""

from __future__ import annotations

import datetime as dt
import math
import re
from typing import Any

import sqlalchemy as sa
from alembic import op

from service.store.migrations.frozen_types import UTCDateTime

revision = "0004_ui"
down_revision = "0004_newuser"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "alarms",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("asset_id", sa.Integer(), nullable=False),
        sa.Column("sensor_id", sa.Integer(), nullable=False),
        sa.Column("fault", sa.String(20), nullable=False),
        sa.Column("state", sa.String(20), nullable=False),
        sa.Column("opened_at", UTCDateTime(), nullable=False),
        sa.Column("opened_recording_id", sa.Integer(), nullable=False),
        sa.Column("last_fault_recording_id", sa.Integer(), nullable=False),
        sa.Column("fault_count", sa.Integer(), nullable=False),
        sa.Column("normal_streak", sa.Integer(), nullable=False),
        sa.Column("acknowledged_at", UTCDateTime(), nullable=True),
        sa.Column("acknowledged_by", sa.Integer(), nullable=True),
        sa.Column("note", sa.Text(), nullable=False),
        sa.Column("cleared_at", UTCDateTime(), nullable=True),
        sa.Column("cleared_recording_id", sa.Integer(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_alarms"),
        sa.ForeignKeyConstraint(["asset_id"], ["assets.id"], name="fk_alarms_asset_id_assets"),
        sa.ForeignKeyConstraint(["sensor_id"], ["sensors.id"], name="fk_alarms_sensor_id_sensors"),
        sa.ForeignKeyConstraint(
            ["opened_recording_id"], ["recordings.id"], name="fk_alarms_opened_recording_id_recordings"
        ),
        sa.ForeignKeyConstraint(
            ["last_fault_recording_id"], ["recordings.id"], name="fk_alarms_last_fault_recording_id_recordings"
        ),
        sa.ForeignKeyConstraint(["acknowledged_by"], ["api_keys.id"], name="fk_alarms_acknowledged_by_api_keys"),
        sa.ForeignKeyConstraint(
            ["cleared_recording_id"], ["recordings.id"], name="fk_alarms_cleared_recording_id_recordings"
        ),
        sa.CheckConstraint("state IN ('active', 'acknowledged', 'cleared')", name="ck_alarms_state"),
        sa.CheckConstraint("fault IN ('misfire', 'crack')", name="ck_alarms_fault"),
    )
    op.create_index("ix_alarms_state_opened", "alarms", ["state", "opened_at", "id"])
    op.create_index("ix_alarms_sensor_fault_state", "alarms", ["sensor_id", "fault", "state"])
    op.create_table(
        "webhook_deliveries",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("alarm_id", sa.Integer(), nullable=False),
        sa.Column("event", sa.String(20), nullable=False),
        sa.Column("url", sa.Text(), nullable=False),
        sa.Column("payload", sa.JSON(), nullable=False),
        sa.Column("status", sa.String(20), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("last_status_code", sa.Integer(), nullable=True),
        sa.Column("last_error", sa.Text(), nullable=True),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.Column("delivered_at", UTCDateTime(), nullable=True),
        sa.PrimaryKeyConstraint("id", name="pk_webhook_deliveries"),
        sa.ForeignKeyConstraint(["alarm_id"], ["alarms.id"], name="fk_webhook_deliveries_alarm_id_alarms"),
        sa.CheckConstraint("status IN ('pending', 'delivered', 'failed')", name="ck_webhook_deliveries_status"),
    )
    op.create_index("ix_webhook_deliveries_alarm_id", "webhook_deliveries", ["alarm_id"])
    features = op.create_table(
        "diagnosis_features",
        sa.Column("diagnosis_id", sa.Integer(), nullable=False),
        sa.Column("feature", sa.String(60), nullable=False),
        sa.Column("sensor_id", sa.Integer(), nullable=False),
        sa.Column("recording_id", sa.Integer(), nullable=False),
        sa.Column("verdict", sa.String(20), nullable=False),
        sa.Column("recorded_at", UTCDateTime(), nullable=False),
        sa.Column("value", sa.Float(), nullable=True),
        sa.Column("band_min", sa.Float(), nullable=True),
        sa.Column("band_max", sa.Float(), nullable=True),
        sa.Column("threshold", sa.Float(), nullable=True),
        sa.PrimaryKeyConstraint("diagnosis_id", "feature", name="pk_diagnosis_features"),
        sa.ForeignKeyConstraint(["diagnosis_id"], ["diagnoses.id"],
                                name="fk_diagnosis_features_diagnosis_id_diagnoses"),
        sa.ForeignKeyConstraint(["sensor_id"], ["sensors.id"], name="fk_diagnosis_features_sensor_id_sensors"),
        sa.ForeignKeyConstraint(["recording_id"], ["recordings.id"],
                                name="fk_diagnosis_features_recording_id_recordings"),
    )
    op.create_index("ix_diagnosis_features_sensor_feature_recorded", "diagnosis_features",
                    ["sensor_id", "feature", "recorded_at", "diagnosis_id"])
    _backfill(features)


# A frozen copy of the trend rows' definition as this revision wrote them (the live one,
# service.store.trends.feature_rows, may change; this revision's backfill must not).
#: A component label (``0.5x``, ``5fd``) or a named index (``ripple_index``, ``sideband_index``).
_COMPONENT = re.compile(r"^\d+(\.\d+)?(x|fd)$")
_INDEX = re.compile(r"^[a-z][a-z0-9_]{0,49}_index$")


def _num(v: Any) -> float | None:
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _feature_rows(*, diagnosis_id: int, sensor_id: int, recording_id: int, verdict: str, recorded_at: dt.datetime,
                  findings: list[Any] | None, detail: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The ``diagnosis_features`` rows of one diagnosis: every judged feature and every component/index.

    ``detail`` holds ``components`` (°/s by label; the upload path falls back on the extraction's,
    so a recording without a verdict still has its amplitudes in the trends) and the indices.
    """
    base = {"diagnosis_id": diagnosis_id, "sensor_id": sensor_id, "recording_id": recording_id,
            "verdict": verdict, "recorded_at": recorded_at}
    out: dict[str, dict[str, Any]] = {}
    for f in findings or []:
        name = f.get("feature") if isinstance(f, dict) else None
        if not isinstance(name, str) or not (_COMPONENT.match(name) or _INDEX.match(name)) or name in out:
            continue
        band = f.get("band") if isinstance(f.get("band"), dict) else {}
        lo, hi = _num(band.get("min")), _num(band.get("max"))
        both = lo is not None and hi is not None
        out[name] = {**base, "feature": name, "value": _num(f.get("value")), "band_min": lo if both else None,
                     "band_max": hi if both else None, "threshold": _num(f.get("threshold"))}
    detail = detail or {}
    raw = detail.get("components")
    comps: dict[str, Any] = raw if isinstance(raw, dict) else {}
    values = {**{k: v for k, v in comps.items() if isinstance(k, str) and _COMPONENT.match(k)},
              **{k: v for k, v in detail.items() if isinstance(k, str) and _INDEX.match(k)}}
    for name, v in values.items():
        if name not in out:
            out[name] = {**base, "feature": name, "value": _num(v), "band_min": None, "band_max": None,
                         "threshold": None}
    return list(out.values())


def _backfill(features: sa.Table) -> None:
    """Trend rows of the diagnoses stored before this revision, in batches."""
    conn = op.get_bind()
    diag = sa.table("diagnoses", sa.column("id", sa.Integer()), sa.column("sensor_id", sa.Integer()),
                    sa.column("recording_id", sa.Integer()), sa.column("verdict", sa.String()),
                    sa.column("recorded_at", UTCDateTime()), sa.column("findings", sa.JSON()),
                    sa.column("detail", sa.JSON()))
    last = 0
    while True:
        rows = conn.execute(sa.select(diag).where(diag.c.id > last).order_by(diag.c.id).limit(2000)).all()
        if not rows:
            return
        batch = [r for d in rows for r in _feature_rows(
            diagnosis_id=d.id, sensor_id=d.sensor_id, recording_id=d.recording_id, verdict=d.verdict,
            recorded_at=d.recorded_at, findings=d.findings, detail=d.detail)]
        if batch:
            conn.execute(features.insert(), batch)
        last = rows[-1].id


def downgrade() -> None:
    op.drop_index("ix_diagnosis_features_sensor_feature_recorded", table_name="diagnosis_features")
    op.drop_table("diagnosis_features")
    op.drop_index("ix_webhook_deliveries_alarm_id", table_name="webhook_deliveries")
    op.drop_table("webhook_deliveries")
    op.drop_index("ix_alarms_sensor_fault_state", table_name="alarms")
    op.drop_index("ix_alarms_state_opened", table_name="alarms")
    op.drop_table("alarms")
