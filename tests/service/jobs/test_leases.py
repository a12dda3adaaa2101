"""Job leases: fenced results, a worker that dies with its service, cooperating processes.

The kill -9 case runs a real service process (``start_runtime`` in a subprocess), kills
it with SIGKILL while its job holds, and checks with the operating system (``/proc``)
that the worker died too, then with the database that after a restart no baseline
appeared from the dead job and the job is ``failed`` with the interruption reason.
"""

from __future__ import annotations

import datetime as dt
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from service.api.routes.jobs import job_public
from service.app import start_runtime
from service.jobs.baselines import store_job_baseline
from service.jobs.context import JobContext, Lease, LeaseLost
from service.jobs.queue import JobQueue
from service.jobs.runner import register_kind, submit_job, worker_main
from service.jobs.worker import Sweeper, Worker
from service.store.baselines import activate_baseline
from service.store.db import make_engine, make_session_factory, migrate
from service.store.jobs import INTERRUPTED, claim_job, recover_interrupted
from service.store.models import Baseline, Job, Sensor, utcnow
from service.store.traces import TraceStore
from tests.service.conftest import FreshDatabase, make_settings
from tests.service.jobs import jobfns

register_kind("test-hold-baseline", jobfns.hold_then_baseline)
register_kind("test-refuse", jobfns.refuse)

REPO = Path(__file__).resolve().parents[3]


def _db(url: str) -> Any:
    engine = make_engine(url)
    migrate(engine)
    return engine, make_session_factory(engine)


def _sensor_id(sessions: Any, name: str = "driven-encoder") -> int:
    with sessions() as s:
        return int(s.scalars(select(Sensor.id).where(Sensor.name == name)).one())


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")  # a zombie has exited


def _ctx(sessions: Any, tmp_path: Path, job_id: int, token: str, params: dict[str, Any]) -> JobContext:
    return JobContext(
        job_id=job_id, params=params, settings=make_settings("sqlite://", tmp_path), sessions=sessions,
        store=TraceStore(tmp_path / "t"), progress=lambda f: None, lease=Lease(job_id, token, 30.0),
    )


def _grid(lo: float, hi: float) -> dict[str, Any]:
    return {"grid": [{"crank_hz": lo, "bands": {}}, {"crank_hz": hi, "bands": {}}]}


class TestFencing:
    def test_lost_lease_stores_nothing(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        engine, sessions = _db(fresh_db.url)
        sensor_id = _sensor_id(sessions)
        with sessions.begin() as s:
            job_id = submit_job(session=s, kind="store-audit", params={}).id
        with sessions.begin() as s:
            token = claim_job(session=s, job_id=job_id, owner="dead-host:1:x", ttl_s=30.0)
        assert token is not None
        with sessions.begin() as s:  # the lease ran out; a restart failed the job
            s.get(Job, job_id).lease_expires_at = utcnow() - dt.timedelta(seconds=1)  # type: ignore[union-attr]
        with sessions.begin() as s:
            assert recover_interrupted(session=s) == 1
        ctx = _ctx(sessions, tmp_path, job_id, token, {"activate": True})
        with pytest.raises(LeaseLost):
            store_job_baseline(ctx, sensor_id, "simulation", _grid(20, 40), {})
        with sessions() as s:
            assert s.scalar(select(func.count()).select_from(Baseline).where(Baseline.job_id == job_id)) == 0
            job = s.get(Job, job_id)
            assert job is not None and (job.status, job.error, job.result) == ("failed", INTERRUPTED, None)
            assert s.get(Sensor, sensor_id).active_baseline_id is None  # type: ignore[union-attr]
        engine.dispose()

    def test_holder_stores_candidate_and_completes_in_one_commit(
        self, fresh_db: FreshDatabase, tmp_path: Path
    ) -> None:
        engine, sessions = _db(fresh_db.url)
        sensor_id = _sensor_id(sessions)
        results = []
        for params, data in (({}, _grid(20, 40)), ({"activate": True}, _grid(20, 40)),
                             ({"activate": True}, _grid(25, 30)), ({"activate": True, "force": True}, _grid(25, 30))):
            with sessions.begin() as s:
                job_id = submit_job(session=s, kind="store-audit", params=params).id
                token = claim_job(session=s, job_id=job_id, owner="me", ttl_s=30.0)
            assert token is not None
            res = store_job_baseline(_ctx(sessions, tmp_path, job_id, token, params), sensor_id, "simulation",
                                     data, {})
            with sessions() as s:
                job, sensor = s.get(Job, job_id), s.get(Sensor, sensor_id)
                assert job is not None and sensor is not None
                assert (job.status, job.result) == ("succeeded", res)
                results.append((res["activated"], sensor.active_baseline_id == res["baseline_id"]))
            if params == {"activate": True} and data == _grid(25, 30):
                assert "covers crank speeds 25–30 Hz" in res["activation_refused"]
        # candidate; activated (nothing to replace); refused (narrower); forced
        assert results == [(False, False), (True, True), (False, False), (True, True)]
        engine.dispose()


class TestActivationRoute:
    def test_narrower_refused_409_unless_forced(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        from fastapi.testclient import TestClient

        from service.app import create_app
        from service.store.baselines import store_baseline
        from service.store.keys import create_key

        app = create_app(make_settings(fresh_db.url, tmp_path / "t"))
        with TestClient(app) as c:
            with app.state.sessions.begin() as s:
                key = {"X-API-Key": create_key(session=s, role="writer").secret}
                sensor = s.scalars(select(Sensor).where(Sensor.name == "driven-encoder")).one()
                wide = store_baseline(session=s, sensor=sensor, source="simulation", data=_grid(20, 40),
                                      provenance={}).id
                narrow = store_baseline(session=s, sensor=sensor, source="simulation", data=_grid(25, 30),
                                        provenance={}, activate=False).id
            r = c.post(f"/api/v1/baselines/{narrow}/activate", headers=key)
            assert r.status_code == 409 and r.json()["code"] == "baseline-coverage"
            assert "25–30 Hz" in r.json()["detail"] and "20–40 Hz" in r.json()["detail"]
            assert c.get(f"/api/v1/baselines/{wide}", headers=key).json()["active"] is True
            r = c.post(f"/api/v1/baselines/{narrow}/activate", params={"force": "true"}, headers=key)
            assert r.status_code == 200 and r.json()["active"] is True
            with app.state.sessions() as s:  # wider again: covers, so no force needed
                assert activate_baseline(session=s, baseline_id=wide).id == wide


class TestCooperation:
    def test_start_leaves_live_leases_alone(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        engine, sessions = _db(fresh_db.url)
        with sessions.begin() as s:
            live = submit_job(session=s, kind="store-audit", params={}).id
            dead = submit_job(session=s, kind="store-audit", params={}).id
            assert claim_job(session=s, job_id=live, owner="other:1:a", ttl_s=600.0)
            assert claim_job(session=s, job_id=dead, owner="other:2:b", ttl_s=600.0)
            s.get(Job, dead).lease_expires_at = utcnow() - dt.timedelta(seconds=5)  # type: ignore[union-attr]
        settings = make_settings(fresh_db.url, tmp_path / "t", workers=1)
        queue = JobQueue(settings, sessions)
        worker = Worker(settings, sessions, queue)
        assert worker.start().failed == 1
        worker.close()
        queue.close()
        with sessions() as s:
            assert s.get(Job, live).status == "running"  # type: ignore[union-attr]
            view = job_public(s.get(Job, live)).model_dump()  # type: ignore[arg-type]
            assert view["lease_owner"] == "other:1:a" and view["lease_expires_at"] is not None
            assert "lease_token" not in view  # the fence's secret is never shown
            assert (s.get(Job, dead).status, s.get(Job, dead).error) == ("failed", INTERRUPTED)  # type: ignore[union-attr]
        engine.dispose()


    def test_running_service_fails_a_lease_that_expires_later(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        """A cooperating process that crashed after this one started: its job is failed once
        its lease runs out (every worker sweeps the leases while it runs)."""
        engine, sessions = _db(fresh_db.url)
        with sessions.begin() as s:
            other = submit_job(session=s, kind="store-audit", params={}).id
            assert claim_job(session=s, job_id=other, owner="other:1:a", ttl_s=1.0)
        settings = make_settings(fresh_db.url, tmp_path / "t", workers=1, job_lease_s=0.5)
        queue = JobQueue(settings, sessions)
        worker = Worker(settings, sessions, queue)
        try:
            assert worker.start().failed == 0  # still leased at start: left alone
            with sessions() as s:
                assert s.get(Job, other).status == "running"  # type: ignore[union-attr]
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                with sessions() as s:
                    if s.get(Job, other).status == "failed":  # type: ignore[union-attr]
                        break
                time.sleep(0.1)
            with sessions() as s:
                job = s.get(Job, other)
                assert job is not None and (job.status, job.error) == ("failed", INTERRUPTED)
        finally:
            worker.close()
            queue.close()
        engine.dispose()


    def test_lost_message_enqueued_again_and_a_duplicate_runs_once(
        self, fresh_db: FreshDatabase, tmp_path: Path
    ) -> None:
        """A queued row whose message never reached the queue is enqueued by the sweep,
        once while its message waits; a duplicate message is claimed by nobody."""
        engine, sessions = _db(fresh_db.url)
        settings = make_settings(fresh_db.url, tmp_path / "t", workers=1)
        queue = JobQueue(settings, sessions)
        with sessions.begin() as s:  # committed, but its submitter died before the enqueue
            lost = submit_job(session=s, kind="store-audit", params={}).id
            young = submit_job(session=s, kind="store-audit", params={}).id
            s.get(Job, lost).created_at = utcnow() - dt.timedelta(seconds=60)  # type: ignore[union-attr]
        sweeper = Sweeper(sessions, queue, requeue_after_s=30.0)
        assert sweeper.sweep().requeued == [lost]  # the young one's submitter may still enqueue it
        assert sweeper.sweep().requeued == []  # its message waits: not enqueued twice
        assert queue.pending_ids() == {lost} and queue.pending_count() == 1
        queue.enqueue(lost)  # a duplicate
        queue.enqueue(young)
        worker = Worker(settings, sessions, queue)
        try:
            worker.start()
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                with sessions() as s:
                    states = {s.get(Job, j).status for j in (lost, young)}  # type: ignore[union-attr]
                if states == {"succeeded"} and queue.pending_count() == 0:
                    break
                time.sleep(0.1)
            with sessions() as s:
                for j in (lost, young):
                    job = s.get(Job, j)
                    assert job is not None and (job.status, job.error) == ("succeeded", None)
            assert queue.pending_count() == 0
        finally:
            worker.close()
            queue.close()
        engine.dispose()


class TestLogging:
    def test_user_error_warning_without_traceback(
        self, fresh_db: FreshDatabase, tmp_path: Path, caplog: pytest.LogCaptureFixture
    ) -> None:
        engine, sessions = _db(fresh_db.url)
        settings = make_settings(fresh_db.url, tmp_path / "t")
        with sessions.begin() as s:
            bad = submit_job(session=s, kind="test-refuse", params={"what": "x"}).id
            good = submit_job(session=s, kind="store-audit", params={}).id
        from service.jobs.maintenance import audit_store

        with caplog.at_level(logging.INFO, logger="service.jobs.runner"):
            worker_main(settings, bad, jobfns.refuse)
            worker_main(settings, good, audit_store)
        records = [r for r in caplog.records if r.name == "service.jobs.runner"]
        failed = [r for r in records if "failed" in r.getMessage()]
        assert len(failed) == 1 and failed[0].levelno == logging.WARNING and failed[0].exc_info is None
        assert "cannot do 'x'" in failed[0].getMessage()
        msgs = [r.getMessage() for r in records if r.levelno == logging.INFO]
        assert any(f"job {good} (store-audit) started" in m for m in msgs)
        assert any(f"job {good} (store-audit) succeeded" in m for m in msgs)
        with sessions() as s:
            assert s.get(Job, good).status == "succeeded" and s.get(Job, bad).status == "failed"  # type: ignore[union-attr]
        engine.dispose()


SERVER = """
import sys, time
from service.app import start_runtime
from service.api.routes.jobs import job_public
from service.jobs.runner import register_kind
from tests.service.conftest import make_settings
from tests.service.jobs import jobfns
register_kind("test-hold-baseline", jobfns.hold_then_baseline)
start_runtime(make_settings(sys.argv[1], sys.argv[2], workers=1, job_lease_s=1.0))
print("started", flush=True)
time.sleep(120)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
class TestKillMinus9:
    def test_no_baseline_from_the_dead_job_and_a_true_final_state(
        self, fresh_db: FreshDatabase, tmp_path: Path
    ) -> None:
        engine, sessions = _db(fresh_db.url)
        sensor_id = _sensor_id(sessions)
        pidfile, release = tmp_path / "worker.pid", tmp_path / "release"
        with sessions.begin() as s:
            job_id = submit_job(
                session=s, kind="test-hold-baseline",
                params={"pidfile": str(pidfile), "release": str(release), "sensor_id": sensor_id,
                        "activate": True},
            ).id
        server = subprocess.Popen(
            [sys.executable, "-c", SERVER, fresh_db.url, str(tmp_path / "traces")],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 60
            while not pidfile.exists() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert pidfile.exists(), "the job never started"
            while time.monotonic() < deadline:  # the pid is written before progress 0.5
                with sessions() as s:
                    if s.get(Job, job_id).progress == 0.5:  # type: ignore[union-attr]
                        break
                time.sleep(0.05)
            worker = int(pidfile.read_text())
            assert _alive(worker)
            os.kill(server.pid, signal.SIGKILL)
            server.wait(10)
            t_kill = time.monotonic()
            while _alive(worker) and time.monotonic() - t_kill < 10:
                time.sleep(0.05)
            assert not _alive(worker), "the worker outlived its service"
            release.touch()  # what the orphan waited for: a living worker would store now
            with sessions() as s:  # killed: nobody wrote the job's end yet
                assert s.get(Job, job_id).status == "running"  # type: ignore[union-attr]
            time.sleep(1.5)  # past the 1 s lease
            runtime = start_runtime(make_settings(fresh_db.url, tmp_path / "traces", workers=1, job_lease_s=1.0))
            try:
                time.sleep(1.0)
                with sessions() as s:
                    job = s.get(Job, job_id)
                    assert job is not None
                    assert (job.status, job.error, job.result) == ("failed", INTERRUPTED, None)
                    assert s.scalar(select(func.count()).select_from(Baseline)) == 0
                    assert s.get(Sensor, sensor_id).active_baseline_id is None  # type: ignore[union-attr]
            finally:
                runtime.close()
        finally:
            if server.poll() is None:
                server.kill()
                server.wait(10)
        engine.dispose()
