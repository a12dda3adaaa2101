"""Sign-in and sessions under attack: a rate limit on ``/ui/login``, and sessions ended on the server.

Before: 300 wrong keys in 2 s were all answered 401, and a cookie kept opening pages for its
8 h after sign-out. Independent truth: the status codes and headers the client sees, and a
clock-free count (the limit and window are the settings this test gives).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import inspect

from service.app import create_app
from service.config import LOGIN_CSRF_COOKIE, SESSION_COOKIE
from service.store.db import downgrade, make_engine, migrate
from service.store.keys import create_key
from tests.service.conftest import FreshDatabase, Service, make_settings


def _form_token(client: TestClient) -> str:
    r = client.get("/ui/login")
    m = re.search(r'name="csrf_token" value="([^"]+)"', r.text)
    assert m and client.cookies.get(LOGIN_CSRF_COOKIE) == m.group(1)
    return m.group(1)


def _login(client: TestClient, key: str) -> httpx.Response:
    return client.post("/ui/login", data={"api_key": key, "csrf_token": _form_token(client)}, follow_redirects=False)


@pytest.fixture
def limited(fresh_db: FreshDatabase, tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str]]]:
    """An app of its own (the failures it counts touch no other test): 3 failures per 60 s."""
    app = create_app(make_settings(fresh_db.url, tmp_path / "t", login_max_failures=3, login_window_s=60.0,
                                   embedded_worker=False))
    with TestClient(app) as client:
        with app.state.sessions.begin() as s:
            keys = {role: create_key(session=s, role=role).secret for role in ("reader", "admin")}
        yield client, keys


class TestSignInRateLimit:
    def test_per_client_address(self, limited: tuple[TestClient, dict[str, str]]) -> None:
        client, keys = limited
        codes = [_login(client, f"iasmon_wrong{i:04d}xyz").status_code for i in range(3)]
        assert codes == [401, 401, 401]
        r = _login(client, f"iasmon_other{5:04d}xyz")
        assert r.status_code == 429, r.text
        wait = int(r.headers["retry-after"])
        assert 0 < wait <= 60
        assert "too many failed sign-ins" in r.text
        # the right key too, while the address is limited (else guessing goes on)
        right = _login(client, keys["reader"])
        assert right.status_code == 429 and SESSION_COOKIE not in client.cookies

    def test_per_key_prefix_from_many_addresses(self, limited: tuple[TestClient, dict[str, str]]) -> None:
        client, keys = limited
        prefix = keys["admin"][:12]
        for i in range(3):  # a distributed guess at one key: each attempt from another address
            other = TestClient(client.app, client=(f"10.0.0.{i + 1}", 5000))
            assert _login(other, prefix + f"guess{i}").status_code == 401
        fresh = TestClient(client.app, client=("10.0.0.99", 5000))
        r = _login(fresh, prefix + "guess9")
        assert r.status_code == 429 and int(r.headers["retry-after"]) > 0
        # another key's prefix from a fresh address still signs in
        ok = _login(TestClient(client.app, client=("10.0.0.100", 5000)), keys["reader"])
        assert ok.status_code == 303


class TestServerSideSessions:
    def test_cookie_dies_at_sign_out(self, service: Service) -> None:
        c = TestClient(service.client.app)
        r = _login(c, service.headers["reader"]["X-API-Key"])
        assert r.status_code == 303
        cookie = c.cookies.get(SESSION_COOKIE)
        assert cookie and c.get("/ui/", follow_redirects=False).status_code == 200
        page = c.get("/ui/").text
        csrf = re.search(r'name="csrf_token" value="([^"]+)"', page)
        assert csrf, "the sign-out form carries the CSRF token"
        out = c.post("/ui/logout", data={"csrf_token": csrf.group(1)}, follow_redirects=False)
        assert out.status_code == 303
        replay = TestClient(service.client.app)
        replay.cookies.set(SESSION_COOKIE, cookie)  # the old cookie, kept by an attacker
        assert replay.get("/ui/", follow_redirects=False).status_code == 303

    def test_cookie_dies_when_the_key_is_revoked(self, service: Service) -> None:
        with service.sessions.begin() as s:
            issued = create_key(session=s, role="writer", name="to-revoke")
            key_id = issued.record.id
        c = TestClient(service.client.app)
        assert _login(c, issued.secret).status_code == 303
        assert c.get("/ui/", follow_redirects=False).status_code == 200
        r = service.client.delete(f"/api/v1/keys/{key_id}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        assert c.get("/ui/", follow_redirects=False).status_code == 303


class TestSessionsMigration:
    def test_upgrade_and_downgrade_0010(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine, "0009_baseline_mismatch_verdict")
        with engine.connect() as conn:
            assert not {"ui_sessions", "login_failures"} & set(inspect(conn).get_table_names())
        migrate(engine)
        with engine.connect() as conn:
            assert {"ui_sessions", "login_failures"} <= set(inspect(conn).get_table_names())
        downgrade(engine, "0009_baseline_mismatch_verdict")
        with engine.connect() as conn:
            assert not {"ui_sessions", "login_failures"} & set(inspect(conn).get_table_names())
        migrate(engine)
        engine.dispose()
