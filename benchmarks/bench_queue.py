"""Queue engine benchmark (issue 15): what Huey's two storages cost per job message.

Measures, for ``SqliteHuey`` (the embedded default: a file, no server) and ``RedisHuey``
(the fleet's queue), the time to enqueue one job message and to dequeue it again
(median over ``--messages`` messages, three rounds), next to a job's own cost (a
baseline build: tens of seconds; the spawn of its process: ~1-2 s). Target: the queue
adds well under 1 % to a job; the message path is never the bottleneck.

Usage: ``python benchmarks/bench_queue.py [--redis-url URL] [--messages 500]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

from huey import Huey, RedisHuey, SqliteHuey

ROOT = Path(__file__).absolute().parents[1]
sys.path.insert(0, str(ROOT))


def round_trip(huey: Huey, n: int) -> tuple[float, float]:
    """Median enqueue and dequeue time of one message, s."""
    task = huey.task(name="run_job")(lambda job_id: None)
    enq, deq = [], []
    for i in range(n):
        t = time.perf_counter()
        task(i)
        enq.append(time.perf_counter() - t)
    for _ in range(n):
        t = time.perf_counter()
        msg = huey.dequeue()
        deq.append(time.perf_counter() - t)
        assert msg is not None
    assert huey.dequeue() is None
    return statistics.median(enq), statistics.median(deq)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--redis-url", default=os.environ.get("IASMON_TEST_REDIS_URL", "redis://127.0.0.1:6379/0"))
    ap.add_argument("--messages", type=int, default=500)
    args = ap.parse_args()
    print(f"bench_queue: load average {os.getloadavg()[0]:.1f}, {args.messages} messages x 3 rounds")
    with tempfile.TemporaryDirectory() as tmp:
        makers = {
            "SqliteHuey (embedded)": lambda: SqliteHuey(f"b-{uuid.uuid4().hex[:6]}", filename=f"{tmp}/q.db",
                                                         results=False, timeout=30),
            "RedisHuey (fleet)": lambda: RedisHuey(f"b-{uuid.uuid4().hex[:6]}", url=args.redis_url, results=False,
                                                   blocking=False),
        }
        for name, make in makers.items():
            try:
                rounds = [round_trip(make(), args.messages) for _ in range(3)]
            except Exception as exc:  # Redis not running
                print(f"{name:24s} skipped: {exc}")
                continue
            e = statistics.median(r[0] for r in rounds) * 1e3
            d = statistics.median(r[1] for r in rounds) * 1e3
            print(f"{name:24s} enqueue {e:.3f} ms, dequeue {d:.3f} ms per message "
                  f"(target: << 1 % of a 30 s baseline job = 300 ms)")


if __name__ == "__main__":
    main()
