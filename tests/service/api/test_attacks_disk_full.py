"""A database on a full disk answers 507 like the full trace store, and ``/health`` says so.

Before: ``POST /api/v1/assets`` and ``/api/v1/baselines/simulate`` answered 500. The full disk
is the driver's own error: SQLite's ``SQLITE_FULL`` (``database or disk is full``, raised by
SQLite itself once ``PRAGMA max_page_count`` is reached, or by the driver as injected here)
and PostgreSQL's ``disk_full`` (SQLSTATE 53100), raised at the first INSERT of a request.
"""

from __future__ import annotations

import shutil
import sqlite3
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event, func, select, text

from service.app import create_app
from service.store.keys import create_key
from service.store.models import Asset, Job
from tests.service.conftest import DRIVEN_ENCODER, FreshDatabase, Service, make_settings


def _disk_full_error(backend: str) -> Exception:
    if backend == "sqlite":
        exc = sqlite3.OperationalError("database or disk is full")
        exc.sqlite_errorcode = 13  # type: ignore[attr-defined]  # SQLITE_FULL, as the driver sets it
        return exc
    import psycopg.errors

    return psycopg.errors.DiskFull("could not extend file \"base/16384/2619\": No space left on device")


@pytest.fixture
def full_disk(service: Service) -> Iterator[None]:
    """Every INSERT fails as on a full disk (the driver's own error class), until the test ends."""
    engine = service.sessions.kw["bind"]

    def refuse(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        if statement.lstrip().upper().startswith("INSERT"):
            raise _disk_full_error(service.backend)

    event.listen(engine, "before_cursor_execute", refuse)
    try:
        yield
    finally:
        event.remove(engine, "before_cursor_execute", refuse)
        service.client.app.state.database_full_at = None  # type: ignore[attr-defined]


def _counts(service: Service) -> tuple[int, int]:
    with service.sessions() as s:
        return (s.scalar(select(func.count()).select_from(Asset)) or 0,
                s.scalar(select(func.count()).select_from(Job)) or 0)


class TestDiskFull:
    def test_create_asset_507_nothing_kept(self, service: Service, full_disk: None) -> None:
        before = _counts(service)
        body = {"name": f"full-{uuid.uuid4().hex[:8]}", "pinion_teeth": 22, "gear_teeth": 47,
                "sensors": [DRIVEN_ENCODER]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 507, r.text
        assert r.json()["code"] == "storage-full" and r.headers["content-type"].startswith("application/problem+json")
        assert "disk is full" in r.json()["detail"]
        assert _counts(service) == before

    def test_simulate_baseline_507_nothing_kept(self, service: Service, full_disk: None) -> None:
        before = _counts(service)
        r = service.client.post("/api/v1/baselines/simulate", json={"asset": "beta14-tmc40p",
                                                                    "sensor": "driven-encoder"},
                                headers=service.headers["writer"])
        assert r.status_code == 507 and r.json()["code"] == "storage-full", r.text
        assert _counts(service) == before

    def test_health_reports_the_full_database(self, service: Service, full_disk: None) -> None:
        assert service.client.get("/health").json()["database"] == "ok"
        body = {"name": f"full-{uuid.uuid4().hex[:8]}", "pinion_teeth": 22, "gear_teeth": 47,
                "sensors": [DRIVEN_ENCODER]}
        assert service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"]).status_code == 507
        r = service.client.get("/health")
        assert r.status_code == 503 and (r.json()["status"], r.json()["database"]) == ("degraded", "full"), r.text

    def test_other_database_errors_are_not_called_full(self, service: Service) -> None:
        from service.store.db import is_disk_full

        assert not is_disk_full(sqlite3.OperationalError("database is locked"))
        assert not is_disk_full(RuntimeError("database or disk is full"))


@pytest.fixture
def sqlite_app(tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str], Any]]:
    db = FreshDatabase(f"sqlite:///{tmp_path / 'iasmon.db'}", "sqlite")
    app = create_app(make_settings(db.url, tmp_path / "t", embedded_worker=False))
    with TestClient(app) as client:
        with app.state.sessions.begin() as s:
            key = {"X-API-Key": create_key(session=s, role="writer").secret}
        yield client, key, app.state.sessions.kw["bind"]


class TestSqlitePageLimit:
    """SQLite itself refuses to grow the file past ``PRAGMA max_page_count``: a real SQLITE_FULL."""

    def test_file_at_its_limit_507_and_health_full(self, sqlite_app: tuple[TestClient, dict[str, str], Any],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
        client, key, engine = sqlite_app

        def cap(dbapi_connection: Any, _record: Any) -> None:
            cur = dbapi_connection.cursor()
            pages = cur.execute("PRAGMA page_count").fetchone()[0]
            cur.execute(f"PRAGMA max_page_count = {int(pages)}")
            cur.close()

        event.listen(engine, "connect", cap)
        engine.dispose()  # every connection from now on is capped at the file's present size
        assert client.get("/health").json()["database"] == "full"
        names = []
        for i in range(40):  # enough rows to need a new page whatever free space the file had
            body = {"name": f"cap-{i}-{'x' * 80}", "description": "d" * 2000, "pinion_teeth": 22,
                    "gear_teeth": 47, "sensors": [DRIVEN_ENCODER]}
            r = client.post("/api/v1/assets", json=body, headers=key)
            if r.status_code != 201:
                break
            names.append(body["name"])
        assert r.status_code == 507 and r.json()["code"] == "storage-full", r.text
        with engine.connect() as conn:
            stored = set(conn.execute(text("SELECT name FROM assets")).scalars())
        assert set(names) <= stored and body["name"] not in stored
        event.remove(engine, "connect", cap)
        engine.dispose()
        client.app.state.database_full_at = None  # type: ignore[attr-defined]  # the 507 is forgotten
        assert client.get("/health").json()["database"] == "ok"
        real = shutil.disk_usage
        monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1024))
        r = client.get("/health")
        assert r.status_code == 503 and r.json()["database"] == "full"
