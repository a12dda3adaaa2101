"""Speed of ``iasmon model calibrate`` (target: <= 60 s on this 2-core machine, with its progress bar).

The case: a machine drawn off the reference (tests/service/pipeline/machines.py, seed 5) with
healthy recordings at 20, 30 and 40 Hz from both sensors (6 traces of 10 s at 102.4 kHz, WAV),
calibrated end to end by the command in a fresh process: reading and extracting every trace,
the fit with two rounds of the sensor-chain correction (6 short simulations in all), the
uncertainties, the parameter file. ``REPEATS`` runs, the median printed against the target;
beside it, as a yardstick measured in the same run, the wall time of one 10 s simulation of
the same machine (``iasmon simulate``-like, one run), so the ratio stays meaningful on a
loaded machine.

Run: ``python benchmarks/bench_calibrate.py`` (about 3 minutes).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from simulator.encoder import SENSOR_NODE, synthesize_trace, write_trace
from simulator.errors import UnsteadyResponseWarning
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate, simulate_many
from tests.service.pipeline.machines import draw_machine

REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
TARGET_S = 60.0
FS = 102_400.0
SPEEDS_HZ = (20.0, 30.0, 40.0)
SENSORS = ("driven-encoder", "flywheel-pickup")


def main() -> None:
    machine, _ = draw_machine(load_parameter_set("paper"), 5)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnsteadyResponseWarning)
            responses = simulate_many(machine, [Condition(s) for s in SPEEDS_HZ], duration_s=10.0)
        args = [sys.executable, "-m", "service.cli", "model", "calibrate"]
        for r in responses:
            for i, sensor in enumerate(SENSORS):
                volts = synthesize_trace(r.time_s, r.absolute_angle(SENSOR_NODE[sensor]), sensor,
                                         sample_rate_hz=FS, noise_v=0.02, seed=i)
                args += [str(write_trace(d / f"{sensor}-{r.speed_hz:g}.wav", volts, FS)), "--sensor", sensor]
        args += ["--out", str(d / "machine.json"), "--quiet"]
        walls, yardsticks = [], []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UnsteadyResponseWarning)
                simulate(machine, Condition(30.0), duration_s=10.0)
            yardsticks.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            res = subprocess.run(args, capture_output=True, text=True, check=False)
            walls.append(time.perf_counter() - t0)
            if res.returncode != 0:
                raise SystemExit(f"calibrate failed: {res.stderr}")
        print(res.stdout)
    median = statistics.median(walls)
    yard = statistics.median(yardsticks)
    print(f"load average {os.getloadavg()[0]:.2f}, cores {os.cpu_count()}")
    print(f"iasmon model calibrate, 6 recordings (3 speeds x 2 sensors, 10 s): median {median:.1f} s "
          f"over {REPEATS} runs (each {', '.join(f'{w:.1f}' for w in walls)} s); target <= {TARGET_S:.0f} s: "
          f"{'met' if median <= TARGET_S else 'NOT met'}")
    print(f"yardstick: one 10 s simulation {yard:.1f} s; calibration = {median / yard:.1f} simulations")


if __name__ == "__main__":
    main()
