"""Off-reference machines: the draw stays within the stated spread and is not the reference.

The spread is the issue's, written out here (gas-torque scale +/-40 %, damping +/-50 %, inertias
+/-5 %, stiffnesses +/-10 %), and the parameters are classed by the unit their own metadata carry,
so the test does not read the ranges from the code under test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from service.pipeline.machines import COMMISSION_SPEEDS_HZ, draw_machine, machine_record
from service.pipeline.simulated import HEALTHY_IMPERFECTIONS, NOISE_MAX_V
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set

REFERENCE = load_parameter_set("paper")
#: The issue's spread by kind of parameter (relative half-width of the draw).
ISSUE_SPREAD = {"gas": 0.40, "damping": 0.50, "inertia": 0.05, "stiffness": 0.10}
#: Parameters by their unit (simulator.parameters metadata): what is a damping, an inertia, a stiffness.
KIND_BY_UNIT = {"N m s/rad": "damping", "kg m^2": "inertia", "N m/rad": "stiffness"}


def _kind(params: DrivetrainParameters, key: str) -> str | None:
    if key == "pressure.scale":
        return "gas"
    if key in ("damping.loss_factor", "damping.mesh_damping_ratio"):
        return "damping"  # dimensionless dampings: internal loss factor, mesh damping ratio
    if key == "gearbox.face_width":
        return "stiffness"  # the mesh stiffness is proportional to it
    return KIND_BY_UNIT.get(params.unit(key))


def _keys(params: DrivetrainParameters) -> list[str]:
    out = []
    for group in params.GROUPS:
        for f in dataclasses.fields(getattr(params, group)):
            value = getattr(getattr(params, group), f.name)
            if isinstance(value, float) and not isinstance(value, bool):
                out.append(f"{group}.{f.name}")
    return out


class TestDrawMachine:
    @pytest.mark.parametrize("index", range(8))
    def test_every_parameter_within_the_issue_spread(self, index: int) -> None:
        machine = draw_machine(REFERENCE, 31, index)
        for key in _keys(REFERENCE):
            ref, new = float(REFERENCE.get(key)), float(machine.params.get(key))
            kind = _kind(REFERENCE, key)
            if kind is None or key.startswith(("damping.governor", "damping.omega0", "load.")) or ref == 0.0:
                assert new == ref, key  # not a drawn kind: the reference's value
                continue
            if key.startswith("shaft."):
                assert new == ref, key  # the crack is relative to the shaft: its geometry stays
                continue
            half = ISSUE_SPREAD[kind]
            assert (1.0 - half) * ref <= new <= (1.0 + half) * ref, key
            assert new != ref, key  # drawn, not the reference's
            assert "drawn" in machine.params.source(key)

    def test_every_damping_inertia_and_stiffness_of_the_type_is_drawn(self) -> None:
        machine = draw_machine(REFERENCE, 31, 0)
        drawn = set(machine.factors)
        for key in _keys(REFERENCE):
            kind = _kind(REFERENCE, key)
            if kind in ("damping", "inertia", "stiffness", "gas") and not key.startswith(
                    ("damping.governor", "shaft.")) and float(REFERENCE.get(key)) != 0.0:
                assert key in drawn, key

    def test_the_draw_spans_its_range_and_is_seeded(self) -> None:
        scales = np.array([draw_machine(REFERENCE, 5, i).gas_scale for i in range(300)])
        # uniform on 0.6..1.4: of 300 draws the extremes come within 0.02 of the ends (P(miss) < 1e-3)
        assert scales.min() < 0.62 and scales.max() > 1.38
        assert 0.6 <= scales.min() and scales.max() <= 1.4
        a, b = draw_machine(REFERENCE, 5, 3), draw_machine(REFERENCE, 5, 3)
        assert a.params.to_dict() == b.params.to_dict() and a.imperfections == b.imperfections
        assert draw_machine(REFERENCE, 6, 3).factors != a.factors

    def test_imperfections_within_the_healthy_ranges(self) -> None:
        for i in range(20):
            imp = draw_machine(REFERENCE, 9, i).imperfections
            for name, (lo, hi) in HEALTHY_IMPERFECTIONS.items():
                assert lo <= getattr(imp, name) <= hi, name

    def test_largest_imperfection_is_nearest_its_bound(self) -> None:
        machine = draw_machine(REFERENCE, 9, 0)
        imp = dataclasses.replace(machine.imperfections, encoder_eccentricity_um=1.0, hole_error_deg=0.001,
                                  pinion_te_um=24.0, gear_te_um=1.0, coupling_modulation=0.001, hunting=0.0001,
                                  speed_ramp=-0.0029, cylinder_imbalance=0.01)
        # the speed ramp at 0.967 of its bound is nearer it than the pinion TE at 0.96 (24 of 25 um)
        assert dataclasses.replace(machine, imperfections=imp).largest_imperfection == "speed_ramp"
        imp = dataclasses.replace(imp, speed_ramp=0.0)
        assert dataclasses.replace(machine, imperfections=imp).largest_imperfection == "pinion_te_um"

    def test_no_spread_is_the_reference(self) -> None:
        machine = draw_machine(REFERENCE, 9, 0, spread={})
        assert machine.gas_scale == 1.0
        assert {k: v for k, v in machine.params.to_dict().items() if k not in ("name", "sources")} == {
            k: v for k, v in REFERENCE.to_dict().items() if k not in ("name", "sources")}


class TestMachineRecord:
    def test_a_day_within_its_stated_variation(self) -> None:
        machine = draw_machine(REFERENCE, 11, 2)
        phases = set()
        for k in range(40):
            speed = COMMISSION_SPEEDS_HZ[k % len(COMMISSION_SPEEDS_HZ)]
            spec = machine_record(machine, "driven-encoder", speed, k)
            cond = spec.condition
            assert abs(cond.speed_hz - speed) <= 0.4
            assert abs(cond.imperfections.cylinder_imbalance - machine.imperfections.cylinder_imbalance) <= 0.02
            assert 0.0 <= spec.noise_v <= NOISE_MAX_V["driven-encoder"]
            # the machine's own geometry every day
            assert cond.imperfections.encoder_eccentricity_um == machine.imperfections.encoder_eccentricity_um
            assert cond.imperfections.hole_error_seed == machine.imperfections.hole_error_seed
            assert cond.misfire_cylinder is None and cond.crack_stiffness_ratio is None
            phases.add(cond.imperfections.hunting_phase_deg)
        assert len(phases) == 40  # its own hunting phase each day

    def test_a_fault_keeps_the_day(self) -> None:
        machine = draw_machine(REFERENCE, 11, 2)
        healthy = machine_record(machine, "driven-encoder", 30.0, 7)
        faulty = machine_record(machine, "driven-encoder", 30.0, 7, label="misfire", severity=0.5,
                                misfire_cylinder=2, misfire_fraction=0.5)
        assert faulty.condition.speed_hz == healthy.condition.speed_hz
        assert faulty.condition.imperfections == healthy.condition.imperfections
        assert faulty.condition.misfire_cylinder == 2 and faulty.condition.misfire_fraction == 0.5
        assert faulty.noise_v == healthy.noise_v and faulty.seed == healthy.seed
