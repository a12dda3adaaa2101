"""Mesh stiffness by the potential-energy method, checked against independent closed forms."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from simulator.mesh import (
    _SAINSOT,
    GearGeometry,
    beam_compliances,
    contact_ratio,
    gear_pair,
    hertzian_stiffness,
    mesh_stiffness,
    tooth_compliance,
)
from simulator.parameters import GearboxParameters

E, NU, B = 2.1e11, 0.3, 0.02


@pytest.fixture(scope="module")
def table():
    return mesh_stiffness(GearboxParameters())


class TestClosedForms:
    def test_hertzian(self):
        assert_allclose(hertzian_stiffness(E, NU, B), math.pi * E * B / (4 * (1 - NU**2)), rtol=1e-15)

    def test_contact_ratio_by_hand(self):
        # 22/47 teeth, m = 2 mm, 20 deg: ra = 24, 49 mm; rb = 22 cos20, 47 cos20; a = 69 mm.
        c = math.cos(math.radians(20))
        length = math.sqrt(24**2 - (22 * c) ** 2) + math.sqrt(49**2 - (47 * c) ** 2) - 69 * math.sin(math.radians(20))
        pinion, gear = gear_pair(GearboxParameters())
        assert_allclose(contact_ratio(pinion, gear), length / (math.pi * 2 * c), rtol=1e-12)
        assert_allclose(contact_ratio(pinion, gear), 1.6622, atol=1e-4)

    def test_table_double_contact_share_equals_contact_ratio(self, table):
        # The mean number of pairs in contact over a mesh period is the contact ratio.
        pos = np.append(table.position, 1.0)
        mean_pairs = np.sum(np.diff(pos) * table.pairs)
        assert_allclose(mean_pairs, table.contact_ratio, atol=2.0 / len(table.position))
        assert set(np.unique(table.pairs)) == {1, 2}

    def test_uniform_cantilever(self):
        # A uniform beam loaded at its end perpendicular to its axis: 1/Kb = 4 L^3 / (E b t^3).
        length, t = 0.01, 0.004
        y = np.linspace(0, length, 20001)
        inv_kb, inv_ks, inv_ka = beam_compliances(y, np.full_like(y, t / 2), length - y, 0.0, E, NU, B)
        assert_allclose(inv_kb, 4 * length**3 / (E * B * t**3), rtol=1e-7)
        assert_allclose(inv_ks, 1.2 * length / (E / (2 * (1 + NU)) * B * t), rtol=1e-12)
        assert inv_ka == 0.0

    @pytest.mark.parametrize("teeth", [22, 47])
    @pytest.mark.parametrize("fraction", [0.05, 0.5, 0.95])
    def test_angle_integrals_equal_direct_beam_integration(self, teeth, fraction):
        geom = GearGeometry(teeth=teeth, module=2e-3, pressure_angle=math.radians(20))
        rb, a2 = geom.base_radius, geom.half_base_angle
        r_lo = max(geom.base_radius * 1.0005, geom.pitch_radius - geom.module)
        r_c = r_lo + fraction * (geom.tip_radius - r_lo)
        a1 = geom.working_angle(r_c)
        # Involute flank sampled directly in Cartesian coordinates (centre line = y axis).
        alpha = np.linspace(a2, -a1, 200001)
        y = rb * (np.cos(alpha) - (a2 - alpha) * np.sin(alpha))
        h = rb * (np.sin(alpha) + (a2 - alpha) * np.cos(alpha))
        y_c, h_c = y[-1], h[-1]
        arm = math.cos(a1) * (y_c - y) - math.sin(a1) * h_c
        parts = np.array(beam_compliances(y, h, arm, a1, E, NU, B))
        # Straight segment of base-circle thickness between root and base circles.
        hb = rb * math.sin(a2)
        if geom.root_radius < rb * math.cos(a2):
            ys = np.linspace(math.sqrt(geom.root_radius**2 - hb**2), rb * math.cos(a2), 20001)
            arm_s = math.cos(a1) * (y_c - ys) - math.sin(a1) * h_c
            parts += beam_compliances(ys, np.full_like(ys, hb), arm_s, a1, E, NU, B)
        c = tooth_compliance(geom, a1, E, NU, B)
        assert_allclose([c.bending, c.shear, c.axial], parts, rtol=1e-4)

    def test_sainsot_coefficients_in_published_ranges(self):
        for geom in gear_pair(GearboxParameters()):
            tf, hfi = geom.root_half_angle, geom.root_radius / geom.bore_radius
            x = _SAINSOT @ np.array([1 / tf**2, hfi**2, hfi / tf, 1 / tf, hfi, 1.0])
            for value, (lo, hi) in zip(x, [(6.82, 6.94), (1.08, 3.29), (2.56, 13.47), (0.141, 0.62)], strict=True):
                assert lo <= value <= hi


class TestTable:
    def test_proportional_to_face_width(self, table):
        half = mesh_stiffness(dataclasses.replace(GearboxParameters(), face_width=GearboxParameters().face_width / 2))
        assert_allclose(half.stiffness, table.stiffness / 2, rtol=1e-12)

    def test_double_contact_stiffer_than_single(self, table):
        single = table.stiffness[table.pairs == 1]
        double = table.stiffness[table.pairs == 2]
        assert double.min() > single.max()
        assert 1.4 < table.max / table.min < 2.0

    def test_magnitude_per_face_width(self, table):
        # Single-pair stiffness of steel spur teeth is of the order of 1-2e10 N/m per metre of face.
        per_width = table.min / GearboxParameters().face_width
        assert 0.8e10 < per_width < 2.0e10

    def test_periodic_interpolation(self, table):
        assert_allclose(table.at(0.3), table.at(1.3), rtol=1e-12)
        assert table.min <= table.mean <= table.max
