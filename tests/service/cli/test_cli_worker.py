"""``iasmon db upgrade`` and ``iasmon worker`` (issue 15): migrate once; run jobs elsewhere.

The worker runs as a real process against a SQLite database and the embedded queue
file beside it, takes a job this test submitted and enqueued, and stops on SIGTERM
with exit status 0.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from sqlalchemy import inspect, select

from service.cli import app
from service.config import Settings
from service.jobs.queue import JobQueue
from service.jobs.runner import submit_job
from service.store.db import make_engine, make_session_factory
from service.store.models import Job

runner = CliRunner()
REPO = Path(__file__).resolve().parents[3]


@pytest.fixture
def env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> dict[str, str]:
    for var in ("DATABASE_URL", "TRACE_DIR", "QUEUE_URL", "EMBEDDED_WORKER", "MIGRATE_ON_START", "WORKERS"):
        monkeypatch.delenv(f"IASMON_{var}", raising=False)
    monkeypatch.setenv("IASMON_DATA_DIR", str(tmp_path / "site"))
    return {**os.environ, "IASMON_DATA_DIR": str(tmp_path / "site")}


class TestDbUpgrade:
    def test_creates_then_is_idempotent(self, env: dict[str, str], tmp_path: Path) -> None:
        db = tmp_path / "site" / "iasmon.db"
        res = runner.invoke(app, ["db", "upgrade"])
        assert res.exit_code == 0, res.stderr
        assert "upgraded from empty to" in res.stderr
        engine = make_engine(f"sqlite:///{db}")
        tables = set(inspect(engine).get_table_names())
        engine.dispose()
        assert {"jobs", "recordings", "instance_secrets", "alembic_version"} <= tables
        again = runner.invoke(app, ["db", "upgrade"])
        assert again.exit_code == 0 and "already at" in again.stderr

    def test_unreachable_database_exit_2(self, monkeypatch: pytest.MonkeyPatch, env: dict[str, str]) -> None:
        monkeypatch.setenv("IASMON_DATABASE_URL", "postgresql+psycopg://nobody@127.0.0.1:1/none?connect_timeout=2")
        res = runner.invoke(app, ["db", "upgrade"])
        assert res.exit_code == 2 and "iasmon: error: database" in res.stderr


class TestSettings:
    def test_embedded_worker_follows_the_queue(self, env: dict[str, str]) -> None:
        assert Settings().runs_embedded_worker is True
        assert Settings(queue_url="redis://127.0.0.1:6379/0").runs_embedded_worker is False
        assert Settings(queue_url="redis://127.0.0.1:6379/0", embedded_worker=True).runs_embedded_worker is True
        assert Settings(embedded_worker=False).runs_embedded_worker is False
        s = Settings()
        assert s.queue_file == s.data_dir / "iasmon.db.queue"
        assert Settings(database_url="postgresql+psycopg://u@h/db").queue_file == s.data_dir / "queue.db"

    def test_bad_queue_url_exit_2(self, monkeypatch: pytest.MonkeyPatch, env: dict[str, str]) -> None:
        monkeypatch.setenv("IASMON_QUEUE_URL", "amqp://rabbit")
        res = runner.invoke(app, ["worker"])
        assert res.exit_code == 2 and "IASMON_QUEUE_URL" in res.stderr


class TestWorkerProcess:
    def test_runs_a_job_then_stops_on_sigterm(self, env: dict[str, str], tmp_path: Path) -> None:
        assert runner.invoke(app, ["db", "upgrade"]).exit_code == 0
        settings = Settings()
        engine = make_engine(settings.database_url)
        sessions = make_session_factory(engine)
        queue = JobQueue(settings, sessions)
        with sessions.begin() as s:
            job_id = submit_job(session=s, kind="store-audit", params={}).id
        queue.enqueue(job_id)
        proc = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "worker", "--concurrency", "1"],
            cwd=REPO, env={**env, "IASMON_MIGRATE_ON_START": "false"},
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
        try:
            deadline = time.monotonic() + 60
            status = "queued"
            while time.monotonic() < deadline and status not in ("succeeded", "failed"):
                time.sleep(0.1)
                with sessions() as s:
                    status = s.scalars(select(Job.status).where(Job.id == job_id)).one()
            assert status == "succeeded"
            with sessions() as s:
                owner = s.scalars(select(Job.lease_owner).where(Job.id == job_id)).one()
            assert owner is not None and f":{proc.pid}:" in owner  # run by that process
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
            assert proc.returncode == 0, err
            assert "worker stopped" in err
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
            queue.close()
            engine.dispose()
