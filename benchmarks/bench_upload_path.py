"""Upload path benchmark: what an upload costs the server beyond its analysis, a re-sent upload, 2 API processes.

Runs ``iasmon serve`` (two processes on two ports, one database and trace store) on a
fresh SQLite file and/or a fresh PostgreSQL schema, builds the baseline of
``bench_service.py`` (four tone recordings, the first process's embedded job worker) and
uploads a 40 s, 102.4 kHz driven-encoder trace (16 MB ``.npy``, the trace of
``bench_service.py``; each upload's bytes differ in one sample so that each is a new
recording). Every figure is printed beside its reference measured in
the same run, the ratio and the target (medians of ``--repeats``):

1. server CPU of one new upload (user + system time of the API process over a batch of
   sequential uploads, per upload) against the CPU of the same analysis in this process
   (``analyse_trace`` on the same file, sensor, baseline and rules, with one BLAS thread as
   the API process runs it): target ratio <= 1.3;
2. latency of an identical upload sent again (answered 200 with the stored recording), two ways:
   a. by the project's client (``iasmon upload``'s :func:`~service.cli.upload.send_trace`: the
      file's SHA-256 in ``Content-Digest`` with ``Expect: 100-continue``, answered before the body
      is sent), as ``iasmon upload`` re-sends a file it sent before (the digest its user's cache
      kept for the unchanged file, :mod:`service.cli.digest_cache`: no read, no hash) and, on the
      next line, as a client that never hashed the file sends it (it hashes it first), against the
      client's own SHA-256 of the file measured the same way in the same run (the floor of the second:
      the hash plus one round trip): target <= 20 ms;
   b. without a digest (a multipart body as curl or a browser sends it: the server answers from the
      hash computed while the body streams in), against hashlib's SHA-256 of the same bytes in this
      process (the floor of any answer from a hash the server computes);
3. uploads per second of 4 concurrent clients spread over 2 API processes against the
   same clients on 1 (paired in each repeat): target ratio >= 1.6 (2 cores). Beside it, the
   cores each process kept busy (CPU seconds per wall second of each API process and of the
   clients): what one process already uses bounds what a second can add. Printed after: the share
   of the cores the clients leave that 1 and 2 processes kept busy, and the CPU per upload of each.

The request bodies are encoded once before the clock starts, so the clients cost little
more than their socket writes. The load average is printed with each row: the machine
may be shared, and a loaded machine gives no second API process an idle core.

With ``--py-spy PATH`` one more 1-process run is sampled by ``py-spy record --gil``: the
share of the process's CPU time that holds the GIL, and so how many cores one process can use
before the GIL binds it (an upper bound on the share: a holder descheduled by other work still
holds it).

Usage: ``python benchmarks/bench_upload_path.py [--backend sqlite postgresql] [--repeats 3]
[--database-url URL] [--quick] [--figures 1 2 3] [--new-uploads N] [--py-spy PATH]``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import hashlib
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).absolute().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_service import (  # noqa: E402
    ASSET,
    FS_HZ,
    SENSOR,
    Server,
    build_baseline,
    fresh_postgres,
    make_key,
    tone_pulses,
)

from service.cli.digest_cache import RACY_MARGIN_S, DigestCache  # noqa: E402
from service.cli.upload import send_trace  # noqa: E402
from service.config import Settings  # noqa: E402
from service.pipeline import analysis  # noqa: E402
from service.store.assets import find_asset, find_sensor, sensors_of  # noqa: E402
from service.store.baselines import baseline_data  # noqa: E402
from service.store.db import make_engine, make_session_factory  # noqa: E402
from service.store.traces import file_sha256  # noqa: E402

#: Targets of the issue (2 cores).
CPU_RATIO_TARGET = 1.3
RESENT_TARGET_S = 0.020
SCALE_TARGET = 1.6
CLIENTS = 4
FIELDS = {"asset": ASSET, "sensor": SENSOR, "sample_rate_hz": str(FS_HZ)}


def cpu_s(pids: Sequence[int]) -> float:
    """User + system CPU time of the processes ``pids`` so far, s (``/proc/<pid>/stat``)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of proc(5))
    return total / tick


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (5 min {five:.1f})"


@dataclass
class Traces:
    """The 40 s trace and distinct variants of it, as ready multipart bodies."""

    npy: bytes
    counter: int = 0

    def variant(self) -> bytes:
        """The trace with its last sample changed to a value no other variant has."""
        self.counter += 1
        data = bytearray(self.npy)
        data[-4:] = struct.pack("<f", 2.5 + 1e-4 * self.counter)
        return bytes(data)

    @staticmethod
    def body(npy: bytes, name: str) -> tuple[bytes, dict[str, str]]:
        """``npy`` as the multipart body of an upload and its headers (encoded by httpx)."""
        req = httpx.Request("POST", "http://bench/", data=FIELDS, files={"file": (name, npy)})
        return req.read(), {"content-type": req.headers["content-type"]}


def post(client: httpx.Client, body: tuple[bytes, dict[str, str]], expect: int) -> dict[str, Any]:
    r = client.post("/api/v1/recordings", content=body[0], headers=body[1])
    if r.status_code != expect:
        raise RuntimeError(f"upload answered {r.status_code} (expected {expect}): {r.text[:300]}")
    out: dict[str, Any] = r.json()
    return out


def analysis_reference(database_url: str, npy: bytes, repeats: int) -> tuple[float, str]:
    """CPU of the server's analysis of ``npy`` run in this process, s (median), and its verdict."""
    engine = make_engine(database_url)
    with make_session_factory(engine)() as session:
        asset = find_asset(session=session, name=ASSET)
        sensor = find_sensor(session=session, asset=asset, name=SENSOR)
        spec = analysis.sensor_spec(sensor, asset)
        others = [analysis.sensor_reading(s.name, s.pulses_per_rev, s.crank_ratio, s.preset)
                  for s in sensors_of(session=session, asset_id=asset.id) if s.id != sensor.id]
        baseline = baseline_data(session=session, baseline_id=sensor.active_baseline_id)
    engine.dispose()
    if baseline is None:
        raise RuntimeError("the sensor has no active baseline")
    rules = Settings(database_url=database_url).rules
    times, verdict = [], ""
    # with one BLAS thread, as the API process runs it (service.app.one_blas_thread)
    with tempfile.TemporaryDirectory() as d, threadpool_limits(limits=1, user_api="blas"):
        path = Path(d) / "ref.npy"
        path.write_bytes(npy)
        for _ in range(repeats + 1):  # the first warms the caches, as the server's warm-up does
            t = time.process_time()
            result = analysis.analyse_trace(path, spec=spec, baseline=baseline, others=others, rules=rules,
                                            filename="ref.npy", sample_rate_hz=FS_HZ)
            times.append(time.process_time() - t)
            verdict = result.verdict
    return statistics.median(times[1:]), verdict


def hash_reference(npy: bytes, repeats: int) -> float:
    """hashlib's SHA-256 of ``npy`` in this process, s (median)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        hashlib.sha256(npy).hexdigest()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def new_uploads_cpu(server: Server, headers: dict[str, str], traces: Traces, n: int) -> tuple[float, float]:
    """``n`` sequential new uploads: (server CPU per upload s, median latency s)."""
    bodies = [Traces.body(traces.variant(), f"cpu{traces.counter}.npy") for _ in range(n)]
    lat = []
    with httpx.Client(base_url=server.url, headers=headers, timeout=120) as c:
        c0 = cpu_s([server.proc.pid])
        for body in bodies:
            t = time.perf_counter()
            post(c, body, 201)
            lat.append(time.perf_counter() - t)
        used = cpu_s([server.proc.pid]) - c0
    return used / n, statistics.median(lat)


def resent_uploads(server: Server, headers: dict[str, str], traces: Traces, n: int) -> tuple[float, float]:
    """One new upload, then the same body ``n`` times: (median latency s, server CPU per re-send s)."""
    body = Traces.body(traces.variant(), f"again{traces.counter}.npy")
    lat = []
    with httpx.Client(base_url=server.url, headers=headers, timeout=120) as c:
        first = post(c, body, 201)
        c0 = cpu_s([server.proc.pid])
        for _ in range(n):
            t = time.perf_counter()
            again = post(c, body, 200)
            lat.append(time.perf_counter() - t)
            if again["id"] != first["id"]:
                raise RuntimeError(f"a re-sent upload answered recording {again['id']}, not {first['id']}")
        used = cpu_s([server.proc.pid]) - c0
    return statistics.median(lat), used / n


def declared_resent(server: Server, headers: dict[str, str], traces: Traces, tmp: Path,
                    n: int) -> tuple[float, float, float, float]:
    """One new upload, then the same file sent ``n`` times by the project's client with its digest declared,
    as ``iasmon upload`` sends it (the user's digest cache holds the unchanged file's digest) and as a client
    without it sends it (it hashes the file first): (median latency s of each, median client SHA-256 of the
    file s, server CPU per re-send s). The two kinds of send and the hashes alternate, so that all see the
    same load."""
    npy = traces.variant()
    path = tmp / f"declared{traces.counter}.npy"
    path.write_bytes(npy)
    written = time.monotonic()
    key = headers["X-API-Key"]
    cache = DigestCache(tmp / "upload-digests")
    first = send_trace(server.url, key, path, FIELDS, digest_cache=cache)
    if first.status != 201:
        raise RuntimeError(f"a new upload answered {first.status}: {first.body}")
    # a digest is kept only from a hash that began RACY_MARGIN_S after the file's last change
    time.sleep(max(0.0, written + RACY_MARGIN_S + 0.1 - time.monotonic()))
    cache.sha256(path)  # hashed, and now kept
    if not cache.sha256(path)[1]:
        raise RuntimeError("the digest cache did not keep the file's digest")
    lat_cached, lat_hashing, hashed = [], [], []
    c0 = cpu_s([server.proc.pid])
    for _ in range(n):
        for lat, kept in ((lat_cached, cache), (lat_hashing, None)):
            t = time.perf_counter()
            again = send_trace(server.url, key, path, FIELDS, digest_cache=kept)
            lat.append(time.perf_counter() - t)
            if again.status != 200 or again.body.get("id") != first.body.get("id"):
                raise RuntimeError(f"a re-sent upload answered {again.status}: {str(again.body)[:300]}")
        t = time.perf_counter()
        file_sha256(path)
        hashed.append(time.perf_counter() - t)
    used = cpu_s([server.proc.pid]) - c0
    return statistics.median(lat_cached), statistics.median(lat_hashing), statistics.median(hashed), used / (2 * n)


@dataclass
class Throughput:
    """One throughput run: uploads/s and the cores each process kept busy (CPU s per wall s)."""

    rate: float
    api_cores: list[float]  # per API process that served, in order
    client_cores: float  # this process: the clients (and the bodies' sends)


def throughput(servers: Sequence[Server], headers: dict[str, str], traces: Traces, n: int) -> Throughput:
    """``n`` new uploads from :data:`CLIENTS` clients spread over ``servers``: rate and cores used."""
    bodies = [Traces.body(traces.variant(), f"tp{traces.counter}.npy") for _ in range(n)]
    clients = [httpx.Client(base_url=servers[k % len(servers)].url, headers=headers, timeout=300)
               for k in range(CLIENTS)]
    todo = iter(range(n))

    def client(k: int) -> None:
        for i in todo:  # the clients share one iterator: each takes the next upload when it is free
            post(clients[k], bodies[i], 201)

    api0 = [cpu_s([s.proc.pid]) for s in servers]
    own0 = time.process_time()
    t = time.perf_counter()
    with cf.ThreadPoolExecutor(CLIENTS) as pool:
        for f in [pool.submit(client, k) for k in range(CLIENTS)]:
            f.result()
    wall = time.perf_counter() - t
    own = time.process_time() - own0
    api = [(cpu_s([s.proc.pid]) - c0) / wall for s, c0 in zip(servers, api0, strict=True)]
    for c in clients:
        c.close()
    return Throughput(n / wall, api, own / wall)


def gil_share(py_spy: str, server: Server, headers: dict[str, str], traces: Traces, n: int) -> str:
    """One more 1-process throughput run sampled by ``py-spy record --gil``: the GIL's share of it."""
    rate = 200
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "gil.txt"
        spy = subprocess.Popen([py_spy, "record", "-p", str(server.proc.pid), "-r", str(rate), "--gil",
                                "--nonblocking", "--format", "raw", "-o", str(out)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.5)  # py-spy attaches
        t = time.perf_counter()
        tp = throughput([server], headers, traces, n)
        wall = time.perf_counter() - t
        spy.send_signal(signal.SIGINT)
        spy.wait(60)
        held = sum(int(line.rpartition(" ")[2]) for line in out.read_text().splitlines() if line.strip()) / rate
    # samples outside the uploads (attach, stop) count too: the share is an upper bound, and so is
    # any share taken on a loaded machine (a holder descheduled by other work still holds the GIL)
    share = held / wall / tp.api_cores[0]
    return (f"GIL held {held / wall:.2f} of the wall while the process used {tp.api_cores[0]:.2f} cores: "
            f"{share:.0%} of its CPU, so one process can use >= {1 / share:.2f} cores before the GIL binds")


def row(what: str, figure: str, reference: str, ratio: float, target: str, met: bool) -> None:
    print(f"  {what}: {figure}; reference {reference}; ratio {ratio:.2f}; target {target} -> "
          f"{'PASS' if met else 'MISS'}")


def bench_backend(database_url: str, tmp: Path, repeats: int, quick: bool, py_spy: str | None = None,
                  figures: Sequence[int] = (1, 2, 3), new_uploads: int | None = None) -> None:
    traces = Traces(tone_pulses(20.5, 101.0, 40.0, 7))
    data = {"IASMON_DATA_DIR": str(tmp / "data")}  # the embedded job queue's file, of this run only
    # the first process's embedded worker builds the baseline; a loaded machine migrates slowly
    first = Server(database_url, tmp / "traces", tmp / "api-1.log", data, start_timeout_s=300)
    servers = [first]
    try:
        servers.append(Server(database_url, tmp / "traces", tmp / "api-2.log",
                              {**data, "IASMON_EMBEDDED_WORKER": "false", "IASMON_MIGRATE_ON_START": "false"},
                              start_timeout_s=300))
        headers = make_key(database_url)
        build_baseline(first.url, headers)
        for s in servers:  # warm each process: imports, numba caches, the baseline read once
            with httpx.Client(base_url=s.url, headers=headers, timeout=300) as c:
                for _ in range(2):
                    post(c, Traces.body(traces.variant(), f"warm{traces.counter}.npy"), 201)
        n_cpu, n_again, n_tp = (4, 6, 12) if quick else (6, 10, 16)
        n_cpu = new_uploads or n_cpu
        print(f"  {load()} before; {repeats} repeat(s)")
        if 1 in figures:
            ref_cpu, verdict = analysis_reference(database_url, traces.npy, 5)
            cpu, lat = zip(*(new_uploads_cpu(first, headers, traces, n_cpu) for _ in range(repeats)), strict=True)
            ref_cpu = statistics.median([ref_cpu, analysis_reference(database_url, traces.npy, 5)[0]])
            up_cpu = statistics.median(cpu)
            row("1. server CPU of a new 40 s upload", f"{up_cpu * 1e3:.0f} ms (latency p50 "
                f"{statistics.median(lat) * 1e3:.0f} ms)", f"in-process analysis CPU {ref_cpu * 1e3:.0f} ms "
                f"(verdict {verdict})", up_cpu / ref_cpu, f"<= {CPU_RATIO_TARGET}",
                up_cpu / ref_cpu <= CPU_RATIO_TARGET)
            print(f"     {load()}")
        if 2 in figures:
            runs = []
            for _ in range(repeats):  # 2a and 2b in turns, so that both see the same load
                runs.append((*declared_resent(first, headers, traces, tmp, n_again),
                             *resent_uploads(first, headers, traces, n_again)))
            declared, hashing, client_hash, declared_cpu, again, again_cpu = zip(*runs, strict=True)
            ref_hash = hash_reference(traces.npy, 7)
            resent_declared, floor = statistics.median(declared), statistics.median(client_hash)
            resent_hashing = statistics.median(hashing)
            row("2a. identical upload sent again by `iasmon upload` (its digest cache holds the file; 200)",
                f"{resent_declared * 1e3:.1f} ms (server CPU {statistics.median(declared_cpu) * 1e3:.1f} ms)",
                f"the client's SHA-256 of the file {floor * 1e3:.1f} ms", resent_declared / floor,
                f"<= {RESENT_TARGET_S * 1e3:.0f} ms", resent_declared <= RESENT_TARGET_S)
            row("     the same from a client that hashes the file first (no digest kept: another machine)",
                f"{resent_hashing * 1e3:.1f} ms", f"its SHA-256 of the file {floor * 1e3:.1f} ms",
                resent_hashing / floor, f"<= {RESENT_TARGET_S * 1e3:.0f} ms", resent_hashing <= RESENT_TARGET_S)
            resent = statistics.median(again)
            print(f"  2b. identical upload sent again, no digest (200): {resent * 1e3:.1f} ms (server CPU "
                  f"{statistics.median(again_cpu) * 1e3:.1f} ms); reference in-process SHA-256 "
                  f"{ref_hash * 1e3:.1f} ms; "
                  f"ratio {resent / ref_hash:.2f} (no target: the server receives and hashes the body)")
            print(f"     {load()}")
        if 3 in figures:
            paired, rates, cores = [], [], []
            for _ in range(repeats):
                one = throughput(servers[:1], headers, traces, n_tp)
                two = throughput(servers, headers, traces, n_tp)
                rates.append((one.rate, two.rate))
                paired.append(two.rate / one.rate)
                cores.append((one, two))
            one_m, two_m = statistics.median(r[0] for r in rates), statistics.median(r[1] for r in rates)
            ratio = statistics.median(paired)
            row(f"3. uploads/s, {CLIENTS} clients, 2 API processes", f"{two_m:.2f}/s", f"1 API process {one_m:.2f}/s",
                ratio, f">= {SCALE_TARGET} ({os.cpu_count()} cores)", ratio >= SCALE_TARGET)
            print("     paired ratios per repeat: " + ", ".join(f"{r:.2f}" for r in paired) + f"; {load()} after")
            for one, two in cores:  # how many cores one process already keeps busy bounds what a second can add
                print(f"     CPU s per wall s: 1 API process {one.api_cores[0]:.2f} (clients {one.client_cores:.2f}); "
                      f"2 API processes {' + '.join(f'{c:.2f}' for c in two.api_cores)} "
                      f"(clients {two.client_cores:.2f})")
            # uploads/s = cores busy / CPU per upload: the ratio is the cores' ratio times the CPU per upload's;
            # one process already keeping most of the cores busy leaves a second little to add
            usable = statistics.median((os.cpu_count() or 1) - two.client_cores for _, two in cores)
            busy_1 = statistics.median(one.api_cores[0] for one, _ in cores)
            busy_2 = statistics.median(sum(two.api_cores) for _, two in cores)
            per_1 = statistics.median(one.api_cores[0] / one.rate for one, _ in cores)
            per_2 = statistics.median(sum(two.api_cores) / two.rate for _, two in cores)
            print(f"     of the {usable:.2f} cores the clients leave: 1 API process kept {busy_1:.2f} busy "
                  f"({busy_1 / usable:.0%}), 2 kept {busy_2:.2f} ({busy_2 / usable:.0%}); CPU per upload "
                  f"{per_1 * 1e3:.0f} ms on 1, {per_2 * 1e3:.0f} ms on 2; at one process's CPU per upload 2 could "
                  f"reach {usable / busy_1:.2f}x")
            if py_spy:
                print("     " + gil_share(py_spy, first, headers, traces, n_tp))
    finally:
        for s in servers:
            s.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", nargs="+", choices=["sqlite", "postgresql"], default=["sqlite", "postgresql"])
    ap.add_argument("--database-url", default=os.environ.get(
        "IASMON_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 repeat, fewer uploads")
    ap.add_argument("--figures", type=int, nargs="+", choices=[1, 2, 3], default=[1, 2, 3],
                    help="the figures to measure (default all)")
    ap.add_argument("--py-spy", metavar="PATH", help="a py-spy binary: sample the GIL of one process under "
                    "the 4 clients (py-spy is not a dependency; install it where you run this)")
    ap.add_argument("--new-uploads", type=int, metavar="N",
                    help="new uploads per repeat of figure 1 (default 6, 4 with --quick): each is kept, so many "
                         "grow the page cache as a server's first hours do")
    args = ap.parse_args()
    repeats = 1 if args.quick else args.repeats
    for backend in args.backend:
        with tempfile.TemporaryDirectory(prefix="iasmon-upload-path-") as d:
            tmp = Path(d)
            drop: Callable[[], None] | None = None
            if backend == "sqlite":
                url = f"sqlite:///{tmp / 'bench.db'}"
            else:
                url, drop = fresh_postgres(args.database_url)
            print(f"{backend}: 2 x iasmon serve on localhost")
            try:
                bench_backend(url, tmp, repeats, args.quick, args.py_spy, args.figures, args.new_uploads)
            finally:
                if drop is not None:
                    drop()


if __name__ == "__main__":
    main()
