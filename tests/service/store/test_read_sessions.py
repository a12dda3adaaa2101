"""A session that only read commits on leaving ``with``; one that wrote (or may have) is rolled back as before.

Truth: the database's own record. PostgreSQL's ``pg_prepared_statements`` (the statements the
connection holds prepared: psycopg prepares a statement after five runs on a connection and
forgets them all at a ROLLBACK); the rows another session finds after a session that wrote but did
not commit; and the transaction ends SQLAlchemy's connection events report.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import Engine, event, func, select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from service.store.db import database_answers, make_engine, make_session_factory, migrate
from service.store.keys import authenticate, create_key
from service.store.models import ApiKey
from tests.service.conftest import FreshDatabase


@pytest.fixture
def engine(fresh_db: FreshDatabase) -> Iterator[Engine]:
    # one pooled connection: every session of a test runs on the same one
    engine = make_engine(fresh_db.url, pool_size=1, max_overflow=0)
    migrate(engine)
    yield engine
    engine.dispose()


def _ends(engine: Engine) -> list[str]:
    """The ends of the engine's transactions from now on, in order (``commit`` or ``rollback``)."""
    ends: list[str] = []
    event.listen(engine, "commit", lambda conn: ends.append("commit"))
    event.listen(engine, "rollback", lambda conn: ends.append("rollback"))
    return ends


def _key_count(sessions: sessionmaker[Session]) -> int:
    with sessions() as s:
        return int(s.scalar(select(func.count()).select_from(ApiKey)) or 0)


def test_a_read_commits_and_a_write_nobody_committed_is_rolled_back(engine: Engine) -> None:
    sessions = make_session_factory(engine)
    with sessions.begin() as s:
        secret = create_key(session=s, role="reader", name="kept").secret
    ends = _ends(engine)
    with sessions() as s:
        assert authenticate(session=s, secret=secret).name == "kept"
    assert ends == ["commit"]
    del ends[:]
    with sessions() as s:  # flushed, not committed
        create_key(session=s, role="reader", name="flushed")
    with sessions() as s:  # pending, never flushed (nor sent: no transaction was begun on the database)
        s.add(ApiKey(name="pending", role="reader", prefix="p", key_hash="0" * 64))
    with sessions() as s:  # a text() statement, not committed
        s.execute(text("UPDATE api_keys SET name = 'renamed'"))
    with sessions() as s:  # an ORM object changed in place
        s.scalars(select(ApiKey)).one().name = "changed"
    assert ends == ["rollback"] * 3
    with pytest.raises(LookupError), sessions() as s:  # a read that raised
        s.scalars(select(ApiKey)).one()
        raise LookupError
    assert ends == ["rollback"] * 4
    with sessions() as s:
        assert s.scalars(select(ApiKey.name)).all() == ["kept"]


def test_a_session_that_committed_and_then_read_commits_its_read(engine: Engine) -> None:
    sessions = make_session_factory(engine)
    ends = _ends(engine)
    with sessions() as s:
        create_key(session=s, role="reader", name="first")
        s.commit()
        assert s.scalars(select(ApiKey.name)).all() == ["first"]
    assert ends == ["commit", "commit"]
    assert _key_count(sessions) == 1


def test_a_failed_flush_caught_in_the_block_leaves_quietly(engine: Engine) -> None:
    sessions = make_session_factory(engine)
    with sessions.begin() as s:
        s.add(ApiKey(name="a", role="reader", prefix="p", key_hash="1" * 64))
    with sessions() as s:
        s.add(ApiKey(name="b", role="reader", prefix="p", key_hash="1" * 64))  # the same unique hash
        with pytest.raises(IntegrityError):
            s.flush()
    assert _key_count(sessions) == 1


def test_statements_of_reads_stay_prepared_on_postgresql(engine: Engine, fresh_db: FreshDatabase) -> None:
    if fresh_db.backend != "postgres":
        pytest.skip("prepared statements are psycopg's, on PostgreSQL")
    sessions = make_session_factory(engine)
    with sessions.begin() as s:
        secret = create_key(session=s, role="reader", name="k").secret
    for _ in range(8):  # psycopg prepares a statement at its sixth run on a connection
        with sessions() as s:
            authenticate(session=s, secret=secret)
    with sessions() as s:  # the health check's question: a read too
        database_answers(session=s)
    with sessions() as s:
        prepared = s.scalars(text("SELECT statement FROM pg_prepared_statements")).all()
    assert any("FROM api_keys" in statement for statement in prepared), prepared
    # the plain session of SQLAlchemy on the same connection: its ROLLBACK forgets them
    plain = sessionmaker(bind=engine)
    for _ in range(8):
        with plain() as s:
            authenticate(session=s, secret=secret)
    with plain() as s:
        assert s.scalars(text("SELECT statement FROM pg_prepared_statements")).all() == []
