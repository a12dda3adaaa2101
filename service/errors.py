"""Domain exceptions of the service layer.

Each carries the HTTP status and a machine-readable ``code``; the one problem
handler in :mod:`service.api.problems` turns them (and the libraries' domain errors)
into ``application/problem+json`` bodies. Nothing here knows about FastAPI.
"""

from __future__ import annotations

__all__ = [
    "BadRequest",
    "Conflict",
    "Forbidden",
    "InsufficientStorage",
    "InvalidInput",
    "NotFound",
    "OutcomeUnknown",
    "PayloadTooLarge",
    "ServiceError",
    "ServiceUnavailable",
    "TraceMissing",
    "Unauthorized",
    "UnsupportedMediaType",
]


class ServiceError(Exception):
    """Base class: a request the service refuses, with a status and a problem code.

    Parameters
    ----------
    detail : str
        Human-readable explanation naming what was wrong.
    field : str, optional
        The request field at fault (``"file"``, ``"sample_rate_hz"``, ...).
    code : str, optional
        Machine-readable problem code; the class default when omitted.
    """

    status: int = 400
    code: str = "bad-request"
    title: str = "Bad request"

    def __init__(self, detail: str, *, field: str | None = None, code: str | None = None):
        super().__init__(detail)
        self.detail = detail
        self.field = field
        if code is not None:
            self.code = code


class BadRequest(ServiceError):
    """The request itself is malformed (e.g. a broken multipart body)."""


class InvalidInput(ServiceError):
    """A field is present but its value cannot be used."""

    status = 422
    code = "invalid-input"
    title = "Invalid input"


class Unauthorized(ServiceError):
    """No API key, or an unknown or revoked one."""

    status = 401
    code = "unauthorized"
    title = "Unauthorized"


class Forbidden(ServiceError):
    """The API key's role does not allow the operation."""

    status = 403
    code = "forbidden"
    title = "Forbidden"


class NotFound(ServiceError):
    """The addressed resource does not exist."""

    status = 404
    code = "not-found"
    title = "Not found"


class Conflict(ServiceError):
    """The request conflicts with the current state (duplicate name, last admin key)."""

    status = 409
    code = "conflict"
    title = "Conflict"


class TraceMissing(ServiceError):
    """A recording's raw trace is no longer in the trace store."""

    status = 410
    code = "trace-missing"
    title = "Trace missing"


class PayloadTooLarge(ServiceError):
    """The upload exceeds the configured limit."""

    status = 413
    code = "payload-too-large"
    title = "Payload too large"


class UnsupportedMediaType(ServiceError):
    """The request body is not of the media type the operation takes."""

    status = 415
    code = "unsupported-media-type"
    title = "Unsupported media type"


class InsufficientStorage(ServiceError):
    """The trace store cannot take the upload (its filesystem is full or read-only)."""

    status = 507
    code = "insufficient-storage"
    title = "Insufficient storage"


class ServiceUnavailable(ServiceError):
    """The service cannot take more work now; retry after ``retry_after_s`` seconds.

    Parameters
    ----------
    retry_after_s : int
        Sent as the ``Retry-After`` header, s.
    """

    status = 503
    code = "unavailable"
    title = "Service unavailable"

    def __init__(self, detail: str, *, retry_after_s: int = 60, field: str | None = None,
                 code: str | None = None):
        super().__init__(detail, field=field, code=code)
        self.retry_after_s = int(retry_after_s)


class OutcomeUnknown(ServiceUnavailable):
    """The database connection was lost around a commit and the outcome could not be read back.

    A file placed for that commit is kept (a row may refer to it; the orphan sweep removes it
    after its grace period if none does). The same request again is safe: an upload's bytes
    identify it, so a retry answers the stored recording if the commit did happen.
    """

    code = "database-unavailable"
