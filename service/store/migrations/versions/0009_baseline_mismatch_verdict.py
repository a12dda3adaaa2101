"""The verdict ``baseline-mismatch``: the diagnoses' verdict check admits it.

A diagnosis whose baseline does not describe the machine (its engine orders all differ
from the bands by one common factor) is stored with the verdict ``baseline-mismatch``.
The verdict list is written out here (a migration is frozen: it imports nothing from the
live code).

PostgreSQL drops and re-creates the named check. SQLite cannot alter a check in place and
rebuilding ``diagnoses`` would break the references to it, so its stored schema text is edited
as SQLite documents for changing a CHECK constraint (``PRAGMA writable_schema`` and a new
``schema_version``, in the migration's transaction): the new check only admits more values,
so every stored row satisfies it.

Revision ID: 0009_baseline_mismatch_verdict
Revises: 0008_reanalysis
Create Date: 2026-12-24
"""

from __future__ import annotations

from alembic import op
from sqlalchemy import text

revision = "0009_baseline_mismatch_verdict"
down_revision = "0008_reanalysis"
branch_labels = None
depends_on = None

_OLD = "verdict IN ('normal', 'misfire', 'crack', 'misfire+crack', 'no-baseline')"
_NEW = "verdict IN ('normal', 'misfire', 'crack', 'misfire+crack', 'baseline-mismatch', 'no-baseline')"
_NAME = "ck_diagnoses_verdict"


def _sqlite_replace_check(old: str, new: str) -> None:
    bind = op.get_bind()
    version = int(bind.exec_driver_sql("PRAGMA schema_version").scalar_one())
    bind.exec_driver_sql("PRAGMA writable_schema=ON")
    bind.execute(text("UPDATE sqlite_schema SET sql = replace(sql, :old, :new) "
                      "WHERE type = 'table' AND name = 'diagnoses'"), {"old": old, "new": new})
    bind.exec_driver_sql(f"PRAGMA schema_version={version + 1}")
    bind.exec_driver_sql("PRAGMA writable_schema=OFF")


def _replace_check(old: str, new: str) -> None:
    if op.get_bind().dialect.name == "sqlite":
        _sqlite_replace_check(old, new)
    else:
        op.drop_constraint(_NAME, "diagnoses", type_="check")
        op.create_check_constraint(_NAME, "diagnoses", new)


def upgrade() -> None:
    _replace_check(_OLD, _NEW)


def downgrade() -> None:
    # The older schema has no word for these judgements: they become "no judgement".
    op.execute("UPDATE diagnoses SET verdict = 'no-baseline' WHERE verdict = 'baseline-mismatch'")
    op.execute("UPDATE diagnosis_features SET verdict = 'no-baseline' WHERE verdict = 'baseline-mismatch'")
    _replace_check(_NEW, _OLD)
