"""Accuracy of the machine calibration: true against fitted parameters over drawn machines.

Each machine is drawn around the ``paper`` set (gas-torque scale +/-40 %, absorber and
coupling damping +/-50 %, inertias +/-5 %, stiffnesses +/-10 %, the load amplitudes' common
factor +/-50 %; uniform,
``tests/service/pipeline/machines.py``); its healthy recordings (one per speed and sensor,
4 s, sensor noise) are simulated and read through the sensor chain, and
:func:`service.pipeline.calibration.calibrate_machine` fits the ``paper`` set to them. The
script prints per parameter the median and 90th-percentile |fitted/true - 1|, the share of
machines within +/-10 %, how often the fit says the recordings (not the prior) set it, and
the same for the prior alone (the error of not fitting), then the issue's figure: gas-torque
scale within +/-10 % in >= 90 % of machines.

Run: ``python scripts/calibration_accuracy.py [--machines 12] [--imperfections] [--sensors both]``
(about 20 s per machine on two cores).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.pipeline.calibration import CalibrationRecord, calibrate_machine
from simulator.presets import load_parameter_set
from tests.service.pipeline.machines import DRAW_SPREAD, draw_machine, healthy_records

SENSORS = {"both": ("driven-encoder", "flywheel-pickup"), "driven-encoder": ("driven-encoder",),
           "flywheel-pickup": ("flywheel-pickup",)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machines", type=int, default=12)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--speeds-hz", default="20,30,40")
    ap.add_argument("--sensors", choices=sorted(SENSORS), default="both")
    ap.add_argument("--imperfections", action="store_true", help="one draw of healthy imperfections per machine")
    ap.add_argument("--json", type=Path, help="write the per-machine rows here")
    args = ap.parse_args()
    base = load_parameter_set("paper")
    speeds = [float(s) for s in args.speeds_hz.split(",")]
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.machines):
        machine, truth = draw_machine(base, seed)
        recs = [CalibrationRecord(sensor=s, features=f, name=n)
                for s, f, n in healthy_records(machine, speeds, SENSORS[args.sensors], seed=seed,
                                               imperfections=args.imperfections)]
        t0 = time.perf_counter()
        result = calibrate_machine(recs, base)
        elapsed = time.perf_counter() - t0
        err = {k: result.values[k] / v - 1.0 for k, v in truth.items()}
        prior_err = {k: (1.0 if k == "load.amplitudes" else float(base.get(k))) / v - 1.0 for k, v in truth.items()}
        rows.append({"seed": seed, "error": err, "prior_error": prior_err, "determined_by": result.determined_by,
                     "sigma_log": result.sigma_log, "rms_log_residual": result.rms_log_residual,
                     "calibrate_s": elapsed})
        print(f"machine {seed}: scale {100 * err['pressure.scale']:+.1f} %, absorber "
              f"{100 * err['damping.absorber_damping']:+.1f} %, coupling {100 * err['damping.coupling_damping']:+.1f} %"
              f", residual rms {100 * result.rms_log_residual:.2f} %, {elapsed:.1f} s", file=sys.stderr)
    print(f"{len(rows)} machines, speeds {speeds} Hz, sensors {args.sensors}, "
          f"imperfections {'on' if args.imperfections else 'off'}")
    print(f"{'parameter':<26} {'median|err|':>11} {'p90|err|':>9} {'<=10%':>6} {'by data':>8} "
          f"{'prior p90':>9} {'median|z|':>9}")
    for key in DRAW_SPREAD:
        e = np.abs([r["error"][key] for r in rows])
        pe = np.abs([r["prior_error"][key] for r in rows])
        by_data = np.mean([r["determined_by"].get(key) == "recordings" for r in rows])
        # |log(fitted/true)| over the stated sigma: 0.67 for honest Gaussian uncertainties
        z = [abs(np.log1p(r["error"][key])) / max(r["sigma_log"][key], 1e-12) for r in rows]
        print(f"{key:<26} {100 * np.median(e):>10.1f}% {100 * np.percentile(e, 90):>8.1f}% "
              f"{100 * np.mean(e <= 0.10):>5.0f}% {100 * by_data:>7.0f}% {100 * np.percentile(pe, 90):>8.1f}% "
              f"{np.median(z):>9.2f}")
    within = np.mean([abs(r["error"]["pressure.scale"]) <= 0.10 for r in rows])
    print(f"gas-torque scale within +/-10 %: {100 * within:.0f} % of machines (target >= 90 %)")
    print(f"calibration time median {np.median([r['calibrate_s'] for r in rows]):.1f} s (features given)")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
