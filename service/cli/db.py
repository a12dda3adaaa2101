"""``iasmon db upgrade``: migrate the configured database to the head, once.

For deployments that start many API and worker processes: run it as a one-shot step
before them and set ``IASMON_MIGRATE_ON_START=false``. Idempotent (a database at the
head is left as it is); concurrent runs on PostgreSQL wait for each other.
"""

from __future__ import annotations

import click

from service.cli._common import fail
from service.cli._params import Group


def register(app: click.Group) -> None:
    """Add the ``db`` command group to ``app``."""
    db = Group("db", help="The service database.", no_args_is_help=True)

    @db.command("upgrade")
    def upgrade() -> None:
        """Migrate the database of the IASMON_* settings to the newest schema and exit."""
        from alembic.runtime.migration import MigrationContext
        from pydantic import ValidationError
        from sqlalchemy.exc import SQLAlchemyError

        from service.config import Settings
        from service.store.db import make_engine, migrate

        try:
            settings = Settings()
        except ValidationError as exc:
            fail(f"bad settings: {exc.errors()[0].get('msg', exc)}")
        engine = make_engine(settings.database_url)
        try:
            with engine.connect() as conn:
                before = MigrationContext.configure(conn).get_current_revision()
            migrate(engine)
            with engine.connect() as conn:
                after = MigrationContext.configure(conn).get_current_revision()
        except SQLAlchemyError as exc:
            fail(f"database {settings.database_display}: {exc.__class__.__name__}: {str(exc).splitlines()[0]}")
        finally:
            engine.dispose()
        state = "already at" if before == after else f"upgraded from {before or 'empty'} to"
        click.echo(f"iasmon: database {settings.database_display} {state} {after}", err=True)

    app.add_command(db)
