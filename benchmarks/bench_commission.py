"""Speed of commissioning a baseline from 20 healthy recordings.

Timed: :func:`diagnostics.commission.commission_baseline` over 20 WAV files of the driven-shaft
encoder (10 s at 102.4 kHz each, 4 records at each of 5 speeds, with hole errors and an
eccentricity): read every file, find its pulses, estimate the hole spacing from all of them,
extract every record through it, build the tolerance-interval bands and re-base the reference
severity tables. Reference in the same run: reading the 20 files and computing their features
plainly (``read_trace`` + ``extract`` + ``features_from_extraction``, what the min/max baseline
from recordings cost), the floor any baseline from these recordings costs; the ratio is
printed. Median of several runs after one warm-up run (first-use costs: imports, the
tolerance factors' cache).

Target: <= 5 s for the 20 recordings.

Run: ``python benchmarks/bench_commission.py [--runs 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from diagnostics import component_frequencies, extract, features_from_extraction, read_trace, sensor_config
from diagnostics.commission import CommissioningRecord, commission_baseline
from diagnostics.readers import Trace
from simulator.encoder import synthesize_trace, write_trace

FS = 102400.0
DURATION_S = 10.0
SPEEDS_HZ = (20.0, 24.0, 28.0, 32.0, 36.0)
PER_SPEED = 4
TARGET_S = 5.0
N = 60


def make_records(folder: Path) -> list[Path]:
    """Write the 20 healthy records; return their paths."""
    rng = np.random.default_rng(19)
    holes = rng.normal(0.0, np.deg2rad(0.15), N) + np.deg2rad(0.25) * np.sin(2 * np.pi * np.arange(N) / N)
    t = np.arange(0.0, DURATION_S + 1e-9, 1e-4)
    paths = []
    for speed in SPEEDS_HZ:
        for k in range(PER_SPEED):
            crank = speed + rng.uniform(-0.4, 0.4)
            fr = component_frequencies(crank)
            angle = 2 * np.pi * crank * 22.0 / 47.0 * t
            for label, amp in (("0.5x", 110.0), ("1x", 40.0), ("1.5x", 20.0), ("5x", 10.0), ("2fd", 3.0)):
                a = amp * (1.0 + 0.03 * rng.normal())
                angle += np.deg2rad(a) / (2 * np.pi * fr[label]) * np.sin(2 * np.pi * fr[label] * t + rng.uniform(0, 6))
            v = synthesize_trace(t, angle, "driven-encoder", noise_v=0.02, geometric_error_rad=holes,
                                 seed=int(rng.integers(2**31)))
            paths.append(write_trace(folder / f"r{speed:g}-{k}.wav", v, FS))
    return paths


def _loader(path: Path) -> Callable[[], Trace]:
    return lambda: read_trace(path)


def commission(paths: list[Path]) -> float:
    from service.pipeline.commissioning import reference_severity

    records = [CommissioningRecord(trace=_loader(p), label=p.name) for p in paths]
    t0 = time.perf_counter()
    commission_baseline(records, sensor_config("driven-encoder"), asset="bench",
                        severity=reference_severity("driven-encoder"))
    return time.perf_counter() - t0


def plain(paths: list[Path]) -> float:
    sensor = sensor_config("driven-encoder")
    t0 = time.perf_counter()
    for p in paths:
        features_from_extraction(extract(read_trace(p), sensor))
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = make_records(Path(tmp))
        first = commission(paths)
        plain(paths)
        times = [commission(paths) for _ in range(args.runs)]
        floors = [plain(paths) for _ in range(args.runs)]
    median, floor = statistics.median(times), statistics.median(floors)
    print(f"commissioning from {len(paths)} recordings ({DURATION_S:g} s, {FS / 1e3:g} kHz): "
          f"median {median:.2f} s over {args.runs} runs (first run {first:.2f} s); target <= {TARGET_S:g} s: "
          f"{'met' if median <= TARGET_S else 'MISSED'}")
    print(f"reading the same files and computing their features plainly: median {floor:.2f} s; "
          f"ratio {median / floor:.2f}")


if __name__ == "__main__":
    main()
