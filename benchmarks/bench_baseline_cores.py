"""A simulated baseline built on every core: CPU time / wall time of the build.

Target: a baseline of 6 grid speeds x 20 healthy variants with its severity tables
(186 runs), driven encoder, on 2 cores: **CPU / wall >= 1.8**, the build's CPU time
counted over this process and its worker processes (``RUSAGE_CHILDREN`` once the pool
has joined them).

Measured in the same run, ``REPEATS`` times each, medians:

1. the build on worker processes (:mod:`service.pipeline.pool`, every usable core): wall,
   CPU, CPU / wall;
2. the former path, worker *threads* (6 runs per task, one numba thread each, as
   ``simulate_features`` ran them before the processes): the reference its CPU / wall is
   compared with (the features step holds the GIL);
3. one worker (the runs in this process, the integrator on numba threads): the wall-time
   reference of the speed-up.

Also the start-up of a spawned worker: wall time from the pool's creation to the end of a
first short run, less that of a second run in the same worker (interpreter, imports, the
encoder kernel from numba's cache, the integrator from the ahead-of-time module), numba's
cache hits and misses there (a miss would be a compilation in each worker), and a worker's
peak memory after a 10 s run. The load average (``uptime``) is printed with each figure:
on a shared machine the ratio cannot reach what an idle one gives.
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from diagnostics.baseline import DEFAULT_GRID_HZ
from service.pipeline import pool, simulated
from simulator.errors import UnsteadyResponseWarning

REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
TARGET = 1.8
SENSOR = "driven-encoder"
#: Runs per task of the former thread path.
THREAD_BATCH = 6


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        one, five, fifteen = os.getloadavg()
        return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f}"


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _thread_init() -> None:
    import numba

    numba.set_num_threads(1)  # the workers share the cores; one integrator thread each


def _threads(specs: Sequence[simulated.VariantSpec], sensor: str, duration_s: float, warmup_s: float,
             progress: Callable[[float], None] | None, workers: int | None,
             ) -> Iterator[tuple[simulated.VariantSpec, Any, dict[str, float]]]:
    """The former thread path of ``simulate_features`` (the reference of the comparison)."""
    chunks = [list(specs[i:i + THREAD_BATCH]) for i in range(0, len(specs), THREAD_BATCH)]
    done = 0
    with ThreadPoolExecutor(max_workers=workers or pool.usable_cores(), initializer=_thread_init) as threads:
        futures = [threads.submit(simulated._chunk_features, c, sensor, duration_s, warmup_s) for c in chunks]
        for chunk, future in zip(chunks, futures, strict=True):
            for spec, (feats, summary) in zip(chunk, future.result(), strict=True):
                done += 1
                yield spec, feats, summary
                if progress is not None:
                    progress(done / len(specs))


@contextmanager
def _thread_path() -> Iterator[None]:
    kept = simulated._features_in_workers, simulated.shared_pool
    simulated._features_in_workers = _threads  # type: ignore[assignment]
    simulated.shared_pool = lambda *a, **k: nullcontext()  # type: ignore[assignment]
    try:
        yield
    finally:
        simulated._features_in_workers, simulated.shared_pool = kept


def _build(workers: int, label: str) -> tuple[float, float]:
    c, k, t = time.process_time(), _children_cpu(), time.perf_counter()
    simulated.simulate_baseline(None, SENSOR, DEFAULT_GRID_HZ, 20, 0, with_severity=True, workers=workers)
    wall = time.perf_counter() - t
    cpu = time.process_time() - c + _children_cpu() - k
    print(f"   {label:34s} wall {wall:6.1f} s, CPU {cpu:6.1f} s, CPU/wall {cpu / wall:4.2f}   [{_uptime()}]",
          flush=True)
    return wall, cpu


def _probe(duration_s: float) -> dict[str, Any]:
    """In a worker: its CPU time so far (the first call: interpreter, imports, initializer), one
    run's CPU and wall time, numba's cache hits and misses of the encoder kernel, the integrator's
    source, the peak memory."""
    from simulator import _aot, load_parameter_set

    before = time.process_time()
    spec = simulated.normal_variants(load_parameter_set("paper"), SENSOR, [20.0], 1, 0)[0]
    t = time.perf_counter()
    simulated._run_features((spec, SENSOR, duration_s, 2.0))
    jit = sys.modules.get("simulator._encoder_kernel")  # numba's JIT of the encoder, if this worker needed it
    stats = None if jit is None else jit.sensor_volts.stats
    return {"before_cpu_s": before, "run_cpu_s": time.process_time() - before, "run_s": time.perf_counter() - t,
            "cache_hits": 0 if stats is None else sum(stats.cache_hits.values()),
            "cache_misses": 0 if stats is None else sum(stats.cache_misses.values()),
            "aot": {name: _aot.compiled(name) is not None for name in _aot.KERNELS},
            "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def start_up() -> None:
    """A spawned worker's start-up: CPU before its first task, the first run's extra CPU (the
    kernels loaded), wall time to the first answer less a second run's; numba's cache; memory."""
    print(f"1. start-up of a spawned worker (pools of 1 and of {pool.usable_cores()}) [{_uptime()}]:", flush=True)
    for n in (1, pool.usable_cores()):
        walls, imports, loads = [], [], []
        info: dict[str, Any] = {}
        for _ in range(REPEATS):
            t = time.perf_counter()
            with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context(pool.START_METHOD),
                                     initializer=simulated._worker_start) as workers:
                first = list(workers.map(_probe, [1.0] * n))
                wall = time.perf_counter() - t
                second = list(workers.map(_probe, [1.0] * n))
                walls.append(wall - statistics.median(r["run_s"] for r in second))
                imports.append(statistics.median(r["before_cpu_s"] for r in first))
                loads.append(statistics.median(a["run_cpu_s"] - b["run_cpu_s"] for a, b in zip(first, second,
                                                                                                strict=True)))
                info = workers.submit(_probe, 10.0).result()
        print(f"   {n} worker(s): wall to the first answer less a run {statistics.median(walls):.2f} s; CPU per "
              f"worker: {statistics.median(imports):.2f} s before its first task (interpreter, imports), "
              f"{statistics.median(loads):.2f} s more on its first run (kernels loaded); encoder kernel "
              f"from numba's cache (its JIT, when used): {info['cache_hits']} hit(s), {info['cache_misses']} "
              f"compilation(s); kernels ahead of time: {info['aot']}; peak memory after a 10 s run "
              f"{info['maxrss_mb']:.0f} MB",
              flush=True)


def main() -> int:
    cores = pool.usable_cores()
    warnings.simplefilter("ignore", UnsteadyResponseWarning)
    simulated.simulate_baseline(None, SENSOR, (20.0,), 2, 0, duration_s=1.0, with_severity=False,
                                workers=1)  # numba's cache loaded in this process
    start_up()
    print(f"2. whole builds, 6 speeds x 20 variants + severity tables (186 runs), {SENSOR}, "
          f"{cores} usable cores, {REPEATS} repeats:", flush=True)
    rows: dict[str, list[tuple[float, float]]] = {}
    for _ in range(REPEATS):
        rows.setdefault("processes", []).append(_build(cores, f"{cores} worker processes"))
        with _thread_path():
            rows.setdefault("threads", []).append(_build(cores, f"{cores} worker threads (former)"))
        rows.setdefault("one", []).append(_build(1, "1 worker (this process)"))
    print("   medians:")
    ratio = {}
    for name, runs in rows.items():
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        ratio[name] = statistics.median(r[1] / r[0] for r in runs)
        print(f"   {name:10s} wall {wall:6.1f} s, CPU {cpu:6.1f} s, CPU/wall {ratio[name]:.2f} "
              f"(walls {', '.join(f'{r[0]:.1f}' for r in runs)})")
    speedup = statistics.median(o[0] / p[0] for o, p in zip(rows["one"], rows["processes"], strict=True))
    versus = statistics.median(t[0] / p[0] for t, p in zip(rows["threads"], rows["processes"], strict=True))
    print(f"   wall 1 worker / processes {speedup:.2f}; threads / processes {versus:.2f}")
    print(f"   [{_uptime()}]")
    figure = ratio["processes"]
    print(f"target: CPU/wall >= {TARGET} on the worker processes ({cores} cores): {figure:.2f} "
          f"(the former threads {ratio['threads']:.2f} in the same run) -",
          "PASS" if figure >= TARGET else "MISS")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
