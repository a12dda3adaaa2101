"""Speed of the evaluation on machines that are not the reference (``iasmon evaluate --machines N``).

Target: one full run (:data:`FULL_MACHINES` machines, the defaults otherwise: 4 commissioning and
2 healthy records per speed at 5 speeds, every misfire fraction of each cylinder, 2 crack ratios,
10 s records, the driven encoder) in <= 10 min on this 2-core machine.

A full run takes minutes, so the figure held to the target is extrapolated: ``BENCH_MACHINES``
machines (default 2) are evaluated ``BENCH_REPEATS`` times (default 1) and the median wall time
per recording is multiplied by the full run's recordings. The baseline measured in the same run
is the simulation of the same recordings alone (``simulate_features``): the ratio evaluation /
simulation says what the judging adds, and is robust to the load of a shared machine. The load
average before and after is printed; set ``BENCH_FULL=1`` to time the full run itself.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from diagnostics.baseline import Baseline
from service.pipeline.machines import draw_machine
from service.pipeline.offreference import evaluate_off_reference, machine_cases
from service.pipeline.reference import load_shipped
from service.pipeline.simulated import simulate_features
from simulator.presets import load_parameter_set

SENSOR = "driven-encoder"
FULL_MACHINES = 48
TARGET_S = 600.0
MACHINES = FULL_MACHINES if os.environ.get("BENCH_FULL") else int(os.environ.get("BENCH_MACHINES", "2"))
REPEATS = int(os.environ.get("BENCH_REPEATS", "1"))


def main() -> int:
    shipped = load_shipped(SENSOR)
    assert shipped is not None
    reference = Baseline.from_dict(shipped.data)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    evaluation, simulation = [], []
    recordings = 0
    for r in range(REPEATS):
        t0 = time.perf_counter()
        rep = evaluate_off_reference(SENSOR, reference=reference, machines=MACHINES, seed=9000 + r)
        evaluation.append(time.perf_counter() - t0)
        recordings = rep.setup["recordings"]
        base = load_parameter_set(None)
        specs = [c.spec for m in range(MACHINES) for c in machine_cases(draw_machine(base, 9000 + r, m), SENSOR)]
        t0 = time.perf_counter()
        for _ in simulate_features(specs, SENSOR):
            pass
        simulation.append(time.perf_counter() - t0)
    per_record = statistics.median(evaluation) / recordings
    full_records = recordings // MACHINES * FULL_MACHINES
    print(f"{MACHINES} machines, {recordings} recordings: evaluation {statistics.median(evaluation):.1f} s "
          f"({1e3 * per_record:.0f} ms a recording), simulation alone {statistics.median(simulation):.1f} s; "
          f"ratio evaluation / simulation {statistics.median(evaluation) / statistics.median(simulation):.2f}")
    print(f"full run ({FULL_MACHINES} machines, {full_records} recordings): {per_record * full_records:.0f} s "
          f"(target <= {TARGET_S:.0f} s)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
