"""Health: liveness plus a database round trip (open, no key)."""

from __future__ import annotations

from importlib.metadata import version
from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import SQLAlchemyError

from service.schemas import Health
from service.store.db import database_answers

router = APIRouter(tags=["health"])

#: The installed distribution's version (pyproject.toml is its one source).
VERSION = version("iasmon")


@router.get(
    "/health",
    operation_id="health",
    response_model=Health,
    responses={
        503: {"model": Health, "description": "The database does not answer, or the store is full"}
    },
)
def health(request: Request) -> Health | JSONResponse:
    """``ok`` when the service runs, the database answers and the trace store takes files.

    ``store`` is ``full`` below ``IASMON_STORE_MIN_FREE_BYTES`` of free space and
    ``unavailable`` when its directory cannot be written; either is ``degraded`` (503).
    """
    database: Literal["ok", "unavailable"] = "ok"
    try:
        with request.app.state.sessions() as session:
            database_answers(session=session)
    except SQLAlchemyError:
        database = "unavailable"
    store = request.app.state.store.health(request.app.state.settings.store_min_free_bytes)
    ok = database == "ok" and store == "ok"
    body = Health(status="ok" if ok else "degraded", database=database, store=store, version=VERSION)
    if not ok:
        return JSONResponse(body.model_dump(), status_code=503)
    return body
