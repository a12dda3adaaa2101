"""Benchmark: ``iasmon diagnose`` on a 40 s, 102.4 kHz trace (target ≤ 0.5 s).

Times, median of several runs, for both sensors:

- the whole command, ``iasmon diagnose FILE --baseline B --json`` in a new
  process (Python start-up and imports included): the figure the target is
  about;
- in one process: read the WAV → extract → features (ripple and sideband
  indices) → rules, with read + extract alone (issue 4's part) as the
  reference timed in the same run, so the ratio shows what the diagnosis adds;
- a new process that only starts Python and imports numpy (the floor any
  command pays).

The trace comes from a known shaft angle through
``simulator.encoder.synthesize_trace``; the baseline has a band for every
feature the default rule set reads.

Run: ``python benchmarks/bench_diagnose.py``
"""

from __future__ import annotations

import functools
import statistics
import subprocess
import sys
import tempfile
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.extract import extract
from diagnostics.features import features_from_extraction
from diagnostics.readers import read_trace
from diagnostics.rules import DEFAULT_RULE_PRESET, diagnose, rule_preset
from diagnostics.sensors import SensorConfig, sensor_config
from simulator.encoder import synthesize_trace, write_trace

FS = 102_400
DURATION_S = 40.0
CRANK_HZ = 20.0
TARGET_S = 0.5
RUNS = 5
RATIO = {"driven-encoder": 47.0 / 22.0, "flywheel-pickup": 1.0}


def _median(fn: Callable[[], object]) -> float:
    return statistics.median(timeit.repeat(fn, setup="gc.enable()", number=1, repeat=RUNS))


def _trace(path: Path, sensor: str) -> Path:
    fa = 10_000.0
    t = np.arange(round(DURATION_S * fa) + 1) / fa
    u = CRANK_HZ * t
    fl = 110.0 * np.cos(np.pi * u + 0.3) + 20.0 * np.cos(2 * np.pi * u + 1.1) + 1.85 * np.cos(
        2 * np.pi * 5 * 22 / 47 * u)
    shaft = 360.0 * CRANK_HZ / RATIO[sensor] + fl
    angle = np.deg2rad(np.concatenate([[0.0], np.cumsum(0.5 * (shaft[1:] + shaft[:-1]) / fa)]))
    return write_trace(path, synthesize_trace(t, angle, sensor, sample_rate_hz=FS, noise_v=0.05,
                                              seed=1), FS)


def main() -> None:
    bands = {name: Band(0.0, 1e3, 1.0, 1.0, 20) for name in ("0.5x", "1x", "5fd")}
    bands["ripple_index"] = Band(-0.1, 0.1, 0.0, 0.05, 20)
    bands["sideband_index"] = Band(0.0, 1.0, 0.1, 0.05, 20)
    print(f"diagnose path, {DURATION_S:g} s trace at {FS / 1e3:g} kHz, f = {CRANK_HZ:g} Hz, "
          f"median of {RUNS} runs")
    print(f"{'sensor':>16} {'samples':>9} {'diagnose':>10} {'read+extract':>13} {'ratio':>6} "
          f"{'target':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for sensor in ("driven-encoder", "flywheel-pickup"):
            path = _trace(Path(tmp) / f"{sensor}.wav", sensor)
            cfg = sensor_config(sensor)
            baseline = Baseline(asset="bench", sensor=sensor, provenance=Provenance(
                source="simulation", seed=0), grid=(GridPoint(10.0, bands), GridPoint(40.0, bands)))

            def full(path: Path = path, cfg: SensorConfig = cfg,
                     baseline: Baseline = baseline) -> object:
                ex = extract(read_trace(path), cfg)
                return diagnose(features_from_extraction(ex), baseline, rules=rule_preset(DEFAULT_RULE_PRESET))

            def ref(path: Path = path, cfg: SensorConfig = cfg) -> object:
                return extract(read_trace(path), cfg)

            full()
            t_full, t_ref = _median(full), _median(ref)
            n = read_trace(path).voltage.size
            ok = "ok" if t_full <= TARGET_S else "OVER"
            print(f"{sensor:>16} {n:>9d} {1e3 * t_full:>8.1f}ms {1e3 * t_ref:>11.1f}ms "
                  f"{t_full / t_ref:>6.2f} {ok:>8}")
            bl_path = Path(tmp) / f"baseline-{sensor}.json"
            baseline.save(bl_path)
            argv = [sys.executable, "-m", "service.cli", "diagnose", str(path), "--sensor", sensor,
                    "--baseline", str(bl_path), "--json"]
            cmd = _median(functools.partial(subprocess.run, argv, check=True, capture_output=True))
            floor = _median(functools.partial(subprocess.run, [sys.executable, "-c", "import numpy"], check=True))
            ok = "ok" if cmd <= TARGET_S else "OVER"
            print(f"{'':>16} whole command `iasmon diagnose --json` in a new process: {1e3 * cmd:.0f} ms "
                  f"{ok} (a process that only imports numpy: {1e3 * floor:.0f} ms)")
    print(f"target: iasmon diagnose on a 40 s trace ≤ {1e3 * TARGET_S:.0f} ms")


if __name__ == "__main__":
    main()
