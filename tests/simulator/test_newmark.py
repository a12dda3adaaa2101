"""The Newmark kernel: closed-form checks on linear cases, and the plain-loop oracle.

Analytic tier: with constant inertia, constant mesh stiffness, no damping and
no excitation the drivetrain is a linear time-invariant 8-DOF system; started
in one mode shape, the average-acceleration scheme gives exactly
``x_n = phi_j cos(w~ n dt)`` with the known period elongation
``w~ dt = 2 arctan(w dt / 2)``, and conserves energy. With damping and a
harmonic load the steady state equals the frequency-response solution.
"""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import eigh

from simulator._kernel_layout import P_WD
from simulator.assembly import DRIVEN, DrivetrainModel
from simulator.crack import CrackStiffness
from simulator.newmark import integrate_batch, integrate_reference, kernel_inputs
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set


def lti_model(damped: bool = False) -> tuple[DrivetrainModel, DrivetrainParameters]:
    p = DrivetrainParameters()
    p.cylinder = dataclasses.replace(p.cylinder, m_piston=0.0, j=0.0)  # eps = 0: constant inertia
    zero = {"C1": 0.0, "C2": 0.0, "loss_factor": 0.0, "mesh_damping_ratio": 0.0, "coupling_damping": 0.0,
            "driven_damping": 0.0, "governor_bandwidth_hz": 0.0, "absorber_damping": 0.0}
    if damped:
        zero.update({"coupling_damping": 2.0, "driven_damping": 0.5, "loss_factor": 0.02, "C1": 0.1, "C2": 0.1})
    p.damping = dataclasses.replace(p.damping, **zero)
    return DrivetrainModel(p), p


def lti_inputs(model: DrivetrainModel, speed_hz: float = 20.0):
    k = kernel_inputs(model, speed_hz)
    return dataclasses.replace(
        k, torque1=np.zeros_like(k.torque1), torque2=np.zeros_like(k.torque2),
        mesh=np.full_like(k.mesh, model.mesh.mean), load_amplitudes=np.zeros_like(k.load_amplitudes),
    )


class TestFreeVibration:
    @pytest.mark.parametrize("mode", [1, 3, 7])
    def test_single_mode_exact_newmark_solution(self, mode):
        model, _ = lti_model()
        m = np.diag(model.mass(0.0))
        k = model.stiffness(model.mesh.mean, model.crack.healthy)
        lam, vecs = eigh(k, m)
        w = math.sqrt(lam[mode])
        dt, n = 1e-4, 4000
        x0 = 1e-3 * vecs[:, mode] / np.abs(vecs[:, mode]).max()
        x, _v, _ = integrate_batch([lti_inputs(model)], dt, n, 0, x0[None], np.zeros((1, 8)))
        w_num = 2.0 / dt * math.atan(w * dt / 2.0)
        t = dt * np.arange(1, n + 1)
        assert_allclose(x[0], np.outer(np.cos(w_num * t), x0), atol=1e-9 * np.abs(x0).max())

    def test_two_modes_superpose_and_energy_is_conserved(self):
        model, _ = lti_model()
        m = np.diag(model.mass(0.0))
        k = model.stiffness(model.mesh.mean, model.crack.healthy)
        lam, vecs = eigh(k, m)
        dt, n = 1e-4, 3000
        a = 1e-3 * vecs[:, 2] / np.abs(vecs[:, 2]).max()
        b = 5e-4 * vecs[:, 5] / np.abs(vecs[:, 5]).max()
        x, v, _ = integrate_batch([lti_inputs(model)], dt, n, 0, (a + b)[None], np.zeros((1, 8)))
        t = dt * np.arange(1, n + 1)
        wa, wb = (2 / dt * math.atan(math.sqrt(lam[j]) * dt / 2) for j in (2, 5))
        expected = np.outer(np.cos(wa * t), a) + np.outer(np.cos(wb * t), b)
        assert_allclose(x[0], expected, atol=1e-9 * np.abs(a).max())
        energy = 0.5 * np.einsum("ti,ij,tj->t", v[0], m, v[0]) + 0.5 * np.einsum("ti,ij,tj->t", x[0], k, x[0])
        assert_allclose(energy, energy[0], rtol=1e-9)


class TestForcedResponse:
    def test_damped_harmonic_steady_state_equals_frequency_response(self):
        model, _p = lti_model(damped=True)
        inputs = lti_inputs(model)
        load_w = inputs.scalars[P_WD] * 2.0  # second load harmonic, rad/s
        inputs = dataclasses.replace(inputs, load_amplitudes=np.array([0.0, 1.0, 0.0]))
        m = np.diag(model.mass(0.0))
        c = model.damping(0.0, 0.0)
        k = model.stiffness(model.mesh.mean, model.crack.healthy)
        f = np.zeros(8, complex)
        f[DRIVEN] = -1j  # sin(w t) = Re(-i e^{i w t})
        z = np.linalg.solve(k - load_w**2 * m + 1j * load_w * c, f)
        dt = 2e-5  # small step: the period error of the scheme is (w dt)^2 / 12
        n = int(30.0 / dt)
        x, _v, _ = integrate_batch([inputs], dt, n, n - int(1.0 / dt), z.real[None], (1j * load_w * z).real[None])
        t = dt * np.arange(n - int(1.0 / dt) + 1, n + 1)
        expected = np.real(np.outer(np.exp(1j * load_w * t), z))
        assert_allclose(x[0][:, DRIVEN], expected[:, DRIVEN], atol=2e-3 * np.abs(z[DRIVEN]))


class TestAgainstReference:
    def test_cracked_system_matches_plain_loop(self):
        params = load_parameter_set("paper")
        crack = CrackStiffness.from_ratio(0.5, params.shaft)
        model = DrivetrainModel(params, crack=crack)
        inputs = kernel_inputs(model, 24.0, firing=(0.3, 1.0))
        rng = np.random.default_rng(1)
        x0 = 1e-3 * rng.normal(size=8)
        v0 = 1e-2 * rng.normal(size=8)
        n = 3000
        xr, vr, open_r = integrate_reference(model, inputs, 1e-4, n, x0, v0)
        xk, vk, open_k = integrate_batch([inputs], 1e-4, n, 0, x0[None], v0[None])
        assert_allclose(vk[0], vr, rtol=1e-6, atol=1e-9 * np.abs(vr).max())
        assert_allclose(xk[0], xr, rtol=1e-6, atol=1e-9 * np.abs(xr).max())
        assert np.array_equal(open_k[0], open_r)
        assert 0 < open_r.mean() < 1  # the crack really breathes in this run

    def test_single_run_equals_the_parallel_batch_bit_for_bit(self):
        # One run takes the serial kernel without numba's parallel layer; two runs go through the
        # prange batch. Same kernel, same inputs: the same numbers, with or without a progress thread.
        params = load_parameter_set("paper")
        model = DrivetrainModel(params, crack=CrackStiffness.from_ratio(0.5, params.shaft))
        inputs = kernel_inputs(model, 24.0, firing=(0.3, 1.0))
        rng = np.random.default_rng(2)
        x0, v0 = 1e-3 * rng.normal(size=8), 1e-2 * rng.normal(size=8)
        one = integrate_batch([inputs], 1e-4, 2500, 500, x0[None], v0[None])
        two = integrate_batch([inputs, inputs], 1e-4, 2500, 500, np.stack([x0, x0]), np.stack([v0, v0]))
        seen = []
        threaded = integrate_batch([inputs], 1e-4, 2500, 500, x0[None], v0[None], progress=seen.append)
        for a, b, c in zip(one, two, threaded, strict=True):
            assert a.shape[0] == 1 and np.array_equal(a[0], b[0]) and np.array_equal(a[0], b[1])
            assert np.array_equal(a, c)
        assert seen[-1] == 1.0
