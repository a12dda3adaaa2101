"""Scale-out benchmark (issue 15): API and worker processes on one PostgreSQL schema + Redis.

Starts the fleet of ``tests/service/fleet.py`` (``iasmon db upgrade`` once, two
``iasmon serve`` without embedded workers, ``iasmon worker`` processes; a fresh
PostgreSQL schema, dropped afterwards, and the Redis queue) and measures, in the
same run, each figure ``--repeats`` times (median reported):

- uploads per second (upload + extraction + diagnosis of a 10 s, 102.4 kHz driven-encoder
  trace, 4 MB .npy) with 8 concurrent clients against 1 API process, then spread over
  2 API processes; p50/p95 of one upload + diagnose with 2 API processes and 8 clients;
- baseline jobs per minute (``POST /baselines/simulate``, 2 speeds x 2 variants each)
  with 1 ``iasmon worker`` process, then 2.

The ratios (2 / 1) are printed with what bounds them: the machine's cores. Target of
the issue: show the figures; on N cores the ratio cannot exceed N, and a baseline build
already uses every core through numba's threads.

Usage: ``python benchmarks/bench_scale.py [--database-url URL] [--redis-url URL]
[--repeats 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime as dt
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).absolute().parents[1]
sys.path.insert(0, str(ROOT))

from tests.service.fleet import Fleet, Proc, pg_schema, redis_url_or_skip_reason  # noqa: E402
from tests.service.ui._traces import FS, npy, tone_pulses  # noqa: E402

ASSET, SENSOR = "beta14-tmc40p", "driven-encoder"
T0 = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
CLIENTS = 8
JOB_BODY = {"asset": ASSET, "sensor": SENSOR, "speeds_hz": [24.0, 32.0], "variants": 2}


def pct(xs: list[float], q: float) -> float:
    """The q-quantile (0-1) of xs, nearest rank."""
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def uploads(apis: list[Proc], key: dict[str, str], n: int, seed0: int) -> tuple[float, list[float]]:
    """``n`` distinct uploads from 8 clients spread over ``apis``: (uploads/s, latencies s)."""
    traces = [npy(tone_pulses(20.3 + 0.01 * (i % 7), 80.0, 10.0, seed=seed0 + i)) for i in range(n)]
    clients = [httpx.Client(base_url=a.url or "", headers=key, timeout=300) for a in apis]

    def one(i: int) -> float:
        t = time.perf_counter()
        r = clients[i % len(clients)].post(
            "/api/v1/recordings", files={"file": (f"b{seed0 + i}.npy", traces[i])},
            data={"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS),
                  "recorded_at": (T0 + dt.timedelta(minutes=seed0 + i)).isoformat()})
        if r.status_code != 201:
            raise RuntimeError(f"upload {i}: {r.status_code} {r.text[:300]}")
        return time.perf_counter() - t

    t0 = time.perf_counter()
    with cf.ThreadPoolExecutor(CLIENTS) as pool:
        lat = list(pool.map(one, range(n)))
    wall = time.perf_counter() - t0
    for c in clients:
        c.close()
    return n / wall, lat


def wait_ready(worker: Proc, timeout_s: float = 120.0) -> None:
    """Until the worker logged that it consumes the queue."""
    deadline = time.monotonic() + timeout_s
    while "job(s) at once" not in worker.log.read_text(errors="replace"):
        if worker.popen.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{worker.name} did not start: {worker.log.read_text()[-2000:]}")
        time.sleep(0.1)


def jobs(fleet: Fleet, api: Proc, key: dict[str, str], n_workers: int, n_jobs: int, seed0: int) -> float:
    """Baseline jobs per minute with ``n_workers`` worker processes (started and stopped here)."""
    workers = [fleet.start_worker(f"w{seed0}-{i}") for i in range(n_workers)]
    for w in workers:
        wait_ready(w)
    with httpx.Client(base_url=api.url or "", headers=key, timeout=60) as c:
        t0 = time.perf_counter()
        ids = []
        for i in range(n_jobs):
            r = c.post("/api/v1/baselines/simulate", json={**JOB_BODY, "seed": seed0 + i})
            if r.status_code != 202:
                raise RuntimeError(f"job {i}: {r.status_code} {r.text[:300]}")
            ids.append(r.json()["id"])
        left = set(ids)
        while left:
            time.sleep(0.2)
            for j in list(left):
                st = c.get(f"/api/v1/jobs/{j}").json()
                if st["status"] == "failed":
                    raise RuntimeError(f"job {j} failed: {st['error']}")
                if st["status"] == "succeeded":
                    left.discard(j)
        wall = time.perf_counter() - t0
    for w in workers:
        fleet.stop(w)
    return n_jobs / wall * 60.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--database-url", default=os.environ.get(
        "IASMON_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"))
    ap.add_argument("--redis-url", default=os.environ.get("IASMON_TEST_REDIS_URL", "redis://127.0.0.1:6379/0"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 repeat, fewer uploads and jobs")
    args = ap.parse_args()
    repeats = 1 if args.quick else args.repeats
    n_up, n_jobs = (16, 2) if args.quick else (32, 4)
    if (reason := redis_url_or_skip_reason(args.redis_url)) is not None:
        sys.exit(f"bench_scale: {reason}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"bench_scale: {cores} cores, load average at start {os.getloadavg()[0]:.1f}; "
          f"{repeats} repeat(s), {n_up} uploads and {n_jobs} baseline jobs per measurement")
    url, drop = pg_schema(args.database_url)
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        fleet = Fleet(url, args.redis_url, Path(tmp), lease_s=10.0)
        try:
            up = fleet.cli("db", "upgrade")
            assert up.returncode == 0, up.stderr
            key = {"X-API-Key": fleet.cli("keys", "create", "--role", "writer").stdout.strip()}
            apis = [fleet.start_api("api-1"), fleet.start_api("api-2")]
            uploads(apis, key, 4, seed0=10_000)  # warm both processes (imports, numba caches)
            res: dict[str, list[Any]] = {"up1": [], "up2": [], "lat2": [], "job1": [], "job2": []}
            for r in range(repeats):
                base = 1000 * (r + 1)
                res["up1"].append(uploads(apis[:1], key, n_up, seed0=base)[0])
                rate, lat = uploads(apis, key, n_up, seed0=base + 500)
                res["up2"].append(rate)
                res["lat2"].extend(lat)
                res["job1"].append(jobs(fleet, apis[0], key, 1, n_jobs, seed0=base))
                res["job2"].append(jobs(fleet, apis[0], key, 2, n_jobs, seed0=base + 500))
                print(f"  repeat {r + 1}: uploads/s 1 API {res['up1'][-1]:.2f}, 2 APIs {res['up2'][-1]:.2f}; "
                      f"baseline jobs/min 1 worker {res['job1'][-1]:.2f}, 2 workers {res['job2'][-1]:.2f}")
        finally:
            fleet.stop_all()
            drop()
    med = {k: statistics.median(v) for k, v in res.items() if k != "lat2"}
    # ratios of the measurements taken side by side in one repeat (the load of a shared machine drifts)
    paired_up = [b / a for a, b in zip(res["up1"], res["up2"], strict=True)]
    paired_job = [b / a for a, b in zip(res["job1"], res["job2"], strict=True)]
    print("paired ratios per repeat (2 / 1): uploads " + ", ".join(f"{r:.2f}" for r in paired_up)
          + f" (median {statistics.median(paired_up):.2f}); baseline jobs "
          + ", ".join(f"{r:.2f}" for r in paired_job) + f" (median {statistics.median(paired_job):.2f})")
    lat = res["lat2"]
    print(f"uploads (8 clients):   1 API process {med['up1']:.2f}/s, 2 API processes {med['up2']:.2f}/s, "
          f"ratio {med['up2'] / med['up1']:.2f} (bound: {cores} cores; the analysis is CPU-bound)")
    print(f"upload + diagnose with 2 API processes, 8 clients: p50 {pct(lat, 0.5):.2f} s, "
          f"p95 {pct(lat, 0.95):.2f} s ({len(lat)} uploads)")
    print(f"baseline jobs:         1 worker {med['job1']:.2f}/min, 2 workers {med['job2']:.2f}/min, "
          f"ratio {med['job2'] / med['job1']:.2f} (bound: {cores} cores; each build already runs "
          "numba threads on every core)")
    print(f"load average at end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
