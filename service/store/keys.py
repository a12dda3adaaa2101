"""API keys: generation, hashed storage, roles.

A key is ``iasmon_`` followed by 43 URL-safe characters (256 random bits). Only
its SHA-256 is stored — a slow password hash buys nothing for a key of that
entropy — plus a short prefix to recognise it in listings. Roles are ordered:
``reader`` (GET) < ``writer`` (uploads, baselines) < ``admin`` (keys,
maintenance); a key may do what its role and every lower role may.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from typing import Literal, cast

from sqlalchemy import bindparam, func, select
from sqlalchemy.orm import Session

from service.errors import Conflict, Forbidden, NotFound, Unauthorized
from service.store.models import ROLES, ApiKey, utcnow
from service.store.sessions import end_key_sessions

__all__ = [
    "KEY_PREFIX",
    "KEY_PREFIX_LENGTH",
    "Caller",
    "IssuedKey",
    "Role",
    "authenticate",
    "caller_of",
    "create_key",
    "ensure_admin_key",
    "hash_key",
    "key_holds_role",
    "list_keys",
    "require_role",
    "revoke_key",
]

Role = Literal["reader", "writer", "admin"]
KEY_PREFIX = "iasmon_"
#: Characters of a key shown and stored in the clear (its prefix: listings, audit, the sign-in limit).
KEY_PREFIX_LENGTH = 12
_RANK = {role: i for i, role in enumerate(ROLES)}


@dataclass(frozen=True)
class Caller:
    """Who made a request: the id, role and shown prefix of the API key it carried (no row, no secret)."""

    id: int
    role: Role
    prefix: str


@dataclass(frozen=True)
class IssuedKey:
    """A key just created: the secret is available here and nowhere else, once."""

    record: ApiKey
    secret: str


def hash_key(secret: str) -> str:
    """SHA-256 hex digest of an API key."""
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def create_key(*, session: Session, role: Role, name: str = "") -> IssuedKey:
    """Create a key of ``role`` (the caller commits).

    Parameters
    ----------
    session : Session
        Session inside a transaction.
    role : {"reader", "writer", "admin"}
        Role of the new key.
    name : str
        Free label shown in listings.
    """
    if role not in _RANK:
        raise ValueError(f"unknown role {role!r}; expected one of {', '.join(ROLES)}")
    secret = KEY_PREFIX + secrets.token_urlsafe(32)
    record = ApiKey(name=name, role=role, prefix=secret[:KEY_PREFIX_LENGTH], key_hash=hash_key(secret))
    session.add(record)
    session.flush()
    return IssuedKey(record=record, secret=secret)


#: :func:`authenticate`'s query (every request's), built once: its construction and cache key cost more
#: than the database's answer.
_BY_HASH = select(ApiKey).where(ApiKey.key_hash == bindparam("key_hash"))


def authenticate(*, session: Session, secret: str | None) -> ApiKey:
    """The active key matching ``secret``; :class:`Unauthorized` otherwise."""
    if not secret:
        raise Unauthorized("an API key is required in the X-API-Key header", field="X-API-Key")
    if len(secret) > 200:
        raise Unauthorized("unknown API key", field="X-API-Key")
    key = session.scalars(_BY_HASH, {"key_hash": hash_key(secret)}).one_or_none()
    if key is None or key.revoked_at is not None:
        raise Unauthorized("unknown or revoked API key", field="X-API-Key")
    return key


def list_keys(*, session: Session) -> list[ApiKey]:
    """Every key, in the order they were issued."""
    return list(session.scalars(select(ApiKey).order_by(ApiKey.id)))


def key_holds_role(*, session: Session, key_id: int, role: str) -> bool:
    """True if the key ``key_id`` exists, is not revoked and still has ``role`` (a signed-in session's check)."""
    key = session.get(ApiKey, key_id)
    return key is not None and key.revoked_at is None and key.role == role


def caller_of(key: ApiKey) -> Caller:
    """The caller a key row stands for."""
    return Caller(id=key.id, role=cast(Role, key.role), prefix=key.prefix)


def require_role(key: ApiKey | Caller, role: Role) -> None:
    """Raise :class:`Forbidden` unless ``key`` has ``role`` or a higher one."""
    if _RANK[key.role] < _RANK[role]:
        raise Forbidden(f"this operation needs the {role} role; the key has {key.role}")


def active_key_count(*, session: Session, role: Role | None = None) -> int:
    """Number of keys not revoked (of ``role`` if given)."""
    stmt = select(func.count()).select_from(ApiKey).where(ApiKey.revoked_at.is_(None))
    if role is not None:
        stmt = stmt.where(ApiKey.role == role)
    return int(session.scalar(stmt) or 0)


def ensure_admin_key(*, session: Session) -> IssuedKey | None:
    """On a database without any key, create an admin key and return it (else None)."""
    if session.scalar(select(func.count()).select_from(ApiKey)):
        return None
    return create_key(session=session, role="admin", name="bootstrap")


def revoke_key(*, session: Session, key_id: int) -> ApiKey:
    """Revoke a key; refuses to revoke the last active admin key."""
    key = session.get(ApiKey, key_id)
    if key is None:
        raise NotFound(f"no API key with id {key_id}")
    if key.revoked_at is not None:
        return key
    if key.role == "admin" and active_key_count(session=session, role="admin") <= 1:
        raise Conflict("refusing to revoke the last active admin key")
    key.revoked_at = utcnow()
    end_key_sessions(session=session, key_id=key.id)  # its web sessions end with it
    return key
