"""Health: liveness plus a database round trip (open, no key)."""

from __future__ import annotations

import time
from importlib.metadata import version
from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import SQLAlchemyError

from service.schemas import Health
from service.store.db import database_answers, database_space

router = APIRouter(tags=["health"])

#: The installed distribution's version (pyproject.toml is its one source).
VERSION = version("iasmon")
#: How long /health reports the database ``full`` after a write failed for a full disk, s.
FULL_REPORTED_S = 60.0


@router.get(
    "/health",
    operation_id="health",
    response_model=Health,
    responses={
        503: {"model": Health, "description": "The database does not answer or is full, or the store is full"}
    },
)
def health(request: Request) -> Health | JSONResponse:
    """``ok`` when the service runs, the database answers and the trace store takes files.

    ``store`` is ``full`` below ``IASMON_STORE_MIN_FREE_BYTES`` of free space and
    ``unavailable`` when its directory cannot be written; ``database`` is ``full`` when a
    SQLite file is at its page limit or its filesystem has less than that free space, or
    when a write failed for a full disk (507) within the last minute; each of these is
    ``degraded`` (503).
    """
    settings = request.app.state.settings
    database: Literal["ok", "full", "unavailable"] = "ok"
    try:
        with request.app.state.sessions() as session:
            database_answers(session=session)
            database = database_space(session=session, database_url=settings.database_url,
                                      min_free_bytes=settings.store_min_free_bytes)
    except SQLAlchemyError:
        database = "unavailable"
    full_at = getattr(request.app.state, "database_full_at", None)
    if database == "ok" and full_at is not None and time.monotonic() - full_at < FULL_REPORTED_S:
        database = "full"
    store = request.app.state.store.health(settings.store_min_free_bytes)
    ok = database == "ok" and store == "ok"
    body = Health(status="ok" if ok else "degraded", database=database, store=store, version=VERSION)
    if not ok:
        return JSONResponse(body.model_dump(), status_code=503)
    return body
