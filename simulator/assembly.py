"""Assembly of the 8-DOF equation of motion M(theta) phi'' + C(theta) phi' + K(t, phi) phi = T(t, theta).

Coordinates (torsional deviation from rigid rotation, rad)::

    0 absorber, 1 cylinder 1, 2 cylinder 2, 3 flywheel,
    4 pinion,   5 gear,       6 coupling,   7 driven shaft

Crank node angles are ``theta_i = omega t + phi_i + xi_i`` with
``xi = (0, 0, pi, 0)`` (paper Eq. (10)). The gear-side coordinates follow the
paper's sign convention, in which the mesh deflection is ``Rp phi_p + Rg phi_g``
(paper Eq. (14)); the rigid-body mode is therefore
``(1, 1, 1, 1, 1, -Rp/Rg, -Rp/Rg, -Rp/Rg)``.

Notes
-----
Stiffness matrix: paper Eq. (23). Damping: absolute damping C1, C2 on the
cylinders; internal damping 0.02 K_i/(pi omega0) across K0..K3; the
velocity part IE'(theta_i) omega of the variable inertia on the cylinder
diagonals; mesh damping c_m along the line of action (c_m = 2 zeta
sqrt(Km_mean m_e), m_e = 1/(Rp^2/Ip + Rg^2/Ig)); coupling and driven-shaft
damping across Kc and Kd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from simulator.crack import CrackStiffness
from simulator.cylinder import CylinderKinematics
from simulator.errors import ConditionError
from simulator.load import load_amplitudes
from simulator.mesh import MeshStiffness, mesh_stiffness_cached
from simulator.parameters import DrivetrainParameters
from simulator.pressure import PressureCurve, gauge, pressure_curve

__all__ = [
    "ABSORBER",
    "COUPLING",
    "CYLINDER_1",
    "CYLINDER_2",
    "DRIVEN",
    "FLYWHEEL",
    "GEAR",
    "NODE_NAMES",
    "PINION",
    "DrivetrainModel",
    "mean_matrices",
]

ABSORBER, CYLINDER_1, CYLINDER_2, FLYWHEEL, PINION, GEAR, COUPLING, DRIVEN = range(8)
NODE_NAMES = ("absorber", "cylinder1", "cylinder2", "flywheel", "pinion", "gear", "coupling", "driven")
#: Phase offsets xi of the crank nodes, rad (paper Eq. (10)).
CRANK_PHASE = (0.0, 0.0, math.pi, 0.0)


@dataclass
class DrivetrainModel:
    """Matrices and excitations of the coupled crankshaft-gearbox system.

    Parameters
    ----------
    params : DrivetrainParameters
        The drivetrain.
    crack : CrackStiffness, optional
        Driven-shaft crack; the healthy shaft by default.
    """

    params: DrivetrainParameters
    crack: CrackStiffness | None = None
    kinematics: CylinderKinematics = field(init=False)
    mesh: MeshStiffness = field(init=False)

    def __post_init__(self) -> None:
        self.kinematics = CylinderKinematics(self.params.cylinder)
        self.mesh = mesh_stiffness_cached(self.params.gearbox)
        if self.crack is None:
            self.crack = CrackStiffness.healthy_shaft(self.params.shaft)
        self._pressure: PressureCurve | None = None

    # -- geometry -------------------------------------------------------------
    @property
    def rp(self) -> float:
        """Pinion pitch radius Rp, m."""
        return self.params.gearbox.pitch_radius_pinion

    @property
    def rg(self) -> float:
        """Gear pitch radius Rg, m."""
        return self.params.gearbox.pitch_radius_gear

    @property
    def ratio(self) -> float:
        """f_driven / f = Np / Ng."""
        return self.params.gearbox.ratio

    @property
    def rigid_mode(self) -> NDArray[np.float64]:
        """Rigid-body mode shape (null vector of K)."""
        g = -self.rp / self.rg
        return np.array([1.0, 1.0, 1.0, 1.0, 1.0, g, g, g])

    @property
    def pressure(self) -> PressureCurve:
        """Tabulated cylinder pressure (computed on first use)."""
        if self._pressure is None:
            self._pressure = pressure_curve(self.params.pressure, self.params.cylinder)
        return self._pressure

    def mesh_phase(self, pinion_angle: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """Mesh phase in base pitches for an absolute pinion angle (rad)."""
        return np.asarray(pinion_angle, dtype=np.float64) * self.params.gearbox.teeth_pinion / (2.0 * math.pi)

    # -- matrices -------------------------------------------------------------
    def mass(self, crank1: float, crank2: float | None = None) -> NDArray[np.float64]:
        """Diagonal of M, kg m^2.

        ``crank1``, ``crank2`` are omega t + phi_i of cylinders 1 and 2 (rad; the
        phase xi_2 = pi is added here); ``crank2`` defaults to ``crank1``.
        """
        crank2 = crank1 if crank2 is None else crank2
        c, g = self.params.crankshaft, self.params.gearbox
        ie1 = float(self.kinematics.inertia(crank1 + CRANK_PHASE[1]))
        ie2 = float(self.kinematics.inertia(crank2 + CRANK_PHASE[2]))
        return np.array([c.I0, ie1, ie2, c.I3, g.Ip, g.Ig, g.Ic, g.Id])

    def stiffness(self, km: float, kd: float, *, k3: float | None = None) -> NDArray[np.float64]:
        """K of paper Eq. (23) for mesh stiffness ``km`` (N/m) and driven-shaft ``kd`` (N m/rad).

        ``k3`` overrides the flywheel-pinion stiffness (0 splits the system).
        """
        c, g = self.params.crankshaft, self.params.gearbox
        k3 = self.flywheel_pinion_stiffness if k3 is None else k3
        rp, rg = self.rp, self.rg
        k = np.zeros((8, 8))
        for i, ki in enumerate((c.K0, c.K1, c.K2, k3)):
            k[i, i] += ki
            k[i + 1, i + 1] += ki
            k[i, i + 1] -= ki
            k[i + 1, i] -= ki
        k[PINION, PINION] += km * rp * rp
        k[PINION, GEAR] += km * rp * rg
        k[GEAR, PINION] += km * rp * rg
        k[GEAR, GEAR] += km * rg * rg
        for i, ki in ((GEAR, g.Kc), (COUPLING, kd)):
            k[i, i] += ki
            k[i + 1, i + 1] += ki
            k[i, i + 1] -= ki
            k[i + 1, i] -= ki
        return k

    @property
    def flywheel_pinion_stiffness(self) -> float:
        """Stiffness between flywheel and pinion, N m/rad: K3, in series with the clutch damper plate if any.

        ``K3 Kp / (K3 + Kp)`` for a damper plate of stiffness ``Kp``
        (``gearbox.clutch_damper_stiffness``; 0 is a rigid clutch disc, K3 alone).
        """
        k3 = self.params.crankshaft.K3
        kp = self.params.gearbox.clutch_damper_stiffness
        return k3 if kp <= 0.0 else k3 * kp / (k3 + kp)

    def shaft_dampings(self) -> tuple[float, float, float, float]:
        """Damping across K0..K3, N m s/rad: internal shaft damping, plus the absorber's own across K0.

        With a clutch damper plate (stiffness Kp, friction damping Cp across it, in series with K3)
        the flywheel-pinion element is the series pair; below its corner frequency
        ``(K3 + Kp) / Cp`` its damping is ``Cp (K3 / (K3 + Kp))^2`` (the first term of the
        series element's impedance in ``omega``), added to K3's internal damping.
        """
        c, d, g = self.params.crankshaft, self.params.damping, self.params.gearbox
        c3p = d.internal(c.K3)
        if g.clutch_damper_stiffness > 0.0:
            c3p += g.clutch_damper_damping * (c.K3 / (c.K3 + g.clutch_damper_stiffness)) ** 2
        return (d.internal(c.K0) + d.absorber_damping, d.internal(c.K1), d.internal(c.K2), c3p)

    @property
    def mesh_damping(self) -> float:
        """c_m = 2 zeta sqrt(Km_mean m_e) along the line of action, N s/m."""
        g = self.params.gearbox
        m_e = 1.0 / (self.rp**2 / g.Ip + self.rg**2 / g.Ig)
        return 2.0 * self.params.damping.mesh_damping_ratio * math.sqrt(self.mesh.mean * m_e)

    def damping(self, omega: float, crank1: float, crank2: float | None = None) -> NDArray[np.float64]:
        """C at speed ``omega`` (rad/s) and cylinder angles as in :meth:`mass`, N m s/rad."""
        crank2 = crank1 if crank2 is None else crank2
        d = self.params.damping
        cm = self.mesh_damping
        rp, rg = self.rp, self.rg
        cmat = np.zeros((8, 8))
        for i, ci in enumerate(self.shaft_dampings()):
            cmat[i, i] += ci
            cmat[i + 1, i + 1] += ci
            cmat[i, i + 1] -= ci
            cmat[i + 1, i] -= ci
        cmat[CYLINDER_1, CYLINDER_1] += d.C1 + float(
            self.kinematics.inertia_derivative(crank1 + CRANK_PHASE[1])) * omega
        cmat[CYLINDER_2, CYLINDER_2] += d.C2 + float(
            self.kinematics.inertia_derivative(crank2 + CRANK_PHASE[2])) * omega
        cmat[PINION, PINION] += cm * rp * rp
        cmat[PINION, GEAR] += cm * rp * rg
        cmat[GEAR, PINION] += cm * rp * rg
        cmat[GEAR, GEAR] += cm * rg * rg
        for i, ci in ((GEAR, d.coupling_damping), (COUPLING, d.driven_damping)):
            cmat[i, i] += ci
            cmat[i + 1, i + 1] += ci
            cmat[i, i + 1] -= ci
            cmat[i + 1, i] -= ci
        return cmat

    @property
    def reflected_inertia(self) -> float:
        """Inertia of the rigid-body rotation referred to the crankshaft, kg m^2."""
        m = self.mass(0.0)
        m[1] = m[2] = self.kinematics.mean_inertia
        return float(np.sum(m * self.rigid_mode**2))

    def governor(self) -> tuple[float, float]:
        """Stiffness (N m/rad) and damping (N m s/rad) of the speed governor at the flywheel.

        ``k = J w_g^2`` and ``c = 2 zeta J w_g`` with J the rigid-body inertia and
        w_g the governor bandwidth: the rigid-body rotation becomes a slow,
        well-damped mode instead of a free drift. Not part of the structural K
        (modal analysis keeps its rigid-body mode).
        """
        d = self.params.damping
        w_g = 2.0 * math.pi * d.governor_bandwidth_hz
        j = self.reflected_inertia
        return j * w_g * w_g, 2.0 * d.governor_damping_ratio * j * w_g

    # -- excitation -----------------------------------------------------------
    def cylinder_torque_table(
        self, omega: float, *, firing: float = 1.0, gas_model: str = "motored"
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mnc + Mre + Mp of one cylinder over a 4 pi cycle, mean removed (see :meth:`cylinder_torque`)."""
        theta, torque = self.cylinder_torque(omega, firing=firing, gas_model=gas_model)
        return theta, torque - torque.mean()

    def cylinder_torque(
        self, omega: float, *, firing: float = 1.0, gas_model: str = "motored"
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mnc + Mre + Mp of one cylinder over a 4 pi cycle, with its mean (the indicated torque).

        Parameters
        ----------
        omega : float
            Crank speed, rad/s.
        firing : float
            Combustion fraction: 1 for a firing cylinder, 0 for a full misfire.
        gas_model : {"motored", "no-gas"}
            What a misfire leaves of the gas pressure: the motored curve (the
            cylinder still compresses; physical), or nothing — the paper's
            misfire removes Mp entirely. ``firing`` blends linearly.

        Returns
        -------
        theta, torque : ndarray
            Crank angle grid over [-2 pi, 2 pi) (rad, firing TDC at 0) and torque (N m).
        """
        curve = self.pressure
        theta = curve.theta
        if gas_model == "motored":
            pg = gauge(curve.motored + firing * (curve.fired - curve.motored))
        elif gas_model == "no-gas":
            pg = firing * gauge(curve.fired)
        else:
            raise ConditionError(f"gas_model must be 'motored' or 'no-gas', got {gas_model!r}")
        torque = (
            self.kinematics.non_constant_inertia_torque(theta, omega)
            + self.kinematics.reciprocating_torque(theta, omega)
            + self.kinematics.gas_torque(theta, pg)
        )
        return theta, torque

    def load_amplitudes(self, crank_hz: float) -> NDArray[np.float64]:
        """Propeller-load amplitudes at ``crank_hz``, N m."""
        return load_amplitudes(self.params.load, crank_hz)


def mean_matrices(model: DrivetrainModel) -> tuple[NDArray[np.float64], ...]:
    """Time-averaged M, C, K (cylinder inertia Ie, mean Km, healthy Kd, governor included)."""
    ie = model.kinematics.mean_inertia
    m = model.mass(0.0)
    m[1] = m[2] = ie
    c = model.damping(0.0, 0.0)  # without the velocity part IE'(theta) omega, whose mean is zero
    assert model.crack is not None
    k = model.stiffness(model.mesh.mean, model.crack.healthy)
    k_gov, c_gov = model.governor()
    k[FLYWHEEL, FLYWHEEL] += k_gov
    c[FLYWHEEL, FLYWHEEL] += c_gov
    return np.diag(m), c, k
