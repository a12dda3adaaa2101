"""Fixtures of the service tests: the same suite on SQLite and on PostgreSQL.

``backend_url`` is parametrised over ``sqlite`` (a file in a temporary directory)
and ``postgres`` (a fresh schema in the database of ``IASMON_TEST_POSTGRES_URL``,
dropped afterwards; skipped with a reason when the variable is unset).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, func, make_url, select, text
from sqlalchemy.orm import Session, sessionmaker

from service.app import create_app
from service.config import Settings
from service.store.keys import create_key
from service.store.models import Diagnosis, Recording
from tests.browser import browser, offline_page  # noqa: F401  (headless Chromium fixtures for the service's pages)

PG_ENV = "IASMON_TEST_POSTGRES_URL"


@pytest.fixture(autouse=True, scope="session")
def _own_digest_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """``iasmon upload``'s digest cache in a folder of the test session (it and the commands it
    starts), not the user's ``~/.cache``."""
    from service.cli.digest_cache import ENV

    before = os.environ.get(ENV)
    os.environ[ENV] = str(tmp_path_factory.mktemp("upload-digests"))
    yield
    if before is None:
        os.environ.pop(ENV, None)
    else:
        os.environ[ENV] = before


@dataclass
class FreshDatabase:
    """A database URL that nothing else uses, and how to get rid of it."""

    url: str
    backend: str
    _drop: object = None

    def drop(self) -> None:
        if callable(self._drop):
            self._drop()


def fresh_database(backend: str, tmp_dir: Path) -> FreshDatabase:
    """A new empty SQLite file or PostgreSQL schema."""
    if backend == "sqlite":
        return FreshDatabase(f"sqlite:///{tmp_dir / 'iasmon.db'}", backend)
    base = os.environ.get(PG_ENV)
    if not base:
        pytest.skip(f"{PG_ENV} is not set: the PostgreSQL half of the service suite is skipped")
    schema = f"iasmon_test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    url = make_url(base).update_query_dict({"options": f"-csearch_path={schema}"})

    def drop() -> None:
        with admin.connect() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()

    return FreshDatabase(url.render_as_string(hide_password=False), backend, drop)


@pytest.fixture(scope="session", params=["sqlite", "postgres"])
def backend(request: pytest.FixtureRequest) -> str:
    """Name of the database backend under test."""
    return str(request.param)


def make_settings(db_url: str, trace_dir: Path, **kw: object) -> Settings:
    """Test settings: no bootstrap baselines, no printed key unless asked."""
    defaults: dict[str, object] = {
        "database_url": db_url,
        "trace_dir": trace_dir,
        "environment": "test",
        "bootstrap_baselines": False,
        "print_bootstrap_key": False,
        "workers": 2,
        # the embedded job queue's file (and anything else of the data directory) per test
        "data_dir": Path(trace_dir).parent,
    }
    defaults.update(kw)
    return Settings(**defaults)  # type: ignore[arg-type]


#: Sensors of the reference gearbox (22/47 teeth) as the asset API takes them.
DRIVEN_ENCODER = {"name": "enc", "preset": "driven-encoder", "location": "driven-shaft", "pulses_per_rev": 60}
FLYWHEEL_PICKUP = {"name": "fly", "preset": "flywheel-pickup", "location": "crankshaft", "pulses_per_rev": 86}


@dataclass
class Service:
    """A running app on one backend with keys of every role."""

    client: TestClient
    settings: Settings
    sessions: sessionmaker[Session]
    headers: dict[str, dict[str, str]]
    backend: str

    def create_asset(self, name: str, *sensors: dict[str, Any]) -> str:
        """Create an asset with the reference gearbox and ``sensors`` (201 asserted); its name."""
        body = {"name": name, "pinion_teeth": 22, "gear_teeth": 47, "sensors": list(sensors)}
        r = self.client.post("/api/v1/assets", json=body, headers=self.headers["writer"])
        assert r.status_code == 201, r.text
        return name

    def snapshot(self) -> tuple[int, int, list[str]]:
        """Rows of recordings and diagnoses, and every file in the trace store."""
        with self.sessions() as s:
            recs = s.scalar(select(func.count()).select_from(Recording)) or 0
            diags = s.scalar(select(func.count()).select_from(Diagnosis)) or 0
        files = sorted(
            str(p.relative_to(self.settings.trace_dir)) for p in Path(self.settings.trace_dir).rglob("*") if p.is_file()
        )
        return recs, diags, files


@contextmanager
def serving(app: Any, backend: str) -> Iterator[Service]:
    """``app`` under a test client (lifespan run), with a reader, a writer and an admin key."""
    with TestClient(app) as client:
        sessions = app.state.sessions
        headers = {}
        with sessions.begin() as s:
            for role in ("reader", "writer", "admin"):
                headers[role] = {"X-API-Key": create_key(session=s, role=role).secret}
        yield Service(client, app.state.settings, sessions, headers, backend)


@pytest.fixture(scope="session")
def service(backend: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """The app on ``backend``, started once for the session (lifespan run)."""
    tmp = tmp_path_factory.mktemp(f"svc-{backend}")
    db = fresh_database(backend, tmp)
    settings = make_settings(db.url, tmp / "traces")
    app = create_app(settings)
    try:
        with serving(app, backend) as svc:
            yield svc
    finally:
        db.drop()


@pytest.fixture
def fresh_db(backend: str, tmp_path: Path) -> Iterator[FreshDatabase]:
    """A fresh empty database on ``backend`` for one test."""
    db = fresh_database(backend, tmp_path)
    try:
        yield db
    finally:
        db.drop()
