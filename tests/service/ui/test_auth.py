"""Sign-in, session cookie, CSRF and roles of the /ui pages (TestClient, SQLite and PostgreSQL)."""

from __future__ import annotations

import re
import time
import uuid
from typing import Any

import pytest
from sqlalchemy import select

from service.config import LOGIN_CSRF_COOKIE, SESSION_COOKIE
from service.pipeline import analysis
from service.store.keys import create_key, revoke_key
from service.store.models import ApiKey
from service.ui.session import UiSession, read_token, sign_token
from tests.service.api._fake_analysis import fake_analyse, trace_bytes
from tests.service.conftest import DRIVEN_ENCODER, Service


def login_csrf(service: Service) -> str:
    r = service.client.get("/ui/login")
    assert r.status_code == 200
    m = re.search(r'name="csrf_token" value="([^"]+)"', r.text)
    assert m and service.client.cookies.get(LOGIN_CSRF_COOKIE) == m.group(1)
    return m.group(1)


def sign_in(service: Service, role: str) -> str:
    """Sign in with the ``role`` key; the session's CSRF token."""
    service.client.cookies.clear()
    token = login_csrf(service)
    r = service.client.post("/ui/login", data={"api_key": service.headers[role]["X-API-Key"], "csrf_token": token},
                            follow_redirects=False)
    assert (r.status_code, r.headers["location"]) == (303, "/ui/"), r.text
    s = read_token(service.settings.session_secret, service.client.cookies.get(SESSION_COOKIE))
    assert s is not None and s.role == role
    return s.csrf


@pytest.fixture
def fresh_client(service: Service) -> Any:
    service.client.cookies.clear()
    yield service
    service.client.cookies.clear()


class TestSignIn:
    def test_pages_redirect_to_the_form_without_a_session(self, fresh_client: Service) -> None:
        for path in ("/ui/", "/ui/recordings/1", "/ui/assets/x", "/ui/baselines/1"):
            r = fresh_client.client.get(path, follow_redirects=False)
            assert (r.status_code, r.headers.get("location")) == (303, "/ui/login"), path

    def test_login_sets_a_strict_httponly_expiring_cookie(self, fresh_client: Service) -> None:
        token = login_csrf(fresh_client)
        r = fresh_client.client.post("/ui/login", data={"api_key": fresh_client.headers["reader"]["X-API-Key"],
                                                         "csrf_token": token}, follow_redirects=False)
        assert (r.status_code, r.headers["location"]) == (303, "/ui/")
        cookie = next(c for c in r.headers.get_list("set-cookie") if c.startswith(SESSION_COOKIE + "="))
        attrs = {a.strip().split("=")[0].lower() for a in cookie.split(";")[1:]}
        assert {"httponly", "samesite", "max-age", "path"} <= attrs and "secure" not in attrs
        assert "samesite=strict" in cookie.lower()
        assert f"max-age={fresh_client.settings.session_max_age_s}" in cookie.lower()
        assert fresh_client.client.get("/ui/").status_code == 200

    def test_secure_cookie_in_production(self, fresh_client: Service) -> None:
        app = fresh_client.client.app
        old = app.state.settings  # type: ignore[attr-defined]
        app.state.settings = old.model_copy(update={"environment": "production"})  # type: ignore[attr-defined]
        try:  # Secure cookies travel over https only
            r = fresh_client.client.get("https://testserver/ui/login")
            m = re.search(r'name="csrf_token" value="([^"]+)"', r.text)
            assert m and "secure" in r.headers["set-cookie"].lower()
            r = fresh_client.client.post("https://testserver/ui/login", follow_redirects=False,
                                         data={"api_key": fresh_client.headers["reader"]["X-API-Key"],
                                               "csrf_token": m.group(1)})
            cookie = next(c for c in r.headers.get_list("set-cookie") if c.startswith(SESSION_COOKIE + "="))
            assert "secure" in cookie.lower()
        finally:
            app.state.settings = old  # type: ignore[attr-defined]

    def test_login_refusals(self, fresh_client: Service) -> None:
        c = fresh_client.client
        key = fresh_client.headers["reader"]["X-API-Key"]
        token = login_csrf(fresh_client)
        assert c.post("/ui/login", data={"api_key": key}, follow_redirects=False).status_code == 403
        assert c.post("/ui/login", data={"api_key": key, "csrf_token": "forged"},
                      follow_redirects=False).status_code == 403
        r = c.post("/ui/login", data={"api_key": "iasmon_wrong", "csrf_token": token}, follow_redirects=False)
        assert r.status_code == 401 and "unknown or revoked" in r.text
        assert SESSION_COOKIE not in c.cookies

    def test_forged_expired_and_revoked_sessions_end(self, fresh_client: Service) -> None:
        secret = fresh_client.settings.session_secret
        c = fresh_client.client
        with fresh_client.sessions.begin() as s:
            issued = create_key(session=s, role="reader", name="to-revoke")
            key_id = issued.record.id
        forged = sign_token("not-the-secret", UiSession(key_id, "reader", int(time.time()) + 600, "x"))
        expired = sign_token(secret, UiSession(key_id, "reader", int(time.time()) - 1, "x"))
        for value in (forged, expired, "garbage", forged.split(".")[0] + "." + expired.split(".")[1]):
            c.cookies.set(SESSION_COOKIE, value)
            assert c.get("/ui/", follow_redirects=False).status_code == 303
        # rightly signed but never opened by a sign-in: no session on the server
        c.cookies.set(SESSION_COOKIE, sign_token(secret, UiSession(key_id, "reader", int(time.time()) + 600, "x")))
        assert c.get("/ui/", follow_redirects=False).status_code == 303
        token = login_csrf(fresh_client)
        r = c.post("/ui/login", data={"api_key": issued.secret, "csrf_token": token}, follow_redirects=False)
        assert r.status_code == 303
        assert c.get("/ui/", follow_redirects=False).status_code == 200
        with fresh_client.sessions.begin() as s:
            revoke_key(session=s, key_id=key_id)
        assert c.get("/ui/", follow_redirects=False).status_code == 303
        # a role claim that is not the key's is refused
        with fresh_client.sessions() as s:
            writer_id = s.scalars(select(ApiKey.id).where(ApiKey.role == "reader", ApiKey.revoked_at.is_(None))).first()
        c.cookies.set(SESSION_COOKIE, sign_token(secret, UiSession(int(writer_id or 0), "admin", int(time.time()) + 60,
                                                                   "x")))
        assert c.get("/ui/", follow_redirects=False).status_code == 303

    def test_logout_needs_the_token_and_ends_the_session(self, fresh_client: Service) -> None:
        csrf = sign_in(fresh_client, "reader")
        c = fresh_client.client
        assert c.post("/ui/logout", data={}, follow_redirects=False).status_code == 403
        r = c.post("/ui/logout", data={"csrf_token": csrf}, follow_redirects=False)
        assert (r.status_code, r.headers["location"]) == (303, "/ui/login")
        assert SESSION_COOKIE not in c.cookies
        assert c.get("/ui/", follow_redirects=False).status_code == 303


class TestFormsAndRoles:
    @pytest.fixture
    def alarm(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> tuple[str, int]:
        monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
        name = service.create_asset(f"ui-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        r = service.client.post("/api/v1/recordings", data={"asset": name, "sensor": "enc"},
                                files={"file": ("t.npy", trace_bytes("misfire", 50.0, 1.0))},
                                headers=service.headers["writer"])
        assert r.status_code == 201
        a = service.client.get("/api/v1/alarms", params={"state": "active"}, headers=service.headers["reader"])
        return name, next(x["id"] for x in a.json()["data"] if x["asset"] == name)

    def test_acknowledge_needs_csrf_and_writer(self, fresh_client: Service, alarm: tuple[str, int]) -> None:
        name, alarm_id = alarm
        c = fresh_client.client
        csrf = sign_in(fresh_client, "reader")
        page = c.get("/ui/").text
        assert f"/ui/alarms/{alarm_id}/acknowledge" not in page  # no form for a reader
        r = c.post(f"/ui/alarms/{alarm_id}/acknowledge", data={"csrf_token": csrf, "note": "x"}, follow_redirects=False)
        assert r.status_code == 403 and "writer" in r.text
        csrf = sign_in(fresh_client, "writer")
        assert f"/ui/alarms/{alarm_id}/acknowledge" in c.get("/ui/").text
        r = c.post(f"/ui/alarms/{alarm_id}/acknowledge", data={"note": "x"}, follow_redirects=False)
        assert r.status_code == 403
        r = c.post(f"/ui/alarms/{alarm_id}/acknowledge", data={"note": "x", "csrf_token": "forged"},
                   follow_redirects=False)
        assert r.status_code == 403
        r = c.post(f"/ui/alarms/{alarm_id}/acknowledge", data={"note": "seen on the UI", "csrf_token": csrf,
                                                               "back": f"/ui/assets/{name}"}, follow_redirects=False)
        assert (r.status_code, r.headers["location"]) == (303, f"/ui/assets/{name}")
        a = c.get("/api/v1/alarms", params={"state": "acknowledged"}, headers=fresh_client.headers["reader"]).json()
        assert any(x["id"] == alarm_id and x["note"] == "seen on the UI" for x in a["data"])

    def test_browser_upload_needs_csrf_header_and_writer(self, fresh_client: Service, alarm: tuple[str, int],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
        name, _ = alarm
        c = fresh_client.client
        files = {"file": ("u.npy", trace_bytes("normal", 100.0, 1.0, n=77))}
        csrf = sign_in(fresh_client, "reader")
        r = c.post(f"/ui/assets/{name}/recordings", data={"sensor": "enc"}, files=files,
                   headers={"X-CSRF-Token": csrf})
        assert r.status_code == 403
        csrf = sign_in(fresh_client, "writer")
        assert c.post(f"/ui/assets/{name}/recordings", data={"sensor": "enc"}, files=files).status_code == 403
        r = c.post(f"/ui/assets/{name}/recordings", data={"sensor": "enc", "recorded_at": "2026-11-02T10:30"},
                   files=files, headers={"X-CSRF-Token": csrf})
        assert r.status_code == 201, r.text
        rid = r.json()["id"]
        assert r.json()["url"] == f"/ui/recordings/{rid}"
        rec = c.get(f"/api/v1/recordings/{rid}", headers=fresh_client.headers["reader"]).json()
        assert rec["recorded_at"].startswith("2026-11-02T10:30:00")
        r = c.post(f"/ui/assets/{name}/recordings", data={"sensor": "nope"}, files=files,
                   headers={"X-CSRF-Token": csrf})
        assert r.status_code == 404 and r.json()["field"] == "sensor"
        # the page script's errors are the API's RFC 9457 bodies
        api = c.post("/api/v1/recordings", data={"asset": name, "sensor": "nope"}, files=files,
                     headers=fresh_client.headers["writer"])
        assert r.headers["content-type"] == api.headers["content-type"] == "application/problem+json"
        assert (r.status_code, r.json()) == (api.status_code, api.json())
        c.cookies.clear()
        r = c.post(f"/ui/assets/{name}/recordings", data={"sensor": "enc"}, files=files)
        assert r.status_code == 401 and r.headers["content-type"] == "application/problem+json"
        assert r.json()["status"] == 401 and r.json()["detail"] == "sign in first"

    def test_pages_answer_404_as_html(self, fresh_client: Service) -> None:
        sign_in(fresh_client, "reader")
        for path in ("/ui/recordings/999999", "/ui/assets/no-such", "/ui/baselines/999999"):
            r = fresh_client.client.get(path)
            assert r.status_code == 404 and r.headers["content-type"].startswith("text/html"), path
            assert "Content-Security-Policy" in r.headers
