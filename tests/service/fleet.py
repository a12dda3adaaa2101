"""A fleet on one machine: ``iasmon serve`` and ``iasmon worker`` processes on one database and queue.

The same process topology as ``docker/compose.yaml`` without containers: a one-shot
``iasmon db upgrade``, API processes on 127.0.0.1 ports (no embedded worker, no
migration on start) and worker processes, all on one PostgreSQL schema and one
Redis queue, with a shared trace directory. Used by the scale-out test and
``benchmarks/bench_scale.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import httpx
from sqlalchemy import create_engine, make_url, text

from tests.service.live import ROOT, free_port

__all__ = ["Fleet", "pg_schema", "redis_url_or_skip_reason"]


def pg_schema(base_url: str) -> tuple[str, Callable[[], None]]:
    """A fresh schema in the database of ``base_url``: its URL and a function dropping it."""
    schema = f"iasmon_fleet_{uuid.uuid4().hex[:12]}"
    admin = create_engine(base_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    url = make_url(base_url).update_query_dict({"options": f"-csearch_path={schema}"})

    def drop() -> None:
        with admin.connect() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()

    return url.render_as_string(hide_password=False), drop


def redis_url_or_skip_reason(url: str) -> str | None:
    """None if the Redis server of ``url`` answers PING, else why not."""
    import redis

    try:
        client = redis.Redis.from_url(url, socket_connect_timeout=2)
        client.ping()
        client.close()
    except redis.RedisError as exc:
        return f"Redis at {url} does not answer: {exc}"
    return None


@dataclass
class Proc:
    """One process of the fleet and its log."""

    name: str
    popen: subprocess.Popen[bytes]
    log: Path
    url: str | None = None


@dataclass
class Fleet:
    """API and worker processes on ``database_url`` + ``queue_url`` (see the module docstring)."""

    database_url: str
    queue_url: str
    root: Path
    lease_s: float = 3.0
    extra_env: dict[str, str] = field(default_factory=dict)
    procs: list[Proc] = field(default_factory=list)

    @property
    def env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("IASMON_")}
        env.update({
            "PYTHONPATH": str(ROOT),
            "IASMON_DATA_DIR": str(self.root / "data"),
            "IASMON_DATABASE_URL": self.database_url,
            "IASMON_QUEUE_URL": self.queue_url,
            "IASMON_TRACE_DIR": str(self.root / "traces"),
            "IASMON_MIGRATE_ON_START": "false",
            "IASMON_EMBEDDED_WORKER": "false",
            "IASMON_PRINT_BOOTSTRAP_KEY": "false",
            "IASMON_JOB_LEASE_S": str(self.lease_s),
            "IASMON_JOB_REQUEUE_S": "5",
            **self.extra_env,
        })
        return env

    def cli(self, *args: str) -> subprocess.CompletedProcess[str]:
        """Run ``iasmon ARGS`` once with the fleet's settings (stdout, stderr captured)."""
        return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=ROOT, env=self.env,
                              capture_output=True, text=True, timeout=300, check=False)

    def _start(self, name: str, args: list[str], env: dict[str, str] | None = None) -> Proc:
        self.root.mkdir(parents=True, exist_ok=True)
        log = self.root / f"{name}.log"
        with log.open("wb") as out:
            popen = subprocess.Popen([sys.executable, "-m", "service.cli", *args], cwd=ROOT,
                                     env=env or self.env, stdout=out, stderr=subprocess.STDOUT)
        proc = Proc(name, popen, log)
        self.procs.append(proc)
        return proc

    def start_api(self, name: str, timeout_s: float = 120.0) -> Proc:
        """``iasmon serve`` on a free port; returns once ``/health`` answers."""
        port = free_port()
        proc = self._start(name, ["serve", "--port", str(port)])
        proc.url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.popen.poll() is not None:
                raise RuntimeError(f"{name} exited: {proc.log.read_text()[-2000:]}")
            try:
                if httpx.get(proc.url + "/health", timeout=2).status_code == 200:
                    return proc
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"{name} did not answer /health in {timeout_s} s")
            time.sleep(0.1)

    def start_worker(self, name: str, concurrency: int = 1) -> Proc:
        """``iasmon worker --concurrency N`` (returns at once)."""
        return self._start(name, ["worker", "--concurrency", str(concurrency)])

    def stop(self, proc: Proc, timeout_s: float = 30.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout_s``; the exit status."""
        if proc.popen.poll() is None:
            proc.popen.terminate()
            try:
                proc.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.popen.kill()
                proc.popen.wait(10)
        return int(proc.popen.returncode)

    def stop_all(self) -> None:
        """Stop every process (workers first)."""
        for proc in sorted(self.procs, key=lambda p: p.url is not None):
            self.stop(proc)
