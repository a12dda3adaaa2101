"""The service's ORM session: a transaction that only read ends with COMMIT, not ROLLBACK.

psycopg prepares a statement on a connection once it has run it five times (its
``prepare_threshold``), so that PostgreSQL parses and plans it once instead of at every call, and
it forgets every prepared statement of the connection at each ROLLBACK (it cannot tell what the
rolled-back transaction created or dropped). SQLAlchemy's session ends a transaction nobody
committed with a ROLLBACK, and most of the service's sessions only read: the key check of every
request, a re-sent upload's look-up, the history pages. So no statement of theirs was ever
prepared, and each paid its parse and plan at every request (the key check and a re-sent upload's
look-up in one session: 4.80 ms ended by ROLLBACK against 3.23 ms by COMMIT, medians of 2,000
interleaved pairs on PostgreSQL 15, docs/deployment.md). For a transaction that wrote nothing,
COMMIT and ROLLBACK leave the database the same; on SQLite both are the same no-op for a read.

A session that leaves its ``with`` block without an exception, in a transaction that neither
flushed nor executed anything but SELECTs and with no pending object, commits; every other ends as
before, rolled back by :meth:`~sqlalchemy.orm.Session.close` (a write nobody committed is still
discarded).
"""

from __future__ import annotations

from types import TracebackType

from sqlalchemy import event
from sqlalchemy.orm import ORMExecuteState, Session, SessionTransaction, UOWTransaction

__all__ = ["ReadCommittingSession"]

#: Key in :attr:`Session.info`: set once the session's transaction has written (or may have).
_WROTE = "iasmon_transaction_wrote"


class ReadCommittingSession(Session):
    """A :class:`~sqlalchemy.orm.Session` whose transaction, when it only read, ends with COMMIT on leaving ``with``."""

    def __exit__(self, type_: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        try:
            if type_ is None and self._only_read():
                self.commit()
        finally:
            self.close()

    def _only_read(self) -> bool:
        """True if the root transaction is open and active and nothing in it wrote or waits to be written."""
        transaction = self.get_transaction()
        if transaction is None or not transaction.is_active or self.in_nested_transaction():
            return False
        return not (self.info.get(_WROTE) or self.new or self.dirty or self.deleted)


@event.listens_for(ReadCommittingSession, "after_flush")
def _flushed(session: Session, flush_context: UOWTransaction) -> None:
    session.info[_WROTE] = True


@event.listens_for(ReadCommittingSession, "do_orm_execute")
def _executed(state: ORMExecuteState) -> None:
    # anything but a SELECT (DML, DDL, a text() statement, which may be either) counts as a write
    if not state.is_select:
        state.session.info[_WROTE] = True


@event.listens_for(ReadCommittingSession, "after_transaction_end")
def _ended(session: Session, transaction: SessionTransaction) -> None:
    if transaction.parent is None:
        session.info.pop(_WROTE, None)
