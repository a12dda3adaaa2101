"""The service under load and faults: fair job admission, the queue down, the database lost.

Independent truth: the rows and files actually present after each request, the order in which
the one worker started the jobs (their ``started_at``), a Redis server this test starts and
kills itself, and PostgreSQL backends killed with ``pg_terminate_backend`` from a side thread.
"""

from __future__ import annotations

import datetime as dt
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from service.app import create_app
from service.jobs.worker import Sweeper
from service.store.keys import create_key
from service.store.models import Job
from tests.service.api.test_reanalyse import A_SOURCES, DAY0, _baseline, _upload
from tests.service.conftest import DRIVEN_ENCODER, FreshDatabase, Service, make_settings
from tests.service.jobs.test_jobs import wait_job


@contextmanager
def _service(db: FreshDatabase, tmp: Path, **kw: object) -> Iterator[Service]:
    app = create_app(make_settings(db.url, tmp / "traces", **kw))
    with TestClient(app) as client:
        sessions = app.state.sessions
        headers = {}
        with sessions.begin() as s:
            for role in ("reader", "writer", "admin"):
                headers[role] = {"X-API-Key": create_key(session=s, role=role).secret}
        yield Service(client, app.state.settings, sessions, headers, db.backend)


@pytest.fixture
def small_queue(fresh_db: FreshDatabase, tmp_path: Path) -> Iterator[Service]:
    """One worker running one job at a time, at most 3 requests queued, 1 per kind, 1 recording per chunk."""
    with _service(fresh_db, tmp_path, workers=1, max_queued_jobs=3, max_queued_per_kind=1, reanalyse_chunk=1) as s:
        yield s


def _job_rows(service: Service, ids: list[int]) -> dict[int, Job]:
    with service.sessions() as s:
        return {j.id: j for j in s.scalars(select(Job).where(Job.id.in_(ids)))}


class TestFairScheduling:
    def test_a_reanalysis_leaves_room_and_runs_after_other_work(self, small_queue: Service) -> None:
        service = small_queue
        w, a = service.headers["writer"], service.headers["admin"]
        service.create_asset("fair", DRIVEN_ENCODER)
        recs = [_upload(service, "fair", amp, hz, seed=i, at=DAY0 + dt.timedelta(hours=i))["id"]
                for i, (hz, amp) in enumerate(A_SOURCES)]
        baseline_id = _baseline(service, recs, activate=False)

        r = service.client.post("/api/v1/recordings/reanalyse", json={"baseline_id": baseline_id}, headers=w)
        assert r.status_code == 202, r.text
        parent = r.json()
        chunks = [int(c) for c in parent["params"]["children"]]
        assert len(chunks) == len(recs) > service.settings.max_queued_jobs  # more chunks than the bound

        # A second re-analysis is refused while the first one's chunks wait (one kind, one slot) ...
        again = service.client.post("/api/v1/recordings/reanalyse", json={"baseline_id": baseline_id}, headers=w)
        assert again.status_code == 503 and again.json()["code"] == "job-queue-full", again.text
        assert int(again.headers["retry-after"]) > 0
        # ... but the admin's audit and a baseline build are taken at once, not refused for the chunks.
        audit = service.client.post("/api/v1/jobs/store-audit", headers=a)
        assert audit.status_code == 202, audit.text
        build = service.client.post("/api/v1/baselines/from-recordings", json={"recording_ids": recs}, headers=w)
        assert build.status_code == 202, build.text
        waiting = [j.id for j in _job_rows(service, chunks).values() if j.status == "queued"]
        assert waiting, "every chunk already started: the test proves nothing about the order"

        for job_id in (audit.json()["id"], build.json()["id"], parent["id"]):
            done = wait_job(service.client, w, job_id, {"succeeded", "failed"}, timeout_s=120)
            assert done["status"] == "succeeded", done
        rows = _job_rows(service, [audit.json()["id"], build.json()["id"], *waiting])
        audit_start, build_start = rows[audit.json()["id"]].started_at, rows[build.json()["id"]].started_at
        assert audit_start is not None and build_start is not None
        # The one worker took the audit, then the build, before every chunk still waiting at their submission.
        assert audit_start <= build_start
        assert all(build_start <= rows[c].started_at for c in waiting)  # type: ignore[operator]

    def test_the_bound_still_holds_for_other_kinds(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        with _service(fresh_db, tmp_path, embedded_worker=False, max_queued_jobs=2, max_queued_per_kind=5) as service:
            body = {"asset": "beta14-tmc40p", "sensor": "driven-encoder"}
            w, a = service.headers["writer"], service.headers["admin"]
            codes = [service.client.post("/api/v1/baselines/simulate", json=body, headers=w).status_code
                     for _ in range(3)]
            assert codes == [202, 202, 503]
            # The maintenance job is not refused because other kinds fill the bound.
            assert service.client.post("/api/v1/jobs/store-audit", headers=a).status_code == 202
            with service.sessions() as s:
                assert s.scalar(select(func.count()).select_from(Job).where(Job.status == "queued")) == 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RedisServer:
    """A ``redis-server`` of this test's own, on a free port, keeping nothing on disk."""

    def __init__(self, tmp: Path) -> None:
        self.port = _free_port()
        self.tmp = tmp
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        exe = shutil.which("redis-server")
        assert exe is not None
        self.proc = subprocess.Popen(
            [exe, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
             "--daemonize", "no", "--dir", str(self.tmp)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("redis-server did not start")

    def kill(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(10)
            self.proc = None


@pytest.fixture
def own_redis(tmp_path: Path) -> Iterator[RedisServer]:
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed: the queue-down test needs a Redis it can kill")
    server = RedisServer(tmp_path)
    server.start()
    try:
        yield server
    finally:
        server.kill()


class TestQueueDown:
    def test_503_saves_nothing_and_a_lost_message_still_runs(
        self, fresh_db: FreshDatabase, tmp_path: Path, own_redis: RedisServer
    ) -> None:
        with _service(fresh_db, tmp_path, queue_url=own_redis.url, embedded_worker=False) as service:
            a = service.headers["admin"]
            jobs = service.client.app.state.jobs  # type: ignore[attr-defined]

            def queued(service: Service = service) -> list[int]:
                with service.sessions() as s:
                    return list(s.scalars(select(Job.id).where(Job.status == "queued").order_by(Job.id)))

            first = service.client.post("/api/v1/jobs/store-audit", headers=a)
            assert first.status_code == 202, first.text
            assert jobs.pending_ids() == {first.json()["id"]}

            own_redis.kill()
            for path, body in (("/api/v1/jobs/store-audit", None),
                               ("/api/v1/baselines/simulate", {"asset": "beta14-tmc40p", "sensor": "driven-encoder"})):
                r = service.client.post(path, json=body, headers=a)
                assert r.status_code == 503, r.text
                assert r.headers["content-type"].startswith("application/problem+json")
                assert r.json()["code"] == "queue-unavailable" and int(r.headers["retry-after"]) > 0
            assert queued() == [first.json()["id"]]  # nothing saved

            # The queue dies between the check and the enqueue: the row stays queued, the
            # message is not sent, and the sweep enqueues it once the queue is back.
            from service.jobs.runner import submit_job

            with service.sessions.begin() as s:
                lost = submit_job(session=s, kind="store-audit", params={}).id
            assert jobs.enqueue(lost, "store-audit") is False
            own_redis.start()  # the same port, empty: the first message is lost too
            swept = Sweeper(service.sessions, jobs, requeue_after_s=0.0).sweep()
            assert sorted(swept.requeued) == [first.json()["id"], lost]
            assert jobs.pending_ids() == {first.json()["id"], lost}
