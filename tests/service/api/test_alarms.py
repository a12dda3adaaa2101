"""Alarms through the API: one alarm per asset, sensor and fault while it persists, acknowledged by a
writer with a note, cleared after IASMON_ALARM_CLEAR_AFTER (3 here) consecutive normal verdicts; webhooks
signed with HMAC-SHA256, retried with backoff and recorded, checked against a local receiver.

Truth: the verdict sequence the test uploads (stand-in analysis, tests/service/api/_fake_analysis.py) and,
for the signature, an HMAC computed here with the standard library.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import threading
import time
import uuid
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from sqlalchemy import select

from service.jobs.webhooks import Notifier
from service.pipeline import analysis
from service.store.models import WebhookDelivery
from tests.service.api._fake_analysis import fake_analyse, trace_bytes
from tests.service.conftest import DRIVEN_ENCODER, Service

SECRET = "webhook-test-secret"


class Uploader:
    def __init__(self, service: Service, asset: str) -> None:
        self.service, self.asset, self.n = service, asset, 0

    def __call__(self, verdict: str) -> int:
        self.n += 1
        half = 100.0 if verdict == "normal" else 50.0
        r = self.service.client.post(
            "/api/v1/recordings", data={"asset": self.asset, "sensor": "enc"},
            files={"file": ("t.npy", trace_bytes(verdict, half, 10.0, n=self.n))},
            headers=self.service.headers["writer"])
        assert r.status_code == 201, r.text
        return int(r.json()["id"])


@pytest.fixture
def asset(service: Service, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[str, Uploader]]:
    monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
    name = service.create_asset(f"al-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    yield name, Uploader(service, name)


def alarms(service: Service, asset: str, state: str | None = None) -> list[dict[str, Any]]:
    params = {"state": state} if state else {}
    r = service.client.get("/api/v1/alarms", params=params, headers=service.headers["reader"])
    assert r.status_code == 200, r.text
    return [a for a in r.json()["data"] if a["asset"] == asset]


def ack(service: Service, alarm_id: int, note: str, role: str = "writer") -> Any:
    return service.client.post(f"/api/v1/alarms/{alarm_id}/acknowledge", json={"note": note},
                               headers=service.headers[role])


class TestLifecycle:
    def test_open_persist_acknowledge_clear(self, service: Service, asset) -> None:
        name, up = asset
        assert service.settings.alarm_clear_after == 3
        up("normal")
        assert alarms(service, name) == []
        first = up("misfire")
        second = up("misfire")
        (a,) = alarms(service, name, "active")
        assert (a["fault"], a["sensor"], a["fault_count"]) == ("misfire", "enc", 2)
        assert (a["opened_recording_id"], a["last_fault_recording_id"]) == (first, second)

        assert ack(service, a["id"], "checking injector", role="reader").status_code == 403
        r = ack(service, a["id"], "checking injector")
        assert r.status_code == 200, r.text
        assert (r.json()["state"], r.json()["note"]) == ("acknowledged", "checking injector")
        assert r.json()["acknowledged_at"] is not None
        assert ack(service, a["id"], "again").status_code == 409
        assert alarms(service, name, "active") == []

        up("normal")
        up("normal")
        (a,) = alarms(service, name, "acknowledged")
        assert a["normal_streak"] == 2
        up("misfire+crack")  # breaks the run of normals and opens a crack alarm beside it
        by_fault = {x["fault"]: x for x in alarms(service, name)}
        assert set(by_fault) == {"misfire", "crack"}
        assert (by_fault["misfire"]["normal_streak"], by_fault["misfire"]["fault_count"]) == (0, 3)
        assert by_fault["crack"]["state"] == "active"

        up("normal")
        up("normal")
        assert {x["state"] for x in alarms(service, name)} == {"acknowledged", "active"}
        last = up("normal")
        cleared = alarms(service, name, "cleared")
        assert {x["fault"] for x in cleared} == {"misfire", "crack"}
        assert all(x["cleared_recording_id"] == last and x["cleared_at"] for x in cleared)
        assert alarms(service, name, "active") == alarms(service, name, "acknowledged") == []

    def test_no_baseline_verdicts_change_nothing(self, service: Service, asset) -> None:
        name, up = asset
        up("misfire")
        for _ in range(4):
            up("no-baseline")
        (a,) = alarms(service, name, "active")
        assert a["normal_streak"] == 0 and a["fault_count"] == 1

    def test_baseline_mismatch_opens_no_alarm_and_clears_none(self, service: Service, asset) -> None:
        """``baseline-mismatch`` is no judgement: it opens no fault alarm, and a run of them neither
        clears an open alarm nor breaks its count of faults."""
        name, up = asset
        up("baseline-mismatch")
        assert alarms(service, name) == []
        up("misfire")
        for _ in range(4):
            up("baseline-mismatch")
        (a,) = alarms(service, name, "active")
        assert a["normal_streak"] == 0 and a["fault_count"] == 1
        r = service.client.get("/api/v1/diagnoses", params={"asset": name, "verdict": "baseline-mismatch"},
                               headers=service.headers["reader"])
        assert r.status_code == 200, r.text
        assert [d["verdict"] for d in r.json()["data"]] == ["baseline-mismatch"] * 5

    def test_refusals(self, service: Service) -> None:
        assert ack(service, 2**31 - 1, "x").status_code == 404
        assert service.client.get("/api/v1/alarms", params={"state": "bogus"},
                                  headers=service.headers["reader"]).status_code == 422
        r = service.client.post("/api/v1/alarms/1/acknowledge", json={"note": "x", "extra": 1},
                                headers=service.headers["writer"])
        assert r.status_code in (404, 422)
        assert service.client.get("/api/v1/alarms").status_code == 401


class Receiver:
    """A local webhook receiver on 127.0.0.1 that answers 500 to the first ``fail_first`` requests."""

    def __init__(self, fail_first: int) -> None:
        self.requests: list[dict[str, Any]] = []
        self.fail_first = fail_first
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                outer.requests.append({"body": body, "headers": dict(self.headers), "t": time.monotonic()})
                code = 500 if len(outer.requests) <= outer.fail_first else 200
                self.send_response(code)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_port}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def webhook(service: Service) -> Iterator[Receiver]:
    app = service.client.app
    receiver = Receiver(fail_first=2)
    old_settings, old_notifier = app.state.settings, app.state.notifier  # type: ignore[attr-defined]
    app.state.settings = old_settings.model_copy(update={"webhook_urls": receiver.url,  # type: ignore[attr-defined]
                                                         "webhook_secret": SECRET})
    app.state.notifier = Notifier(service.sessions, SECRET, first_backoff_s=0.05)  # type: ignore[attr-defined]
    try:
        yield receiver
    finally:
        app.state.notifier.close()  # type: ignore[attr-defined]
        app.state.settings, app.state.notifier = old_settings, old_notifier  # type: ignore[attr-defined]
        receiver.close()


def wait_for(predicate: Any, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


class TestWebhook:
    def test_signed_retried_recorded(self, service: Service, asset, webhook: Receiver) -> None:
        name, up = asset
        up("misfire")
        wait_for(lambda: len(webhook.requests) >= 3)  # two refused attempts, then delivered
        (a,) = alarms(service, name, "active")
        assert ack(service, a["id"], "seen").status_code == 200
        for _ in range(3):
            up("normal")
        wait_for(lambda: len(webhook.requests) >= 5)
        reqs = webhook.requests
        events = [r["headers"]["X-Iasmon-Event"] for r in reqs]
        assert events == ["opened", "opened", "opened", "acknowledged", "cleared"]
        for r in reqs:
            expected = "sha256=" + hmac.new(SECRET.encode(), r["body"], hashlib.sha256).hexdigest()
            assert hmac.compare_digest(r["headers"]["X-Iasmon-Signature"], expected)
            assert r["headers"]["Content-Type"] == "application/json"
        payloads = [json.loads(r["body"]) for r in reqs]
        assert [p["alarm"]["id"] for p in payloads] == [a["id"]] * 5
        assert [p["alarm"]["state"] for p in payloads[2:]] == ["active", "acknowledged", "cleared"]
        assert payloads[3]["alarm"]["note"] == "seen"
        gaps = [reqs[1]["t"] - reqs[0]["t"], reqs[2]["t"] - reqs[1]["t"]]
        assert gaps[0] >= 0.05 and gaps[1] >= 0.1  # backoff doubles
        def deliveries() -> list[WebhookDelivery]:
            with service.sessions() as s:
                return list(s.scalars(select(WebhookDelivery).where(WebhookDelivery.alarm_id == a["id"])
                                      .order_by(WebhookDelivery.id)))

        wait_for(lambda: all(r.status != "pending" for r in deliveries()))  # recorded after the answer
        rows = deliveries()
        assert [(r.event, r.status, r.attempts) for r in rows] == [
            ("opened", "delivered", 3), ("acknowledged", "delivered", 1), ("cleared", "delivered", 1)]
        assert rows[0].last_status_code == 200 and rows[0].url == webhook.url

    def test_unreachable_receiver_fails_after_retries(self, service: Service, asset, webhook: Receiver) -> None:
        name, up = asset
        webhook.close()  # nothing listens any more: every attempt is refused
        up("crack")
        (a,) = alarms(service, name, "active")

        def done() -> bool:
            with service.sessions() as s:
                row = s.scalars(select(WebhookDelivery).where(WebhookDelivery.alarm_id == a["id"])).first()
                return row is not None and row.status == "failed"

        wait_for(done, timeout_s=15)
        with service.sessions() as s:
            row = s.scalars(select(WebhookDelivery).where(WebhookDelivery.alarm_id == a["id"])).one()
        assert row.attempts == 5 and row.last_status_code is None and row.last_error
