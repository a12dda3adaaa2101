"""API keys: roles, hashed storage, first-start admin key, revocation, the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient
from sqlalchemy import select

from service.app import create_app
from service.cli import app as cli_app
from service.store.db import make_engine, make_session_factory
from service.store.keys import hash_key
from service.store.models import ApiKey
from tests.service.conftest import FreshDatabase, Service, make_settings


def _is_problem(r, status: int, code: str) -> None:  # type: ignore[no-untyped-def]
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    assert body["status"] == status and body["code"] == code
    assert body["type"] == f"/problems/{code}" and body["title"] and body["detail"]


class TestAuthentication:
    def test_no_key_is_401(self, service: Service) -> None:
        r = service.client.get("/api/v1/assets")
        _is_problem(r, 401, "unauthorized")
        assert r.json()["field"] == "X-API-Key"

    def test_unknown_key_is_401(self, service: Service) -> None:
        r = service.client.get("/api/v1/assets", headers={"X-API-Key": "iasmon_nope"})
        _is_problem(r, 401, "unauthorized")

    def test_open_endpoints(self, service: Service) -> None:
        for path in ("/health", "/openapi.json", "/docs"):
            assert service.client.get(path).status_code == 200, path

    @pytest.mark.parametrize(
        ("role", "method", "path", "allowed"),
        [
            ("reader", "get", "/api/v1/assets", True),
            ("reader", "post", "/api/v1/recordings", False),
            ("reader", "post", "/api/v1/jobs/store-audit", False),
            ("writer", "get", "/api/v1/keys", False),
            ("writer", "post", "/api/v1/keys", False),
            ("admin", "get", "/api/v1/keys", True),
        ],
    )
    def test_roles(self, service: Service, role: str, method: str, path: str, allowed: bool) -> None:
        r = service.client.request(method, path, headers=service.headers[role])
        if allowed:
            assert r.status_code == 200, r.text
        else:
            _is_problem(r, 403, "forbidden")


class TestKeysApi:
    def test_create_use_list_revoke(self, service: Service) -> None:
        c, admin = service.client, service.headers["admin"]
        r = c.post("/api/v1/keys", json={"role": "reader", "name": "dash"}, headers=admin)
        assert r.status_code == 201, r.text
        created = r.json()
        secret = created["key"]
        assert secret.startswith("iasmon_") and created["role"] == "reader"
        assert c.get("/api/v1/assets", headers={"X-API-Key": secret}).status_code == 200
        with service.sessions() as s:
            row = s.get(ApiKey, created["id"])
            assert row is not None
            assert row.key_hash == hash_key(secret) and secret not in (row.key_hash, row.prefix)
        listing = c.get("/api/v1/keys", headers=admin).json()
        assert created["id"] in [k["id"] for k in listing["data"]]
        assert secret not in str(listing)
        r = c.delete(f"/api/v1/keys/{created['id']}", headers=admin)
        assert r.status_code == 200 and r.json()["revoked_at"] is not None
        _is_problem(c.get("/api/v1/assets", headers={"X-API-Key": secret}), 401, "unauthorized")

    def test_bad_role_422(self, service: Service) -> None:
        r = service.client.post("/api/v1/keys", json={"role": "root"}, headers=service.headers["admin"])
        _is_problem(r, 422, "invalid-input")
        assert r.json()["field"] == "role"

    def test_unknown_key_id_404(self, service: Service) -> None:
        r = service.client.delete("/api/v1/keys/999999", headers=service.headers["admin"])
        _is_problem(r, 404, "not-found")


class TestBootstrap:
    def test_first_start_prints_admin_key_once(
        self, fresh_db: FreshDatabase, tmp_path: Path, capsys: pytest.CaptureFixture[str]
    ) -> None:
        settings = make_settings(fresh_db.url, tmp_path / "t", print_bootstrap_key=True, workers=1)
        with TestClient(create_app(settings)) as c:
            out = capsys.readouterr().out
            keys = [w for w in out.split() if w.startswith("iasmon_")]
            assert len(keys) == 1, out
            r = c.post("/api/v1/keys", json={"role": "writer"}, headers={"X-API-Key": keys[0]})
            assert r.status_code == 201
            # the last admin key cannot be revoked
            admin_id = c.get("/api/v1/keys", headers={"X-API-Key": keys[0]}).json()["data"][0]["id"]
            r = c.delete(f"/api/v1/keys/{admin_id}", headers={"X-API-Key": keys[0]})
            assert r.status_code == 409
        with TestClient(create_app(settings)):
            assert "iasmon_" not in capsys.readouterr().out  # not again on a later start


class TestKeysCommand:
    def test_create_prints_key_stored_hashed(
        self, fresh_db: FreshDatabase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
    ) -> None:
        monkeypatch.setenv("IASMON_DATABASE_URL", fresh_db.url)
        monkeypatch.setenv("IASMON_TRACE_DIR", str(tmp_path / "t"))
        # A fresh database: issue 13 makes `keys create` refuse it without --create
        # (tests/service/cli/test_cli_serve_keys.py checks the refusal).
        result = CliRunner().invoke(cli_app, ["keys", "create", "--role", "writer", "--create"])
        assert result.exit_code == 0, result.output
        secret = result.stdout.strip().splitlines()[0]
        assert secret.startswith("iasmon_")
        engine = make_engine(fresh_db.url)
        with make_session_factory(engine)() as s:
            rows = s.scalars(select(ApiKey)).all()
        engine.dispose()
        assert [(r.role, r.key_hash) for r in rows] == [("writer", hash_key(secret))]

    def test_bad_role_exit_2(self) -> None:
        result = CliRunner().invoke(cli_app, ["keys", "create", "--role", "root"])
        assert result.exit_code == 2
