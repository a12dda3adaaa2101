"""A pooled PostgreSQL connection whose pre-ping fails in any way is replaced, not an error.

Truth: the backend's own process id (``pg_backend_pid()``) before and after a checkout whose ping
raises psycopg's ``ProgrammingError`` — what psycopg raises when a backend killed during the ping's
``SELECT 1`` leaves the connection unable to switch autocommit back; the same ping on an engine
without the handler raises it.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from sqlalchemy import Engine, create_engine, text

from service.store.db import make_engine
from tests.service.conftest import FreshDatabase, fresh_database

psycopg = pytest.importorskip("psycopg")

CUT = "can't change 'autocommit' now: connection in transaction status ACTIVE"


@pytest.fixture
def pg(tmp_path: Any) -> Iterator[FreshDatabase]:
    db = fresh_database("postgres", tmp_path)
    try:
        yield db
    finally:
        db.drop()


def _pid(engine: Engine) -> int:
    with engine.connect() as conn:
        return int(conn.execute(text("SELECT pg_backend_pid()")).scalar_one())


def _fail_first_ping(engine: Engine, monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    ping = engine.dialect.do_ping

    def cut(dbapi_connection: Any) -> bool:
        calls.append(1)
        if len(calls) == 1:
            raise psycopg.ProgrammingError(CUT)
        return ping(dbapi_connection)

    monkeypatch.setattr(engine.dialect, "do_ping", cut)
    return calls


def test_a_ping_that_fails_gives_a_new_connection(pg: FreshDatabase, monkeypatch: pytest.MonkeyPatch) -> None:
    engine = make_engine(pg.url)
    try:
        before = _pid(engine)
        calls = _fail_first_ping(engine, monkeypatch)
        after = _pid(engine)  # the pooled connection's ping fails: a new one answers
        assert calls == [1] and after != before
        assert _pid(engine) == after  # and is pooled as any other
    finally:
        engine.dispose()


def test_without_the_handler_the_same_ping_is_an_error(pg: FreshDatabase, monkeypatch: pytest.MonkeyPatch) -> None:
    engine = create_engine(pg.url, pool_pre_ping=True)
    try:
        _pid(engine)
        _fail_first_ping(engine, monkeypatch)
        with pytest.raises(Exception, match="can't change 'autocommit' now"):
            _pid(engine)
    finally:
        engine.dispose()
