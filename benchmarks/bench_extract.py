"""Speed and memory of the extraction chain on a 40 s, 102.4 kHz trace (issue 4).

Timed: load the WAV file + pulses (hysteresis, glitch and missing-pulse
handling, step-area edge instants for the encoder) + IAS (sinc-compensated
anti-aliasing, resampling) + order tracking (mean-angle map, angle-domain
resampling, speed statistics) + the 20 components read as orders, i.e.
``read_trace(path)`` then ``extract(trace, sensor)``.
Reference in the same process: a bare vectorised numpy pipeline (threshold
crossings with linear interpolation, 360/N/dt, one FFT) including the same
WAV load (both read it with soundfile). Median of several runs; the first
call (first-use costs) is reported separately and kept out of the median.

Targets: <= 50 ms per trace, >= 80 M samples/s, extra memory <= 3x the trace;
the ratio to the bare numpy reference is printed, of the wall and of the CPU time
(2.2-2.8x before order tracking; 3.5-4.6x with issue 10's prefilter, plausibility and
order tracking, 2026-12-15, load 5-6; after the pulse-chain speed pass, at load 10-17
where wall times are 2-5x a quiet machine's: CPU ratio pickup 3.0-3.1x (3.7-3.95x
before), encoder 3.7-4.0x (3.7-4.2x before) - see docs/extraction.md, "Speed and memory").

Run: ``python benchmarks/bench_extract.py [--runs 11]``.
"""

from __future__ import annotations

import argparse
import functools
import gc
import statistics
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import soundfile

from diagnostics import component_frequencies, extract, read_trace, sensor_config
from simulator.encoder import synthesize_trace, write_trace

FS = 102400.0
DURATION_S = 40.0
TARGET_S = 0.050
TARGET_RATE = 80e6
TARGET_MEMORY = 3.0


def make_trace(path: Path, sensor: str, crank_hz: float) -> int:
    """Write a 40 s trace with a representative mix of components; return its samples."""
    ratio = 47.0 / 22.0 if sensor == "driven-encoder" else 1.0
    shaft = crank_hz / ratio
    fr = component_frequencies(crank_hz)
    t = np.arange(0.0, DURATION_S + 1e-9, 1e-4)
    angle = 2 * np.pi * shaft * t
    for label, amp in (("0.5x", 110.0), ("1x", 40.0), ("5x", 10.0), ("2fd", 15.0), ("5fd", 2.0)):
        angle += np.deg2rad(amp) / (2 * np.pi * fr[label]) * np.sin(2 * np.pi * fr[label] * t)
    v = synthesize_trace(t, angle, sensor, noise_v=0.02, seed=1)
    write_trace(path, v, FS)
    return int(v.size)


def bare_numpy(path: Path, n: int) -> np.ndarray:
    """The reference: fixed-level crossings, linear interpolation, 360/N/dt, one spectrum."""
    v, rate = soundfile.read(path, dtype="float32")
    level = 0.5 * (float(v.min()) + float(v.max())) if n == 86 else 3.5
    above = v >= level
    i = np.flatnonzero(~above[:-1] & above[1:])
    x0 = v[i].astype(np.float64)
    x1 = v[i + 1].astype(np.float64)
    t = (i + (level - x0) / (x1 - x0)) / rate
    ias = 360.0 / n / np.diff(t)
    spectrum: np.ndarray = np.abs(np.fft.rfft((ias - ias.mean()) * np.hanning(ias.size)))
    return spectrum


def chain(path: Path, sensor_name: str) -> dict[str, float]:
    result = extract(read_trace(path), sensor_config(sensor_name))
    return result.components


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """Wall and CPU seconds of one call (garbage collection left on, as in real use).

    The CPU time (this process, all threads) leaves out the time spent waiting for a
    core, which dominates the wall time on a loaded shared machine.
    """
    gc.enable()
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def peak_memory(fn: Callable[[], object]) -> int:
    tracemalloc.start()
    tracemalloc.reset_peak()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11, help="timed runs per case (median)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        cases = [("driven-encoder", 20.0, 60), ("flywheel-pickup", 20.0, 86)]
        for sensor, crank, n in cases:
            path = Path(tmp) / f"{sensor}.wav"
            samples = make_trace(path, sensor, crank)
            trace_bytes = samples * 4
            t0 = time.perf_counter()
            chain(path, sensor)  # first call: first-use costs, kept out of the median
            first = time.perf_counter() - t0

            ours: list[float] = []
            ref: list[float] = []
            ours_cpu: list[float] = []
            ref_cpu: list[float] = []
            ours_fn = functools.partial(chain, path, sensor)
            ref_fn = functools.partial(bare_numpy, path, n)
            for _ in range(args.runs):  # interleaved so both see the same machine load
                wall, cpu = timed(ours_fn)
                ours.append(wall)
                ours_cpu.append(cpu)
                wall, cpu = timed(ref_fn)
                ref.append(wall)
                ref_cpu.append(cpu)
            med, med_ref = statistics.median(ours), statistics.median(ref)
            cpu_med, cpu_ref = statistics.median(ours_cpu), statistics.median(ref_cpu)
            mem = peak_memory(ours_fn)
            mem_ref = peak_memory(ref_fn)

            print(f"\n{sensor} at f = {crank:g} Hz: {samples:,} samples ({DURATION_S:g} s at "
                  f"{FS / 1e3:g} kHz, float32 WAV, {trace_bytes / 1e6:.1f} MB)")
            print(f"  first call                        {first * 1e3:8.1f} ms"
                  "  (not in the median)")
            print(f"  iasmon read_trace + extract  median {med * 1e3:8.1f} ms  "
                  f"(min {min(ours) * 1e3:.1f}, max {max(ours) * 1e3:.1f}, {args.runs} runs)"
                  f"   target <= {TARGET_S * 1e3:.0f} ms   {'OK' if med <= TARGET_S else 'MISSED'}")
            print(f"  bare numpy reference          median {med_ref * 1e3:8.1f} ms  "
                  f"(min {min(ref) * 1e3:.1f})   ratio iasmon / reference {med / med_ref:.2f}")
            print(f"  CPU time: iasmon median {cpu_med * 1e3:8.1f} ms, reference {cpu_ref * 1e3:.1f} ms,"
                  f"   ratio {cpu_med / cpu_ref:.2f}")
            rate = samples / med
            print(f"  throughput {rate / 1e6:8.1f} M samples/s   target >= {TARGET_RATE / 1e6:.0f}"
                  f"   {'OK' if rate >= TARGET_RATE else 'MISSED'}")
            mem_ok = "OK" if mem <= TARGET_MEMORY * trace_bytes else "MISSED"
            print(f"  peak extra memory {mem / 1e6:6.1f} MB = {mem / trace_bytes:.2f} x trace   "
                  f"target <= {TARGET_MEMORY:g} x   {mem_ok}"
                  f"   (reference {mem_ref / trace_bytes:.2f} x)")
    print("\n(memory: tracemalloc peak of Python/numpy allocations, the trace as read into memory "
          "included)")


if __name__ == "__main__":
    main()
