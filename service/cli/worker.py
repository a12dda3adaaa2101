"""``iasmon worker [--concurrency N]``: run jobs from the configured database's queue.

Start as many as the machines have cores to spare for baseline builds, on any machine
that reaches the database and the queue (``IASMON_DATABASE_URL``, ``IASMON_QUEUE_URL``,
a shared ``IASMON_TRACE_DIR``). SIGTERM or SIGINT stops it; its running jobs are
cancelled (failed with the reason).
"""

from __future__ import annotations

import logging

import click

from service.cli._common import fail


def register(app: click.Group) -> None:
    """Add the ``worker`` command to ``app``."""

    @app.command("worker")
    @click.option("--concurrency", type=click.IntRange(1, 64),
                  help="Jobs run at once, each in its own process (default IASMON_WORKERS or 1)")
    def worker(concurrency: int | None) -> None:
        """Run job workers against the configured database and queue until stopped."""
        from pydantic import ValidationError
        from sqlalchemy.exc import SQLAlchemyError

        from service.config import Settings
        from service.jobs.worker import run_worker

        try:
            settings = Settings()
        except ValidationError as exc:
            fail(f"bad settings: {exc.errors()[0].get('msg', exc)}")
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
        logging.getLogger("huey").setLevel(logging.WARNING)
        click.echo(f"iasmon: database {settings.database_display}", err=True)
        click.echo(f"iasmon: queue {settings.queue_display}", err=True)
        try:
            code = run_worker(settings, concurrency)
        except SQLAlchemyError as exc:
            fail(f"database {settings.database_display}: {exc.__class__.__name__}: {str(exc).splitlines()[0]}")
        except OSError as exc:  # the queue (Redis) cannot be reached
            fail(f"queue: {exc}")
        raise click.exceptions.Exit(code)
