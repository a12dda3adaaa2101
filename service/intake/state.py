"""What the running app holds, as request dependencies of both HTTP faces.

``SettingsDep`` (the settings), ``SessionsDep`` (the session factory, for work done in a
thread), ``StoreDep`` (the trace store) and ``NotifierDep`` (the webhook notifier), read
from ``request.app.state`` where :func:`service.app.create_app` put them.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request
from sqlalchemy.orm import Session, sessionmaker

from service.config import Settings
from service.jobs.webhooks import Notifier
from service.store.traces import TraceStore

__all__ = [
    "NotifierDep",
    "SessionsDep",
    "SettingsDep",
    "StoreDep",
    "get_notifier",
    "get_sessions",
    "get_settings",
    "get_store",
]

T = TypeVar("T")


def get_settings(request: Request) -> Settings:
    """The app's settings."""
    settings: Settings = request.app.state.settings
    return settings


def get_sessions(request: Request) -> sessionmaker[Session]:
    """The app's session factory."""
    sessions: sessionmaker[Session] = request.app.state.sessions
    return sessions


def get_store(request: Request) -> TraceStore:
    """The trace store."""
    store: TraceStore = request.app.state.store
    return store


def get_notifier(request: Request) -> Notifier:
    """The webhook notifier of the app."""
    notifier: Notifier = request.app.state.notifier
    return notifier


def _on_the_loop(read: Callable[[Request], T]) -> Callable[[Request], Coroutine[Any, Any, T]]:
    """``read`` as a dependency run on the event loop: FastAPI runs a plain ``def`` dependency in its
    thread pool, a round trip through a worker thread (two wake-ups, the GIL handed over twice) for an
    attribute read. The plain functions stay for the callers that are not dependencies."""

    async def dependency(request: Request) -> T:
        return read(request)

    dependency.__name__ = read.__name__
    return dependency


SettingsDep = Annotated[Settings, Depends(_on_the_loop(get_settings))]
SessionsDep = Annotated[sessionmaker[Session], Depends(_on_the_loop(get_sessions))]
StoreDep = Annotated[TraceStore, Depends(_on_the_loop(get_store))]
NotifierDep = Annotated[Notifier, Depends(_on_the_loop(get_notifier))]
