"""Signed, expiring session cookies and CSRF tokens of the web UI (stdlib ``hmac`` only).

A session token is ``base64url(JSON payload) "." base64url(HMAC-SHA256(payload))``
under ``IASMON_SESSION_SECRET``; the payload holds the API key's id and role, the
expiry (Unix seconds), the session's CSRF token and the id of its row on the server
(:mod:`service.store.sessions`: sign-out and key revocation end it there, at once). The cookie is HttpOnly,
SameSite=Strict, and Secure in production. Every form carries the CSRF token
(``csrf_token`` field or ``X-CSRF-Token`` header), compared in constant time;
the sign-in form, which has no session yet, uses a double-submit cookie.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import hmac
import json
import secrets
import time
from dataclasses import dataclass

__all__ = ["UiSession", "csrf_ok", "new_csrf", "read_token", "sign_token"]


@dataclass(frozen=True)
class UiSession:
    """A signed-in person: the API key they signed in with, its role, expiry and CSRF token."""

    key_id: int
    role: str
    expires_at: int
    csrf: str
    #: Id of the session's row on the server (``ui_sessions``); empty opens nothing.
    sid: str = ""


def _b64(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).decode().rstrip("=")


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


def _mac(secret: str, payload: bytes) -> bytes:
    return hmac.new(secret.encode(), b"iasmon-session:" + payload, hashlib.sha256).digest()


def new_csrf() -> str:
    """A fresh random CSRF token."""
    return secrets.token_urlsafe(24)


def sign_token(secret: str, session: UiSession) -> str:
    """The cookie value of ``session``.

    Examples
    --------
    >>> s = UiSession(key_id=1, role="reader", expires_at=2**40, csrf="t")
    >>> read_token("k", sign_token("k", s)) == s, read_token("other", sign_token("k", s))
    (True, None)
    """
    payload = json.dumps({"k": session.key_id, "r": session.role, "e": session.expires_at, "c": session.csrf,
                          "s": session.sid}, separators=(",", ":")).encode()
    return f"{_b64(payload)}.{_b64(_mac(secret, payload))}"


def read_token(secret: str, token: str | None, *, now: float | None = None) -> UiSession | None:
    """The session of a cookie value, or None if it is absent, forged, malformed or expired."""
    if not token or len(token) > 1000 or token.count(".") != 1:
        return None
    body, mac = token.split(".")
    try:
        payload = _unb64(body)
        given = _unb64(mac)
    except (binascii.Error, ValueError):
        return None
    if not hmac.compare_digest(given, _mac(secret, payload)):
        return None
    try:
        obj = json.loads(payload)
        s = UiSession(key_id=int(obj["k"]), role=str(obj["r"]), expires_at=int(obj["e"]), csrf=str(obj["c"]),
                      sid=str(obj.get("s", "")))
    except (ValueError, KeyError, TypeError):
        return None
    if s.expires_at <= (time.time() if now is None else now):
        return None
    return s


def csrf_ok(expected: str | None, given: str | None) -> bool:
    """Whether a submitted CSRF token matches (constant time; empty never matches)."""
    return bool(expected) and bool(given) and hmac.compare_digest(str(expected), str(given))
