"""Scale-out (issue 15): 2 API processes and 2 workers on one PostgreSQL schema and Redis.

The fleet of :mod:`tests.service.fleet` (``iasmon db upgrade`` once, two ``iasmon serve``
without embedded workers, two ``iasmon worker``) takes baseline jobs and 40 uploads
through both API processes while one worker is killed with SIGKILL in the middle of a
job. What must hold, checked against the database and every HTTP answer:

- every job ends exactly once: the killed worker's job ``failed`` with the interruption
  reason and no baseline (a stalled job is failed, never retried), every other job
  ``succeeded`` with exactly one baseline; nothing changes afterwards;
- every upload is stored once (40 rows, 40 files; the same bytes again through the
  other API process answer 200 with the existing recording);
- no answer is a 5xx.

Needs ``IASMON_TEST_POSTGRES_URL`` and a Redis server (``IASMON_TEST_REDIS_URL``, default
``redis://127.0.0.1:6379/0``; ``.ci/run`` starts both); skipped with the reason otherwise.
"""

from __future__ import annotations

import datetime as dt
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import create_engine, func, select

from service.store.jobs import INTERRUPTED
from service.store.models import Baseline, Job, Recording
from tests.service.conftest import PG_ENV
from tests.service.fleet import Fleet, pg_schema, redis_url_or_skip_reason
from tests.service.ui._traces import FS, npy, tone_pulses

pytestmark = pytest.mark.postgres

REDIS_ENV = "IASMON_TEST_REDIS_URL"
ASSET, SENSOR = "beta14-tmc40p", "driven-encoder"
T0 = dt.datetime(2026, 11, 1, 8, 0, tzinfo=dt.UTC)
N_UPLOADS, N_JOBS = 40, 4
#: Cheap baseline jobs: one grid speed, the fewest variants.
JOB_BODY = {"asset": ASSET, "sensor": SENSOR, "speeds_hz": [24.0], "variants": 2}


def _redis() -> str:
    url = os.environ.get(REDIS_ENV)
    if url:  # asked for: must be there
        reason = redis_url_or_skip_reason(url)
        assert reason is None, reason
        return url
    url = "redis://127.0.0.1:6379/0"
    if (reason := redis_url_or_skip_reason(url)) is not None:
        pytest.skip(f"{REDIS_ENV} is not set and {reason}")
    return url


@pytest.fixture
def fleet(tmp_path: Path) -> Any:
    base = os.environ.get(PG_ENV)
    if not base:
        pytest.skip(f"{PG_ENV} is not set: the multi-process test needs PostgreSQL")
    redis_url = _redis()
    url, drop = pg_schema(base)
    f = Fleet(url, redis_url, tmp_path / "fleet", lease_s=2.0)
    try:
        yield f
    finally:
        f.stop_all()
        drop()


def test_two_apis_two_workers_one_killed(fleet: Fleet) -> None:
    up = fleet.cli("db", "upgrade")
    assert up.returncode == 0, up.stderr
    made = fleet.cli("keys", "create", "--role", "writer")
    assert made.returncode == 0, made.stderr
    key = {"X-API-Key": made.stdout.strip()}
    apis = [fleet.start_api("api-1"), fleet.start_api("api-2")]
    workers = [fleet.start_worker("worker-1"), fleet.start_worker("worker-2")]
    answers: list[tuple[str, int]] = []  # (what, status) of every request
    clients = [httpx.Client(base_url=a.url, headers=key, timeout=120) for a in apis]  # type: ignore[arg-type]

    def call(i: int, method: str, path: str, **kw: Any) -> httpx.Response:
        r = clients[i % 2].request(method, path, **kw)
        answers.append((f"{method} {path} via api-{i % 2 + 1}", r.status_code))
        return r

    jobs = []
    for i in range(N_JOBS):
        r = call(i, "POST", "/api/v1/baselines/simulate", json={**JOB_BODY, "seed": i})
        assert r.status_code == 202, r.text
        jobs.append(r.json()["id"])
    traces = [npy(tone_pulses(20.3, 80.0, 2.0, seed=100 + i)) for i in range(N_UPLOADS)]

    def upload(i: int) -> httpx.Response:
        return call(i, "POST", "/api/v1/recordings",
                    files={"file": (f"run-{i}.npy", traces[i])},
                    data={"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS),
                          "recorded_at": (T0 + dt.timedelta(minutes=i)).isoformat()})

    victim = workers[0]
    with ThreadPoolExecutor(max_workers=4) as pool:
        uploads = [pool.submit(upload, i) for i in range(N_UPLOADS)]
        # kill -9 worker-1 while it holds a job (its pid is in the job's lease owner)
        killed_job = None
        deadline = time.monotonic() + 180
        while killed_job is None and time.monotonic() < deadline:
            for j in jobs:
                view = call(j, "GET", f"/api/v1/jobs/{j}").json()
                if view["status"] == "running" and f":{victim.popen.pid}:" in (view["lease_owner"] or ""):
                    killed_job = j
                    break
            else:
                time.sleep(0.2)
        assert killed_job is not None, "worker-1 never ran a job"
        os.kill(victim.popen.pid, signal.SIGKILL)
        victim.popen.wait(10)
        results = [u.result() for u in uploads]
    assert [r.status_code for r in results] == [201] * N_UPLOADS, [r.text for r in results if r.status_code != 201]
    # the same bytes again, through the other API process: the existing recording
    for i in range(5):
        again = call(i + 1, "POST", "/api/v1/recordings", files={"file": (f"again-{i}.npy", traces[i])},
                     data={"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS),
                           "recorded_at": (T0 + dt.timedelta(minutes=i)).isoformat()})
        assert again.status_code == 200 and again.json()["id"] == results[i].json()["id"], again.text

    final: dict[int, dict[str, Any]] = {}
    deadline = time.monotonic() + 300
    while len(final) < N_JOBS and time.monotonic() < deadline:
        for j in jobs:
            view = call(j, "GET", f"/api/v1/jobs/{j}").json()
            if view["status"] in ("succeeded", "failed"):
                final[j] = view
        time.sleep(0.5)
    assert len(final) == N_JOBS, f"jobs not finished: {set(jobs) - set(final)}; logs in {fleet.root}"
    time.sleep(2 * fleet.lease_s)  # past another lease: no late write from anyone
    engine = create_engine(fleet.database_url)
    try:
        with engine.connect() as conn:
            rows = {r.id: r for r in conn.execute(select(Job.id, Job.status, Job.error, Job.result)
                                                  .where(Job.id.in_(jobs)))}
            per_job = dict(conn.execute(select(Baseline.job_id, func.count()).where(Baseline.job_id.in_(jobs))
                                        .group_by(Baseline.job_id)).all())
            recordings = conn.execute(select(func.count(), func.count(func.distinct(Recording.sha256)))
                                      .select_from(Recording)).one()
    finally:
        engine.dispose()
    for j in jobs:
        assert (rows[j].status, rows[j].error) == (final[j]["status"], final[j]["error"])  # settled once
        if j == killed_job:
            assert (rows[j].status, rows[j].error, rows[j].result) == ("failed", INTERRUPTED, None)
            assert per_job.get(j, 0) == 0  # failed, not also retried into a baseline
        else:
            assert rows[j].status == "succeeded", (j, rows[j].error)
            assert per_job.get(j, 0) == 1 and rows[j].result["baseline_id"] is not None
    assert tuple(recordings) == (N_UPLOADS, N_UPLOADS)
    files = [p for p in (fleet.root / "traces").rglob("*") if p.is_file() and p.parent.name != "tmp"]
    assert len(files) == N_UPLOADS
    assert not [a for a in answers if a[1] >= 500], [a for a in answers if a[1] >= 500]
    # clean stops: the worker exits 0; uvicorn re-raises the SIGTERM it handled once it has shut down
    assert [fleet.stop(p) for p in (workers[1], *apis)] == [0, -signal.SIGTERM, -signal.SIGTERM]
    for c in clients:
        c.close()
