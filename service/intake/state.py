"""What the running app holds, as request dependencies of both HTTP faces.

``SettingsDep`` (the settings), ``SessionsDep`` (the session factory, for work done in a
thread), ``StoreDep`` (the trace store) and ``NotifierDep`` (the webhook notifier), read
from ``request.app.state`` where :func:`service.app.create_app` put them.
"""

from __future__ import annotations

from typing import Annotated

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


# The dependencies read the app's state on the event loop: FastAPI runs a plain ``def`` dependency in its
# thread pool, a round trip through a worker thread (two wake-ups, the GIL handed over twice) for an
# attribute read. The plain functions stay for the callers that are not dependencies.


async def _settings_dep(request: Request) -> Settings:
    return get_settings(request)


async def _sessions_dep(request: Request) -> sessionmaker[Session]:
    return get_sessions(request)


async def _store_dep(request: Request) -> TraceStore:
    return get_store(request)


async def _notifier_dep(request: Request) -> Notifier:
    return get_notifier(request)


SettingsDep = Annotated[Settings, Depends(_settings_dep)]
SessionsDep = Annotated[sessionmaker[Session], Depends(_sessions_dep)]
StoreDep = Annotated[TraceStore, Depends(_store_dep)]
NotifierDep = Annotated[Notifier, Depends(_notifier_dep)]
