"""``iasmon keys create --role reader|writer|admin``: issue an API key, printed once."""

from __future__ import annotations

from enum import StrEnum

import click

from service.cli._common import fail
from service.cli._params import Group


class RoleChoice(StrEnum):
    """Roles of an API key."""

    reader = "reader"
    writer = "writer"
    admin = "admin"


def register(app: click.Group) -> None:
    """Add the ``keys`` command group to ``app``."""
    keys = Group("keys", help="API keys of the service.", no_args_is_help=True)

    @keys.command("create")
    @click.option("--role", type=click.Choice([r.value for r in RoleChoice]), required=True,
                  help="Role of the new key")
    @click.option("--name", default="", show_default=False, help="Label shown in key listings")
    @click.option("--create", "create_db", is_flag=True,
                  help="Create (and migrate) the database if it does not exist yet")
    def create(role: str, name: str, create_db: bool) -> None:
        """Create a key in the configured database and print it (the only time it is shown).

        The database is the one ``iasmon serve`` uses with the same ``IASMON_*`` settings
        (printed on stderr). A database that does not exist yet is refused unless
        ``--create`` is given: a key in a new, empty database would not open the service.
        """
        from pydantic import ValidationError
        from sqlalchemy import inspect
        from sqlalchemy.exc import SQLAlchemyError

        from service.config import Settings
        from service.store.db import make_engine, make_session_factory, migrate, sqlite_file
        from service.store.keys import create_key

        try:
            settings = Settings()
        except ValidationError as exc:
            fail(f"bad settings: {exc.errors()[0].get('msg', exc)}")
        shown = settings.database_display
        click.echo(f"iasmon: database {shown}", err=True)
        missing_hint = (
            "start `iasmon serve` once with the same IASMON_* settings, set IASMON_DATABASE_URL "
            "(or IASMON_DATA_DIR) to the service's database, or pass --create"
        )
        path = sqlite_file(settings.database_url)
        if path is not None and not path.exists() and not create_db:
            fail(f"database {shown} does not exist; {missing_hint}")
        engine = make_engine(settings.database_url)
        try:
            if not create_db and not inspect(engine).has_table("api_keys"):
                fail(f"database {shown} holds no iasmon schema; {missing_hint}")
            migrate(engine)
            with make_session_factory(engine).begin() as session:
                issued = create_key(session=session, role=RoleChoice(role).value, name=name)
                secret = issued.secret
        except SQLAlchemyError as exc:
            fail(f"database {shown}: {exc.__class__.__name__}")
        finally:
            engine.dispose()
        click.echo(secret)
        click.echo(f"iasmon: created a {role} key; it is not shown again", err=True)

    app.add_command(keys)
