"""Secrets shared by every process on one database, generated once (:func:`shared_secret`).

A secret that each process drew for itself (the web UI's session key used to be one)
breaks as soon as two API processes serve the same users: a cookie signed by one is
refused by the other. The first process to need it inserts a random value; the
insert does nothing when another process won the race, and everyone reads the row.
"""

from __future__ import annotations

import secrets

from sqlalchemy import select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from service.store.models import InstanceSecret, utcnow

__all__ = ["shared_secret"]


def shared_secret(*, session: Session, name: str, nbytes: int = 32) -> str:
    """The secret ``name`` of this database, created (``nbytes`` random bytes, URL-safe
    base64) by whichever process asks first; commit the session to keep a new one.
    """
    dialect = session.get_bind().dialect.name
    insert = pg_insert if dialect == "postgresql" else sqlite_insert
    stmt = insert(InstanceSecret).values(name=name, value=secrets.token_urlsafe(nbytes), created_at=utcnow())
    session.execute(stmt.on_conflict_do_nothing(index_elements=["name"]))
    return str(session.scalars(select(InstanceSecret.value).where(InstanceSecret.name == name)).one())
