"""Service benchmark: upload + diagnose latency, history query latency, concurrent uploads.

Runs the real service (``iasmon serve`` in a subprocess, uvicorn, HTTP on localhost)
against a fresh database — PostgreSQL by default (a new schema, dropped afterwards),
or SQLite with ``--sqlite`` — and prints figures against the targets of issue 6:

- upload and diagnose one 40 s, 102.4 kHz trace (driven-shaft encoder, 16 MB .npy):
  p50/p95, target p50 <= 1 s; reference: the same analysis in-process, no HTTP/DB;
- history query (GET /api/v1/diagnoses, four shapes) over 100 000 stored diagnoses:
  p50/p95, target p95 <= 50 ms on PostgreSQL; reference: GET /health (one DB round trip);
- uploads per second with 8 concurrent clients.

Usage: ``python benchmarks/bench_service.py [--database-url URL | --sqlite] [--quick]``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import datetime as dt
import io
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from sqlalchemy import create_engine, insert, make_url, select, text

ROOT = Path(__file__).absolute().parents[1]
sys.path.insert(0, str(ROOT))

from service.pipeline import analysis  # noqa: E402
from service.store.db import make_engine, make_session_factory  # noqa: E402
from service.store.keys import create_key  # noqa: E402
from service.store.models import Asset, Diagnosis, Recording, Sensor  # noqa: E402

FS_HZ = 102_400.0
ASSET, SENSOR = "beta14-tmc40p", "driven-encoder"


def tone_pulses(crank_hz: float, half_order_deg_s: float, duration_s: float, seed: int) -> bytes:
    """A 60-hole driven-shaft encoder trace (.npy, float32) with a 0.5x IAS tone and noise."""
    rng = np.random.default_rng(seed)
    fm = 0.5 * crank_hz
    t = np.arange(int(FS_HZ * duration_s)) / FS_HZ
    theta = 2 * np.pi * crank_hz * 22 / 47 * t + np.deg2rad(half_order_deg_s) / (2 * np.pi * fm) * np.sin(
        2 * np.pi * fm * t
    )
    v = np.where((theta * 60 / (2 * np.pi)) % 1.0 < 0.5, 5.0, 0.0)
    v = (v + 0.05 * rng.standard_normal(t.size)).astype(np.float32)
    buf = io.BytesIO()
    np.save(buf, v)
    return buf.getvalue()


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``iasmon serve`` in a subprocess on a free port."""

    def __init__(self, database_url: str, trace_dir: Path, log: Path, extra_env: dict[str, str] | None = None,
                 start_timeout_s: float = 60.0):
        self.port = free_port()
        env = {
            **os.environ,
            "IASMON_DATABASE_URL": database_url,
            "IASMON_TRACE_DIR": str(trace_dir),
            "IASMON_BOOTSTRAP_BASELINES": "false",
            "IASMON_PRINT_BOOTSTRAP_KEY": "false",
            "PYTHONPATH": str(ROOT),
            **(extra_env or {}),
        }
        self.log = log.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(self.port)],
            cwd=ROOT,
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        self.url = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + start_timeout_s
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the service did not start; see {log}")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()


def fresh_postgres(base: str) -> tuple[str, Any]:
    schema = f"iasmon_bench_{uuid.uuid4().hex[:10]}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as c:
        c.execute(text(f'CREATE SCHEMA "{schema}"'))

    def drop() -> None:
        with admin.connect() as c:
            c.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()

    url = make_url(base).update_query_dict({"options": f"-csearch_path={schema}"})
    return url.render_as_string(hide_password=False), drop


def seed_history(database_url: str, n: int) -> tuple[float, list[int]]:
    """Insert ``n`` recordings + diagnoses of the reference sensors over one year."""
    engine = make_engine(database_url)
    sessions = make_session_factory(engine)
    rng = np.random.default_rng(42)
    with sessions() as s:
        asset_id = s.scalars(select(Asset.id).where(Asset.name == ASSET)).one()
        sensor_ids = list(s.scalars(select(Sensor.id).where(Sensor.asset_id == asset_id)))
    t_end = dt.datetime(2026, 12, 1, tzinfo=dt.UTC)
    verdicts = np.array(["normal", "misfire", "crack", "misfire+crack", "no-baseline"])
    p = [0.9, 0.04, 0.03, 0.01, 0.02]
    t0 = time.perf_counter()
    batch = 10_000
    for start in range(0, n, batch):
        m = min(batch, n - start)
        offs = rng.uniform(0, 365 * 86400, m)
        sens = rng.choice(sensor_ids, m)
        verd = rng.choice(verdicts, m, p=p)
        times = [t_end - dt.timedelta(seconds=float(o)) for o in offs]
        with sessions.begin() as s:
            rec_ids = s.scalars(
                insert(Recording).returning(Recording.id),
                [
                    {
                        "asset_id": asset_id,
                        "sensor_id": int(sens[i]),
                        "sha256": f"{start + i:064x}",
                        "size_bytes": 16_000_000,
                        "filename": "",
                        "format": "npy",
                        "sample_rate_hz": FS_HZ,
                        "recorded_at": times[i],
                        "uploaded_at": times[i],
                        "note": "",
                        "extraction": {},
                    }
                    for i in range(m)
                ],
            ).all()
            s.execute(
                insert(Diagnosis),
                [
                    {
                        "recording_id": rec_ids[i],
                        "asset_id": asset_id,
                        "sensor_id": int(sens[i]),
                        "baseline_id": None,
                        "verdict": str(verd[i]),
                        "crank_hz": 20.0,
                        "findings": [],
                        "detail": {},
                        "recorded_at": times[i],
                        "created_at": times[i],
                    }
                    for i in range(m)
                ],
            )
    with engine.begin() as c:
        if engine.dialect.name == "postgresql":
            c.execute(text("ANALYZE diagnoses"))
    engine.dispose()
    return time.perf_counter() - t0, sensor_ids


def make_key(database_url: str, role: str = "admin") -> dict[str, str]:
    engine = make_engine(database_url)
    with make_session_factory(engine).begin() as s:
        secret = create_key(session=s, role=role, name="bench").secret
    engine.dispose()
    return {"X-API-Key": secret}


def bench_history(url: str, headers: dict[str, str], queries: int) -> None:
    shapes = {
        "newest 50 of a sensor": {"asset": ASSET, "sensor": SENSOR, "limit": 50},
        "verdict=misfire, 100": {"verdict": "misfire", "limit": 100},
        "one-week window": {
            "asset": ASSET,
            "since": "2026-06-01T00:00:00+00:00",
            "until": "2026-06-08T00:00:00+00:00",
            "limit": 500,
        },
    }
    with httpx.Client(base_url=url, headers=headers, timeout=30) as c:
        first = c.get("/api/v1/diagnoses", params=shapes["newest 50 of a sensor"]).json()
        shapes["page 2 via cursor"] = {**shapes["newest 50 of a sensor"], "cursor": first["next_cursor"]}
        ref: list[float] = []
        for _ in range(queries):
            t = time.perf_counter()
            c.get("/health")
            ref.append(time.perf_counter() - t)
        all_t: list[float] = []
        print(f"  {'query':28s} {'p50 ms':>8s} {'p95 ms':>8s} {'rows':>5s} {'count':>7s}")
        for name, params in shapes.items():
            ts: list[float] = []
            for _ in range(queries):
                t = time.perf_counter()
                r = c.get("/api/v1/diagnoses", params=params)
                ts.append(time.perf_counter() - t)
                assert r.status_code == 200, r.text
            all_t += ts
            page = r.json()  # count: all matching diagnoses (issue 13), rows: this page
            print(f"  {name:28s} {pct(ts, 50) * 1e3:8.1f} {pct(ts, 95) * 1e3:8.1f} {len(page['data']):5d} "
                  f"{page['count']:7d}")
    p95 = pct(all_t, 95)
    print(
        f"  all shapes: p50 {pct(all_t, 50) * 1e3:.1f} ms, p95 {p95 * 1e3:.1f} ms "
        f"(target p95 <= 50 ms) -> {'MET' if p95 <= 0.050 else 'NOT MET'}"
    )
    print(
        f"  reference GET /health (1 DB round trip): p50 {pct(ref, 50) * 1e3:.1f} ms; "
        f"ratio history/health p50 = {pct(all_t, 50) / pct(ref, 50):.1f}"
    )


def build_baseline(url: str, headers: dict[str, str]) -> None:
    ids = []
    with httpx.Client(base_url=url, headers=headers, timeout=120) as c:
        for i, (f, a) in enumerate([(19.0, 110.0), (20.0, 100.0), (21.0, 104.0), (22.0, 98.0)]):
            r = c.post(
                "/api/v1/recordings",
                data={"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS_HZ)},
                files={"file": (f"n{i}.npy", tone_pulses(f, a, 4.0, 100 + i))},
            )
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        job = c.post(
            "/api/v1/baselines/from-recordings", json={"recording_ids": ids, "activate": True}
        ).json()
        for _ in range(600):
            job = c.get(f"/api/v1/jobs/{job['id']}").json()
            if job["status"] in ("succeeded", "failed"):
                break
            time.sleep(0.1)
        assert job["status"] == "succeeded", job


def bench_uploads(
    url: str, headers: dict[str, str], database_url: str, n: int, n_concurrent: int, trace_dir: Path
) -> None:
    build_baseline(url, headers)
    print(f"  generating {n + n_concurrent} distinct 40 s traces ...", flush=True)
    traces = [tone_pulses(20.5, 101.0, 40.0, seed) for seed in range(n + n_concurrent)]
    fields = {"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS_HZ)}
    # reference: the same analysis in-process (read + extract + features + rules), no HTTP/DB
    engine = make_engine(database_url)
    with make_session_factory(engine)() as s:
        asset = s.scalars(select(Asset).where(Asset.name == ASSET)).one()
        sensor = s.scalars(select(Sensor).where(Sensor.asset_id == asset.id, Sensor.name == SENSOR)).one()
        spec = analysis.sensor_spec(sensor, asset)
        from service.store.models import Baseline

        base = s.get(Baseline, sensor.active_baseline_id)
        assert base is not None
        baseline = base.data
    engine.dispose()
    ref: list[float] = []
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "ref.npy"
        p.write_bytes(traces[0])
        for _ in range(5):
            t = time.perf_counter()
            analysis.analyse_trace(p, spec=spec, baseline=baseline, sample_rate_hz=FS_HZ)
            ref.append(time.perf_counter() - t)
    lat: list[float] = []
    verdicts: dict[str, int] = {}
    with httpx.Client(base_url=url, headers=headers, timeout=120) as c:
        for i in range(n):
            t = time.perf_counter()
            r = c.post("/api/v1/recordings", data=fields, files={"file": (f"u{i}.npy", traces[i])})
            lat.append(time.perf_counter() - t)
            assert r.status_code == 201, r.text
            v = r.json()["diagnosis"]["verdict"]
            verdicts[v] = verdicts.get(v, 0) + 1
    p50 = pct(lat, 50)
    print(
        f"  upload+diagnose 40 s trace ({len(traces[0]) / 1e6:.1f} MB), {n} runs: "
        f"p50 {p50 * 1e3:.0f} ms, p95 {pct(lat, 95) * 1e3:.0f} ms "
        f"(target p50 <= 1000 ms) -> {'MET' if p50 <= 1.0 else 'NOT MET'}; verdicts {verdicts}"
    )
    print(
        f"  reference in-process analysis (no HTTP/DB): median "
        f"{statistics.median(ref) * 1e3:.0f} ms; ratio service/in-process = "
        f"{p50 / statistics.median(ref):.2f}"
    )

    def one(i: int) -> float:
        with httpx.Client(base_url=url, headers=headers, timeout=300) as c:
            t = time.perf_counter()
            r = c.post("/api/v1/recordings", data=fields, files={"file": (f"c{i}.npy", traces[n + i])})
            assert r.status_code == 201, r.text
            return time.perf_counter() - t

    t = time.perf_counter()
    with cf.ThreadPoolExecutor(8) as ex:
        each = list(ex.map(one, range(n_concurrent)))
    wall = time.perf_counter() - t
    print(
        f"  8 concurrent clients, {n_concurrent} uploads: {n_concurrent / wall:.2f} uploads/s "
        f"(per-upload p50 {pct(each, 50) * 1e3:.0f} ms under load; "
        f"sequential would give {1 / p50:.2f}/s)"
    )


def bench_arguments(description: str) -> argparse.Namespace:
    """``--database-url`` (PostgreSQL, a fresh schema of it), ``--sqlite``, ``--quick``."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument(
        "--database-url",
        default=os.environ.get("IASMON_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"),
    )
    ap.add_argument("--sqlite", action="store_true", help="use a fresh SQLite file instead")
    ap.add_argument("--quick", action="store_true", help="fewer rows and runs")
    return ap.parse_args()


@contextlib.contextmanager
def served_database(args: argparse.Namespace) -> Iterator[tuple[str, Server, Path]]:
    """A fresh database (SQLite file or PostgreSQL schema) and a live service on it.

    Yields the database URL, the server and the temporary directory; stops and drops both after.
    """
    with tempfile.TemporaryDirectory(prefix="iasmon-bench-") as tmp:
        tmpd = Path(tmp)
        drop = None
        if args.sqlite:
            database_url = f"sqlite:///{tmpd / 'bench.db'}"
        else:
            database_url, drop = fresh_postgres(args.database_url)
        server = None
        try:
            server = Server(database_url, tmpd / "traces", tmpd / "server.log")
            yield database_url, server, tmpd
        finally:
            if server is not None:
                server.stop()
            if drop is not None:
                drop()


def main() -> None:
    args = bench_arguments(__doc__.splitlines()[0])
    rows = 20_000 if args.quick else 100_000
    queries = 40 if args.quick else 200
    n_up, n_conc = (4, 8) if args.quick else (10, 16)
    with served_database(args) as (database_url, server, tmpd):
        headers = make_key(database_url)
        print(f"iasmon service benchmark — {make_url(database_url).get_backend_name()}, uvicorn on localhost")
        secs, _ = seed_history(database_url, rows)
        print(f"history: {rows} diagnoses (+ recordings) inserted in {secs:.1f} s")
        bench_history(server.url, headers, queries)
        print("uploads:")
        bench_uploads(server.url, headers, database_url, n_up, n_conc, tmpd / "traces")


if __name__ == "__main__":
    main()
