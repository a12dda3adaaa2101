"""The machine as it runs: mean load, backlash, the crack models and the imperfections, for the kernel.

:func:`machine_inputs` turns an operating condition (mean load, crack model)
and the :class:`~simulator.imperfections.Imperfections` of a healthy
drivetrain into the extra scalars and tables of the Newmark kernel
(:mod:`simulator.newmark`); :func:`static_deflection` gives the mean twist
the start of integration adds to the harmonic-balance state. With nothing on
the kernel's inputs are returned unchanged.

Notes
-----
Mean load (propeller law, assumed: a fixed-pitch propeller in water,
``T = c n^2``). The paper's model, and this one by default, removes the
mean of each cylinder torque and has no mean load. With ``mean_load =
"propeller"`` the cylinder torques keep their mean (the indicated torque of
the pressure model) and the driven node carries the mean load torque
``T_L = c omega_d^2``, a generalised force ``+T_L`` on ``phi_d`` (gear-side
coordinates turn the other way). ``c`` comes from the rated point,
``c = T_r / omega_d,r^2`` (:func:`rated_torque_nm`: ``load.rated_torque_nm``,
or by default the propeller matched to the engine, whose full-fuel mean
torque at ``load.rated_crank_hz`` it absorbs), so below the rated speed the
engine runs at part load. A given ``mean_load_nm`` replaces ``T_L``. The
part-load governor (:mod:`simulator.governor`) sets both cylinders' fuel so
that the engine's mean torque meets ``(Np / Ng) T_L``, refuelling a misfire
(``governor="refuel"``) or keeping the healthy fuel (``"trim"``); what full
fuel cannot meet (and, with ``"trim"``, a misfire's loss) the governor
supplies as a constant torque at the flywheel. (Before the rated point,
``c`` was set at every speed so that the full-fuel engine balanced it, ``c``
proportional to ``1 / n^2``.) The propeller law is evaluated at the set speed:
its slope ``2 c omega_d`` (propeller damping) is left out, so the linear
response, and with it the calibration against the paper's Table 7, is
unchanged by the mean load at equal fuel; when the speed set point varies the
mean load follows ``T_L (1 + s(t))^2``.

Backlash: total normal backlash ``2 b`` on the line of action, the mesh force
``Km (delta - b)`` beyond ``b``, zero inside, ``Km (delta + b)`` beyond ``-b``
(Kahraman & Singh, J. Sound Vib. 142 (1990) 49-75); mesh damping acts only in
contact. The static state puts the teeth on the drive flank.

Rotation-governed crack (the shaft's bending governs the breathing): the
driven shaft carries a static, non-rotating bending moment (the propeller's
overhung weight and thrust offset) that is assumed to dominate the crack's
opening; the crack is open while its mouth passes the tension side, whatever
the torsion. Its stiffness is ``Kd0 - beta(psi) (Kd0 - K_open)`` with
``psi = driven angle + phase`` and the breathing function ``beta``:
``"switching"`` (Gasch, J. Sound Vib. 160 (1993) 313-332: fully open for the
half revolution in tension, ``cos psi < 0``) or ``"cosine"`` (Mayes & Davies,
J. Vib. Acoust. Stress Reliab. Des. 106 (1984) 139-145: ``(1 - cos psi) / 2``).
Mean open fraction 1/2 for both.

Stress-based crack (``crack_model="stress"``, :mod:`simulator.crack_stress`):
open where the normal stress on the 45-degree crack plane at the crack mouth,
``sigma_ax / 2 - sigma_b cos(psi) / 2 + tau``, is tensile, with the static
bending and thrust of the operating point's mean torque and the shear of the
torque the shaft carries at each step (its mean included); the twist-sign crack
without bending and the switching rotation crack without torsion are its limits.

Speed set point: ``s(t) = h sin(2 pi f_h t + phase) + r (t - t_c) / T`` (hunting
and a ramp of ``r`` over the record of length ``T`` centred at ``t_c``). The
governor's spring and damper pull the flywheel toward the rigid-body
deviation ``omega int s dt`` and a feed-forward ``J omega ds/dt + (C1 + C2)
omega s`` (J the rigid-body inertia, C1, C2 the cylinders' absolute damping)
drives the drivetrain along it; the propeller
harmonics then follow the driven shaft's angle (blade passing), not time.
The cylinder torque tables stay those of the nominal speed (a ±0.3 % speed
change alters the inertia torques by ±0.6 %).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from simulator._kernel_layout import (
    BREATHING_POINTS,
    P_ATTEMPTS,
    P_BACKLASH,
    P_CRACK_PH,
    P_CRACK_ROT,
    P_CRACK_STRESS,
    P_HUNT_A,
    P_HUNT_PH,
    P_HUNT_W,
    P_KCMOD,
    P_KCORD,
    P_KCPH,
    P_LOAD_ANGLE,
    P_RAMP,
    P_RAMP_TC,
    P_SIG_AX,
    P_SIG_B,
    P_TAU_PER_NM,
    P_TEG,
    P_TEG_PH,
    P_TEP,
    P_TEP_PH,
    P_TLOAD,
    P_TLOAD_SPEED,
    P_TRIM,
)
from simulator.assembly import COUPLING, DRIVEN, GEAR, DrivetrainModel, mean_matrices
from simulator.crack_stress import SectionStresses, section_stresses
from simulator.errors import ConditionError
from simulator.governor import Fuelling, part_load_fuel
from simulator.imperfections import Imperfections
from simulator.load import propeller_torque_nm
from simulator.newmark import KernelInputs, kernel_inputs
from simulator.operating_point import MEAN_LOADS, check_mean_load

__all__ = [
    "CRACK_BREATHING",
    "CRACK_MODELS",
    "GOVERNORS",
    "MEAN_LOADS",
    "MachineSettings",
    "breathing_table",
    "engine_mean_torque",
    "machine_inputs",
    "propeller_coefficient",
    "rated_torque_nm",
    "static_deflection",
]

CRACK_MODELS = ("twist", "rotation", "stress")
CRACK_BREATHING = ("switching", "cosine")
#: What the governor does when a cylinder loses combustion under a mean load (:mod:`simulator.governor`).
GOVERNORS = ("refuel", "trim")
#: Solves allowed per step when the mesh can lose contact (mesh and crack states resolved together).
CONTACT_ATTEMPTS = 4


@dataclasses.dataclass(frozen=True)
class MachineSettings:
    """What the machine adds to one run (all off by default).

    Attributes
    ----------
    mean_load : {"none", "propeller"}
        No mean load (the paper), or the propeller law.
    mean_load_nm : float or None
        Mean load torque at the driven shaft, N m; None follows the propeller law
        from the rated point.
    crack_model : {"twist", "rotation", "stress"}
        The paper's twist-sign breathing, the rotation-governed one, or the stress-based one
        (:mod:`simulator.crack_stress`) that holds both as its limits.
    crack_breathing : {"switching", "cosine"}
        Breathing function of the rotation-governed crack.
    crack_phase_deg : float
        Angle of the crack from the bending's compression side at the driven shaft's angle 0, deg.
    imperfections : Imperfections
        The healthy drivetrain's imperfections.
    governor : {"refuel", "trim"}
        Under a mean load: the part-load governor refuels a misfire (a compensated misfire), or
        keeps the healthy fuel and makes up the loss by a trim torque at the flywheel.
    """

    mean_load: str = "none"
    mean_load_nm: float | None = None
    crack_model: str = "twist"
    crack_breathing: str = "switching"
    crack_phase_deg: float = 0.0
    imperfections: Imperfections = dataclasses.field(default_factory=Imperfections)
    governor: str = "refuel"

    def __post_init__(self) -> None:
        if self.governor not in GOVERNORS:
            raise ConditionError(f"governor must be one of {', '.join(GOVERNORS)}, got {self.governor!r}")
        check_mean_load(self.mean_load)
        if self.mean_load_nm is not None:
            if self.mean_load != "propeller":
                raise ConditionError("a mean load torque needs mean_load='propeller'")
            if not (math.isfinite(self.mean_load_nm) and abs(self.mean_load_nm) <= 5000.0):
                raise ConditionError(f"mean load torque must be within +/-5000 N m, got {self.mean_load_nm}")
        if self.crack_model not in CRACK_MODELS:
            raise ConditionError(f"crack model must be one of {', '.join(CRACK_MODELS)}, got {self.crack_model!r}")
        if self.crack_breathing not in CRACK_BREATHING:
            raise ConditionError(
                f"crack breathing must be one of {', '.join(CRACK_BREATHING)}, got {self.crack_breathing!r}")
        if not math.isfinite(self.crack_phase_deg):
            raise ConditionError("crack phase must be finite")

    @property
    def is_default(self) -> bool:
        """True when nothing is added to the paper's model."""
        return (self.mean_load == "none" and self.crack_model == "twist"
                and not self.imperfections.any_mechanical)


def engine_mean_torque(model: DrivetrainModel, omega: float, firing: float, gas_model: str) -> float:
    """Mean (over the sampled cycle) of one cylinder's torque Mnc + Mre + Mp, N m.

    The sample mean that :meth:`DrivetrainModel.cylinder_torque_table` removes:
    the indicated torque (Mnc and Mre average to zero over a cycle).
    """
    return float(model.cylinder_torque(omega, firing=firing, gas_model=gas_model)[1].mean())


def rated_torque_nm(model: DrivetrainModel, gas_model: str = "motored") -> float:
    """The propeller's torque at the rated speed, N m at the driven shaft.

    ``load.rated_torque_nm`` when set (> 0); else the propeller matched to the
    engine: the healthy engine's full-fuel mean torque at ``load.rated_crank_hz``
    through the gear, ``2 m1 / (Np / Ng)``.
    """
    load = model.params.load
    if load.rated_torque_nm > 0.0:
        return float(load.rated_torque_nm)
    omega = 2.0 * math.pi * load.rated_crank_hz
    return 2.0 * engine_mean_torque(model, omega, 1.0, gas_model) / model.ratio


def propeller_coefficient(mean_load_nm: float, driven_hz: float) -> float:
    """c of the propeller law T = c omega_d^2, N m s^2/rad^2, for a mean load at a driven-shaft speed (Hz)."""
    return mean_load_nm / (2.0 * math.pi * driven_hz) ** 2


def breathing_table(kind: str, points: int = BREATHING_POINTS) -> NDArray[np.float64]:
    """Open fraction of the rotation-governed crack over one revolution, uniform on [0, 2 pi).

    Examples
    --------
    >>> float(breathing_table("cosine").mean()), float(breathing_table("switching").mean())
    (0.5, 0.5)
    """
    psi = 2.0 * math.pi * np.arange(points) / points
    if kind == "cosine":
        return 0.5 * (1.0 - np.cos(psi))
    if kind == "switching":
        out = (np.cos(psi) < 0.0).astype(np.float64)
        # the two switching points lie between samples; give them half so that the mean is exactly 1/2
        edges = np.isclose(np.cos(psi), 0.0, atol=1e-12)
        out[edges] = 0.5
        return out
    raise ConditionError(f"crack breathing must be one of {', '.join(CRACK_BREATHING)}, got {kind!r}")


@dataclasses.dataclass(frozen=True)
class MachineInputs:
    """Kernel inputs with the machine added, and what was resolved on the way.

    Attributes
    ----------
    inputs : KernelInputs
        For :func:`simulator.newmark.integrate_batch_states`.
    mean_load_nm : float
        Mean load torque at the driven shaft, N m (0 without mean load).
    engine_mean_torque_nm : float
        Mean torque of both cylinders as integrated, N m.
    trim_nm : float
        Constant torque the governor adds at the flywheel, N m.
    propeller_c : float
        c of T = c omega_d^2, N m s^2/rad^2 (0 without mean load).
    firing : (float, float)
        Combustion fractions of the cylinders as integrated (the governor's fuel included).
    fuel : float
        The governor's fuel relative to full fuel (1 without mean load).
    crack_stresses : SectionStresses or None
        Static stresses at the crack section (stress-based crack only).
    """

    inputs: KernelInputs
    mean_load_nm: float
    engine_mean_torque_nm: float
    trim_nm: float
    propeller_c: float
    firing: tuple[float, float] = (1.0, 1.0)
    fuel: float = 1.0
    crack_stresses: SectionStresses | None = None


# Over 80 lines by its docstring: the body fills the kernel's machine slots (_kernel_layout) in one place, about
# 70 lines.
def machine_inputs(
    model: DrivetrainModel,
    inputs: KernelInputs,
    settings: MachineSettings,
    *,
    speed_hz: float,
    firing: tuple[float, float],
    healthy_firing: tuple[float, float],
    gas_model: str,
    record_start_s: float,
    record_s: float,
) -> MachineInputs:
    """Add the machine of ``settings`` to the kernel inputs of one run.

    Parameters
    ----------
    model : DrivetrainModel
        The drivetrain (with its crack).
    inputs : KernelInputs
        From :func:`simulator.newmark.kernel_inputs` for the same speed, firing and gas model.
    settings : MachineSettings
        Mean load, crack model, imperfections.
    speed_hz : float
        Crank speed f, Hz.
    firing : (float, float)
        Combustion fractions of the run.
    healthy_firing : (float, float)
        The same engine without its misfire (the fuel of the ``"trim"`` governor is its).
    gas_model : str
        As in :func:`simulator.newmark.kernel_inputs`.
    record_start_s, record_s : float
        Start (after the warm-up) and length of the kept record, s: the speed ramp is centred on it.
    """
    imp = settings.imperfections
    s = inputs.scalars.copy()
    torque1, torque2 = inputs.torque1, inputs.torque2
    omega = 2.0 * math.pi * speed_hz
    ratio = model.ratio
    wd = omega * ratio
    mean_load = trim = c = 0.0
    engine = 0.0
    run_firing = tuple(firing)
    fuel = 1.0
    if settings.mean_load == "propeller":
        if settings.mean_load_nm is not None:
            mean_load = float(settings.mean_load_nm)
        else:  # the propeller law from the rated point
            mean_load = propeller_torque_nm(model.params.load, speed_hz, rated_torque_nm(model, gas_model))
        fuelling = engine_fuelling(model, omega, (firing[0], firing[1]), (healthy_firing[0], healthy_firing[1]),
                                   mean_load * ratio, gas_model=gas_model, refuel=settings.governor == "refuel")
        fuel, run_firing = fuelling.fuel, fuelling.firing
        refuelled = kernel_inputs(model, speed_hz, firing=fuelling.firing, gas_model=gas_model)
        means = [engine_mean_torque(model, omega, f, gas_model) for f in fuelling.firing]
        torque1, torque2 = refuelled.torque1 + means[0], refuelled.torque2 + means[1]
        engine = float(torque1.mean() + torque2.mean())
        trim = mean_load * ratio - engine
        if abs(trim) < 1e-9 * max(abs(engine), 1.0):
            trim = 0.0  # the fuel meets the demand: no trim (rounding of the tables' means)
        c = propeller_coefficient(mean_load, wd / (2.0 * math.pi))
        s[P_TLOAD] = mean_load
        s[P_TRIM] = trim
    if imp.backlash_um > 0:
        s[P_BACKLASH] = 0.5 * imp.backlash_um * 1e-6
        s[P_ATTEMPTS] = CONTACT_ATTEMPTS
    s[P_TEP], s[P_TEP_PH] = imp.pinion_te_um * 1e-6, math.radians(imp.pinion_te_phase_deg)
    s[P_TEG], s[P_TEG_PH] = imp.gear_te_um * 1e-6, math.radians(imp.gear_te_phase_deg)
    s[P_KCMOD], s[P_KCORD] = imp.coupling_modulation, float(imp.coupling_order)
    s[P_KCPH] = math.radians(imp.coupling_phase_deg)
    breathing = inputs.breathing
    if settings.crack_model == "rotation":
        s[P_CRACK_ROT] = 1.0
        s[P_CRACK_PH] = math.radians(settings.crack_phase_deg)
        breathing = breathing_table(settings.crack_breathing)
    stresses = None
    if settings.crack_model == "stress":
        stresses = crack_section_stresses(model, mean_load)
        s[P_CRACK_STRESS] = 1.0
        s[P_CRACK_PH] = math.radians(settings.crack_phase_deg)
        s[P_SIG_B], s[P_SIG_AX], s[P_TAU_PER_NM] = stresses.bending_pa, stresses.axial_pa, stresses.shear_per_nm
    if imp.varies_speed:
        s[P_HUNT_A], s[P_HUNT_W] = imp.hunting, 2.0 * math.pi * imp.hunting_hz
        s[P_HUNT_PH] = math.radians(imp.hunting_phase_deg)
        s[P_RAMP] = imp.speed_ramp / record_s
        s[P_RAMP_TC] = record_start_s + 0.5 * record_s
        s[P_LOAD_ANGLE] = 1.0
        s[P_TLOAD_SPEED] = 1.0 if settings.mean_load == "propeller" else 0.0
    out = dataclasses.replace(inputs, scalars=s, torque1=torque1, torque2=torque2, breathing=breathing)
    return MachineInputs(inputs=out, mean_load_nm=mean_load, engine_mean_torque_nm=engine, trim_nm=trim,
                         propeller_c=c, firing=(run_firing[0], run_firing[1]), fuel=fuel, crack_stresses=stresses)


def engine_fuelling(model: DrivetrainModel, omega: float, firing: tuple[float, float],
                    healthy_firing: tuple[float, float], demand_nm: float, *, gas_model: str,
                    refuel: bool = True) -> Fuelling:
    """The governor's fuel for a demand ``demand_nm`` (N m at the crankshaft) at ``omega`` (rad/s).

    See :func:`simulator.governor.part_load_fuel`; the cylinder's motored and full-fuel
    means come from the pressure model at this speed.
    """
    motored = engine_mean_torque(model, omega, 0.0, gas_model)
    full = engine_mean_torque(model, omega, 1.0, gas_model)
    return part_load_fuel(motored, full, firing, healthy_firing, demand_nm, refuel=refuel)


def crack_section_stresses(model: DrivetrainModel, mean_load_nm: float) -> SectionStresses:
    """Static stresses at the crack section under a mean load ``mean_load_nm`` (N m at the driven shaft).

    The load's torque is signed in the crack's opening sense by the static twist it
    causes (:func:`static_deflection`): the propeller law's load twists the shaft to
    ``phi_d - phi_c > 0``, the sense that closes the paper's crack.
    """
    torque = 0.0
    if mean_load_nm != 0.0:
        _m, _c, k = mean_matrices(model)
        f = np.zeros(8)
        f[1] = f[2] = 0.5 * mean_load_nm * model.ratio
        f[DRIVEN] = mean_load_nm
        x = np.linalg.solve(k, f)
        assert model.crack is not None
        torque = float(model.crack.healthy * (x[COUPLING] - x[DRIVEN]))
    return section_stresses(model.params.shaft, model.params.gearbox, torque)


def static_deflection(model: DrivetrainModel, scalars: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mean twist of every node under the mean load and trim (rad), teeth on the drive flank.

    Solves the time-averaged stiffness (mean Km, healthy Kd, governor spring)
    against the mean forces: the engine's mean torque on the cylinders, the
    trim on the flywheel and the load on the driven node; then moves the
    gear side by ``b / Rg`` so that the teeth rest on the drive flank.
    """
    _m, _c, k = mean_matrices(model)
    f = np.zeros(8)
    load, trim = float(scalars[P_TLOAD]), float(scalars[P_TRIM])
    if load == 0.0 and trim == 0.0 and scalars[P_BACKLASH] == 0.0:
        return f
    engine = load * model.ratio - trim
    f[1] = f[2] = 0.5 * engine  # the split between the cylinders only shifts the crankshaft's twist
    f[3] = trim
    f[DRIVEN] = load
    x: NDArray[np.float64] = np.linalg.solve(k, f).astype(np.float64)
    x[GEAR:COUPLING + 2] += float(scalars[P_BACKLASH]) / model.rg
    return x
