"""Extraction in process against a bare numpy floor, on the same 40 s file (both sensors).

Timed (ours): what ``iasmon extract`` does in process, through the library's face:
``diagnostics.read_trace(path)`` then ``diagnostics.extract(trace, sensor_config(name))``
(the service's ``read_and_extract`` wraps the same two calls). That is the read, the
trigger with hysteresis (a loop compiled ahead of time for this CPU at either level,
``diagnostics/_trigger_kernel.py`` and ``_fixed_kernel.py``: ``make install`` builds them;
without them the pickup's first call of a process pays numba's JIT and the encoder runs
numpy passes), glitch / extra / missing-pulse handling, the edge-instant
refinement, the mains check and (pickup) the comb and re-timing, the IAS, order tracking
and the 20 components read as orders. Figures by branch and load: docs/extraction.md,
"Speed and memory".

Timed (the floor), written here so that the ratio is honest: read the same file with
soundfile, threshold crossings interpolated linearly between the two samples around the
level, 360/N/dt, one ``rfft`` of the Hann-windowed IAS. No hysteresis, no cleaning, no
order tracking.

Both are timed interleaved (ours, floor, ours, floor, ...) so that both see the same
machine load; the figure is the median of ``--runs`` repeats of each, after one
untimed warm-up call of each. Printed per sensor: figure, floor, ratio, target, PASS/MISS.

What the extra time buys is checked too (``order tracking kept``): a 40 s encoder trace
whose crank speed drifts by +-1 % (one slow sinusoidal period over the record), a 110 deg/s
0.5x. The extraction's order-tracked 0.5x must be within 1 % of the truth; the floor's
fixed-frequency DFT of the same trace is printed beside it (it smears the tone over the
speed range: 14 % low on this drift law).

Targets: extraction / floor <= 2.0 (encoder), <= 2.5 (pickup); order tracking kept.

Run: ``python benchmarks/bench_extraction_floor.py [--runs 41]`` (under ``nice -n 10`` on
a shared machine).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import soundfile
from bench_extract import bare_numpy  # the one floor: read, crossings, 360/N/dt, one rfft (this folder)

from diagnostics import component_frequencies, extract, read_trace, sensor_config
from simulator.encoder import synthesize_trace, write_trace

FS = 102400.0
DURATION_S = 40.0
CRANK_HZ = 20.0
#: Target ratios extraction / floor, per sensor.
TARGETS = {"driven-encoder": 2.0, "flywheel-pickup": 2.5}
#: Pulses per revolution of each preset (the floor's 360/N).
PULSES = {"driven-encoder": 60, "flywheel-pickup": 86}
#: Largest relative error of the order-tracked 0.5x on the drifting trace.
ORDER_TRACKING_TOLERANCE = 0.01
#: Amplitude of the 0.5x on the drifting trace, deg/s of IAS.
HALF_ORDER_DEG_S = 110.0
#: Speed drift of the order-tracking check, relative (+-).
DRIFT = 0.01


def make_trace(path: Path, sensor: str, *, drift: float = 0.0) -> None:
    """Write a 40 s trace at 20 Hz crank with a representative mix of components.

    With ``drift`` the crank speed follows ``f (1 + drift sin(2 pi t / T))`` over the
    record ``T``, and the components ride on the crank angle (orders of it).
    """
    ratio = 47.0 / 22.0 if sensor == "driven-encoder" else 1.0
    t = np.arange(0.0, DURATION_S + 1e-9, 1e-4)
    omega = 2 * np.pi * CRANK_HZ
    crank = omega * t + omega * drift * DURATION_S / (2 * np.pi) * (1 - np.cos(2 * np.pi * t / DURATION_S))
    shaft = crank / ratio
    fr = component_frequencies(CRANK_HZ)
    angle = shaft.copy()
    mix = (("0.5x", HALF_ORDER_DEG_S),) if drift else (
        ("0.5x", HALF_ORDER_DEG_S), ("1x", 40.0), ("5x", 10.0), ("2fd", 15.0), ("5fd", 2.0))
    for label, amp in mix:
        order = fr[label] / CRANK_HZ  # in crank orders: the tone follows the speed
        # shaft speed ripple of amp deg/s at order q of the crank angle
        angle += np.deg2rad(amp) / (omega * order) * np.sin(order * crank)
    v = synthesize_trace(t, angle, sensor, noise_v=0.02, seed=1)
    write_trace(path, v, FS)


def floor(path: Path, n: int) -> np.ndarray:
    """The bare numpy floor: read, linear-interpolated crossings, 360/N/dt, one rfft (``bench_extract``'s)."""
    return bare_numpy(path, n)


def floor_half_order(path: Path, n: int, ratio: float) -> float:
    """The floor's 0.5x, deg/s of the shaft's IAS: its fixed DFT at the mean-speed bin."""
    v, rate = soundfile.read(path, dtype="float32")
    above = v >= 3.5
    i = np.flatnonzero(~above[:-1] & above[1:])
    x0, x1 = v[i].astype(np.float64), v[i + 1].astype(np.float64)
    t = (i + (3.5 - x0) / (x1 - x0)) / rate
    ias = 360.0 / n / np.diff(t)
    mid = 0.5 * (t[1:] + t[:-1])
    freq = 0.5 * CRANK_HZ
    w = np.hanning(ias.size)
    amp = 2 * abs(np.sum((ias - ias.mean()) * w * np.exp(-2j * np.pi * freq * mid))) / w.sum()
    return float(amp) * ratio  # in crank deg/s, as the extraction reports


def ours(path: Path, sensor: str) -> dict[str, float]:
    """The in-process extraction through the face, read included."""
    return extract(read_trace(path), sensor_config(sensor)).components


def cpu_and_wall(fn: Callable[[], object]) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def compare(path: Path, sensor: str, runs: int) -> tuple[float, float, float, float]:
    """Medians (wall, CPU) of ours and of the floor, interleaved."""
    n = PULSES[sensor]
    ours(path, sensor)  # first-use costs out of the medians
    floor(path, n)
    w_ours, c_ours, w_floor, c_floor = [], [], [], []
    gc.collect()
    for _ in range(runs):
        w, c = cpu_and_wall(lambda: ours(path, sensor))
        w_ours.append(w)
        c_ours.append(c)
        w, c = cpu_and_wall(lambda: floor(path, n))
        w_floor.append(w)
        c_floor.append(c)
    med = statistics.median
    return med(w_ours), med(w_floor), med(c_ours), med(c_floor)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=41, help="interleaved repeats of each (median)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for sensor, target in TARGETS.items():
            path = Path(tmp) / f"{sensor}.wav"
            make_trace(path, sensor)
            wall, wall_floor, cpu, cpu_floor = compare(path, sensor, args.runs)
            ratio = wall / wall_floor
            print(f"{sensor:16s} extraction {wall * 1e3:7.2f} ms   floor {wall_floor * 1e3:6.2f} ms   "
                  f"ratio {ratio:5.2f}   target <= {target:g}   {'PASS' if ratio <= target else 'MISS'}"
                  f"   (CPU {cpu * 1e3:.2f} / {cpu_floor * 1e3:.2f} ms = {cpu / cpu_floor:.2f}; "
                  f"medians of {args.runs}, wall)")
        path = Path(tmp) / "drift.wav"
        make_trace(path, "driven-encoder", drift=DRIFT)
        got = ours(path, "driven-encoder")["0.5x"]
        fixed = floor_half_order(path, PULSES["driven-encoder"], 47.0 / 22.0)
        err = got / HALF_ORDER_DEG_S - 1.0
        kept = abs(err) <= ORDER_TRACKING_TOLERANCE
        print(f"order tracking   +-{DRIFT:.0%} speed drift, 0.5x = {HALF_ORDER_DEG_S:g} deg/s: extraction "
              f"{got:.2f} deg/s ({err:+.2%}), floor's fixed DFT {fixed:.2f} deg/s "
              f"({fixed / HALF_ORDER_DEG_S - 1:+.1%})   target |error| <= {ORDER_TRACKING_TOLERANCE:.0%}"
              f"   {'PASS' if kept else 'MISS'}")


if __name__ == "__main__":
    main()
