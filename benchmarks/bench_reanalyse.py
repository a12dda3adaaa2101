"""Re-analysis benchmark: POST /api/v1/recordings/reanalyse with 1 and 2 worker processes.

Runs the real service (``iasmon serve`` in a subprocess, as benchmarks/bench_service.py does) on a
fresh PostgreSQL schema (or ``--sqlite``), uploads N driven-encoder tone traces (4 s each) of the
reference asset, builds baseline A from four of them, and re-analyses all N recordings against fresh
copies of A (a new baseline id each run, so nothing is skipped) with ``IASMON_WORKERS`` = 1 and 2 in
alternation, restarting the service in between; ``IASMON_REANALYSE_CHUNK`` splits them into 8 chunk
jobs. Prints the median wall time from the request to the parent job's end per worker count, the
recordings per second and the ratio 1 worker / 2 workers (ideal 2 on 2 free cores; say how loaded
the machine was). No target: the issue asks that re-analysis spread over the workers.

Usage: ``python benchmarks/bench_reanalyse.py [--database-url URL | --sqlite] [--quick]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import httpx
from sqlalchemy import make_url, select

sys.path.insert(0, str(Path(__file__).absolute().parent))
from bench_service import (
    ASSET,
    FS_HZ,
    ROOT,
    SENSOR,
    Server,
    bench_arguments,
    build_baseline,
    make_key,
    served_database,
    tone_pulses,
)

sys.path.insert(0, str(ROOT))
from service.store.db import make_engine, make_session_factory
from service.store.models import Baseline, Sensor


def copy_active_baseline(database_url: str) -> int:
    """A new baseline row with the data of the reference sensor's active baseline; its id."""
    engine = make_engine(database_url)
    with make_session_factory(engine).begin() as s:
        sensor = s.scalars(select(Sensor).where(Sensor.name == SENSOR)).first()
        assert sensor is not None and sensor.active_baseline_id is not None
        src = s.get(Baseline, sensor.active_baseline_id)
        assert src is not None
        row = Baseline(asset_id=src.asset_id, sensor_id=src.sensor_id, source=src.source, data=src.data,
                       provenance={**src.provenance, "copied_from": src.id})
        s.add(row)
        s.flush()
        bid = row.id
    engine.dispose()
    return bid


def reanalyse(url: str, headers: dict[str, str], baseline_id: int, n: int) -> float:
    """Seconds from the request to the end of the re-analysis of every recording against ``baseline_id``."""
    with httpx.Client(base_url=url, headers=headers, timeout=60) as c:
        t0 = time.perf_counter()
        r = c.post("/api/v1/recordings/reanalyse", json={"baseline_id": baseline_id, "asset": ASSET})
        assert r.status_code == 202, r.text
        job = r.json()
        while job["status"] not in ("succeeded", "failed"):
            time.sleep(0.05)
            job = c.get(f"/api/v1/jobs/{job['id']}").json()
        secs = time.perf_counter() - t0
    assert job["status"] == "succeeded", job
    res = job["result"]
    assert res["diagnosed"] == n and res["failed"] == 0, res
    return secs


def main() -> None:
    args = bench_arguments(__doc__.splitlines()[0])
    n, repeats = (16, 2) if args.quick else (32, 3)
    os.environ["IASMON_REANALYSE_CHUNK"] = str(n // 8)
    os.environ["IASMON_WORKERS"] = "1"
    with served_database(args) as (database_url, server, tmpd):
        headers = make_key(database_url, role="writer")
        backend = make_url(database_url).get_backend_name()
        print(f"iasmon re-analysis benchmark — {backend}, {n} recordings of 4 s, chunks of {n // 8}; "
              f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        build_baseline(server.url, headers)  # 4 uploads + a from-recordings job, activated
        with httpx.Client(base_url=server.url, headers=headers, timeout=120) as c:
            for i in range(n - 4):
                r = c.post("/api/v1/recordings",
                           data={"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS_HZ)},
                           files={"file": (f"r{i}.npy", tone_pulses(20.0 + 0.05 * i, 100.0, 4.0, 500 + i))})
                assert r.status_code == 201, r.text
        server.stop()
        times: dict[int, list[float]] = {1: [], 2: []}
        for rep in range(repeats):
            for workers in (1, 2):
                os.environ["IASMON_WORKERS"] = str(workers)
                run = Server(database_url, tmpd / "traces", tmpd / f"server-{rep}-{workers}.log")
                try:
                    secs = reanalyse(run.url, headers, copy_active_baseline(database_url), n)
                finally:
                    run.stop()
                times[workers].append(secs)
                print(f"  run {rep + 1}, {workers} worker(s): {secs:6.1f} s ({n / secs:5.2f} recordings/s); "
                      f"load average {os.getloadavg()[0]:.1f}")
        m1, m2 = statistics.median(times[1]), statistics.median(times[2])
        print(f"median: 1 worker {m1:.1f} s, 2 workers {m2:.1f} s; ratio 1/2 = {m1 / m2:.2f} (ideal 2.0 on "
              "2 free cores; each chunk job also pays a worker process start-up)")


if __name__ == "__main__":
    main()
