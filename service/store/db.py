"""Database engine, sessions and migrations (SQLite by default, PostgreSQL for real).

The schema is owned by the alembic history shipped in :mod:`service.store.migrations`;
:func:`migrate` brings any database to its head: once by ``iasmon db upgrade``, and on
every start unless ``IASMON_MIGRATE_ON_START=false``. Processes starting together on one
PostgreSQL database migrate one after the other (an advisory lock of the schema, held
for the migration's transaction), so the second finds the head and does nothing.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, TypeVar

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, ExceptionContext, create_engine, event, literal_column, make_url, select, text
from sqlalchemy.exc import DBAPIError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from service.errors import ServiceUnavailable
from service.store.read_sessions import ReadCommittingSession

__all__ = [
    "MIGRATIONS_DIR",
    "DatabaseError",
    "advisory_lock",
    "database_answers",
    "database_space",
    "is_disk_full",
    "make_engine",
    "make_session_factory",
    "migrate",
    "retry_transient",
    "sqlite_file",
    "transient_error",
    "unavailable",
]

log = logging.getLogger(__name__)
T = TypeVar("T")

#: The base class of every error the database driver raises (for the API's problem handler).
DatabaseError = DBAPIError

#: SQLSTATEs of a database fault a retry may clear: connection exceptions (class 08), the
#: server shutting down or the backend terminated (57P01–57P03, ``pg_terminate_backend``),
#: serialization failures and deadlocks (40001, 40P01), too many connections (53300).
TRANSIENT_SQLSTATES = frozenset({"57P01", "57P02", "57P03", "40001", "40P01", "53300"})
#: SQLite's words for a lock another connection holds past the busy timeout.
_SQLITE_BUSY = ("database is locked", "database table is locked", "database is busy")
#: ``Retry-After`` of a request refused because the database is away, s.
DATABASE_RETRY_AFTER_S = 5


def transient_error(exc: BaseException) -> bool:
    """True if ``exc`` is a database fault that a retry may clear (lost connection, lock, deadlock).

    A lost or terminated PostgreSQL connection (SQLAlchemy marks it ``connection_invalidated``,
    or psycopg reports it with a class 08 / 57P0x SQLSTATE or none), a serialization failure or
    deadlock, and SQLite's "database is locked" are transient; a constraint violation, bad SQL
    or a full disk are not.
    """
    if not isinstance(exc, DBAPIError):
        return False
    if exc.connection_invalidated:
        return True
    orig = exc.orig
    sqlstate = getattr(orig, "sqlstate", None)
    if isinstance(sqlstate, str) and (sqlstate.startswith("08") or sqlstate in TRANSIENT_SQLSTATES):
        return True
    if not isinstance(exc, OperationalError):
        return False
    if type(orig).__module__.startswith("psycopg"):
        return sqlstate is None  # psycopg's connection-level failures carry no SQLSTATE
    return any(words in str(orig).lower() for words in _SQLITE_BUSY)


def unavailable(what: str = "the database did not answer") -> ServiceUnavailable:
    """The 503 problem (code ``database-unavailable``, ``Retry-After``) of a transient database fault."""
    return ServiceUnavailable(f"{what}; nothing was changed, try again shortly",
                              retry_after_s=DATABASE_RETRY_AFTER_S, code="database-unavailable")


def retry_transient(fn: Callable[[], T], *, attempts: int = 2, delay_s: float = 0.2) -> T:
    """``fn()``, called again (up to ``attempts`` times, ``delay_s`` apart) after a transient fault.

    Only for work that is safe to repeat (reads, or a transaction that rolled back whole).
    The last transient fault raises :func:`unavailable` (503); any other error propagates.
    """
    for attempt in range(1, attempts + 1):
        try:
            return fn()
        except DBAPIError as exc:
            if not transient_error(exc):
                raise
            log.warning("transient database fault (attempt %d of %d): %s", attempt, attempts, exc.orig)
            if attempt == attempts:
                raise unavailable() from exc
            time.sleep(delay_s)
    raise AssertionError("unreachable")  # pragma: no cover

#: Directory of the alembic environment shipped inside the package.
MIGRATIONS_DIR = Path(__file__).with_name("migrations")


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA busy_timeout=30000")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def sqlite_file(database_url: str) -> Path | None:
    """The file of a SQLite URL (None for another backend or an in-memory database).

    >>> sqlite_file("sqlite:////srv/iasmon/iasmon.db")
    PosixPath('/srv/iasmon/iasmon.db')
    >>> sqlite_file("postgresql+psycopg://u@h/db") is None
    True
    """
    url = make_url(database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        return None
    return Path(url.database)


def make_engine(database_url: str, **kwargs: Any) -> Engine:
    """Create the engine for ``database_url``.

    For a SQLite file the parent directory is created and every connection is put
    in WAL mode with foreign keys on and a 30 s busy timeout (the job workers write
    from other processes). PostgreSQL connections are checked before use.

    Parameters
    ----------
    database_url : str
        SQLAlchemy URL, e.g. ``sqlite:///data/iasmon.db`` or
        ``postgresql+psycopg://postgres@127.0.0.1:5432/test``.
    **kwargs
        Passed on to :func:`sqlalchemy.create_engine`.
    """
    url = make_url(database_url)
    if url.get_backend_name() == "sqlite":
        if url.database and url.database != ":memory:":
            Path(url.database).parent.mkdir(parents=True, exist_ok=True)
        kwargs.setdefault("connect_args", {"check_same_thread": False, "timeout": 30})
        engine = create_engine(url, **kwargs)
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    kwargs.setdefault("pool_pre_ping", True)
    engine = create_engine(url, **kwargs)
    event.listen(engine, "handle_error", _failed_ping_is_a_disconnect)
    return engine


def _failed_ping_is_a_disconnect(context: ExceptionContext) -> None:
    """A pre-ping that fails in any way is a lost connection: the pool drops it and connects anew.

    psycopg's pre-ping switches autocommit on for its ``SELECT 1`` and back off after it; a backend
    killed during the ping makes the switch back raise ``ProgrammingError`` ("can't change 'autocommit'
    now"), which the dialect does not class as a disconnect, so the request would fail with it.
    """
    if context.is_pre_ping:
        context.is_disconnect = True


def advisory_lock(session: Session, name: str) -> None:
    """Serialise a transaction with every other process's transaction of the same ``name``.

    PostgreSQL: a transaction-scoped advisory lock keyed by ``name`` and the current
    schema (released at commit or rollback). SQLite: the transaction takes the
    database's write lock now (``BEGIN IMMEDIATE`` semantics via a no-op write),
    which serialises every writer of the file.
    """
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(hashtext(:k || current_schema()))"),
                        {"k": f"iasmon-{name}:"})
    else:
        session.execute(text("UPDATE alembic_version SET version_num = version_num WHERE 0"))


def database_answers(*, session: Session) -> None:
    """Ask the database the cheapest question (``SELECT 1``); its driver's error if it cannot answer.

    A SELECT the session knows as one (not a ``text()`` statement), so that the health check's session
    ends as a read (:class:`~service.store.read_sessions.ReadCommittingSession`) and leaves the
    connection's prepared statements in place."""
    session.execute(select(literal_column("1")))


#: SQLite's result code of a write the file cannot take (``SQLITE_FULL``).
_SQLITE_FULL = 13
#: PostgreSQL's SQLSTATE ``disk_full`` (class 53, insufficient resources).
_PG_DISK_FULL = "53100"


def is_disk_full(exc: BaseException) -> bool:
    """True if ``exc`` (a driver error, or SQLAlchemy's wrapper of one) says the database's disk is full.

    SQLite: ``SQLITE_FULL`` ("database or disk is full", also when ``PRAGMA max_page_count``
    is reached); PostgreSQL: SQLSTATE 53100 ``disk_full``.

    >>> import sqlite3
    >>> is_disk_full(sqlite3.OperationalError("database or disk is full")), is_disk_full(ValueError("x"))
    (True, False)
    """
    orig = getattr(exc, "orig", None) or exc
    if getattr(orig, "sqlite_errorcode", None) == _SQLITE_FULL:
        return True
    if getattr(orig, "sqlstate", None) == _PG_DISK_FULL or getattr(orig, "pgcode", None) == _PG_DISK_FULL:
        return True
    return type(orig).__name__ in ("OperationalError", "DiskFull") and "database or disk is full" in str(orig)


def database_space(*, session: Session, database_url: str, min_free_bytes: int) -> Literal["ok", "full"]:
    """Whether the database can still grow: ``full`` for a SQLite file at its page limit
    (``PRAGMA max_page_count``) or on a filesystem with less than ``min_free_bytes`` free.

    A PostgreSQL server's disk is not visible from here: ``ok`` (its disk-full errors are
    reported by the requests they fail, 507).
    """
    path = sqlite_file(database_url)
    if path is None:
        return "ok"
    pages = int(session.execute(text("PRAGMA page_count")).scalar_one())
    limit = int(session.execute(text("PRAGMA max_page_count")).scalar_one())
    if pages >= limit:
        return "full"
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return "ok"
    return "full" if free < min_free_bytes else "ok"


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Session factory bound to ``engine``; objects stay usable after commit, and a session that only
    read commits on leaving ``with`` (:class:`~service.store.read_sessions.ReadCommittingSession`: its
    prepared statements survive)."""
    return sessionmaker(bind=engine, class_=ReadCommittingSession, expire_on_commit=False)


def alembic_config() -> Config:
    """Alembic configuration pointing at the migrations inside the package."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    return cfg


def migrate(engine: Engine, revision: str = "head") -> None:
    """Upgrade the database behind ``engine`` to ``revision`` (default: head).

    Safe to run from several processes at once: on PostgreSQL the migration runs under
    a transaction-scoped advisory lock keyed by the current schema (concurrent callers
    wait, then find the schema at head); SQLite's write lock serialises the DDL of one
    machine's processes.
    """
    cfg = alembic_config()
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":
            connection.execute(text("SELECT pg_advisory_xact_lock(hashtext('iasmon-migrate:' || current_schema()))"))
        cfg.attributes["connection"] = connection
        command.upgrade(cfg, revision)


def downgrade(engine: Engine, revision: str = "base") -> None:
    """Downgrade the database behind ``engine`` to ``revision`` (default: empty)."""
    cfg = alembic_config()
    with engine.begin() as connection:
        cfg.attributes["connection"] = connection
        command.downgrade(cfg, revision)
