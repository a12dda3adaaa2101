"""Column types of the revisions, frozen; the models use them too.

A migration is a frozen file: it imports nothing from the live code (the models may
change; a revision that ran must keep meaning what it meant). So the column types the
revisions name live here, beside them, and :mod:`service.store.models` takes them from
here. Never edit a type once a revision uses it; a changed type is a new class beside
the old one.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import DateTime, Dialect, TypeDecorator

__all__ = ["UTCDateTime"]


class UTCDateTime(TypeDecorator[dt.datetime]):
    """A timestamp stored as UTC and always read back timezone-aware (revisions 0001 on).

    PostgreSQL keeps ``timestamptz``; SQLite stores naive UTC text. A naive value on the
    way in is refused (it would be ambiguous).
    """

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: dt.datetime | None, dialect: Dialect) -> Any:
        if value is None:
            return None
        if value.tzinfo is None or value.utcoffset() is None:
            raise ValueError("timestamps must be timezone-aware")
        value = value.astimezone(dt.UTC)
        if dialect.name == "sqlite":
            return value.replace(tzinfo=None)
        return value

    def process_result_value(self, value: dt.datetime | None, dialect: Dialect) -> Any:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=dt.UTC)
        return value.astimezone(dt.UTC)
