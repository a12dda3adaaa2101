"""Machines of the reference's type that are not the reference: drawn parameters and records.

An off-reference machine is another engine and drivetrain of the same type: its own gas
torque, damping, inertias and stiffnesses drawn around the reference parameter set
(:data:`MACHINE_SPREAD`), and its own healthy imperfections (encoder geometry, transmission
error, coupling, hunting, cylinder imbalance: :func:`service.pipeline.simulated.healthy_imperfections`),
fixed for the machine. Every recording of it is another day: its speed within
:data:`SPEED_WITHIN_HZ` of the set speed, its own sensor noise, its cylinder imbalance within
:data:`DAY_IMBALANCE` of the machine's own, its own hunting phase and speed ramp, and the
day-to-day healthy spread of combustion strength, load amplitudes and damping of the existing
baselines (:func:`service.pipeline.simulated.healthy_variant`).

Every draw is seeded (``numpy.random.default_rng``): machine ``m`` of seed ``s`` draws from
``[s, 4099, m]``, its imperfections from ``[s, 4099, m, 12]``, its recording ``k`` from
``[s, 4099, m, 1, k]``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from plaindata import PlainData
from service.pipeline.simulated import (
    HEALTHY_IMPERFECTIONS,
    NOISE_MAX_V,
    VariantSpec,
    healthy_imperfections,
    healthy_variant,
)
from simulator import Condition, DrivetrainParameters, Imperfections, OperatingPoint

__all__ = [
    "COMMISSION_SPEEDS_HZ",
    "DAY_IMBALANCE",
    "MACHINE_SPREAD",
    "SPEED_WITHIN_HZ",
    "Machine",
    "draw_machine",
    "machine_record",
]

#: Relative half-widths of the uniform draw of a machine's parameters around the reference
#: (assumed: the spread of engines of one type, issue "learn the user's machine"): gas-torque scale
#: +/-40 %, every damping +/-50 %, every inertia +/-5 %, every stiffness +/-10 % (the mesh stiffness
#: through the face width, which it is proportional to in the potential-energy method). Each
#: parameter draws its own factor. The driven shaft's geometry is not drawn: the crack is given
#: relative to its healthy stiffness.
MACHINE_SPREAD: dict[str, float] = {
    "pressure.scale": 0.40,
    "damping.C1": 0.50,
    "damping.C2": 0.50,
    "damping.loss_factor": 0.50,
    "damping.absorber_damping": 0.50,
    "damping.mesh_damping_ratio": 0.50,
    "damping.coupling_damping": 0.50,
    "damping.driven_damping": 0.50,
    "crankshaft.I0": 0.05,
    "crankshaft.I3": 0.05,
    "cylinder.I_crank": 0.05,
    "cylinder.I_counterweight": 0.05,
    "gearbox.Ip": 0.05,
    "gearbox.Ig": 0.05,
    "gearbox.Ic": 0.05,
    "gearbox.Id": 0.05,
    "crankshaft.K0": 0.10,
    "crankshaft.K1": 0.10,
    "crankshaft.K2": 0.10,
    "crankshaft.K3": 0.10,
    "gearbox.Kc": 0.10,
    "gearbox.face_width": 0.10,
}
#: Set speeds of a machine's commissioning and later recordings, Hz: five speeds inside the
#: reference baselines' grid (20-40 Hz) with room for the day's speed offset.
COMMISSION_SPEEDS_HZ: tuple[float, ...] = (22.0, 26.0, 30.0, 34.0, 38.0)
#: A day's running speed lies uniformly within this distance of the set speed, Hz (assumed).
SPEED_WITHIN_HZ = 0.4
#: A day's cylinder imbalance lies uniformly within this distance of the machine's own (absolute,
#: of the relative combustion strength; assumed).
DAY_IMBALANCE = 0.02


@dataclass(frozen=True)
class Machine(PlainData):
    """One off-reference machine: its parameters, the factors drawn, its imperfections.

    Attributes
    ----------
    index : int
        The machine's number in its evaluation (0, 1, ...).
    seed : int
        Seed of the evaluation that drew it.
    params : DrivetrainParameters
        The machine's parameters; every drawn value's provenance names the draw.
    factors : dict of str to float
        ``"group.field"`` -> drawn value / reference value.
    imperfections : Imperfections
        The machine's own healthy imperfections (hunting phase and speed ramp are re-drawn
        per recording).
    """

    PLAIN_WHAT = "machine"
    #: The JSON form is a summary: factors, gas-torque scale, imperfections; the parameters stay
    #: out (they are drawn again from index and seed). Written, never read back.
    PLAIN_SKIP = ("params",)
    PLAIN_DERIVED = ("gas_scale", "largest_imperfection", "pressure_scale")
    PLAIN_ORDER = ("index", "seed", "gas_scale", "largest_imperfection", "pressure_scale", "factors",
                   "imperfections")

    index: int
    seed: int
    params: DrivetrainParameters
    factors: dict[str, float]
    imperfections: Imperfections

    @property
    def gas_scale(self) -> float:
        """The machine's gas-torque scale relative to the reference's (1: the reference's)."""
        return self.factors.get("pressure.scale", 1.0)

    @property
    def largest_imperfection(self) -> str:
        """The imperfection nearest its range's largest bound (as a fraction of it), of the ranges of
        :data:`~service.pipeline.simulated.HEALTHY_IMPERFECTIONS` (not the hunting frequency)."""

        def fraction(name: str) -> float:
            lo, hi = HEALTHY_IMPERFECTIONS[name]
            return abs(float(getattr(self.imperfections, name))) / max(abs(lo), abs(hi))

        return max((n for n in HEALTHY_IMPERFECTIONS if n != "hunting_hz"), key=fraction)

    @property
    def pressure_scale(self) -> float:
        """The machine's gas-pressure scale (``pressure.scale`` of its parameters)."""
        return float(self.params.pressure.scale)


def draw_machine(reference: DrivetrainParameters, seed: int, index: int, *,
                 spread: Mapping[str, float] | None = None) -> Machine:
    """Machine ``index`` of ``seed``: each parameter of ``spread`` (default :data:`MACHINE_SPREAD`)
    times its own factor, uniform on 1 +/- half-width, and its own healthy imperfections."""
    spread = MACHINE_SPREAD if spread is None else spread
    rng = np.random.default_rng([seed, 4099, index])
    factors = {key: float(rng.uniform(1.0 - half, 1.0 + half)) for key, half in spread.items()}
    values = {key: float(reference.get(key)) * f for key, f in factors.items()}
    source = (f"drawn: off-reference machine {index} of seed {seed}, uniform within the stated spread "
              f"around {reference.name}")
    params = reference.with_values(values, source)
    params.name = f"{reference.name}-machine-{seed}-{index}"
    imperfections = healthy_imperfections(np.random.default_rng([seed, 4099, index, 12]))
    return Machine(index=index, seed=seed, params=params, factors=factors, imperfections=imperfections)


def machine_record(machine: Machine, sensor: str, speed_hz: float, record: int, *, label: str = "normal",
                   severity: float | None = None, operating: OperatingPoint = OperatingPoint(),
                   **fault: Any) -> VariantSpec:
    """Recording ``record`` of ``machine`` at set speed ``speed_hz``: another day of the machine.

    ``fault`` holds the fault's :class:`~simulator.response.Condition` fields (e.g.
    ``misfire_cylinder``, ``misfire_fraction``, ``crack_model``, ``crack_stiffness_ratio``).
    The recording's generator is ``[seed, 4099, index, 1, record]``: a record number gives
    the same day whatever the fault.
    """
    rng = np.random.default_rng([machine.seed, 4099, machine.index, 1, record])
    params, _, _ = healthy_variant(machine.params, rng)
    speed = speed_hz + float(rng.uniform(-SPEED_WITHIN_HZ, SPEED_WITHIN_HZ))
    noise = float(rng.uniform(0.0, NOISE_MAX_V[sensor]))
    lo, hi = HEALTHY_IMPERFECTIONS["speed_ramp"]
    imbalance = machine.imperfections.cylinder_imbalance + float(rng.uniform(-DAY_IMBALANCE, DAY_IMBALANCE))
    day = dataclasses.replace(machine.imperfections, hunting_phase_deg=float(rng.uniform(0.0, 360.0)),
                              speed_ramp=float(rng.uniform(lo, hi)), cylinder_imbalance=imbalance)
    condition = operating.apply(Condition(speed, imperfections=day, **fault))
    return VariantSpec(condition, params, noise, int(rng.integers(2**31)), label, severity)

