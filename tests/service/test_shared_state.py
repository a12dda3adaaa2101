"""Stateless API processes (issue 15): what one process needs of another's state is shared.

- the UI session key, when ``IASMON_SESSION_SECRET`` is unset, is generated once per
  database and every app on it signs with it (a cookie from one process opens the other);
- the trace store's placement lock holds across processes (a ``flock``);
- the start-up clean-up leaves another process's in-flight upload alone;
- ``iasmon serve --workers 2``: two uvicorn processes start together on one fresh
  database, one admin key is created, and the embedded workers run a job;
- a webhook delivery a dead process left pending is sent by a worker's sweep.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
from fastapi.testclient import TestClient

from service.app import create_app
from service.store.traces import TraceStorage, TraceStore
from tests.service.conftest import FreshDatabase, make_settings
from tests.service.live import ROOT, LiveServer


def test_session_key_shared_by_every_app_on_a_database(fresh_db: FreshDatabase, tmp_path: Path) -> None:
    secrets = []
    for _ in range(2):
        settings = make_settings(fresh_db.url, tmp_path / "traces")
        assert settings.session_secret == ""
        with TestClient(create_app(settings)):
            secrets.append(settings.session_secret)
    assert secrets[0] == secrets[1] and len(secrets[0]) >= 40
    explicit = make_settings(fresh_db.url, tmp_path / "traces", session_secret="s" * 32)
    with TestClient(create_app(explicit)):
        assert explicit.session_secret == "s" * 32


HOLDER = """
import sys, time
from pathlib import Path
from service.store.traces import TraceStore
store = TraceStore(Path(sys.argv[1]))
with store.exclusive():
    Path(sys.argv[2]).write_text(str(time.time()))
    time.sleep(1.5)
    released = time.time()
Path(sys.argv[3]).write_text(str(released))
"""


def test_placement_lock_holds_across_processes(tmp_path: Path) -> None:
    store = TraceStore(tmp_path / "store")
    assert isinstance(store, TraceStorage)
    held, released = tmp_path / "held", tmp_path / "released"
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(store.root), str(held), str(released)],
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.monotonic() + 60
        while not held.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert held.exists()
        with store.exclusive():
            got = time.time()
        proc.wait(30)
        assert got >= float(released.read_text()) - 0.05  # only after the other process let go
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_clean_tmp_spares_young_in_flight_files(tmp_path: Path) -> None:
    store = TraceStore(tmp_path / "store")
    old, young = store.tmp_dir / "upload-old.part", store.tmp_dir / "upload-young.part"
    old.write_bytes(b"x")
    young.write_bytes(b"y")
    os.utime(old, (time.time() - 7200, time.time() - 7200))
    assert store.clean_tmp(min_age_s=3600) == 1
    assert not old.exists() and young.exists()


def test_serve_with_two_worker_processes(tmp_path: Path) -> None:
    server = LiveServer(tmp_path / "site", args=("--workers", "2"),
                        extra_env={"IASMON_BOOTSTRAP_BASELINES": "false"})
    try:
        assert server.stdout().count("created an admin key") == 1  # two processes, one key
        assert "2 API processes" in server.stderr()
        key = {"X-API-Key": server.admin_key}
        with httpx.Client(base_url=server.url, headers=key, timeout=30) as c:
            job = c.post("/api/v1/jobs/store-audit").json()
            deadline = time.monotonic() + 90
            while job["status"] not in ("succeeded", "failed") and time.monotonic() < deadline:
                time.sleep(0.2)
                job = c.get(f"/api/v1/jobs/{job['id']}").json()
            assert job["status"] == "succeeded", job
            assert all(c.get("/health").status_code == 200 for _ in range(6))
    finally:
        server.stop()
    assert server.proc.returncode in (0, -15)


def test_worker_sends_webhook_deliveries_a_dead_process_left_pending(
    fresh_db: FreshDatabase, tmp_path: Path
) -> None:
    """A delivery recorded by a process that died before sending it (pending, old) is sent by
    a worker's sweep, signed, once by that worker; a young pending one is left to its process."""
    import datetime as dt

    from sqlalchemy import select

    from service.jobs.queue import JobQueue
    from service.jobs.webhooks import sign
    from service.jobs.worker import Worker
    from service.store.db import make_engine, make_session_factory, migrate
    from service.store.models import Alarm, Recording, Sensor, WebhookDelivery, utcnow
    from tests.service.api.test_alarms import Receiver

    engine = make_engine(fresh_db.url)
    migrate(engine)
    sessions = make_session_factory(engine)
    receiver = Receiver(fail_first=0)
    with sessions.begin() as s:
        sensor = s.scalars(select(Sensor).where(Sensor.name == "driven-encoder")).one()
        rec = Recording(asset_id=sensor.asset_id, sensor_id=sensor.id, sha256="a" * 64, size_bytes=1, format="npy",
                        sample_rate_hz=1e5, recorded_at=utcnow(), extraction={})
        s.add(rec)
        s.flush()
        alarm = Alarm(asset_id=sensor.asset_id, sensor_id=sensor.id, fault="misfire", opened_recording_id=rec.id,
                      last_fault_recording_id=rec.id)
        s.add(alarm)
        s.flush()
        rows = [WebhookDelivery(alarm_id=alarm.id, event="opened", url=receiver.url, payload={"n": i},
                                status="pending", attempts=0, created_at=utcnow() - dt.timedelta(seconds=age))
                for i, age in enumerate((600.0, 5.0))]
        s.add_all(rows)
        s.flush()
        old, young = rows[0].id, rows[1].id
    settings = make_settings(fresh_db.url, tmp_path / "traces", webhook_secret="k" * 16)
    queue = JobQueue(settings, sessions)
    worker = Worker(settings, sessions, queue)
    try:
        worker.start()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            with sessions() as s:
                if s.get(WebhookDelivery, old).status != "pending":  # type: ignore[union-attr]
                    break
            time.sleep(0.05)
        assert worker.resend_webhooks() == []  # already sent by this worker: not again
        with sessions() as s:
            assert s.get(WebhookDelivery, old).status == "delivered"  # type: ignore[union-attr]
            assert s.get(WebhookDelivery, young).status == "pending"  # type: ignore[union-attr]
    finally:
        worker.close()
        queue.close()
        receiver.close()
        engine.dispose()
    assert len(receiver.requests) == 1
    req = receiver.requests[0]
    assert req["headers"]["X-Iasmon-Delivery"] == str(old)
    assert req["headers"]["X-Iasmon-Signature"] == sign("k" * 16, req["body"])
