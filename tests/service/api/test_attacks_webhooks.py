"""Webhooks under attack: redirects, a slow receiver, a weak secret, and the delivery log.

Before: a receiver's 302 was followed as a GET with the signature headers and recorded as
delivered; one sender thread served every URL, so a receiver that timed out delayed the
others by ~32 s a delivery; an empty secret was accepted in production. Independent truth:
local HTTP receivers started here record what reaches them and when.
"""

from __future__ import annotations

import re
import threading
import time
import uuid
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient
from pydantic import ValidationError
from sqlalchemy import select

from service.cli import app as cli_app
from service.config import MIN_WEBHOOK_SECRET_BYTES, Settings
from service.jobs.webhooks import Notifier
from service.pipeline import analysis
from service.store.models import WebhookDelivery
from tests.service.api._fake_analysis import fake_analyse, trace_bytes
from tests.service.conftest import DRIVEN_ENCODER, Service

SECRET = "s" * MIN_WEBHOOK_SECRET_BYTES


class Receiver:
    """A local receiver: answers ``status`` (with ``Location`` for a 3xx) after ``delay_s``."""

    def __init__(self, status: int = 200, delay_s: float = 0.0, location: str = "") -> None:
        self.requests: list[dict[str, Any]] = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def _answer(self) -> None:
                n = int(self.headers.get("Content-Length") or 0)
                body = self.rfile.read(n) if n else b""
                outer.requests.append({"method": self.command, "path": self.path, "t": time.monotonic(),
                                       "headers": dict(self.headers), "body": body})
                time.sleep(delay_s)
                try:
                    self.send_response(status)
                    if location:
                        self.send_header("Location", location)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                except OSError:  # the sender gave up waiting
                    pass

            do_POST = do_GET = _answer

            def log_message(self, *args: Any) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.server.server_port}/hook"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


def _wait(predicate: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture
def hooked(service: Service, monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """``hook(*receivers, timeout_s)``: the app's webhooks pointed at the receivers; an upload of a misfire."""
    monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
    app = service.client.app
    old_settings, old_notifier = app.state.settings, app.state.notifier  # type: ignore[attr-defined]
    opened: list[Receiver] = []

    def hook(*receivers: Receiver, timeout_s: float = 5.0) -> Any:
        opened.extend(receivers)
        app.state.settings = old_settings.model_copy(  # type: ignore[attr-defined]
            update={"webhook_urls": ",".join(r.url for r in receivers), "webhook_secret": SECRET})
        app.state.notifier = Notifier(service.sessions, SECRET, first_backoff_s=0.05,  # type: ignore[attr-defined]
                                      timeout_s=timeout_s)
        name = service.create_asset(f"wh-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        r = service.client.post("/api/v1/recordings", data={"asset": name, "sensor": "enc"},
                                files={"file": ("t.npy", trace_bytes("misfire", 50.0, 10.0, n=1))},
                                headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        return time.monotonic()

    try:
        yield hook
    finally:
        app.state.notifier.close(timeout_s=0.5)  # type: ignore[attr-defined]
        app.state.settings, app.state.notifier = old_settings, old_notifier  # type: ignore[attr-defined]
        for r in opened:
            r.close()


def _rows(service: Service, url: str) -> list[WebhookDelivery]:
    with service.sessions() as s:
        return list(s.scalars(select(WebhookDelivery).where(WebhookDelivery.url == url).order_by(WebhookDelivery.id)))


class TestRedirects:
    def test_3xx_is_a_failed_delivery_never_followed(self, service: Service, hooked: Any) -> None:
        target = Receiver()
        redirector = Receiver(status=302, location=target.url)
        hooked(redirector)
        assert _wait(lambda: bool(_rows(service, redirector.url))
                     and _rows(service, redirector.url)[0].status != "pending", 10)
        (row,) = _rows(service, redirector.url)
        assert (row.status, row.last_status_code, row.attempts) == ("failed", 302, 1)
        assert row.last_error and "redirect" in row.last_error and "not followed" in row.last_error
        assert len(redirector.requests) == 1 and redirector.requests[0]["method"] == "POST"
        time.sleep(0.2)
        assert target.requests == []  # the signed body went nowhere else
        target.close()

    def test_delivery_log_for_admins(self, service: Service, hooked: Any) -> None:
        redirector = Receiver(status=307, location="http://127.0.0.1:9/elsewhere")
        ok = Receiver()
        hooked(redirector, ok)
        assert _wait(lambda: all(r.status != "pending" for r in _rows(service, redirector.url) + _rows(service, ok.url))
                     and len(ok.requests) == 1, 10)
        for role in ("reader", "writer"):
            assert service.client.get("/api/v1/webhooks/deliveries", headers=service.headers[role]).status_code == 403
        r = service.client.get("/api/v1/webhooks/deliveries", params={"status": "failed", "limit": 1000},
                               headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        mine = [d for d in r.json()["data"] if d["url"] == redirector.url]
        assert [(d["status"], d["last_status_code"], d["event"]) for d in mine] == [("failed", 307, "opened")]
        delivered = service.client.get("/api/v1/webhooks/deliveries", params={"status": "delivered", "limit": 1000},
                                       headers=service.headers["admin"]).json()["data"]
        assert [(d["status"], d["attempts"]) for d in delivered if d["url"] == ok.url] == [("delivered", 1)]
        page = service.client.get("/api/v1/webhooks/deliveries", params={"limit": 1},
                                  headers=service.headers["admin"]).json()
        assert len(page["data"]) == 1 and page["count"] >= 2 and page["next_before_id"] == page["data"][0]["id"]
        nxt = service.client.get("/api/v1/webhooks/deliveries",
                                 params={"limit": 1, "before_id": page["next_before_id"]},
                                 headers=service.headers["admin"]).json()
        assert nxt["data"][0]["id"] < page["data"][0]["id"]
        # the fleet page shows admins the same log (a sentence for each outcome), others nothing of it
        for role, shown in (("admin", True), ("writer", False)):
            c = TestClient(service.client.app)
            form = c.get("/ui/login").text
            token = re.search(r'name="csrf_token" value="([^"]+)"', form)
            assert token
            r = c.post("/ui/login", data={"api_key": service.headers[role]["X-API-Key"], "csrf_token": token.group(1)},
                       follow_redirects=False)
            assert r.status_code == 303
            page_html = c.get("/ui/").text
            assert ("Webhook deliveries" in page_html) is shown
            if shown:
                assert redirector.url in page_html and "HTTP 307" in page_html and "not followed" in page_html


class TestSlowReceiver:
    def test_a_slow_receiver_delays_only_itself(self, service: Service, hooked: Any) -> None:
        slow = Receiver(delay_s=3.0)  # answers after the sender's 0.5 s time-out, every time
        fast = Receiver()
        sent_at = hooked(slow, fast, timeout_s=0.5)  # the slow one first in the list
        assert _wait(lambda: len(fast.requests) == 1, 5)
        assert fast.requests[0]["t"] - sent_at < 0.45  # not behind the slow one's 0.5 s time-out
        assert _wait(lambda: _rows(service, slow.url)[0].status == "failed", 15)
        (row,) = _rows(service, slow.url)
        assert row.attempts == 5 and row.last_status_code is None and "timed out" in (row.last_error or "")
        assert _rows(service, fast.url)[0].status == "delivered"


class TestSecretInProduction:
    BASE: dict[str, Any] = {"environment": "production", "database_url": "sqlite:////tmp/iasmon-prod-test.db",  # noqa: RUF012
                            "trace_dir": "/tmp/iasmon-prod-traces", "webhook_urls": "https://hooks.example/alarm"}

    @pytest.mark.parametrize("secret", ["", "short", "x" * (MIN_WEBHOOK_SECRET_BYTES - 1)])
    def test_short_secret_refused(self, secret: str) -> None:
        with pytest.raises(ValidationError, match="IASMON_WEBHOOK_SECRET must be at least 32 bytes"):
            Settings(**self.BASE, webhook_secret=secret)

    def test_long_secret_or_no_webhooks_accepted(self) -> None:
        assert Settings(**self.BASE, webhook_secret="x" * MIN_WEBHOOK_SECRET_BYTES).webhook_secret
        assert Settings(**{**self.BASE, "webhook_urls": ""}).webhook_url_list == []
        assert Settings(environment="development", webhook_urls="http://h/", webhook_secret="").webhook_url_list

    def test_serve_refuses_to_start(self, monkeypatch: pytest.MonkeyPatch) -> None:
        for k, v in {"IASMON_ENVIRONMENT": "production", "IASMON_DATABASE_URL": self.BASE["database_url"],
                     "IASMON_TRACE_DIR": self.BASE["trace_dir"], "IASMON_WEBHOOK_URLS": self.BASE["webhook_urls"],
                     "IASMON_WEBHOOK_SECRET": "short"}.items():
            monkeypatch.setenv(k, v)
        res = CliRunner().invoke(cli_app, ["serve"])
        assert res.exit_code == 2
        assert "IASMON_WEBHOOK_SECRET must be at least 32 bytes" in res.output
