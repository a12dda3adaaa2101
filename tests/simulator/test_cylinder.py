"""Cylinder kinematics and torques against the paper's closed forms.

Literature tier: Tables 1-2 of Wu et al. (2022) reproduce the crankshaft
rows of Table 5 (checked in test_modal.py); here the closed forms of
Eqs. (4), (5), (11)-(13) are checked against independent evaluations.
"""

import math

import numpy as np
from numpy.testing import assert_allclose

from simulator.cylinder import CylinderKinematics
from simulator.parameters import CylinderParameters


def kin():
    return CylinderKinematics(CylinderParameters())


class TestInertia:
    def test_mean_inertia_and_epsilon_by_hand(self):
        p = CylinderParameters()
        r = p.crank_radius
        ie = 1.78e-2 + 1e-2 + 2.6478 * (0.1039 * r) ** 2 + 0.71 * 1.14 * r**2 + 0.5 * (0.29 * 1.14 + 1.2078) * r**2
        assert_allclose(kin().mean_inertia, ie, rtol=1e-12)
        assert_allclose(kin().epsilon, (0.29 * 1.14 + 1.2078) * r**2 / (2 * ie), rtol=1e-12)

    def test_eq4_equals_eq5_form(self):
        # Eq. (4): IE = Icrank + Iwi + mc (hr)^2 + (1-j) mr r^2 + (j mr + mp) r^2 sin^2 theta
        p = CylinderParameters()
        th = np.linspace(0, 2 * math.pi, 50)
        eq4 = (p.I_crank + p.I_counterweight + p.m_crank * (p.h * p.crank_radius) ** 2
               + (1 - p.j) * p.m_rod * p.crank_radius**2
               + (p.j * p.m_rod + p.m_piston) * p.crank_radius**2 * np.sin(th) ** 2)
        assert_allclose(kin().inertia(th), eq4, rtol=1e-12)

    def test_derivative_is_numerical_derivative(self):
        th = np.linspace(0.1, 6.0, 40)
        h = 1e-6
        num = (kin().inertia(th + h) - kin().inertia(th - h)) / (2 * h)
        assert_allclose(kin().inertia_derivative(th), num, rtol=1e-6, atol=1e-12)


class TestTorques:
    def test_torque_arm_is_minus_dx_dtheta(self):
        k = kin()
        th = np.linspace(0.05, 12.0, 60)
        h = 1e-6
        dx = (k.piston_displacement(th + h) - k.piston_displacement(th - h)) / (2 * h)
        assert_allclose(k.torque_arm(th), dx, rtol=1e-6, atol=1e-12)  # displacement from TDC grows as x_p falls

    def test_reciprocating_torque_has_zero_mean_and_scales_with_omega_squared(self):
        k = kin()
        th = np.linspace(0, 4 * math.pi, 4000, endpoint=False)
        m1 = k.reciprocating_torque(th, 100.0)
        assert abs(m1.mean()) < 1e-9 * np.abs(m1).max()
        assert_allclose(k.reciprocating_torque(th, 200.0), 4 * m1, rtol=1e-12)

    def test_gas_torque_zero_at_dead_centres_and_positive_in_expansion(self):
        k = kin()
        assert_allclose(k.gas_torque([0.0, math.pi], 5e6), 0.0, atol=1e-9)
        assert k.gas_torque(0.5, 5e6) > 0
        assert k.gas_torque(-0.5, 5e6) < 0
