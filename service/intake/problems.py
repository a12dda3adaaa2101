"""RFC 9457 problem bodies: the one error shape of the API and the web pages.

Body: ``{"type", "title", "status", "detail", "code", "field"}`` with media type
``application/problem+json`` (:func:`problem_response`). The API's handler of every
error class is :func:`service.api.problems.install_problem_handlers`; the web pages
answer their script's requests (the upload) with the same bodies.
"""

from __future__ import annotations

from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from service.errors import ServiceError

__all__ = ["PROBLEM_MEDIA_TYPE", "PROBLEM_TITLES", "Problem", "library_status", "problem_for", "problem_response"]

PROBLEM_MEDIA_TYPE = "application/problem+json"

#: The title of each status a problem body may carry.
PROBLEM_TITLES = {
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


def library_status(code: str) -> int:
    """The HTTP status of a library error's code: 413 for a size limit, else 422."""
    return 413 if code in _SIZE_CODES else 422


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
        title=title or PROBLEM_TITLES.get(status, "Error"),
        status=status,
        detail=detail,
        code=code,
        field=field,
    )
    return JSONResponse(
        body.model_dump(), status_code=status, media_type=PROBLEM_MEDIA_TYPE, headers=headers
    )


def problem_for(exc: ServiceError) -> JSONResponse:
    """The problem response of a service error (its status, code, field and title; ``Retry-After`` of a 503)."""
    retry = getattr(exc, "retry_after_s", None)
    headers = {"Retry-After": str(retry)} if retry is not None else None
    return problem_response(exc.status, exc.code, exc.detail, field=exc.field, title=exc.title, headers=headers)
