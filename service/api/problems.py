"""One handler that turns every error into an RFC 9457 problem response.

Body: :class:`service.intake.problems.Problem` (``{"type", "title", "status", "detail", "code",
"field"}``, ``application/problem+json``). Sources: :class:`service.errors.ServiceError`, the
libraries' :class:`~diagnostics.errors.DiagnosticsError` and
:class:`~simulator.errors.SimulatorError` (their ``code`` attribute is kept; bad
input → 422, a size limit → 413), request validation, unknown routes and
methods, a database whose disk is full (507, ``storage-full``), transient database faults
(503 ``database-unavailable`` with ``Retry-After``: :func:`service.store.db.transient_error`),
and — as a last resort, logged — anything else (500).
"""

from __future__ import annotations

import logging
import re
import time
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from diagnostics import DiagnosticsError
from service.errors import ServiceError
from service.intake.problems import PROBLEM_MEDIA_TYPE, PROBLEM_TITLES, Problem, library_status, problem_response
from service.store.db import DatabaseError, is_disk_full, transient_error, unavailable
from simulator import SimulatorError

__all__ = ["install_problem_handlers", "problem_responses"]

log = logging.getLogger(__name__)

def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries declaring a problem body for each status."""
    return {
        s: {
            "model": Problem,
            "description": PROBLEM_TITLES.get(s, "Error"),
            "content": {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
        }
        for s in statuses
    }


def _loc_field(loc: tuple[Any, ...] | list[Any]) -> str | None:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "cookie")]
    return ".".join(parts) or None


def _scrub(request: Request, detail: str) -> str:
    """``detail`` without paths into the trace store (a last line of defence)."""
    settings = getattr(request.app.state, "settings", None)
    root = getattr(settings, "trace_dir", None)
    if root is None:
        return detail
    for prefix in {str(Path(root)), str(Path(root).resolve())}:
        detail = re.sub(re.escape(prefix) + r"[^\s:'\"]*", "<trace store>", detail)
    return detail


async def _handle(request: Request, exc: Exception) -> JSONResponse:
    if isinstance(exc, ServiceError):
        headers = {"WWW-Authenticate": "ApiKey"} if exc.status == 401 else None
        if (retry := getattr(exc, "retry_after_s", None)) is not None:
            headers = {"Retry-After": str(retry)}
        return problem_response(
            exc.status,
            exc.code,
            _scrub(request, exc.detail),
            field=exc.field,
            title=exc.title,
            headers=headers,
        )
    if isinstance(exc, DiagnosticsError | SimulatorError):
        code = str(getattr(exc, "code", "") or "invalid-input")
        return problem_response(
            library_status(code),
            code,
            _scrub(request, str(exc) or exc.__class__.__name__),
            field=getattr(exc, "field", None),
        )
    if isinstance(exc, RequestValidationError):
        errors = exc.errors()
        first = errors[0] if errors else {}
        field = _loc_field(first.get("loc", ()))
        msgs = "; ".join(
            f"{_loc_field(e.get('loc', ())) or 'request'}: {e.get('msg', 'invalid')}"
            for e in errors[:5]
        )
        return problem_response(422, "invalid-input", msgs or "invalid request", field=field)
    if isinstance(exc, StarletteHTTPException) and exc.status_code == 405:
        allow = ", ".join(allowed_methods(request))
        return problem_response(405, "method-not-allowed",
                                f"{request.method} is not allowed on {request.url.path}; it takes {allow}",
                                headers={"Allow": allow})
    if isinstance(exc, StarletteHTTPException):
        code = {
            400: "bad-request",
            404: "not-found",
            405: "method-not-allowed",
            413: "payload-too-large",
        }.get(exc.status_code, "http-error")
        return problem_response(
            exc.status_code, code, str(exc.detail), headers=getattr(exc, "headers", None)
        )
    if transient_error(exc):  # a lost connection, a lock held too long: the client may retry
        log.warning("database fault on %s %s: %s", request.method, request.url.path, exc)
        busy = unavailable()
        return problem_response(busy.status, busy.code, busy.detail, title=busy.title,
                                headers={"Retry-After": str(busy.retry_after_s)})
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(500, "internal-error", "an unexpected error occurred")


async def _database_error(request: Request, exc: Exception) -> JSONResponse:
    """A full database disk answers 507 like a full trace store; any other database error is answered as
    every other error is (a transient fault 503, anything else 500)."""
    if not is_disk_full(exc):
        return await _handle(request, exc)
    # nothing was written (the transaction rolled back); /health reports it for a while
    request.app.state.database_full_at = time.monotonic()
    log.error("database full on %s %s: %s", request.method, request.url.path, exc)
    return problem_response(507, "storage-full",
                            "the database cannot take the data: its disk is full; nothing was stored")


#: Methods probed for the ``Allow`` header of a 405.
_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")


def allowed_methods(request: Request) -> list[str]:
    """Every method some route of the app takes on this request's path (the ``Allow`` header).

    Starlette answers 405 from the first route whose path matched and names only its methods;
    a path served by several routes (GET and DELETE of ``/recordings/{id}``) takes them all.
    Each method is tried against the app's routes as the router would (a full match).
    """
    allowed = []
    for method in _METHODS:
        scope = {**request.scope, "method": method}
        if any(route.matches(scope)[0] is Match.FULL for route in request.app.router.routes):
            allowed.append(method)
    return allowed


def install_problem_handlers(app: FastAPI) -> None:
    """Route every error class through the one problem handler."""
    for cls in (
        ServiceError,
        DiagnosticsError,
        SimulatorError,
        RequestValidationError,
        StarletteHTTPException,
        DatabaseError,  # its own class: a 503 is an answer, not an error the server re-raises
        Exception,
    ):
        app.add_exception_handler(cls, _handle)
    app.add_exception_handler(OperationalError, _database_error)
