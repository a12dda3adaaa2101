"""Assembled matrices: structure, rigid-body mode and a static series-spring check."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from simulator.assembly import ABSORBER, DRIVEN, DrivetrainModel
from simulator.parameters import DrivetrainParameters


@pytest.fixture(scope="module")
def model():
    return DrivetrainModel(DrivetrainParameters())


def test_stiffness_symmetric_and_singular_with_rigid_mode(model):
    k = model.stiffness(model.mesh.mean, model.crack.healthy)
    assert_allclose(k, k.T, rtol=0, atol=0)
    assert_allclose(k @ model.rigid_mode, 0.0, atol=1e-6 * np.abs(k).max())
    eig = np.linalg.eigvalsh(k)
    assert abs(eig[0]) < 1e-9 * eig[-1]
    assert eig[1] > 1e-6 * eig[-1]  # only one zero eigenvalue


def test_stiffness_rows_as_eq23(model):
    p = DrivetrainParameters()
    km, kd = 3e8, 4e4
    k = model.stiffness(km, kd)
    rp, rg = 0.022, 0.047
    assert_allclose(k[4, 3:6], [-p.crankshaft.K3, p.crankshaft.K3 + km * rp**2, km * rp * rg])
    assert_allclose(k[5, 4:7], [km * rp * rg, km * rg**2 + p.gearbox.Kc, -p.gearbox.Kc])
    assert_allclose(k[6, 5:8], [-p.gearbox.Kc, p.gearbox.Kc + kd, -kd])
    assert_allclose(k[7, 6:8], [-kd, kd])


def test_damping_annihilates_rigid_rotation_except_absolute_terms(model):
    c = model.damping(0.0, 0.0)  # at theta = 0, IE' = 0
    f = c @ model.rigid_mode
    d = DrivetrainParameters().damping
    expected = np.zeros(8)
    expected[1], expected[2] = d.C1, d.C2
    assert_allclose(f, expected, atol=1e-12)


def test_static_twist_equals_series_springs(model):
    """Constant torque T on the driven node with the absorber held: phi_d = T * series compliance."""
    p = DrivetrainParameters()
    km, kd = model.mesh.mean, model.crack.healthy
    k = model.stiffness(km, kd)
    free = [i for i in range(8) if i != ABSORBER]
    torque = 10.0
    load = np.zeros(7)
    load[free.index(DRIVEN)] = torque
    phi = np.linalg.solve(k[np.ix_(free, free)], load)
    c = p.crankshaft
    ratio = model.rp / model.rg  # crank-side twist reflected through the gear pair
    compliance = (1 / kd + 1 / p.gearbox.Kc + 1 / (km * model.rg**2)
                  + ratio**2 * (1 / c.K0 + 1 / c.K1 + 1 / c.K2 + 1 / c.K3))
    assert_allclose(phi[free.index(DRIVEN)], torque * compliance, rtol=1e-10)


def test_mass_varies_with_twice_crank_angle(model):
    m0 = model.mass(0.0)
    assert_allclose(model.mass(math.pi), m0, rtol=1e-12)
    assert model.mass(math.pi / 2)[1] > m0[1]  # IE max at theta = pi/2
    assert_allclose(m0[1], m0[2])  # xi = pi leaves cos 2 theta unchanged


def test_cylinder_torque_table_mean_free_and_misfire_smaller(model):
    omega = 2 * math.pi * 20
    _, fired = model.cylinder_torque_table(omega)
    _, motored = model.cylinder_torque_table(omega, firing=0.0)
    assert abs(fired.mean()) < 1e-9 * np.abs(fired).max()
    # The half order (one firing per two revolutions) dominates a firing cylinder.
    spec = np.abs(np.fft.rfft(fired))
    spec_m = np.abs(np.fft.rfft(motored))
    assert spec[1] > 2 * spec_m[1]
