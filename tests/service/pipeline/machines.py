"""Independent generator of off-reference machines for the calibration tests and the accuracy script.

A machine is drawn around a reference parameter set with the spreads the calibration must
recover (gas-torque scale +/-40 %, damping +/-50 %, inertias +/-5 %, stiffnesses +/-10 %,
uniform), and its healthy recordings are simulated and read through the sensor chain. The
drawn values are the truth the fitted ones are compared with; nothing here comes from the
code under test (service.pipeline.calibration).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from diagnostics.features import Features
from service.pipeline.simulated import features_of, healthy_imperfections
from simulator.errors import UnsteadyResponseWarning
from simulator.imperfections import Imperfections
from simulator.parameters import DrivetrainParameters
from simulator.response import Condition, simulate_many

#: Relative half-width of each uniform draw, per "group.field".
DRAW_SPREAD: dict[str, float] = {
    "pressure.scale": 0.40,
    "damping.absorber_damping": 0.50,
    "damping.coupling_damping": 0.50,
    "crankshaft.I0": 0.05,
    "crankshaft.I3": 0.05,
    "gearbox.Ig": 0.05,
    "gearbox.Id": 0.05,
    "crankshaft.K0": 0.10,
    "crankshaft.K3": 0.10,
    "gearbox.Kc": 0.10,
    "load.amplitudes": 0.50,  # a common factor on the propeller-load amplitudes (truth: the factor)
}


def draw_machine(base: DrivetrainParameters, seed: int) -> tuple[DrivetrainParameters, dict[str, float]]:
    """A machine drawn around ``base`` and its true values (seeded)."""
    rng = np.random.default_rng([seed, 2020])
    truth: dict[str, float] = {}
    out = base
    for key, spread in DRAW_SPREAD.items():
        group, name = key.split(".", 1)
        factor = 1.0 + rng.uniform(-spread, spread)
        if key == "load.amplitudes":
            truth[key] = factor
            value: Any = tuple(a * factor for a in base.load.amplitudes)
        else:
            value = truth[key] = float(base.get(key)) * factor
        out = dataclasses.replace(out, **{group: dataclasses.replace(getattr(out, group), **{name: value})})
    return out, truth


def healthy_records(machine: DrivetrainParameters, speeds_hz: Sequence[float], sensors: Sequence[str], *,
                    per_speed: int = 1, duration_s: float = 4.0, seed: int = 0,
                    imperfections: bool = False) -> list[tuple[str, Features, str]]:
    """(sensor, features, name) of the machine's healthy recordings: each speed slightly off its set point,
    sensor noise drawn per record; with ``imperfections`` the machine also has one draw of the healthy
    imperfections (encoder geometry, transmission error, coupling, hunting, cylinder imbalance) that
    all its recordings share."""
    rng = np.random.default_rng([seed, 7])
    imp = healthy_imperfections(np.random.default_rng([seed, 12])) if imperfections else Imperfections()
    conditions = [Condition(float(s) * (1.0 + rng.uniform(-0.005, 0.005)), imperfections=imp)
                  for s in speeds_hz for _ in range(per_speed)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        responses = simulate_many(machine, conditions, duration_s=duration_s, warmup_s=2.0)
    out: list[tuple[str, Features, str]] = []
    for i, r in enumerate(responses):
        for sensor in sensors:
            noise = float(rng.uniform(0.0, 0.02))
            out.append((sensor, features_of(r, sensor, noise_v=noise, seed=int(rng.integers(2**31))),
                        f"m{seed}-{r.speed_hz:.2f}Hz-{sensor}-{i}"))
    return out


def relative_errors(fitted: dict[str, float], truth: dict[str, float]) -> dict[str, Any]:
    """fitted / true - 1 per drawn parameter the fit holds."""
    return {k: fitted[k] / v - 1.0 for k, v in truth.items() if k in fitted}
