"""Dependencies of the routes, as ``Annotated`` aliases.

``SessionDep`` (a session per request), ``SessionsDep`` (the factory, for work
done in a thread), ``SettingsDep``, ``StoreDep``, ``JobsDep``, and the API-key
guards ``ApiKeyDep``/``ReaderKeyDep`` (any role), ``WriterKeyDep`` and
``AdminKeyDep``. The key is checked with a short session of its own before the
route runs (and before an upload body is read). ``WriterKeyCheckDep`` hands the route
the check instead (:class:`KeyCheck`), for the upload route to make first, in the
same worker-thread trip as its lookup of a declared digest.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine, Iterator
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader
from sqlalchemy.orm import Session, sessionmaker

from service.errors import InvalidInput
from service.intake.state import SessionsDep, SettingsDep, StoreDep, get_sessions
from service.intake.state import get_notifier as notifier
from service.jobs.queue import JobQueue
from service.store.keys import Caller, Role, authenticate, caller_of, require_role

__all__ = [
    "AdminKeyDep",
    "ApiKeyDep",
    "JobsDep",
    "KeyCheck",
    "ReaderKeyDep",
    "SessionDep",
    "SessionsDep",
    "SettingsDep",
    "StoreDep",
    "WriterKeyCheckDep",
    "WriterKeyDep",
    "notifier",
    "refuse_unknown_query",
]

api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="API key; roles reader (GET), writer (uploads, baselines), admin (keys)",
)


def get_session(request: Request) -> Iterator[Session]:
    """A session for the request, closed afterwards (writes use ``session.begin()``)."""
    with get_sessions(request)() as session:
        yield session


def get_jobs(request: Request) -> JobQueue:
    """The job queue of a route that submits jobs (``enqueue(job_id, kind)`` after the row's commit).

    Checked first (:meth:`~service.jobs.queue.JobQueue.check`): with the queue down the
    request is refused (503) before the route writes anything.
    """
    jobs: JobQueue = request.app.state.jobs
    jobs.check()
    return jobs


async def refuse_unknown_query(request: Request) -> None:
    """Refuse a query parameter the operation does not take (422 naming it), as its schema says.

    Without this a misspelt filter (``?assett=x``) would be ignored and answer everything.
    """
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    known = _query_names(route)
    for name in request.query_params:
        if name not in known:
            takes = ", ".join(sorted(known)) or "none"
            raise InvalidInput(f"unknown query parameter {name[:60]!r} (this operation takes: {takes})",
                               field=name[:60])


def _query_names(route: Any) -> frozenset[str]:
    """The query parameters a route takes (its own, its dependencies' and those of its ``openapi_extra``),
    kept on the route."""
    cached: frozenset[str] | None = getattr(route, "_iasmon_query_names", None)
    if cached is not None:
        return cached
    names: set[str] = set()
    stack = [route.dependant]
    while stack:  # the route's own parameters and those of its dependencies
        dependant = stack.pop()
        names.update(p.alias for p in dependant.query_params)
        stack.extend(dependant.dependencies)
    # and those the operation documents itself (a raw upload's fields, read from the query string by the route)
    extra = getattr(route, "openapi_extra", None) or {}
    names.update(p["name"] for p in extra.get("parameters", ()) if p.get("in") == "query")
    frozen = frozenset(names)
    route._iasmon_query_names = frozen
    return frozen


SessionDep = Annotated[Session, Depends(get_session)]
JobsDep = Annotated[JobQueue, Depends(get_jobs)]


@dataclass(frozen=True)
class KeyCheck:
    """The check of a request's API key (``secret``, from ``X-API-Key``) for ``role``, not yet made.

    Calling it with a session makes it: the caller, or :class:`~service.errors.Unauthorized` (401) /
    :class:`~service.errors.Forbidden` (403). A route that takes one instead of a ``...KeyDep`` makes
    the check first, and may make it in the same trip to a worker thread as its own first database
    work (the upload route's answer from a declared digest: one thread hand-off instead of two).
    """

    secret: str | None
    role: Role

    def __call__(self, session: Session) -> Caller:
        caller = caller_of(authenticate(session=session, secret=self.secret))
        require_role(caller, self.role)
        return caller

    def alone(self, sessions: sessionmaker[Session]) -> Caller:
        """The check in a short session of its own (blocking: call it in a worker thread)."""
        with sessions() as session:
            return self(session)


def _key_guard(role: Role) -> Callable[..., Caller]:
    def guard(
        sessions: SessionsDep,
        secret: Annotated[str | None, Security(api_key_header)] = None,
    ) -> Caller:
        return KeyCheck(secret, role).alone(sessions)

    guard.__name__ = f"require_{role}_key"
    return guard


def _key_check(role: Role) -> Callable[..., Coroutine[Any, Any, KeyCheck]]:
    async def check(secret: Annotated[str | None, Security(api_key_header)] = None) -> KeyCheck:
        return KeyCheck(secret, role)

    check.__name__ = f"check_{role}_key"
    return check


ReaderKeyDep = Annotated[Caller, Depends(_key_guard("reader"))]
ApiKeyDep = ReaderKeyDep
WriterKeyDep = Annotated[Caller, Depends(_key_guard("writer"))]
AdminKeyDep = Annotated[Caller, Depends(_key_guard("admin"))]
#: A writer key's check, for the route to make first (:class:`KeyCheck`).
WriterKeyCheckDep = Annotated[KeyCheck, Depends(_key_check("writer"))]
