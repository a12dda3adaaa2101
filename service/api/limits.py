"""Body limits for every route, enforced before and while the body streams in.

:class:`BodyLimit` is a pure ASGI middleware. It picks a request's limit — the
upload limit for ``POST /api/v1/recordings`` and the web page's upload
(``POST /ui/assets/{asset}/recordings``), ``max_json_bytes`` for any other
request carrying an API key or a web session cookie, and the smallest,
``max_anonymous_bytes``, for a request with neither — refuses a declared ``Content-Length`` above it with 413
before anything is read, and counts the bytes of every ``receive()`` so that a
body without (or lying about) its length is cut off at the limit. Nothing can
make the service buffer more than the limit before the key is checked.

An answer sent before the request's whole body was read (a refusal, or an upload answered from
its declared digest before its body: ``Expect: 100-continue``) says ``Connection: close``: the
client may or may not send the rest, so the connection cannot carry another request (RFC 9110
§10.1.1, RFC 9112 §9.6); uvicorn then closes it after the answer.
"""

from __future__ import annotations

import json
import re
from typing import Any

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.config import SESSION_COOKIE, Settings

__all__ = ["UPLOAD_PATH", "BodyLimit", "BodyTooLarge", "document_body_limit"]

#: The API's streamed upload route: its limit is ``Settings.max_upload_bytes``.
UPLOAD_PATH = "/api/v1/recordings"
#: Every streamed upload route: the API's and the asset page's form.
_UPLOAD_PATHS = re.compile(r"/api/v1/recordings|/ui/assets/[^/]+/recordings")


class BodyTooLarge(HTTPException):
    """Raised from ``receive()`` once the body passes the request's limit (413)."""

    def __init__(self, limit: int):
        super().__init__(413, f"the request body exceeds the limit of {limit} bytes")
        self.limit = limit


def _is_upload(scope: Scope) -> bool:
    return scope.get("method") == "POST" and _UPLOAD_PATHS.fullmatch(str(scope.get("path", "")).rstrip("/")) is not None


def _has_credentials(headers: dict[bytes, bytes]) -> bool:
    """An API key, or the web UI's session cookie (checked by the route, as a key is)."""
    return bool(headers.get(b"x-api-key")) or f"{SESSION_COOKIE}=".encode() in headers.get(b"cookie", b"")


def _problem(limit: int, declared: int | None, field: str | None) -> bytes:
    detail = (
        f"the request body declares {declared} bytes; the limit is {limit}"
        if declared is not None
        else f"the request body exceeds the limit of {limit} bytes"
    )
    body = {
        "type": "/problems/payload-too-large",
        "title": "Payload too large",
        "status": 413,
        "detail": detail,
        "code": "payload-too-large",
        "field": field,
    }
    return json.dumps(body).encode()


class BodyLimit:
    """ASGI middleware limiting request bodies (see the module docstring).

    Parameters
    ----------
    app : ASGI app
        The application wrapped.
    settings : Settings
        Source of the three limits.
    """

    def __init__(self, app: ASGIApp, settings: Settings):
        self.app = app
        self.settings = settings

    def _settings(self, scope: Scope) -> Settings:
        # The running app's settings (app.state.settings, set on start) win.
        state = getattr(scope.get("app"), "state", None)
        current = getattr(state, "settings", None)
        return current if isinstance(current, Settings) else self.settings

    def limit_for(self, scope: Scope) -> int:
        """The body limit of a request, bytes."""
        settings = self._settings(scope)
        headers = dict(scope.get("headers") or [])
        if not _has_credentials(headers):
            return settings.max_anonymous_bytes
        if _is_upload(scope):
            return settings.max_upload_bytes
        return settings.max_json_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limit_for(scope)
        declared_raw = dict(scope.get("headers") or []).get(b"content-length")
        declared: int | None = None
        if declared_raw is not None:
            try:
                declared = int(declared_raw)
            except ValueError:
                declared = None
        if declared is not None and declared > limit:
            await self._refuse(send, limit, declared, scope)
            return
        received = 0
        started = False
        # a request with a body (declared, or chunked) until its last piece has been received
        unread = bool(declared) or (declared is None and b"transfer-encoding" in dict(scope.get("headers") or []))

        async def limited_receive() -> Message:
            nonlocal received, unread
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
                if not message.get("more_body", False):
                    unread = False
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                if unread:
                    message = _closing(message)
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except BodyTooLarge:
            if started:
                raise
            await self._refuse(send, limit, None, scope)

    @staticmethod
    async def _refuse(send: Send, limit: int, declared: int | None, scope: Scope) -> None:
        body = _problem(limit, declared, "file" if _is_upload(scope) else None)
        headers: list[Any] = [
            (b"content-type", b"application/problem+json"),
            (b"content-length", str(len(body)).encode()),
            (b"connection", b"close"),
        ]
        await send({"type": "http.response.start", "status": 413, "headers": headers})
        await send({"type": "http.response.body", "body": body})


def _closing(start: Message) -> Message:
    """The ``http.response.start`` message ``start`` with ``Connection: close`` (unless it says so already)."""
    headers = list(start.get("headers", []))
    if not any(name.lower() == b"connection" for name, _ in headers):
        headers.append((b"connection", b"close"))
    return {**start, "headers": headers}


def document_body_limit(app: Any) -> None:
    """Declare the 413 problem of :class:`BodyLimit` on every operation that takes a body.

    The middleware refuses any body over its request's limit (an anonymous request's is
    8 KiB), so every such operation can answer 413; the OpenAPI document says so.
    """
    build = app.openapi

    def openapi() -> dict[str, Any]:
        cached: dict[str, Any] | None = app.openapi_schema
        if cached is not None:
            return cached
        schema: dict[str, Any] = build()
        for item in schema.get("paths", {}).values():
            for op in item.values():
                if isinstance(op, dict) and "requestBody" in op:
                    op.setdefault("responses", {}).setdefault("413", {
                        "description": "Payload too large",
                        "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}},
                    })
        app.openapi_schema = schema
        return schema

    app.openapi = openapi
