"""One handler that turns every error into an RFC 9457 problem response.

Body: ``{"type", "title", "status", "detail", "code", "field"}`` with media type
``application/problem+json``. Sources: :class:`service.errors.ServiceError`, the
libraries' :class:`~diagnostics.errors.DiagnosticsError` and
:class:`~simulator.errors.SimulatorError` (their ``code`` attribute is kept; bad
input → 422, a size limit → 413), request validation, unknown routes and
methods, and — as a last resort, logged — anything else (500).
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from diagnostics import DiagnosticsError
from service.errors import ServiceError
from simulator import SimulatorError

__all__ = ["PROBLEM_MEDIA_TYPE", "Problem", "install_problem_handlers", "problem_responses"]

log = logging.getLogger(__name__)

PROBLEM_MEDIA_TYPE = "application/problem+json"

_TITLES = {
    400: "Bad request",
    401: "Unauthorized",
    403: "Forbidden",
    404: "Not found",
    405: "Method not allowed",
    409: "Conflict",
    410: "Gone",
    413: "Payload too large",
    415: "Unsupported media type",
    422: "Invalid input",
    429: "Too many requests",
    500: "Internal server error",
    503: "Service unavailable",
    507: "Insufficient storage",
}

#: Library error codes that mean "too big" rather than "unprocessable".
_SIZE_CODES = frozenset({"too-large", "file-too-large", "trace-too-large", "payload-too-large"})


class Problem(BaseModel):
    """An error response (RFC 9457 problem details)."""

    type: str = Field(description="URI reference naming the problem kind")
    title: str = Field(description="Short summary of the problem kind")
    status: int = Field(description="HTTP status code")
    detail: str = Field(description="What was wrong with this request")
    code: str = Field(description="Machine-readable problem code")
    field: str | None = Field(default=None, description="The request field at fault")


def problem_response(
    status: int,
    code: str,
    detail: str,
    *,
    field: str | None = None,
    title: str | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    """Build a problem response."""
    body = Problem(
        type=f"/problems/{code}",
        title=title or _TITLES.get(status, "Error"),
        status=status,
        detail=detail,
        code=code,
        field=field,
    )
    return JSONResponse(
        body.model_dump(), status_code=status, media_type=PROBLEM_MEDIA_TYPE, headers=headers
    )


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries declaring a problem body for each status."""
    return {
        s: {
            "model": Problem,
            "description": _TITLES.get(s, "Error"),
            "content": {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
        }
        for s in statuses
    }


def _library_status(code: str) -> int:
    return 413 if code in _SIZE_CODES else 422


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
            _library_status(code),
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
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(500, "internal-error", "an unexpected error occurred")


def install_problem_handlers(app: FastAPI) -> None:
    """Route every error class through the one problem handler."""
    for cls in (
        ServiceError,
        DiagnosticsError,
        SimulatorError,
        RequestValidationError,
        StarletteHTTPException,
        Exception,
    ):
        app.add_exception_handler(cls, _handle)
