"""Re-analysis: a diagnosis names the re-analysis job that made it; one judgement per recording and baseline.

``diagnoses.job_id`` is null for the judgement made at upload and the re-analysis
job's id otherwise (the history tells them apart). A unique index on
(``recording_id``, ``baseline_id``) makes a re-analysis idempotent: a retried
chunk cannot judge a recording against the same baseline twice (``no-baseline``
rows, whose baseline is null, never collide). An index on (``baseline_id``,
``recorded_at``, ``id``) serves the history filtered by baseline.

Plain ``ALTER TABLE ... ADD COLUMN`` and ``CREATE INDEX`` on both backends: no
table is rebuilt (SQLite keeps its foreign keys on during migrations).

Revision ID: 0008_reanalysis
Revises: 0007_instance_secrets
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008_reanalysis"
down_revision = "0007_instance_secrets"
branch_labels = None
depends_on = None


def upgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        # SQLite adds a column with its (named) reference in place; alembic would rebuild the table.
        op.execute("ALTER TABLE diagnoses ADD COLUMN job_id INTEGER "
                   "CONSTRAINT fk_diagnoses_job_id_jobs REFERENCES jobs (id)")
    else:
        op.add_column(
            "diagnoses",
            sa.Column("job_id", sa.Integer(), sa.ForeignKey("jobs.id", name="fk_diagnoses_job_id_jobs"),
                      nullable=True),
        )
    op.create_index("ix_diagnoses_recording_baseline", "diagnoses", ["recording_id", "baseline_id"],
                    unique=True)
    op.create_index("ix_diagnoses_baseline_recorded", "diagnoses", ["baseline_id", "recorded_at", "id"])


def downgrade() -> None:
    # The re-analysis judgements have no place in the older schema.
    op.execute("DELETE FROM diagnoses WHERE job_id IS NOT NULL")
    op.drop_index("ix_diagnoses_baseline_recorded", table_name="diagnoses")
    op.drop_index("ix_diagnoses_recording_baseline", table_name="diagnoses")
    if op.get_bind().dialect.name == "sqlite":
        op.execute("ALTER TABLE diagnoses DROP COLUMN job_id")  # SQLite >= 3.35
    else:
        op.drop_constraint("fk_diagnoses_job_id_jobs", "diagnoses", type_="foreignkey")
        op.drop_column("diagnoses", "job_id")
