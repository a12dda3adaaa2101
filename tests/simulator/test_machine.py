"""The machine as it runs: mean load, backlash, crack models and imperfections, against closed forms.

Analytic tier (independent truth):

- propeller-law balance: the mean load balances the engine's mean indicated
  torque through the gear ratio (``c omega_d^2 = (Ng/Np) T_e``), the mean speed
  stays that of the run without load, the driven shaft carries the mean twist
  ``T_L / Kd0`` and the mesh the mean force ``T_L / Rg``;
- backlash: a free pinion-gear pair bouncing between the flanks, the exact
  free-flight / contact solution (flight ``2b/v`` between flanks, contact for
  half a period ``pi sqrt(m_e/Km)``, elastic rebound) gives the fraction of
  time out of mesh; under a mean load large enough that the linear mesh force
  never reverses, the mesh never loses contact and the response is the
  linear one shifted by the backlash;
- the rotation-governed crack under a mean load: first-order theory in the
  crack's compliance ``mu = (1/r - 1)/Kd0`` (r = K_open/Kd0): the shaft
  transmits the torque the load sets, so an open crack adds the twist
  ``mu T``, i.e. a torque pair ``((1 - r)/r) Kd0 beta(psi) theta`` on the
  coupling and driven nodes, with ``theta`` the healthy twist; its lines at
  odd n f_driven follow from the time-averaged frequency response;
- the twist-sign crack: the same first-order theory (issue 12: forcing
  ``((1 - r)/r) T_n |S_m|``), the switching ``S`` taken from the sign of the
  healthy twist, gives the sidebands at ``m f/2 +/- f_driven``.

Defaults tier: with every new option off the results are bit-identical.
"""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from simulator._kernel_layout import (
    P_ATTEMPTS,
    P_BACKLASH,
    P_C01,
    P_C1,
    P_C2,
    P_C3P,
    P_C12,
    P_C23,
    P_CC,
    P_CD,
    P_CGOV,
    P_CM,
    P_K3,
    P_KC,
    P_KGOV,
)
from simulator.assembly import COUPLING, DRIVEN, FLYWHEEL, GEAR, PINION, DrivetrainModel
from simulator.errors import ConditionError
from simulator.imperfections import (
    Imperfections,
    eccentricity_te_um,
    encoder_geometric_errors,
    iso1328_runout_um,
    recommended_backlash_um,
)
from simulator.machine import breathing_table
from simulator.mesh_force import mesh_force_n
from simulator.newmark import integrate_batch_states, kernel_inputs
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from simulator.response import Condition, mean_matrices, simulate, simulate_many


def _phasor(signal: np.ndarray, fs: float, freq: float) -> complex:
    """Complex amplitude of a tone at ``freq`` (Hann-windowed projection)."""
    t = np.arange(signal.size) / fs
    w = np.hanning(signal.size)
    return complex(2.0 * np.sum(signal * w * np.exp(-2j * math.pi * freq * t)) / np.sum(w))


@pytest.fixture(scope="module")
def paper() -> DrivetrainParameters:
    return load_parameter_set("paper")


class TestDefaults:
    def test_explicit_default_options_are_bit_identical(self, paper):
        a = simulate(paper, Condition(20.0, crack_stiffness_ratio=0.5), duration_s=0.5, warmup_s=0.2)
        b = simulate(paper, Condition(20.0, crack_stiffness_ratio=0.5, crack_model="twist", mean_load="none",
                                      imperfections=Imperfections()), duration_s=0.5, warmup_s=0.2)
        assert np.array_equal(a.phi, b.phi) and np.array_equal(a.crack_open, b.crack_open)
        assert "machine" not in a.metadata and a.mesh_state is None

    def test_condition_round_trips_through_its_dict(self):
        cond = Condition(24.0, mean_load="propeller", mean_load_nm=30.0, crack_model="rotation",
                         imperfections=Imperfections(backlash_um=100.0, hunting=0.003))
        again = Condition(**cond.to_dict())
        assert again == cond and isinstance(again.imperfections, Imperfections)

    def test_imperfections_round_trip_json_and_reject_bad_values(self):
        imp = Imperfections(encoder_eccentricity_um=10.0, hole_error_deg=0.05, gear_te_um=20.0, coupling_order=2)
        assert Imperfections.from_dict(imp.to_dict()) == imp
        assert imp.active == ("encoder-eccentricity", "hole-errors", "gear-te")
        with pytest.raises(ConditionError, match="unknown imperfections"):
            Imperfections.from_dict({"eccentricity": 1.0})
        with pytest.raises(ConditionError, match="backlash_um"):
            Imperfections(backlash_um=-1.0)
        with pytest.raises(ConditionError, match="coupling_order"):
            Imperfections.from_dict({"coupling_order": 1.5})
        with pytest.raises(ConditionError, match="mean_load='propeller'"):
            Condition(20.0, mean_load_nm=50.0)
        with pytest.raises(ConditionError, match="crack model"):
            Condition(20.0, crack_model="bending")


class TestStandards:
    def test_iso1328_runout_grade_steps_by_root_two(self):
        # grade 5, m = 2 mm (interval 0.5-2: mean 1), d = 94 mm (interval 50-125: mean sqrt(6250))
        f_p = 0.3 * 1.0 + 1.25 * math.sqrt(math.sqrt(50.0 * 125.0)) + 7.0
        assert_allclose(iso1328_runout_um(5, 2.0, 94.0), 0.8 * f_p, rtol=1e-12)
        assert_allclose(iso1328_runout_um(8, 2.0, 94.0), 0.8 * f_p * 2.0**1.5, rtol=1e-12)
        assert_allclose(eccentricity_te_um(8, 2.0, 47), 0.4 * f_p * 2.0**1.5, rtol=1e-12)
        with pytest.raises(ConditionError):
            iso1328_runout_um(13, 2.0, 94.0)

    def test_recommended_backlash(self):
        assert_allclose(recommended_backlash_um(69.0, 2.0), 1e3 * 2 / 3 * (0.06 + 0.0345 + 0.06), rtol=1e-12)

    def test_eccentric_disc_hole_errors_first_order(self):
        e_um, r_mm, phase = 30.0, 40.0, 25.0
        err = encoder_geometric_errors(Imperfections(encoder_eccentricity_um=e_um, encoder_read_radius_mm=r_mm,
                                                     encoder_eccentricity_phase_deg=phase), 60)
        alpha = 2 * math.pi * np.arange(60) / 60
        e1 = e_um * 1e-6 / (r_mm * 1e-3)
        assert_allclose(err, e1 * np.sin(math.radians(phase) - alpha), atol=e1**2)


class TestPropellerLaw:
    @pytest.mark.parametrize("name", ["paper", "physical"])
    def test_mean_load_follows_the_square_law_from_the_rated_point(self, name):
        params = load_parameter_set(name)
        loaded = simulate(params, Condition(20.0, mean_load="propeller"), duration_s=2.0, warmup_s=1.0)
        m = loaded.metadata["machine"]
        # the same engine unloaded with its combustion scaled by the governor's fuel (pressure.scale scales
        # the combustion part of the pressure as the fuel does)
        scaled = params.with_values({"pressure.scale": params.pressure.scale * m["fuel"]}, "test: part load")
        plain = simulate(scaled, Condition(20.0), duration_s=2.0, warmup_s=1.0)
        ratio = params.gearbox.ratio
        model = DrivetrainModel(params)
        # independent truth: the rated torque is the full-fuel mean indicated torque of both cylinders at
        # the rated speed through the gear (the propeller matched to the engine), T = T_r (n / n_r)^2
        _theta, full = model.cylinder_torque(2 * math.pi * params.load.rated_crank_hz, firing=1.0)
        rated = 2.0 * full.mean() / ratio
        assert_allclose(m["mean_load_nm"], rated * (20.0 / params.load.rated_crank_hz) ** 2, rtol=1e-12)
        wd = 2 * math.pi * 20.0 * ratio
        assert_allclose(m["propeller_c"] * wd**2, m["mean_load_nm"], rtol=1e-12)
        # the part-load governor's fuel meets the demand: no trim, fuel = demand over full fuel (no motored torque
        # beyond its small mean, accounted for below)
        assert_allclose(m["mean_load_nm"] * ratio, m["engine_mean_torque_nm"], rtol=1e-9)
        assert m["governor_trim_nm"] == 0.0
        motored = model.cylinder_torque(2 * math.pi * 20.0, firing=0.0)[1].mean()
        fired = model.cylinder_torque(2 * math.pi * 20.0, firing=1.0)[1].mean()
        assert_allclose(m["fuel"], (m["mean_load_nm"] * ratio - 2 * motored) / (2 * (fired - motored)), rtol=1e-9)
        assert 0.0 < m["fuel"] < 1.0
        # mean speed of every node unchanged (the governor carries no mean torque)
        assert_allclose(loaded.phi_dot.mean(axis=0), plain.phi_dot.mean(axis=0), atol=2e-3)
        # the driven shaft's mean twist and the mean mesh force carry the load
        kd0 = params.shaft.stiffness
        twist = (loaded.phi[:, DRIVEN] - loaded.phi[:, COUPLING]).mean()
        assert_allclose(kd0 * twist, m["mean_load_nm"], rtol=0.01)
        assert_allclose(mesh_force_n(model, loaded).mean(), m["mean_load_nm"] / model.rg, rtol=0.01)

    def test_rated_torque_is_settable(self, paper):
        params = paper.with_values({"load.rated_torque_nm": 120.0, "load.rated_crank_hz": 40.0}, "test")
        r = simulate(params, Condition(20.0, mean_load="propeller"), duration_s=0.1, warmup_s=0.0)
        assert_allclose(r.metadata["machine"]["mean_load_nm"], 120.0 * 0.25, rtol=1e-12)

    def test_trim_governor_makes_up_a_misfire_by_the_flywheel_trim(self, paper):
        r = simulate(paper, Condition(20.0, misfire_cylinder=1, mean_load="propeller", governor="trim"),
                     duration_s=1.0, warmup_s=1.0)
        healthy = simulate(paper, Condition(20.0, mean_load="propeller"), duration_s=0.1, warmup_s=0.0)
        m, h = r.metadata["machine"], healthy.metadata["machine"]
        assert_allclose(m["mean_load_nm"], h["mean_load_nm"], rtol=1e-12)
        assert_allclose(m["fuel"], h["fuel"], rtol=1e-12)  # the healthy engine's fuel is kept
        ratio = paper.gearbox.ratio
        assert_allclose(m["governor_trim_nm"], m["mean_load_nm"] * ratio - m["engine_mean_torque_nm"], rtol=1e-12)
        assert m["governor_trim_nm"] > 0.1 * m["engine_mean_torque_nm"]  # the misfire's lost torque
        kd0 = paper.shaft.stiffness
        assert_allclose(kd0 * (r.phi[:, DRIVEN] - r.phi[:, COUPLING]).mean(), m["mean_load_nm"], rtol=0.01)


def _free_pair_inputs(km: float, b: float):
    """Kernel inputs of a pinion-gear pair cut loose from the rest (K3 = Kc = 0), undamped, constant Km."""
    p = DrivetrainParameters()
    p.cylinder = dataclasses.replace(p.cylinder, m_piston=0.0, j=0.0)
    model = DrivetrainModel(p)
    k = kernel_inputs(model, 20.0)
    s = k.scalars.copy()
    for i in (P_K3, P_KC, P_KGOV, P_CGOV, P_C1, P_C2, P_C01, P_C12, P_C23, P_C3P, P_CM, P_CC, P_CD):
        s[i] = 0.0
    s[P_BACKLASH] = b
    s[P_ATTEMPTS] = 4
    inputs = dataclasses.replace(k, scalars=s, torque1=np.zeros_like(k.torque1), torque2=np.zeros_like(k.torque2),
                                 mesh=np.full_like(k.mesh, km), load_amplitudes=np.zeros_like(k.load_amplitudes))
    return model, inputs


class TestBacklash:
    def test_free_flight_and_impacts_match_the_exact_solution(self):
        km, b, v = 1e8, 50e-6, 0.05  # N/m, half backlash m, relative approach speed m/s
        model, inputs = _free_pair_inputs(km, b)
        g = model.params.gearbox
        m_e = 1.0 / (model.rp**2 / g.Ip + model.rg**2 / g.Ig)
        flight, contact = 2 * b / v, math.pi * math.sqrt(m_e / km)
        period = 2 * (flight + contact)
        x0 = np.zeros(8)
        v0 = np.zeros(8)
        v0[PINION], v0[GEAR] = 0.5 * v / model.rp, 0.5 * v / model.rg  # delta' = v, mid-gap at t = 0
        dt = 1e-6
        cycles = 40
        n = round((0.5 * flight + cycles * period) / dt)  # whole cycles after the first half flight
        skip = round(0.5 * flight / dt)
        r = integrate_batch_states([inputs], dt, n, skip, x0[None], v0[None])
        state = r.mesh_state[0]
        expected = flight / (flight + contact)
        assert_allclose(np.mean(state == 0), expected, rtol=3e-3)
        assert_allclose(np.mean(state == 1), np.mean(state == -1), atol=2e-3)  # both flanks alike
        # elastic impacts: the approach speed is kept (energy conserved by the scheme)
        delta_dot = model.rp * r.v[0][:, PINION] + model.rg * r.v[0][:, GEAR]
        assert_allclose(np.abs(delta_dot[state == 0]).max(), v, rtol=2e-3)

    def test_no_contact_loss_while_linear_mesh_force_stays_positive(self, paper):
        imp = Imperfections(backlash_um=103.0)
        lin, bl = simulate_many(paper, [Condition(20.0, mean_load="propeller", mean_load_nm=400.0),
                                        Condition(20.0, mean_load="propeller", mean_load_nm=400.0,
                                                  imperfections=imp)], duration_s=1.0, warmup_s=0.5)
        model = DrivetrainModel(paper)
        assert mesh_force_n(model, lin).min() > 0  # the linear mesh force never reverses
        assert bl.metadata["machine"]["contact_loss_fraction"] == 0.0
        assert np.all(bl.mesh_state == 1)
        shift = np.zeros(8)
        shift[GEAR:] = 0.5 * imp.backlash_um * 1e-6 / model.rg  # the gear side rests on the drive flank
        assert_allclose(bl.phi - shift, lin.phi, rtol=0, atol=1e-9 * np.abs(lin.phi).max())
        assert_allclose(mesh_force_n(model, bl), mesh_force_n(model, lin), rtol=1e-6, atol=1e-3)

    def test_contact_is_lost_where_the_linear_mesh_force_reverses(self, paper):
        lin, bl = simulate_many(paper, [Condition(20.0, mean_load="propeller", mean_load_nm=50.0),
                                        Condition(20.0, mean_load="propeller", mean_load_nm=50.0,
                                                  imperfections=Imperfections(backlash_um=103.0))],
                                duration_s=1.0, warmup_s=0.5)
        assert mesh_force_n(DrivetrainModel(paper), lin).min() < 0
        assert bl.metadata["machine"]["contact_loss_fraction"] > 0.01


class TestRotationCrack:
    def test_breathing_functions(self):
        psi = 2 * math.pi * np.arange(4096) / 4096
        assert_allclose(breathing_table("cosine"), 0.5 * (1 - np.cos(psi)), atol=1e-15)
        sw = breathing_table("switching")
        assert set(np.unique(sw)) <= {0.0, 0.5, 1.0} and sw.mean() == 0.5
        assert np.all(sw[np.cos(psi) < -1e-9] == 1.0) and np.all(sw[np.cos(psi) > 1e-9] == 0.0)

    @pytest.mark.parametrize("breathing", ["switching", "cosine"])
    def test_lines_at_n_fd_follow_first_order_theory(self, paper, breathing):
        ratio, speed, load = 0.9, 20.0, 50.0
        conds = [Condition(speed, mean_load="propeller", mean_load_nm=load),
                 Condition(speed, crack_stiffness_ratio=ratio, crack_model="rotation", crack_breathing=breathing,
                           mean_load="propeller", mean_load_nm=load)]
        healthy, cracked = simulate_many(paper, conds, duration_s=8.0, warmup_s=2.0)
        assert_allclose(cracked.crack_open.mean(), 0.5, atol=0.01)
        model = DrivetrainModel(paper)
        m, c, k = mean_matrices(model)
        kd0 = paper.shaft.stiffness
        dk = (1 - ratio) / ratio * kd0  # first order in the compliance
        twist = load / kd0  # mean twist phi_d - phi_c
        fd = speed * model.ratio
        fs = healthy.sample_rate_hz
        psi = 2 * math.pi * np.arange(4096) / 4096
        beta = breathing_table(breathing)
        for n in (1, 3, 5, 7):
            if breathing == "cosine" and n > 1:
                continue
            # beta(psi) = sum_n Re(B_n e^{i n psi}); psi = omega_d t - phi_d (phi_d small)
            b_n = 2 * np.mean(beta * np.exp(-1j * n * psi))
            f = np.zeros(8, complex)
            f[DRIVEN], f[COUPLING] = dk * twist * b_n, -dk * twist * b_n  # the lost restoring torque
            w = 2 * math.pi * n * fd
            x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
            predicted = math.degrees(abs(w * x[DRIVEN]))
            measured = abs(_phasor(cracked.ias_deg_s("driven"), fs, n * fd) - _phasor(healthy.ias_deg_s("driven"),
                                                                                      fs, n * fd))
            assert_allclose(measured, predicted, rtol=0.10, err_msg=f"{n} fd")


class TestTwistCrackSidebands:
    @pytest.mark.parametrize("ratio", [0.9, 0.5])
    def test_first_order_sideband_theory(self, paper, ratio):
        speed = 20.0
        healthy, cracked = simulate_many(paper, [Condition(speed), Condition(speed, crack_stiffness_ratio=ratio)],
                                         duration_s=8.0, warmup_s=2.0)
        model = DrivetrainModel(paper)
        m, c, k = mean_matrices(model)
        dk = (1 - ratio) / ratio * paper.shaft.stiffness  # first order in the compliance
        twist = healthy.phi[:, DRIVEN] - healthy.phi[:, COUPLING]
        torque = dk * (twist < 0) * twist  # first order: the crack's lost torque along the healthy motion
        fs = healthy.sample_rate_hz
        fd = speed * model.ratio
        checked = 0
        for mm in (1, 3):
            for sign in (-1, 1):
                freq = abs(mm * speed / 2 + sign * fd)
                if freq < speed / 4:  # 0.5x - 1fd sits by the governor mode (the index leaves it out too)
                    continue
                t_hat = _phasor(torque, fs, freq)
                f = np.zeros(8, complex)
                f[DRIVEN], f[COUPLING] = t_hat, -t_hat
                w = 2 * math.pi * freq
                x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
                predicted = math.degrees(abs(w * x[DRIVEN]))
                measured = abs(_phasor(cracked.ias_deg_s("driven"), fs, freq)
                               - _phasor(healthy.ias_deg_s("driven"), fs, freq))
                assert_allclose(measured, predicted, rtol=0.10, err_msg=f"{mm} f/2 {sign:+d} fd")
                checked += 1
        assert checked == 3
        assert 0.2 < cracked.crack_open.mean() < 0.8  # it breathes


class TestImperfectionsInTheKernel:
    def test_gear_te_acts_as_a_displacement_excitation_of_the_mesh(self, paper):
        te_um = 20.0
        plain, te = simulate_many(paper, [Condition(20.0), Condition(20.0, imperfections=Imperfections(
            gear_te_um=te_um))], duration_s=8.0, warmup_s=2.0)
        model = DrivetrainModel(paper)
        m, c, k = mean_matrices(model)
        km = model.mesh.mean
        fd = 20.0 * model.ratio
        w = 2 * math.pi * fd
        f = np.zeros(8, complex)
        # F = Km (delta - TE): forces Km TE (Rp, Rg) on pinion and gear; TE = e sin(omega_d t) = Re(-i e e^{iwt})
        f[PINION], f[GEAR] = km * model.rp * (-1j * te_um * 1e-6), km * model.rg * (-1j * te_um * 1e-6)
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        fs = plain.sample_rate_hz
        for node in ("driven", "flywheel"):
            i = {"driven": DRIVEN, "flywheel": FLYWHEEL}[node]
            predicted = math.degrees(abs(w * x[i]))
            measured = abs(_phasor(te.ias_deg_s(node), fs, fd) - _phasor(plain.ias_deg_s(node), fs, fd))
            assert_allclose(measured, predicted, rtol=0.05, err_msg=node)

    def test_hunting_moves_the_mean_speed_as_set(self, paper):
        plain, r = simulate_many(paper, [Condition(20.0), Condition(20.0, imperfections=Imperfections(
            hunting=0.003, hunting_hz=0.4))], duration_s=10.0, warmup_s=2.0)
        omega = 2 * math.pi * 20.0
        fs = r.sample_rate_hz
        # flywheel speed deviation: omega * 0.003 sin(2 pi 0.4 t), read at 0.4 Hz (4 whole periods), less
        # what the plain run has there (the governor mode's start-up transient at 0.3 Hz)
        amp = abs(_phasor(r.phi_dot[:, FLYWHEEL], fs, 0.4) - _phasor(plain.phi_dot[:, FLYWHEEL], fs, 0.4))
        assert_allclose(amp, 0.003 * omega, rtol=0.02)
        drv = abs(_phasor(r.phi_dot[:, DRIVEN], fs, 0.4) - _phasor(plain.phi_dot[:, DRIVEN], fs, 0.4))
        assert_allclose(drv, 0.003 * omega * paper.gearbox.ratio, rtol=0.02)  # the whole drivetrain follows
        assert r.metadata["machine"]["steady_state_checked"] is False

    @pytest.mark.parametrize("order", [1, 2])
    def test_coupling_modulation_under_mean_load_follows_first_order_theory(self, paper, order):
        mod, load, speed = 0.01, 50.0, 20.0
        imp = Imperfections(coupling_modulation=mod, coupling_order=order)
        plain, modded = simulate_many(paper, [
            Condition(speed, mean_load="propeller", mean_load_nm=load),
            Condition(speed, mean_load="propeller", mean_load_nm=load, imperfections=imp)],
            duration_s=8.0, warmup_s=2.0)
        model = DrivetrainModel(paper)
        m, c, k = mean_matrices(model)
        kc = paper.gearbox.Kc
        twist = load / kc  # mean twist phi_c - phi_g across the coupling
        # Kc (1 + mod cos(order psi_c)) with psi_c = omega_d t: the extra restoring torque kc mod cos(.) twist
        # on the coupling node (and its reaction on the gear) is a torque pair of -kc mod twist e^{i order w t}
        f = np.zeros(8, complex)
        f[COUPLING], f[GEAR] = -kc * mod * twist, kc * mod * twist
        fd = speed * model.ratio
        w = 2 * math.pi * order * fd
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        fs = plain.sample_rate_hz
        predicted = math.degrees(abs(w * x[DRIVEN]))
        measured = abs(_phasor(modded.ias_deg_s("driven"), fs, order * fd)
                       - _phasor(plain.ias_deg_s("driven"), fs, order * fd))
        assert_allclose(measured, predicted, rtol=0.05)

    def test_pinion_te_excites_the_engine_order_1x(self, paper):
        te_um = 10.0
        plain, te = simulate_many(paper, [Condition(20.0), Condition(20.0, imperfections=Imperfections(
            pinion_te_um=te_um))], duration_s=8.0, warmup_s=2.0)
        model = DrivetrainModel(paper)
        m, c, k = mean_matrices(model)
        km = model.mesh.mean
        w = 2 * math.pi * 20.0
        f = np.zeros(8, complex)
        f[PINION], f[GEAR] = km * model.rp * (-1j * te_um * 1e-6), km * model.rg * (-1j * te_um * 1e-6)
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        fs = plain.sample_rate_hz
        for node, i in (("driven", DRIVEN), ("flywheel", FLYWHEEL)):
            predicted = math.degrees(abs(w * x[i]))
            measured = abs(_phasor(te.ias_deg_s(node), fs, 20.0) - _phasor(plain.ias_deg_s(node), fs, 20.0))
            assert_allclose(measured, predicted, rtol=0.05, err_msg=node)

    def test_speed_ramp_changes_the_mean_speed_over_the_record(self, paper):
        ramp, record = 0.005, 8.0
        plain, r = simulate_many(paper, [Condition(20.0), Condition(20.0, imperfections=Imperfections(
            speed_ramp=ramp))], duration_s=record, warmup_s=2.0)
        omega = 2 * math.pi * 20.0
        # the set point rises linearly by ramp * omega over the record, centred on it: the flywheel's angle
        # (less the plain run's) is then a parabola of curvature omega ramp / record whose slope vanishes at the
        # record's centre; the angle averages out the lines that a fit to the speed would pick up
        dphi = r.phi[:, FLYWHEEL] - plain.phi[:, FLYWHEEL]
        t = r.time_s - 0.5 * record
        a2, a1, _a0 = np.polyfit(t, dphi, 2)
        assert_allclose(2 * a2 * record, ramp * omega, rtol=0.01)
        assert abs(a1) < 0.01 * ramp * omega


class TestKernelAgainstPlainLoop:
    """Golden tier: the numba kernel against the independent dense plain loop, every option on."""

    @pytest.mark.parametrize("case", ["rotation-loaded", "twist-rattling"])
    def test_kernel_matches_plain_loop(self, paper, case):
        from simulator.machine import machine_inputs, static_deflection
        from simulator.newmark import integrate_reference_states
        from simulator.response import steady_state_initial

        if case == "rotation-loaded":
            imp = Imperfections(backlash_um=103.0, pinion_te_um=8.0, gear_te_um=12.0, gear_te_phase_deg=40.0,
                                coupling_modulation=0.02, coupling_order=2, hunting=0.003, speed_ramp=0.004)
            cond = Condition(24.0, crack_stiffness_ratio=0.5, crack_model="rotation", crack_breathing="cosine",
                             crack_phase_deg=30.0, mean_load="propeller", mean_load_nm=100.0, misfire_cylinder=2,
                             misfire_fraction=0.5, imperfections=imp)
        else:
            cond = Condition(20.0, crack_stiffness_ratio=0.5, imperfections=Imperfections(backlash_um=103.0))
        crack = cond.crack(paper)
        model = DrivetrainModel(paper, crack=crack)
        base = kernel_inputs(model, cond.speed_hz, firing=cond.firing(), gas_model=cond.gas_model)
        mi = machine_inputs(model, base, cond.machine(), speed_hz=cond.speed_hz, firing=cond.firing(),
                            healthy_firing=cond.healthy_firing(), gas_model=cond.gas_model, record_start_s=0.1,
                            record_s=1.0)
        x0, v0 = steady_state_initial(model, cond)
        x0 = x0 + static_deflection(model, mi.inputs.scalars)
        n = 800  # impacts make the rattling motion sensitive to round-off: compare over a short horizon
        ref = integrate_reference_states(model, mi.inputs, 1e-4, n, x0, v0)
        ker = integrate_batch_states([mi.inputs], 1e-4, n, 0, x0[None], v0[None])
        assert np.array_equal(ker.mesh_state, ref.mesh_state)
        assert np.array_equal(ker.crack_open, ref.crack_open)
        assert_allclose(ker.v, ref.v, rtol=1e-6, atol=1e-9 * np.abs(ref.v).max())
        assert_allclose(ker.x, ref.x, rtol=1e-6, atol=1e-9 * np.abs(ref.x).max())
        states = set(np.unique(ref.mesh_state))
        assert len(states) >= 2  # contact really switches in this run
        if case == "twist-rattling":
            assert 0 < ref.crack_open.mean() < 1
