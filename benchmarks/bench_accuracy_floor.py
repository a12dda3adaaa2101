"""Accuracy at the noise floor: the 51.2 kHz encoder against bare crossings, hum on an engine order.

Figures (medians over seeds; truth from the closed-form generators of ``tests/diagnostics``):

- 51.2 kHz driven encoder, 20 s, the MIX of ``drift_signals`` (120 ... 2 deg/s), white
  noise and a 12-bit ADC over 0-10 V: the chain's absent components (RMS over the 13
  absent labels) against the *floor* of the same trace (bare Schmitt trigger, linearly
  interpolated crossings, a joint least-squares fit of edge angle on time at all 20
  orders; ``tests/diagnostics/floor_signals.py``). Target: ratio <= 1.1. (The 0.2 V case
  read 1.11 while each edge was timed by its equalised linear crossing, whose noise includes
  the plateau sample's beside the ramp sample; with each edge's centre fitted by a linear
  ramp first, 0.67 - docs/extraction.md, "Fitted centres: the one ramp sample".)
- the weak flywheel pickup at idle (12.5 Hz crank, 0.62 V peaks, 0.01 V noise) with
  0.1 V of 50 Hz hum, which is exactly 4x (3.0 deg/s): 4x within 3 % and not flagged
  ``mains-interference``.

Run: ``python benchmarks/bench_accuracy_floor.py [--seeds 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diagnostics import Trace, extract, sensor_config
from tests.diagnostics.drift_signals import MIX, truth_amplitudes
from tests.diagnostics.floor_signals import absent_level, encoder_floor, encoder_trace
from tests.diagnostics.real_signals import MIX as PICKUP_MIX
from tests.diagnostics.real_signals import PICKUP_V_PER_RAD_S, pickup_trace

FS = 51200.0
TARGET_RATIO = 1.1
TARGET_HUM = 0.03
CASES = ((20.0137, 0.02), (20.0137, 0.1), (20.0137, 0.2), (31.0, 0.1), (40.0, 0.02), (57.0, 0.1))


def encoder_case(crank_hz: float, noise_v: float, seeds: int) -> tuple[float, float]:
    """Median over seeds of the chain's and the floor's absent level, deg/s."""
    truth = truth_amplitudes(MIX)
    ours, floor = [], []
    for seed in range(1, seeds + 1):
        x = encoder_trace(crank_hz, MIX, duration_s=20.0, sample_rate_hz=FS, noise_v=noise_v, seed=seed)
        ours.append(absent_level(extract(Trace(x, FS), sensor_config("driven-encoder")).components, truth))
        floor.append(absent_level(encoder_floor(x, FS), truth))
    return statistics.median(ours), statistics.median(floor)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    print(f"51.2 kHz driven encoder, 20 s, medians over {args.seeds} seeds (absent: RMS over 13 labels)")
    print(f"{'crank Hz':>9} {'noise V':>8} {'iasmon':>9} {'floor':>9} {'ratio':>6} {'target':>7}")
    for crank_hz, noise_v in CASES:
        ours, floor = encoder_case(crank_hz, noise_v, args.seeds)
        ratio = ours / floor
        verdict = "PASS" if ratio <= TARGET_RATIO else "MISS"
        print(f"{crank_hz:9.4g} {noise_v:8.3g} {ours:9.4f} {floor:9.4f} {ratio:6.2f} {'<= 1.1':>7} {verdict}")
    print("\nweak pickup at idle, 0.1 V hum on 4x (true 3.0 deg/s), 0.01 V noise, 10 s")
    print(f"{'crank Hz':>9} {'mains Hz':>9} {'4x':>7} {'error':>7} {'flagged':>8} {'target':>10}")
    for crank_hz, mains_hz in ((12.5, 50.0), (15.0, 60.0)):
        reads = []
        flagged = False
        for seed in range(1, args.seeds + 1):
            trace, truth = pickup_trace(crank_hz, PICKUP_MIX, duration_s=10.0, hum_v=0.1, hum_hz=mains_hz,
                                        noise_v=0.01, seed=seed, v_per_rad_s=0.5 * PICKUP_V_PER_RAD_S)
            r = extract(trace, sensor_config("flywheel-pickup"))
            reads.append(r.components["4x"])
            flagged |= "mains-interference" in r.quality.flags
        four = statistics.median(reads)
        err = abs(four / truth["4x"] - 1)
        verdict = "PASS" if err <= TARGET_HUM and not flagged else "MISS"
        print(f"{crank_hz:9.4g} {mains_hz:9.4g} {four:7.3f} {100 * err:6.2f}% {flagged!s:>8} "
              f"{'<= 3 %, no':>10} {verdict}")


if __name__ == "__main__":
    main()
