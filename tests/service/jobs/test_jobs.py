"""Jobs: worker processes, progress on the row, the store audit, crashes, restarts."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from service.app import create_app
from service.config import UNBOUNDED, QueueBounds
from service.errors import ServiceUnavailable
from service.jobs.runner import SHUTDOWN, ProgressWriter, admit, register_kind, submit_job
from service.store.db import make_engine, make_session_factory, migrate
from service.store.jobs import INTERRUPTED, claim_job
from service.store.keys import create_key
from service.store.models import Job, Recording, Sensor
from tests.service.conftest import FreshDatabase, Service, make_settings
from tests.service.jobs import jobfns

register_kind("test-crash", jobfns.crash)
register_kind("test-refuse", jobfns.refuse)
register_kind("test-hold", jobfns.hold)


def wait_job(
    client: TestClient,
    headers: dict[str, str],
    job_id: int,
    until: set[str],
    timeout_s: float = 30.0,
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        job = client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()
        if job["status"] in until or time.monotonic() > deadline:
            return job  # type: ignore[no-any-return]
        time.sleep(0.05)


class TestQueueBounds:
    """The two queue settings travel as one object; the admission they bound, counted by hand."""

    def test_settings_give_both_numbers_as_one_object(self, tmp_path: Path) -> None:
        settings = make_settings("sqlite://", tmp_path / "t", max_queued_jobs=7, max_queued_per_kind=3)
        assert settings.queue_bounds == QueueBounds(total=7, per_kind=3)
        assert UNBOUNDED == QueueBounds(None, None)

    def test_per_kind_then_total_then_maintenance_exempt(self, fresh_db: FreshDatabase) -> None:
        engine = make_engine(fresh_db.url)
        migrate(engine)
        sessions = make_session_factory(engine)
        bounds = QueueBounds(total=3, per_kind=2)
        with sessions.begin() as s:
            for _ in range(2):
                submit_job(session=s, kind="test-hold", params={}, bounds=bounds)
            with pytest.raises(ServiceUnavailable, match="limit per kind is 2") as per_kind:
                submit_job(session=s, kind="test-hold", params={}, bounds=bounds)
            submit_job(session=s, kind="test-refuse", params={}, bounds=bounds)  # 3rd waiting, other kind
            with pytest.raises(ServiceUnavailable, match="3 jobs are waiting already") as total:
                admit(session=s, kind="test-crash", bounds=bounds)
            admit(session=s, kind="store-audit", bounds=bounds)  # maintenance: not refused by the total
            admit(session=s, kind="test-crash", bounds=UNBOUNDED)
        assert per_kind.value.code == total.value.code == "job-queue-full"
        engine.dispose()


class TestProgressWriter:
    def test_clip_monotonic_throttle(self, service: Service) -> None:
        with service.sessions.begin() as s:  # held under a long lease: no worker's sweep touches it
            job_id = submit_job(session=s, kind="store-audit", params={}).id
            token = claim_job(session=s, job_id=job_id, owner="test:1:a", ttl_s=600.0)
        clock = [0.0]
        w = ProgressWriter(service.sessions, job_id, token=token, min_step=0.1, min_interval_s=1.0,
                           clock=lambda: clock[0])

        def stored() -> float:
            with service.sessions() as s:
                return float(s.scalars(select(Job.progress).where(Job.id == job_id)).one())

        w(0.05)
        assert stored() == 0.0 and w.writes == 0  # small step, too soon
        w(0.2)
        assert stored() == pytest.approx(0.2, abs=1e-12) and w.writes == 1
        w(0.1)  # going back is ignored
        assert w.value == pytest.approx(0.2, abs=1e-12) and w.writes == 1
        clock[0] = 2.0
        w(0.21)  # small step but enough time passed
        assert stored() == pytest.approx(0.21, abs=1e-12)
        w(7.0)  # clipped
        assert stored() == 1.0
        with pytest.raises(ValueError, match="finite"):
            w(float("nan"))
        with service.sessions.begin() as s:
            s.get(Job, job_id).status = "failed"  # type: ignore[union-attr]


class TestStoreAudit:
    def test_audit_finds_missing_corrupt_orphan(self, service: Service) -> None:
        store = service.client.app.state.store  # type: ignore[attr-defined]
        rng = np.random.default_rng(7)
        blobs = [rng.bytes(5000 + i) for i in range(4)]
        digests = [hashlib.sha256(b).hexdigest() for b in blobs]
        for b, d in zip(blobs, digests, strict=True):
            p = store.path_for(d)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(b)
        store.path_for(digests[1]).write_bytes(b"tampered")  # corrupt
        store.path_for(digests[2]).unlink()  # missing
        # digests[3]: a file no recording refers to (orphan)
        with service.sessions.begin() as s:
            sensor = s.scalars(select(Sensor).where(Sensor.name == "driven-encoder")).first()
            assert sensor is not None
            for d in digests[:3]:
                s.add(
                    Recording(
                        asset_id=sensor.asset_id,
                        sensor_id=sensor.id,
                        sha256=d,
                        size_bytes=1,
                        format="npy",
                        sample_rate_hz=1e5,
                        recorded_at=__import__("service.store.models").store.models.utcnow(),
                        extraction={},
                    )
                )
        r = service.client.post("/api/v1/jobs/store-audit", headers=service.headers["admin"])
        assert r.status_code == 202 and r.headers["location"] == f"/api/v1/jobs/{r.json()['id']}"
        assert r.json()["status"] == "queued"
        job = wait_job(service.client, service.headers["reader"], r.json()["id"], {"succeeded", "failed"})
        assert job["status"] == "succeeded", job
        assert job["progress"] == 1.0 and job["started_at"] and job["finished_at"]
        res = job["result"]
        assert digests[1] in res["corrupt"] and digests[2] in res["missing"]
        assert digests[3] in res["orphans"]
        assert digests[0] not in res["corrupt"] + res["missing"] + res["orphans"]

    def test_reader_cannot_start(self, service: Service) -> None:
        r = service.client.post("/api/v1/jobs/store-audit", headers=service.headers["writer"])
        assert r.status_code == 403

    def test_unknown_job_404(self, service: Service) -> None:
        r = service.client.get("/api/v1/jobs/2147483647", headers=service.headers["reader"])
        assert r.status_code == 404


def _submit(service: Service, kind: str, params: dict[str, Any]) -> int:
    with service.sessions.begin() as s:
        job_id = submit_job(session=s, kind=kind, params=params).id
    service.client.app.state.jobs.enqueue(job_id)  # type: ignore[attr-defined]
    return job_id


class TestFailures:
    def test_crashed_worker_marks_failed(self, service: Service) -> None:
        job_id = _submit(service, "test-crash", {})
        job = wait_job(service.client, service.headers["reader"], job_id, {"succeeded", "failed"})
        assert job["status"] == "failed"
        assert "exited with code 3" in job["error"]

    def test_error_in_job_marks_failed_with_reason(self, service: Service) -> None:
        job_id = _submit(service, "test-refuse", {"what": "the impossible"})
        job = wait_job(service.client, service.headers["reader"], job_id, {"succeeded", "failed"})
        assert job["status"] == "failed"
        assert job["error"] == "ValueError: cannot do 'the impossible'"


class TestLifecycle:
    def test_progress_then_shutdown_then_restart(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        settings = make_settings(fresh_db.url, tmp_path / "t", workers=1)
        release = tmp_path / "release"
        # a job left 'running' by a previous crash, and one still queued
        engine = make_engine(fresh_db.url)
        migrate(engine)
        sessions = make_session_factory(engine)
        with sessions.begin() as s:
            stale = Job(kind="store-audit", status="running", params={})
            s.add(stale)
            queued = submit_job(session=s, kind="store-audit", params={})
            s.flush()
            stale_id, queued_id = stale.id, queued.id
            key = {"X-API-Key": create_key(session=s, role="admin").secret}
        with TestClient(create_app(settings)) as c:
            job = c.get(f"/api/v1/jobs/{stale_id}", headers=key).json()
            assert job["status"] == "failed" and job["error"] == INTERRUPTED
            assert wait_job(c, key, queued_id, {"succeeded", "failed"})["status"] == "succeeded"
            with sessions.begin() as s:
                held = submit_job(session=s, kind="test-hold", params={"release": str(release)}).id
            c.app.state.jobs.enqueue(held)  # type: ignore[attr-defined]
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                job = c.get(f"/api/v1/jobs/{held}", headers=key).json()
                if job["status"] == "running" and job["progress"] == 0.5:
                    break
                time.sleep(0.05)
            assert (job["status"], job["progress"]) == ("running", 0.5)
        # the service stopped while the job ran: failed with that reason, not left running
        with sessions() as s:
            row = s.get(Job, held)
            assert row is not None and (row.status, row.error) == ("failed", SHUTDOWN)
        engine.dispose()
