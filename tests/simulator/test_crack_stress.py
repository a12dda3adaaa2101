"""Stress-based breathing of the slant crack, the part-load governor, the clutch damper plate, range warnings.

Truth from outside the code under test: the two limits of the stress model are the existing
twist-sign and rotation-governed models (simulated by their own code paths); the closed form
``sigma_ax/2 + sigma_b/2 + tau <= 0`` for a crack that never opens; the plane-stress
transformation of the slant plane; the series-spring formula; the compensated misfire as an
imbalanced healthy engine, which the governor's algebra says runs the same cycle.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from simulator.assembly import COUPLING, DRIVEN, DrivetrainModel
from simulator.crack_stress import GRAVITY_M_S2, section_stresses
from simulator.errors import BeyondModelledRangeWarning
from simulator.governor import cylinder_difference
from simulator.imperfections import Imperfections
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate, simulate_many


@pytest.fixture(scope="module")
def paper() -> DrivetrainParameters:
    return load_parameter_set("paper")


def _shaft(params: DrivetrainParameters, **values: float) -> DrivetrainParameters:
    return dataclasses.replace(params, shaft=dataclasses.replace(params.shaft, **values))


def _quiet(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_many(*args, **kwargs)


class TestSectionStresses:
    def test_slant_plane_and_section_formulas(self, paper):
        s = section_stresses(paper.shaft, paper.gearbox, -100.0)
        r = paper.shaft.radius
        # shear of a solid round shaft T R / Jp, Jp = pi R^4 / 2
        assert_allclose(s.shear_per_nm, 100.0 * r / (0.5 * math.pi * r**4) / 100.0, rtol=1e-12)
        # bending: gravity, thrust offset and the mesh force combined as vectors
        f_mesh = 100.0 / paper.gearbox.pitch_radius_gear
        a = math.radians(paper.shaft.mesh_force_angle_deg)
        thrust = paper.shaft.thrust_per_torque * 100.0
        vert = (paper.shaft.overhung_mass * GRAVITY_M_S2 * paper.shaft.gravity_arm
                + thrust * paper.shaft.thrust_offset + f_mesh * paper.shaft.mesh_force_arm * math.cos(a))
        hor = f_mesh * paper.shaft.mesh_force_arm * math.sin(a)
        assert_allclose(s.bending_moment_nm, math.hypot(vert, hor), rtol=1e-12)
        assert_allclose(s.bending_pa, s.bending_moment_nm / (math.pi * r**3 / 4), rtol=1e-12)
        assert_allclose(s.axial_pa, -thrust / (math.pi * r**2), rtol=1e-12)

    def test_stays_closed_is_the_maximum_over_the_turn(self, paper):
        s = section_stresses(paper.shaft, paper.gearbox, -145.0)
        psi = np.linspace(0, 2 * math.pi, 3601)
        for torque in (-145.0, -20.0, 0.0, 30.0):
            # normal stress on the 45-degree plane: sigma_x cos^2(45) + tau sin(90), over the whole turn
            sigma_n = 0.5 * (s.axial_pa - s.bending_pa * np.cos(psi)) + s.shear_per_nm * torque
            assert s.stays_closed(torque) == bool(sigma_n.max() <= 0.0)


class TestStressCrackLimits:
    """The stress model holds the twist-sign model (no bending) and the rotation model (no torsion)."""

    @pytest.mark.parametrize("load", [None, 60.0])
    def test_without_bending_it_is_the_twist_sign_crack(self, paper, load):
        params = _shaft(paper, overhung_mass=0.0, mesh_force_arm=0.0, thrust_per_torque=0.0)
        extra = {} if load is None else {"mean_load": "propeller", "mean_load_nm": load}
        twist, stress = _quiet(params, [Condition(20.0, crack_stiffness_ratio=0.3, **extra),
                                        Condition(20.0, crack_stiffness_ratio=0.3, crack_model="stress", **extra)],
                               duration_s=1.0, warmup_s=0.5)
        assert np.array_equal(twist.crack_open, stress.crack_open)
        assert_allclose(stress.phi, twist.phi, rtol=1e-12, atol=1e-15)
        if load is None:
            assert 0.2 < twist.metadata["crack_open_fraction"] < 0.9  # it really breathes

    def test_without_torsion_it_is_the_switching_rotation_crack(self, paper):
        # a bending stress a billion times the torsion's: the torsion's share of sigma_n vanishes
        params = _shaft(paper, overhung_mass=1e9)
        rot, stress = _quiet(params, [
            Condition(20.0, crack_stiffness_ratio=0.3, crack_model="rotation", crack_phase_deg=40.0),
            Condition(20.0, crack_stiffness_ratio=0.3, crack_model="stress", crack_phase_deg=40.0)],
            duration_s=2.0, warmup_s=0.5)
        # the switching table flips half a table step (pi/4096 rad) from cos(psi) = 0: a step or so per flip
        agree = np.mean(rot.crack_open == stress.crack_open)
        assert agree > 0.999
        assert_allclose(stress.metadata["crack_open_fraction"], 0.5, atol=0.01)
        fd = 20.0 * rot.ratio
        for node in ("flywheel", "driven"):
            for f in (fd, 2 * fd, 10.0, 20.0):
                assert_allclose(stress.component_amplitude(node, f), rot.component_amplitude(node, f), rtol=2e-3,
                                err_msg=f"{node} {f} Hz")

    def test_a_mean_torque_beyond_the_bending_keeps_it_closed(self, paper):
        load = 145.0
        model = DrivetrainModel(paper)
        from simulator.machine import crack_section_stresses

        s = crack_section_stresses(model, load)
        assert s.mean_torque_nm < 0  # the propeller's torque twists the shaft the closing way
        healthy, cracked = _quiet(paper, [
            Condition(20.0, mean_load="propeller", mean_load_nm=load),
            Condition(20.0, crack_stiffness_ratio=0.3, crack_model="stress", mean_load="propeller",
                      mean_load_nm=load)], duration_s=1.0, warmup_s=0.5)
        # closed form at the healthy shaft's most opening torque of the record (mean and vibration):
        # sigma_ax/2 + sigma_b/2 + tau <= 0 at every angle, so the crack never opens
        torque = paper.shaft.stiffness * (healthy.phi[:, COUPLING] - healthy.phi[:, DRIVEN])
        assert s.stays_closed(float(torque.max()))
        assert cracked.metadata["crack_open_fraction"] == 0.0
        assert_allclose(cracked.phi, healthy.phi, rtol=0, atol=0)  # a crack that never opens changes nothing
        assert cracked.metadata["machine"]["crack_stresses"]["stays_closed_statically"]

    def test_a_light_load_lets_the_bending_open_it(self, paper):
        r = simulate(paper, Condition(20.0, crack_stiffness_ratio=0.3, crack_model="stress", mean_load="propeller",
                                      mean_load_nm=5.0), duration_s=1.0, warmup_s=0.5)
        assert r.metadata["crack_open_fraction"] > 0.05

    def test_kernel_matches_plain_loop(self, paper):
        from simulator.machine import machine_inputs, static_deflection
        from simulator.newmark import integrate_batch_states, integrate_reference_states, kernel_inputs
        from simulator.response import steady_state_initial

        cond = Condition(20.0, crack_stiffness_ratio=0.4, crack_model="stress", crack_phase_deg=70.0,
                         mean_load="propeller", mean_load_nm=8.0)
        model = DrivetrainModel(paper, crack=cond.crack(paper))
        base = kernel_inputs(model, cond.speed_hz, firing=cond.firing())
        mi = machine_inputs(model, base, cond.machine(), speed_hz=20.0, firing=cond.firing(),
                            healthy_firing=cond.healthy_firing(), gas_model="motored", record_start_s=0.1,
                            record_s=1.0)
        x0, v0 = steady_state_initial(model, cond, mi.firing)
        x0 = x0 + static_deflection(model, mi.inputs.scalars)
        ref = integrate_reference_states(model, mi.inputs, 1e-4, 1500, x0, v0)
        ker = integrate_batch_states([mi.inputs], 1e-4, 1500, 0, x0[None], v0[None])
        assert np.array_equal(ker.crack_open, ref.crack_open)
        assert 0 < ref.crack_open.mean() < 1
        assert_allclose(ker.x, ref.x, rtol=1e-6, atol=1e-9 * np.abs(ref.x).max())


class TestPartLoadGovernor:
    def test_compensated_misfire_is_the_imbalanced_healthy_engine(self, paper):
        m = 0.25
        d = -m / (1 - m / 2)  # cylinder 1 minus 2 relative to their mean: -28.6 %
        misfire, imbalance = _quiet(paper, [
            Condition(20.0, misfire_cylinder=1, misfire_fraction=m, mean_load="propeller"),
            Condition(20.0, combustion_imbalance=d, mean_load="propeller")], duration_s=1.0, warmup_s=0.5)
        a, b = misfire.metadata["machine"], imbalance.metadata["machine"]
        assert_allclose(cylinder_difference(tuple(a["firing"])), d, rtol=1e-12)
        assert_allclose(a["cylinder_difference"], -0.2857, atol=1e-4)
        assert_allclose(a["firing"], b["firing"], rtol=1e-12)
        assert a["governor_trim_nm"] == 0.0
        assert_allclose(misfire.phi, imbalance.phi, rtol=1e-9, atol=1e-12)

    def test_at_rated_load_the_misfire_cannot_be_refuelled(self, paper):
        r = simulate(paper, Condition(60.0, misfire_cylinder=1, misfire_fraction=0.5, mean_load="propeller"),
                     duration_s=0.2, warmup_s=0.1)
        m = r.metadata["machine"]
        assert m["fuel"] == 1.0  # full fuel already
        assert m["governor_trim_nm"] > 0.2 * m["engine_mean_torque_nm"]
        assert "beyond-modelled-range" in r.metadata["warning_codes"]


class TestClutchDamperPlate:
    def test_series_stiffness(self, paper):
        params = paper.with_values({"gearbox.clutch_damper_stiffness": 400.0,
                                    "gearbox.clutch_damper_damping": 2.0}, "test")
        model = DrivetrainModel(params)
        k3 = paper.crankshaft.K3
        assert_allclose(model.flywheel_pinion_stiffness, 1 / (1 / k3 + 1 / 400.0), rtol=1e-12)
        assert DrivetrainModel(paper).flywheel_pinion_stiffness == k3
        c_plain = DrivetrainModel(paper).shaft_dampings()[3]
        assert_allclose(model.shaft_dampings()[3] - c_plain, 2.0 * (k3 / (k3 + 400.0)) ** 2, rtol=1e-12)

    def test_old_parameter_files_load_without_it(self, paper):
        data = paper.to_dict()
        for group, names in (("gearbox", ("clutch_damper_stiffness", "clutch_damper_damping")),
                             ("load", ("rated_crank_hz", "rated_torque_nm")),
                             ("shaft", ("overhung_mass", "thrust_per_torque"))):
            for name in names:
                del data[group][name]
        again = DrivetrainParameters.from_dict(data)
        assert again.gearbox.clutch_damper_stiffness == 0.0
        assert again.load.rated_crank_hz == 60.0


class TestRangeWarnings:
    def test_imperfection_beyond_the_modelled_range_warns(self, paper):
        with pytest.warns(BeyondModelledRangeWarning, match=r"pinion_te_um = 60 is beyond the modelled range 0-25"):
            r = simulate(paper, Condition(20.0, imperfections=Imperfections(pinion_te_um=60.0)), duration_s=0.2,
                         warmup_s=0.1)
        assert "beyond-modelled-range" in r.metadata["warning_codes"]

    def test_a_load_beyond_full_fuel_warns(self, paper):
        with pytest.warns(BeyondModelledRangeWarning, match=r"full fuel falls .* short of the 400 N m load"):
            simulate(paper, Condition(20.0, mean_load="propeller", mean_load_nm=400.0), duration_s=0.2,
                     warmup_s=0.1)

    def test_within_the_ranges_no_warning(self, paper):
        with warnings.catch_warnings():
            warnings.simplefilter("error", BeyondModelledRangeWarning)
            r = simulate(paper, Condition(20.0, imperfections=Imperfections(pinion_te_um=20.0)), duration_s=0.2,
                         warmup_s=0.1)
        assert "beyond-modelled-range" not in r.metadata["warning_codes"]
