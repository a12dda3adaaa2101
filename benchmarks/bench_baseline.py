"""Speed of simulated baseline generation (issues: baseline bands, 12).

Target (issue 12): a baseline of 6 grid speeds x 20 healthy variants, with the
healthy imperfections drawn in (the default), through the driven-encoder chain,
in <= 30 s on this 2-core machine. The figure that is held to it includes the
severity tables (66 more runs: 5 misfire fractions and 6 crack stiffness ratios
at every grid speed), as the shipped reference baselines and ``iasmon baseline
simulate`` build them; the build without them is printed too.

1. Where the time goes: CPU time per run of each stage of the chain on 12 runs
   (6 variants at 20 and at 40 Hz), one after another in one thread, and the
   speed-up when two threads share the 12 runs (about 2 where the stage
   releases the GIL - numba ``nogil`` kernels, large numpy operations - about
   1 where it holds it). "synthesis, former" is the numpy synthesis the compiled
   pass replaced (``tests/simulator/numpy_synthesis.py``, the same samples).
2. Whole builds, ``REPEATS`` times each, medians: on every usable core (worker
   processes, :mod:`service.pipeline.pool`) with and without the severity
   tables; on one worker (the integrator on numba threads, the chain serial),
   now and with the former synthesis (the baseline measured in the same run:
   the ratio former/now is robust to the load of a shared machine; on one
   worker, in this process, where the former synthesis is swapped in). Wall and
   CPU time (this process and its worker processes); the load average before
   and after. CPU / wall on every core against the former worker threads:
   ``benchmarks/bench_baseline_cores.py``.
"""

from __future__ import annotations

import os
import resource
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numba

from diagnostics.baseline import DEFAULT_GRID_HZ
from diagnostics.extract import extract
from diagnostics.features import features_from_extraction
from diagnostics.pulses import detect_pulses
from diagnostics.readers import Trace
from diagnostics.sensors import sensor_config
from service.pipeline import simulated
from service.pipeline.simulated import normal_variants, simulate_baseline
from simulator.encoder import ENCODER_PRESETS, synthesize_trace
from simulator.errors import UnsteadyResponseWarning
from simulator.imperfections import Imperfections, encoder_geometric_errors
from simulator.presets import load_parameter_set
from simulator.response import simulate_many
from tests.simulator.numpy_synthesis import reference_trace

REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
TARGET_S = 30.0
SENSOR = "driven-encoder"
FS = simulated.TRACE_RATE_HZ


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@contextmanager
def _former_synthesis() -> Any:
    """The baseline chain with the former numpy synthesis."""
    kept = simulated.synthesize_trace
    simulated.synthesize_trace = reference_trace  # type: ignore[assignment]
    try:
        yield
    finally:
        simulated.synthesize_trace = kept


def _stage_times(items: Sequence[Any], fn: Callable[[Any], Any]) -> tuple[float, float]:
    """CPU s per item in one thread, and the speed-up of two threads over the same items."""
    c, t = time.process_time(), time.perf_counter()
    for item in items:
        fn(item)
    serial_wall, serial_cpu = time.perf_counter() - t, time.process_time() - c

    def half(part: Sequence[Any]) -> None:
        numba.set_num_threads(1)
        for item in part:
            fn(item)

    t = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(half, [items[0::2], items[1::2]]))
    return serial_cpu / len(items), serial_wall / (time.perf_counter() - t)


def where_the_time_goes() -> None:
    base = load_parameter_set("paper")
    specs = normal_variants(base, SENSOR, [20.0, 40.0], 6, 0)
    numba.set_num_threads(1)
    responses = simulate_many([s.params for s in specs], [s.condition for s in specs])
    voltages = []

    def synth(pair: tuple[Any, Any], fn: Callable[..., Any] = synthesize_trace) -> Any:
        spec, r = pair
        imp = Imperfections.from_dict(r.condition.get("imperfections"))
        holes = encoder_geometric_errors(imp, ENCODER_PRESETS[SENSOR].pulses_per_rev)
        return fn(r.time_s, r.absolute_angle("driven"), SENSOR, sample_rate_hz=FS, noise_v=spec.noise_v,
                  seed=spec.seed, geometric_error_rad=holes)

    pairs = list(zip(specs, responses, strict=True))
    voltages = [synth(p) for p in pairs]
    traces = [Trace(voltage=v, sample_rate_hz=FS, channel=None, format="simulated") for v in voltages]
    extractions = [extract(tr, sensor_config(SENSOR), gear_ratio=r.ratio) for tr, r in zip(traces, responses,
                                                                                             strict=True)]
    stages: list[tuple[str, Sequence[Any], Callable[[Any], Any]]] = [
        ("simulation (integrator kernel, numba nogil)", [[s] for s in specs],
         lambda one: simulate_many([one[0].params], [one[0].condition])),
        ("synthesis at 102.4 kHz (compiled, nogil)", pairs, synth),
        ("synthesis at 102.4 kHz, former (numpy)", pairs, lambda p: synth(p, reference_trace)),
        ("pulses (trigger, cleaning)", traces, lambda tr: detect_pulses(tr, sensor_config(SENSOR))),
        ("extraction (pulses, IAS, orders, components)", list(zip(traces, responses, strict=True)),
         lambda p: extract(p[0], sensor_config(SENSOR), gear_ratio=p[1].ratio)),
        ("features (ripple, sideband index)", extractions,
         lambda ex: features_from_extraction(ex, gear_ratio=responses[0].ratio)),
    ]
    print(f"1. where the time goes ({len(specs)} runs of 10 s, 20 and 40 Hz, one thread; "
          f"load {os.getloadavg()[0]:.1f}):")
    total = 0.0
    for name, items, fn in stages:
        cpu, speedup = _stage_times(items, fn)
        if "former" not in name and name != "pulses (trigger, cleaning)":
            total += cpu
        print(f"   {name:48s} {1e3 * cpu:7.1f} ms CPU per run, 2 threads x{speedup:.2f}")
    print(f"   {'chain per run now (simulation + synthesis + extraction + features)':48s} {1e3 * total:7.1f} ms")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed(workers: int, with_severity: bool, label: str = "") -> tuple[float, float]:
    c, k, t = time.process_time(), _children_cpu(), time.perf_counter()
    simulate_baseline(None, SENSOR, DEFAULT_GRID_HZ, 20, 0, with_severity=with_severity, workers=workers)
    wall, cpu = time.perf_counter() - t, time.process_time() - c + _children_cpu() - k
    tables = "with" if with_severity else "without"
    print(f"   ({tables} severity tables, {workers} worker(s){label}: wall {wall:.1f} s, CPU {cpu:.1f} s, "
          f"load {os.getloadavg()[0]:.1f})", flush=True)
    return wall, cpu


def main() -> int:
    cores = _cores()
    warnings.simplefilter("ignore", UnsteadyResponseWarning)
    simulate_baseline(None, SENSOR, (20.0,), 2, 0, duration_s=1.0, with_severity=False)  # JIT warm-up
    where_the_time_goes()
    load_before = os.getloadavg()[0]
    print("2. whole builds (each as it ends, then the medians):", flush=True)
    rows: dict[str, list[tuple[float, float]]] = {}
    ratios: dict[str, list[float]] = {"former synthesis / now (1 worker)": [], "1 worker / all cores": []}
    now_name = f"with severity tables, {cores} worker(s)"
    for _ in range(REPEATS):
        now = _timed(cores, True)
        rows.setdefault(now_name, []).append(now)
        rows.setdefault(f"without severity tables, {cores} worker(s)", []).append(_timed(cores, False))
        with _former_synthesis():  # in this process: the worker processes would not see the swap
            former = _timed(1, True, ", former synthesis")
        rows.setdefault("with severity tables, 1 worker, former synthesis", []).append(former)
        one = _timed(1, True)
        rows.setdefault("with severity tables, 1 worker", []).append(one)
        ratios["former synthesis / now (1 worker)"].append(former[0] / one[0])
        ratios["1 worker / all cores"].append(one[0] / now[0])
    print(f"   medians, 6 speeds x 20 variants (imperfections), driven encoder, {REPEATS} runs each; "
          f"load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after, on {cores} cores:")
    for name, runs in rows.items():
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        print(f"   {name:58s} median wall {wall:6.1f} s, CPU {cpu:6.1f} s  "
              f"(walls {', '.join(f'{r[0]:.1f}' for r in runs)})")
    for name, values in ratios.items():
        print(f"   wall ratio {name:38s} median {statistics.median(values):.2f} "
              f"({', '.join(f'{v:.2f}' for v in values)})")
    best = statistics.median(r[0] for r in rows[now_name])
    print(f"target <= {TARGET_S:.0f} s (with the severity tables, all cores): median {best:.1f} s,",
          "met" if best <= TARGET_S else "MISSED")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
