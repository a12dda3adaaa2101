"""The service under load and faults: fair job admission, the queue down, the database lost.

Independent truth: the rows and files actually present after each request, the order in which
the one worker started the jobs (their ``started_at``), a Redis server this test starts and
kills itself, and PostgreSQL backends killed with ``pg_terminate_backend`` from a side thread.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import hashlib
import io
import json
import os
import random
import shutil
import socket
import sqlite3
import subprocess
import threading
import time
import tracemalloc
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import create_engine, func, make_url, select, text
from sqlalchemy.exc import IntegrityError, OperationalError

from service.app import create_app
from service.jobs.worker import Sweeper
from service.store.db import transient_error
from service.store.models import Job, Recording
from tests.service.api.test_reanalyse import A_SOURCES, DAY0, _baseline, _upload
from tests.service.api.test_upload import BOUNDARY, REF, _stand_in, multipart_body
from tests.service.conftest import (
    DRIVEN_ENCODER,
    PG_ENV,
    FreshDatabase,
    Service,
    fresh_database,
    make_settings,
    serving,
)
from tests.service.jobs.test_jobs import wait_job


@contextmanager
def _service(db: FreshDatabase, tmp: Path, **kw: object) -> Iterator[Service]:
    with serving(create_app(make_settings(db.url, tmp / "traces", **kw)), db.backend) as svc:
        yield svc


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


def _stand_in_upload(monkeypatch: pytest.MonkeyPatch) -> None:
    """Uploads analysed by a fixed stand-in (only the service's storage is under test)."""
    from service.api.routes import recordings

    monkeypatch.setattr(recordings, "upload_analyser", lambda settings: _stand_in())


def _upload_bytes(service: Service, data: bytes, name: str = "t.npy") -> Any:
    return service.client.post("/api/v1/recordings", data=REF, files={"file": (name, data)},
                               headers=service.headers["writer"])


def _stored(service: Service, data: bytes) -> list[int]:
    digest = hashlib.sha256(data).hexdigest()
    with service.sessions() as s:
        return list(s.scalars(select(Recording.id).where(Recording.sha256 == digest)))


def _locked(backend: str) -> OperationalError:
    """The driver error a lost connection (PostgreSQL) or a held lock (SQLite) raises."""
    if backend == "sqlite":
        return OperationalError("INSERT INTO recordings …", {}, sqlite3.OperationalError("database is locked"))
    import psycopg

    return OperationalError("INSERT INTO recordings …", {},
                            psycopg.OperationalError("server closed the connection unexpectedly"))


class TestTransientClassification:
    def test_what_is_transient(self) -> None:
        import psycopg

        assert transient_error(OperationalError("s", {}, sqlite3.OperationalError("database is locked")))
        assert not transient_error(OperationalError("s", {}, sqlite3.OperationalError("database or disk is full")))
        assert not transient_error(OperationalError("s", {}, sqlite3.OperationalError("no such table: x")))
        assert transient_error(OperationalError("s", {}, psycopg.errors.AdminShutdown("terminating connection")))
        assert transient_error(OperationalError("s", {}, psycopg.OperationalError("consuming input failed")))
        assert not transient_error(IntegrityError("s", {}, psycopg.errors.UniqueViolation("duplicate key")))
        assert not transient_error(ValueError("database is locked"))


class TestDatabaseFaults:
    def test_one_fault_is_retried_and_stored_once(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        from service.intake import ingest

        _stand_in_upload(monkeypatch)
        real, faults = ingest.add_recording, [_locked(service.backend)]

        def flaky(**kw: Any) -> Any:
            if faults:
                raise faults.pop()
            return real(**kw)

        monkeypatch.setattr(ingest, "add_recording", flaky)
        data = os.urandom(256)
        r = _upload_bytes(service, data)
        assert r.status_code == 201, r.text
        assert _stored(service, data) == [r.json()["id"]] and not faults

    def test_a_lasting_fault_is_503_and_leaves_nothing(self, service: Service,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
        from service.intake import ingest

        _stand_in_upload(monkeypatch)

        def down(**kw: Any) -> Any:
            raise _locked(service.backend)

        monkeypatch.setattr(ingest, "add_recording", down)
        before = service.snapshot()
        data = os.urandom(256)
        r = _upload_bytes(service, data)
        assert r.status_code == 503, r.text
        assert r.json()["code"] == "database-unavailable" and int(r.headers["retry-after"]) > 0
        assert r.headers["content-type"].startswith("application/problem+json")
        assert service.snapshot() == before  # no row, no file
        # The same upload again, the database back: stored once, 201 — and then 200 with the same id.
        monkeypatch.setattr(ingest, "add_recording", _real_add_recording())
        again = _upload_bytes(service, data)
        assert again.status_code == 201, again.text
        third = _upload_bytes(service, data)
        assert third.status_code == 200 and third.json()["id"] == again.json()["id"]
        assert _stored(service, data) == [again.json()["id"]]

    def test_a_read_fault_answers_503_not_500(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        from service.api.routes import assets

        def down(**kw: Any) -> Any:
            raise _locked(service.backend)

        monkeypatch.setattr(assets, "list_assets", down)
        r = service.client.get("/api/v1/assets", headers=service.headers["reader"])
        assert r.status_code == 503 and r.json()["code"] == "database-unavailable", r.text
        assert int(r.headers["retry-after"]) > 0


def _real_add_recording() -> Any:
    from service.store.recordings import add_recording

    return add_recording


class TestOrphanSweep:
    def test_the_workers_sweep_removes_old_files_without_rows(self, fresh_db: FreshDatabase, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
        _stand_in_upload(monkeypatch)
        with _service(fresh_db, tmp_path, workers=1, orphan_grace_s=600.0) as service:
            worker = service.client.app.state.runtime.worker  # type: ignore[attr-defined]
            store = service.client.app.state.store  # type: ignore[attr-defined]
            kept = os.urandom(200)
            r = _upload_bytes(service, kept)
            assert r.status_code == 201, r.text
            paths = {}
            for name in ("old", "young"):
                blob = os.urandom(100)
                p = store.path_for(hashlib.sha256(blob).hexdigest())
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(blob)
                paths[name] = p
            hour_ago = time.time() - 3600
            os.utime(paths["old"], (hour_ago, hour_ago))
            row_file = store.path_for(hashlib.sha256(kept).hexdigest())
            os.utime(row_file, (hour_ago, hour_ago))  # old too, but a recording refers to it
            removed = worker.sweep_store()
            assert removed == [paths["old"].name]
            assert not paths["old"].exists() and paths["young"].exists() and row_file.exists()


def _terminator(admin_url: str, app_name: str, stop: threading.Event, kills: list[int]) -> None:
    """Terminate the PostgreSQL backends of ``app_name`` (this test's app only) every 20–250 ms."""
    rng = random.Random(7)
    engine = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            while not stop.wait(rng.uniform(0.02, 0.25)):
                n = conn.execute(text(
                    "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                    "WHERE datname = current_database() AND application_name = :app AND pid <> pg_backend_pid()"
                ), {"app": app_name}).scalar()
                kills.append(int(n or 0))
    finally:
        engine.dispose()


class TestPostgresKilled:
    def test_201_is_stored_and_5xx_is_not(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        base = os.environ.get(PG_ENV)
        if not base:
            pytest.skip(f"{PG_ENV} is not set: the PostgreSQL fault test needs a server")
        db = fresh_database("postgres", tmp_path)
        app_name = f"iasmon-fault-{uuid.uuid4().hex[:8]}"
        url = make_url(db.url).update_query_dict({"application_name": app_name}).render_as_string(
            hide_password=False)
        _stand_in_upload(monkeypatch)
        try:
            with _service(FreshDatabase(url, "postgres"), tmp_path, embedded_worker=False) as service:
                stop, kills = threading.Event(), []
                killer = threading.Thread(target=_terminator, args=(base, app_name, stop, kills), daemon=True)
                killer.start()
                answers: list[tuple[int, bytes, Any]] = []
                try:
                    # until both outcomes were met often enough to test them (how often a kill meets an
                    # upload depends on the machine's speed), at most 600 uploads
                    for i in range(600):
                        data = i.to_bytes(4, "big") + os.urandom(252)
                        r = _upload_bytes(service, data, name=f"t{i}.npy")
                        answers.append((r.status_code, data, r.json()))
                        seen = [c for c, _, _ in answers]
                        if i >= 149 and seen.count(201) >= 5 and seen.count(503) >= 5:
                            break
                finally:
                    stop.set()
                    killer.join(10)
                assert sum(kills) > 20, f"too few connections killed to test anything: {sum(kills)}"
                codes = [c for c, _, _ in answers]
                assert 500 not in codes and set(codes) <= {201, 503}, sorted(set(codes))
                assert codes.count(201) >= 5 and codes.count(503) >= 5, (codes.count(201), codes.count(503))
                files = {p.name for p in Path(service.settings.trace_dir).rglob("*") if p.is_file()
                         and p.parent.name != "tmp"}
                unknown = 0
                for code, data, body in answers:
                    ids = _stored(service, data)
                    if code == 201:
                        assert ids == [body["id"]], (code, body)
                        assert hashlib.sha256(data).hexdigest() in files
                    else:
                        assert body["code"] == "database-unavailable" and ids == [], body
                        unknown += hashlib.sha256(data).hexdigest() in files
                # Files without a row are only those of an unknown outcome (the sweep's, later).
                with service.sessions() as s:
                    rows = set(s.scalars(select(Recording.sha256)))
                assert len(files - rows) == unknown
                print(f"\n{len(codes)} uploads, {sum(kills)} backends killed: {codes.count(201)} x 201, "
                      f"{codes.count(503)} x 503, {unknown} of unknown outcome")
        finally:
            db.drop()


#: Samples of the adversarial trace: float64 noise around the encoder's 3.5 V trigger level.
NOISE_SAMPLES = 300_000


def _noise_npy(seed: int) -> bytes:
    buf = io.BytesIO()
    np.save(buf, 3.5 + 3.0 * np.random.default_rng(seed).standard_normal(NOISE_SAMPLES))
    return buf.getvalue()


async def _asgi_upload(app: Any, chunks: list[bytes], headers: list[tuple[bytes, bytes]]) -> tuple[int, Any]:
    sent: list[dict[str, Any]] = []
    pulled = 0

    async def receive() -> dict[str, Any]:
        nonlocal pulled
        if pulled < len(chunks):
            pulled += 1
            return {"type": "http.request", "body": chunks[pulled - 1], "more_body": pulled < len(chunks)}
        return {"type": "http.disconnect"}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
             "scheme": "http", "path": "/api/v1/recordings", "raw_path": b"/api/v1/recordings", "query_string": b"",
             "root_path": "", "headers": headers, "server": ("testserver", 80), "client": ("testclient", 5000)}
    await app(scope, receive, send)
    status = next(m["status"] for m in sent if m["type"] == "http.response.start")
    return status, json.loads(b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body"))


class TestMemoryBudget:
    def test_eight_adversarial_uploads_at_the_limit_stay_within_the_budget(
        self, fresh_db: FreshDatabase, tmp_path: Path
    ) -> None:
        from service.intake.admission import analysis_gate
        from service.pipeline.analysis import analysis_bytes, claimed_samples

        files = [_noise_npy(seed) for seed in range(8)]
        probe = tmp_path / "probe.npy"
        probe.write_bytes(files[0])
        assert claimed_samples(probe) == NOISE_SAMPLES
        # Room for three analyses at once: the eight must take turns (or be told to come back).
        budget = 3 * analysis_bytes(NOISE_SAMPLES)
        with _service(fresh_db, tmp_path, max_upload_bytes=len(files[0]) + 4096, analysis_memory_bytes=budget,
                      max_concurrent_analyses=8) as service:
            app = service.client.app
            gate = analysis_gate(service.settings)
            bodies = [multipart_body({**REF, "sample_rate_hz": "102400"}, f, filename=f"n{i}.npy")
                      for i, f in enumerate(files)]
            requests = [([b[i:i + 65536] for i in range(0, len(b), 65536)],
                         [(b"content-type", f"multipart/form-data; boundary={BOUNDARY}".encode()),
                          (b"content-length", str(len(b)).encode()),
                          (b"x-api-key", service.headers["writer"]["X-API-Key"].encode())]) for b in bodies]
            before = service.snapshot()

            async def all_at_once() -> list[tuple[int, Any]]:
                return list(await asyncio.gather(*(_asgi_upload(app, c, h) for c, h in requests)))

            tracemalloc.start()
            try:
                answers = asyncio.run(all_at_once())
                _, peak = tracemalloc.get_traced_memory()
            finally:
                tracemalloc.stop()
            codes = sorted(code for code, _ in answers)
            # Noise never turns a shaft: analysed → 422 (not-turning); refused for memory → 503.
            assert set(codes) <= {422, 503}, answers
            analysed = [b for c, b in answers if c == 422]
            busy = [b for c, b in answers if c == 503]
            assert analysed and all(b["code"] in ("not-turning", "no-pulses") for b in analysed), answers
            assert all(b["code"] == "analysis-busy" for b in busy), busy
            assert gate.peak_reserved_bytes <= budget and gate.reserved_bytes == 0 and gate.running == 0
            # What the process allocated while the eight ran, the service's own buffers included.
            assert peak <= budget, f"peak {peak / 2**20:.1f} MiB > budget {budget / 2**20:.1f} MiB"
            assert service.snapshot() == before  # nothing stored, no file left
            print(f"\n8 uploads of {NOISE_SAMPLES} noise samples: {len(analysed)} analysed, {len(busy)} x 503; "
                  f"traced peak {peak / 2**20:.1f} MiB of a {budget / 2**20:.1f} MiB budget")

    def test_a_trace_beyond_the_whole_budget_is_413_before_it_is_read(
        self, fresh_db: FreshDatabase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
    ) -> None:
        from service.pipeline import analysis

        reads: list[Path] = []
        real = analysis.read_options_trace
        monkeypatch.setattr(analysis, "read_options_trace",
                            lambda path, *a, **k: reads.append(path) or real(path, *a, **k))
        data = _noise_npy(0)
        budget = analysis.analysis_bytes(NOISE_SAMPLES) - 1
        with _service(fresh_db, tmp_path, analysis_memory_bytes=budget) as service:
            before = service.snapshot()
            r = service.client.post("/api/v1/recordings", data={**REF, "sample_rate_hz": "102400"},
                                    files={"file": ("n.npy", data)}, headers=service.headers["writer"])
            assert r.status_code == 413 and r.json()["code"] == "trace-exceeds-memory-budget", r.text
            assert "'n.npy'" in r.json()["detail"] and reads == []
            assert service.snapshot() == before


class TestPageUpload:
    def test_the_page_answers_the_same_problems(self, fresh_db: FreshDatabase, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
        from service.intake import ingest
        from service.pipeline import analysis
        from tests.service.ui.test_auth import sign_in

        data = _noise_npy(0)
        with _service(fresh_db, tmp_path, analysis_memory_bytes=analysis.analysis_bytes(NOISE_SAMPLES) - 1) as service:
            csrf = sign_in(service, "writer")
            before = service.snapshot()
            url, fields = f"/ui/assets/{REF['asset']}/recordings", {"sensor": REF["sensor"], "sample_rate_hz": "102400"}
            r = service.client.post(url, data=fields, files={"file": ("n.npy", data)}, headers={"X-CSRF-Token": csrf})
            assert r.status_code == 413 and r.json()["code"] == "trace-exceeds-memory-budget", r.text

            def down(**kw: Any) -> Any:
                raise _locked(service.backend)

            from service.ui import pages

            monkeypatch.setattr(pages, "upload_analyser", lambda settings: _stand_in())
            monkeypatch.setattr(ingest, "add_recording", down)
            r = service.client.post(url, data=fields, files={"file": ("s.npy", os.urandom(300))},
                                    headers={"X-CSRF-Token": csrf})
            assert r.status_code == 503 and r.json()["code"] == "database-unavailable", r.text
            assert int(r.headers["retry-after"]) > 0
            assert service.snapshot() == before


class TestFiguresAdmitted:
    def test_figures_of_a_stored_trace_wait_for_the_budget(self, fresh_db: FreshDatabase, tmp_path: Path) -> None:
        from service.intake.admission import analysis_gate
        from tests.service.api.test_upload import _npy, tone_pulses
        from tests.service.ui.test_auth import sign_in

        with _service(fresh_db, tmp_path, analysis_memory_bytes=900 * 2**20, max_concurrent_analyses=3) as service:
            x = tone_pulses(20.0, 100.0, 102400.0, 2.0, seed=1)
            r = service.client.post("/api/v1/recordings", data={**REF, "sample_rate_hz": "102400"},
                                    files={"file": ("t.npy", _npy(x))}, headers=service.headers["writer"])
            assert r.status_code == 201, r.text
            rid, reader = r.json()["id"], service.headers["reader"]
            assert service.client.get(f"/api/v1/recordings/{rid}/ias", headers=reader).status_code == 200
            gate = analysis_gate(service.settings)
            with gate.admitted(gate.budget_bytes - 1000):  # another analysis holds the budget
                for what in ("ias", "spectrum"):
                    busy = service.client.get(f"/api/v1/recordings/{rid}/{what}", headers=reader)
                    assert busy.status_code == 503 and busy.json()["code"] == "analysis-busy", busy.text
                    assert int(busy.headers["retry-after"]) > 0
                sign_in(service, "reader")
                page = service.client.get(f"/ui/recordings/{rid}")
                assert page.status_code == 200 and "memory budget" in page.text
            assert gate.reserved_bytes == 0
            assert service.client.get(f"/api/v1/recordings/{rid}/spectrum", headers=reader).status_code == 200
