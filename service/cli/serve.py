"""``iasmon serve``: run the REST service (settings from ``IASMON_*``)."""

from __future__ import annotations

import copy
import importlib
from typing import TYPE_CHECKING, Any

import click

from service.cli._common import fail
from service.cli._port import port_taken

if TYPE_CHECKING:
    from fastapi import FastAPI

#: Body bytes uvicorn buffers for one request before it pauses reading the connection, bytes.
#: uvicorn's own bound (``HIGH_WATER_LIMIT`` of its HTTP protocols, 64 KiB, no setting) hands a 16 MB
#: upload to the application in about 66 pieces, each passing the middleware stack, the multipart
#: parser and the event loop's wake-up once; at 1 MiB it is about 14 pieces, 3–4 ms less CPU per
#: upload on the event loop (``benchmarks/bench_upload_path.py``). One connection then holds at most
#: this much beyond what the application took.
BODY_BUFFER_BYTES = 1 << 20
_HTTP_PROTOCOLS = ("uvicorn.protocols.http.httptools_impl", "uvicorn.protocols.http.h11_impl")


def buffer_bodies() -> None:
    """Let uvicorn's HTTP protocols buffer :data:`BODY_BUFFER_BYTES` of a request body before pausing."""
    for name in _HTTP_PROTOCOLS:
        try:
            module = importlib.import_module(name)
        except ImportError:  # its parser is not installed: uvicorn will not pick it either
            continue
        limit = getattr(module, "HIGH_WATER_LIMIT", None)
        if isinstance(limit, int):  # read by each protocol as it buffers: set before the first request
            setattr(module, "HIGH_WATER_LIMIT", max(limit, BODY_BUFFER_BYTES))  # noqa: B010  # not a typed API


def worker_app() -> FastAPI:
    """The application of one of ``serve --workers N``'s processes (uvicorn's factory): as :func:`serve`'s."""
    from service.app import create_app

    buffer_bodies()
    return create_app()


def log_config() -> dict[str, Any]:
    """uvicorn's logging configuration plus the service's own loggers at INFO on stderr.

    Without it only uvicorn's loggers print: the service's start-up (database, the
    shipped baselines installed) and its jobs would log nothing.
    """
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config["loggers"]["service"] = {"handlers": ["default"], "level": "INFO", "propagate": False}
    return config


def register(app: click.Group) -> None:
    """Add the ``serve`` command to ``app``."""

    @app.command("serve")
    @click.option("--host", help="Interface to listen on (default IASMON_HOST or 127.0.0.1)")
    @click.option("--port", type=click.IntRange(1, 65535), help="TCP port (default IASMON_PORT or 8000)")
    @click.option("--workers", type=click.IntRange(1, 64), default=1,
                  help="API processes (uvicorn workers) sharing the port; jobs run in job workers")
    def serve(host: str | None, port: int | None, workers: int) -> None:
        """Start the service: migrate the database, then serve /api/v1 and /docs.

        With ``--workers N`` the database is migrated once here, then N uvicorn worker
        processes serve the port, each started from the same IASMON_* settings.
        """
        import uvicorn
        from pydantic import ValidationError

        from service.app import create_app
        from service.config import Settings

        try:
            settings = Settings()
        except ValidationError as exc:
            fail(f"bad settings: {exc.errors()[0].get('msg', exc)}")
        host = settings.host if host is None else host
        port = settings.port if port is None else port
        # Before any database write: a second service whose port is taken must not run
        # its start-up (claiming queued jobs, then cancelling them as it exits).
        if (taken := port_taken(host, port)) is not None:
            fail(f"{taken}; is another iasmon serve running? Nothing was changed")
        click.echo(f"iasmon: database {settings.database_display}", err=True)
        click.echo(f"iasmon: trace store {settings.trace_dir}", err=True)
        runner = "the embedded worker" if settings.runs_embedded_worker else "`iasmon worker` processes"
        click.echo(f"iasmon: job queue {settings.queue_display}, jobs run by {runner}", err=True)
        click.echo(f"iasmon: serving on http://{host}:{port} (API docs at /docs)", err=True)
        if workers == 1:
            buffer_bodies()
            uvicorn.run(create_app(settings), host=host, port=port, log_level="info", log_config=log_config())
            return
        import os

        from service.store.db import make_engine, migrate

        if settings.migrate_on_start:  # once, before the processes start
            engine = make_engine(settings.database_url)
            migrate(engine)
            engine.dispose()
            os.environ["IASMON_MIGRATE_ON_START"] = "false"
        click.echo(f"iasmon: {workers} API processes", err=True)
        uvicorn.run("service.cli.serve:worker_app", factory=True, host=host, port=port, workers=workers,
                    log_level="info", log_config=log_config())
