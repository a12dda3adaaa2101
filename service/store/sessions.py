"""Web sessions kept on the server, and the sign-in rate limit's failures.

A sign-in opens a :class:`~service.store.models.WebSession` row; the signed cookie carries its
id, and a page opens only while the row is neither ended (sign-out, the key revoked) nor past
its expiry, so an old cookie stops working at once. Every refused sign-in is a
:class:`~service.store.models.LoginFailure` of the client address and of the key prefix tried;
more than the allowed failures of either within the window refuse further sign-ins (429)
until the oldest one leaves the window.
"""

from __future__ import annotations

import datetime as dt
import math
import secrets

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from service.store.models import ApiKey, LoginFailure, WebSession, utcnow

__all__ = [
    "end_key_sessions",
    "end_session",
    "login_retry_after_s",
    "open_session",
    "record_login_failure",
    "session_is_open",
]


def open_session(*, session: Session, key_id: int, max_age_s: int) -> str:
    """A new session of key ``key_id`` lasting ``max_age_s`` seconds; its id (the caller commits)."""
    sid = secrets.token_urlsafe(32)
    now = utcnow()
    session.add(WebSession(id=sid, key_id=key_id, created_at=now, expires_at=now + dt.timedelta(seconds=max_age_s)))
    session.flush()
    return sid


def session_is_open(*, session: Session, sid: str, key_id: int, role: str) -> bool:
    """True if ``sid`` is a session of ``key_id``, not ended, not expired, and the key is active with ``role``."""
    if not sid or len(sid) > 64:
        return False
    row = session.get(WebSession, sid)
    if row is None or row.key_id != key_id or row.ended_at is not None or row.expires_at <= utcnow():
        return False
    key = session.get(ApiKey, key_id)
    return key is not None and key.revoked_at is None and key.role == role


def end_session(*, session: Session, sid: str) -> None:
    """End one session (sign-out); nothing if it is unknown or ended already."""
    session.execute(update(WebSession).where(WebSession.id == sid, WebSession.ended_at.is_(None))
                    .values(ended_at=utcnow()))


def end_key_sessions(*, session: Session, key_id: int) -> int:
    """End every open session of a key (it was revoked); how many."""
    res = session.execute(update(WebSession).where(WebSession.key_id == key_id, WebSession.ended_at.is_(None))
                          .values(ended_at=utcnow()))
    return int(getattr(res, "rowcount", 0) or 0)


def record_login_failure(*, session: Session, client: str, key_prefix: str, window_s: float) -> None:
    """Count one refused sign-in; failures older than the window (s) are forgotten (the caller commits)."""
    now = utcnow()
    session.execute(delete(LoginFailure).where(LoginFailure.at < now - dt.timedelta(seconds=window_s)))
    session.add(LoginFailure(at=now, client=client[:100], key_prefix=key_prefix[:20]))


def login_retry_after_s(
    *, session: Session, client: str, key_prefix: str, max_failures: int, window_s: float
) -> int | None:
    """Seconds until a sign-in from ``client`` with a key starting ``key_prefix`` may be tried again,
    or None if it may be tried now.

    Refused while ``max_failures`` or more failures of the client address, or of the key prefix,
    lie within the last ``window_s`` seconds; the wait is until enough of them have left it.
    """
    now = utcnow()
    since = now - dt.timedelta(seconds=window_s)
    waits: list[float] = []
    for cond in (LoginFailure.client == client[:100], LoginFailure.key_prefix == key_prefix[:20]):
        n = int(session.scalar(select(func.count()).select_from(LoginFailure)
                               .where(cond, LoginFailure.at >= since)) or 0)
        if n < max_failures:
            continue
        # the (n - max_failures + 1)-th oldest failure in the window must leave it
        at = session.scalar(select(LoginFailure.at).where(cond, LoginFailure.at >= since)
                            .order_by(LoginFailure.at).offset(n - max_failures).limit(1))
        if at is not None:
            waits.append((at + dt.timedelta(seconds=window_s) - now).total_seconds())
    if not waits:
        return None
    return max(1, math.ceil(max(waits)))

