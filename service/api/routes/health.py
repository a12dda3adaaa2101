"""Health: liveness plus a database round trip (open, no key)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError

from service.schemas import Health

router = APIRouter(tags=["health"])

VERSION = "0.1.0"


@router.get(
    "/health",
    operation_id="health",
    response_model=Health,
    responses={503: {"model": Health, "description": "The database does not answer"}},
)
def health(request: Request) -> Health | JSONResponse:
    """``ok`` when the service runs and the database answers."""
    try:
        with request.app.state.sessions() as session:
            session.execute(text("SELECT 1"))
    except SQLAlchemyError:
        body = Health(status="degraded", database="unavailable", version=VERSION)
        return JSONResponse(body.model_dump(), status_code=503)
    return Health(status="ok", database="ok", version=VERSION)
