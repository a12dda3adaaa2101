"""Seed the reference asset beta14-tmc40p and its two sensors.

Beta 14 two-cylinder diesel with a TMC40P gearbox (pinion 22 -> gear 47); a
3D-printed 60-hole encoder with a photoelectric sensor on the driven shaft
(threshold 3.5 V) and an 86-tooth magnetic pickup on the flywheel (adaptive
level). See DESIGN.md, "The drivetrain".

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-12
"""

from __future__ import annotations

import datetime as dt

import sqlalchemy as sa
from alembic import op

from service.store.migrations.frozen_types import UTCDateTime

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

REFERENCE_ASSET = "beta14-tmc40p"

_assets = sa.table(
    "assets",
    sa.column("id", sa.Integer()),
    sa.column("name", sa.String()),
    sa.column("description", sa.Text()),
    sa.column("pinion_teeth", sa.Integer()),
    sa.column("gear_teeth", sa.Integer()),
    sa.column("params", sa.JSON()),
    sa.column("created_at", UTCDateTime()),
)
_sensors = sa.table(
    "sensors",
    sa.column("asset_id", sa.Integer()),
    sa.column("name", sa.String()),
    sa.column("preset", sa.String()),
    sa.column("location", sa.String()),
    sa.column("description", sa.Text()),
    sa.column("pulses_per_rev", sa.Integer()),
    sa.column("threshold_v", sa.Float()),
    sa.column("hysteresis_v", sa.Float()),
    sa.column("crank_ratio", sa.Float()),
)


def upgrade() -> None:
    conn = op.get_bind()
    asset_id = conn.execute(
        sa.insert(_assets)
        .values(
            name=REFERENCE_ASSET,
            description=(
                "Reference rig of Wu et al. (MSSP 173, 2022): Beta 14 two-cylinder "
                "four-stroke diesel, TMC40P gearbox (pinion 22 -> gear 47), driven "
                "shaft to a three-blade propeller in a water tank."
            ),
            pinion_teeth=22,
            gear_teeth=47,
            params={"parameter_set": "paper"},
            created_at=dt.datetime.now(dt.UTC),
        )
        .returning(_assets.c.id)
    ).scalar_one()
    conn.execute(
        sa.insert(_sensors),
        [
            {
                "asset_id": asset_id,
                "name": "driven-encoder",
                "preset": "driven-encoder",
                "location": "driven-shaft",
                "description": "3D-printed 60-hole encoder, photoelectric sensor, 3.5 V threshold",
                "pulses_per_rev": 60,
                "threshold_v": 3.5,
                "hysteresis_v": None,
                "crank_ratio": 47 / 22,
            },
            {
                "asset_id": asset_id,
                "name": "flywheel-pickup",
                "preset": "flywheel-pickup",
                "location": "crankshaft",
                "description": "86-tooth flywheel, magnetic pickup, adaptive level",
                "pulses_per_rev": 86,
                "threshold_v": None,
                "hysteresis_v": None,
                "crank_ratio": 1.0,
            },
        ],
    )


def downgrade() -> None:
    conn = op.get_bind()
    asset_id = conn.execute(
        sa.select(_assets.c.id).where(_assets.c.name == REFERENCE_ASSET)
    ).scalar_one_or_none()
    if asset_id is not None:
        conn.execute(sa.delete(_sensors).where(_sensors.c.asset_id == asset_id))
        conn.execute(sa.delete(_assets).where(_assets.c.id == asset_id))
