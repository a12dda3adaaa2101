"""Newmark-beta (average acceleration) integration of the 8-DOF drivetrain.

Two implementations of the same scheme:

- :func:`simulator._kernel.integrate_kernel` — a numba kernel exploiting that
  M is diagonal and K, C are tridiagonal in the chain ordering (absorber ...
  driven shaft), so each step is an O(n) Thomas solve; :func:`integrate_batch`
  runs several independent runs in parallel threads. A single run without a
  progress callback takes the same kernel compiled ahead of time
  (:mod:`simulator._aot`), so that the process never imports numba; numba's
  JIT runs it when that copy cannot be built.
- :func:`integrate_reference` — a plain Python loop that re-forms the dense
  M, C, K of :class:`simulator.assembly.DrivetrainModel` every step and calls
  ``numpy.linalg.solve``. It is the oracle the kernel is tested against and
  the baseline of ``benchmarks/bench_simulate.py``.

Notes
-----
Average acceleration (beta = 1/4, gamma = 1/2), unconditionally stable for
linear systems. The time-varying matrices of step n+1 are formed at the
Taylor predictor ``phi* = phi_n + dt v_n + dt^2/2 a_n`` (crank angles
``theta_i = omega t + phi*_i + xi_i``, pinion angle for the mesh phase).
The breathing crack's state within a step is resolved by one correction:
the state is taken from the sign of the predicted relative twist
``phi*_d - phi*_c``; if the solved ``phi_d - phi_c`` has the other sign the
step is solved again with the other stiffness, and that solution is kept.
The speed governor (:meth:`DrivetrainModel.governor`) adds its spring and
damper on the flywheel.

The machine as it runs (:mod:`simulator.machine`, all off by default, which
leaves every result as it was): a mean load at the driven node and a trim
torque at the flywheel; tooth contact loss and backlash, the mesh force
``Km (delta - b)`` on the drive flank, zero inside the clearance, ``Km (delta + b)``
on the coast flank (``delta = Rp phi_p + Rg phi_g - TE``), its contact state
resolved within the step like the crack's (re-solved until the states of
mesh and crack agree with the solution, at most ``P_ATTEMPTS`` solves);
transmission error of pinion and gear eccentricity; a coupling stiffness
modulated with the coupling's angle; a rotation-governed crack whose stiffness
follows a breathing function of the driven shaft's angle (a table over one
revolution); a speed set-point profile (hunting, ramp) the governor follows,
with a feed-forward of the rigid-body inertia and absolute damping torques.
References
----------
N. M. Newmark, "A method of computation for structural dynamics", Journal of
the Engineering Mechanics Division (ASCE) 85(EM3), 67-94, 1959 (the beta-gamma
family; beta = 1/4, gamma = 1/2 is its constant-average-acceleration member).
K.-J. Bathe, *Finite Element Procedures*, Prentice Hall, 1996, Section 9.2.4
(the effective-stiffness form used here, constants a0..a5).
L. H. Thomas, "Elliptic problems in linear difference equations over a
network", Watson Scientific Computing Laboratory report, Columbia University,
1949 (the tridiagonal solve of each step).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from simulator import _aot
from simulator._kernel_layout import (
    BETA,
    BREATHING_POINTS,
    GAMMA,
    MESH_POINTS,
    N_SCALARS,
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
    P_CRACK_PH,
    P_CRACK_ROT,
    P_CRACK_STRESS,
    P_EPS,
    P_HUNT_A,
    P_HUNT_PH,
    P_HUNT_W,
    P_I0,
    P_I3,
    P_IC,
    P_ID,
    P_IE,
    P_IG,
    P_IP,
    P_JRIG,
    P_K0,
    P_K1,
    P_K2,
    P_K3,
    P_KC,
    P_KCMOD,
    P_KCORD,
    P_KCPH,
    P_KD0,
    P_KDO,
    P_KGOV,
    P_LOAD_ANGLE,
    P_OMEGA,
    P_RAMP,
    P_RAMP_TC,
    P_RG,
    P_RP,
    P_SIG_AX,
    P_SIG_B,
    P_TAU_PER_NM,
    P_TEETH,
    P_TEG,
    P_TEG_PH,
    P_TEP,
    P_TEP_PH,
    P_TLOAD,
    P_TLOAD_SPEED,
    P_TRIM,
    P_WD,
    TORQUE_POINTS,
)
from simulator.assembly import (
    COUPLING,
    CRANK_PHASE,
    CYLINDER_1,
    CYLINDER_2,
    DRIVEN,
    FLYWHEEL,
    GEAR,
    PINION,
    DrivetrainModel,
)

__all__ = [
    "BatchResult",
    "KernelInputs",
    "integrate_batch",
    "integrate_batch_states",
    "integrate_reference",
    "integrate_reference_states",
    "kernel_inputs",
]

@dataclass(frozen=True)
class KernelInputs:
    """Everything the kernel needs for one run, as plain arrays.

    Attributes
    ----------
    scalars : ndarray, shape (N_SCALARS,) = (56,)
        Inertias, stiffnesses, dampings, speed, and what the machine adds
        (the ``P_*`` indices of :mod:`simulator._kernel_layout`).
    torque1, torque2 : ndarray, shape (TORQUE_POINTS,)
        Cylinder torques over a 4 pi cycle of each cylinder's own crank angle,
        uniform on [0, 4 pi), N m.
    mesh : ndarray, shape (MESH_POINTS,)
        Km over one mesh period, uniform in phase on [0, 1), N/m.
    load_orders, load_amplitudes : ndarray
        Propeller-load harmonics k and amplitudes A_k (N m).
    breathing : ndarray, shape (BREATHING_POINTS,)
        Open fraction (0 closed ... 1 open) of a rotation-governed crack over
        one revolution of the driven shaft, uniform in angle on [0, 2 pi);
        read only when ``scalars[P_CRACK_ROT]`` is 1.
    """

    scalars: NDArray[np.float64]
    torque1: NDArray[np.float64]
    torque2: NDArray[np.float64]
    mesh: NDArray[np.float64]
    load_orders: NDArray[np.float64]
    load_amplitudes: NDArray[np.float64]
    breathing: NDArray[np.float64] = field(default_factory=lambda: np.zeros(BREATHING_POINTS))


def _uniform_cycle_table(model: DrivetrainModel, omega: float, firing: float, gas_model: str) -> NDArray[np.float64]:
    theta, torque = model.cylinder_torque_table(omega, firing=firing, gas_model=gas_model)
    grid = np.linspace(0.0, 4.0 * math.pi, TORQUE_POINTS, endpoint=False)
    return np.interp(grid, theta, torque, period=4.0 * math.pi)


def kernel_inputs(
    model: DrivetrainModel,
    speed_hz: float,
    *,
    firing: tuple[float, float] = (1.0, 1.0),
    gas_model: str = "motored",
) -> KernelInputs:
    """Build the kernel's arrays for ``model`` at crank speed ``speed_hz`` (Hz).

    Parameters
    ----------
    firing : (float, float)
        Combustion fraction of cylinders 1 and 2: 1 fires normally, 0 is a
        full misfire.
    gas_model : {"motored", "no-gas"}
        What remains of a misfiring cylinder's pressure: its motored curve
        (physical), or nothing — the paper removes Mp entirely.
    """
    p = model.params
    g, c, d = p.gearbox, p.crankshaft, p.damping
    omega = 2.0 * math.pi * speed_hz
    c01, c12, c23, c3p = model.shaft_dampings()
    assert model.crack is not None
    s = np.zeros(N_SCALARS)
    s[[P_I0, P_I3, P_IP, P_IG, P_IC, P_ID]] = [c.I0, c.I3, g.Ip, g.Ig, g.Ic, g.Id]
    s[P_IE], s[P_EPS] = model.kinematics.mean_inertia, model.kinematics.epsilon
    s[[P_K0, P_K1, P_K2, P_K3, P_KC]] = [c.K0, c.K1, c.K2, model.flywheel_pinion_stiffness, g.Kc]
    s[P_KD0], s[P_KDO] = model.crack.healthy, model.crack.open
    s[P_RP], s[P_RG] = model.rp, model.rg
    s[[P_C1, P_C2, P_C01, P_C12, P_C23, P_C3P]] = [d.C1, d.C2, c01, c12, c23, c3p]
    s[[P_CM, P_CC, P_CD]] = [model.mesh_damping, d.coupling_damping, d.driven_damping]
    s[P_OMEGA] = omega
    s[P_WD] = omega * model.ratio
    s[P_TEETH] = g.teeth_pinion
    s[P_KGOV], s[P_CGOV] = model.governor()
    s[P_ATTEMPTS] = 2.0
    s[P_JRIG] = model.reflected_inertia
    tables = [_uniform_cycle_table(model, omega, f, gas_model) for f in firing]
    mesh = model.mesh.at(np.linspace(0.0, 1.0, MESH_POINTS, endpoint=False))
    return KernelInputs(
        scalars=s, torque1=tables[0], torque2=tables[1], mesh=mesh,
        load_orders=np.asarray(p.load.harmonics, float),
        load_amplitudes=model.load_amplitudes(speed_hz),
    )


@dataclass(frozen=True)
class BatchResult:
    """States of a batch of integrations.

    Attributes
    ----------
    x, v : ndarray, shape (runs, kept, 8)
        Deviation (rad) and rate (rad/s) of every node.
    crack_open : ndarray of int8, shape (runs, kept)
        1 where the crack is open.
    mesh_state : ndarray of int8, shape (runs, kept)
        Mesh contact state: 1 drive flank, 0 out of mesh (inside the backlash), -1 coast flank.
    """

    x: NDArray[np.float64]
    v: NDArray[np.float64]
    crack_open: NDArray[np.int8]
    mesh_state: NDArray[np.int8]


def integrate_batch_states(
    inputs: list[KernelInputs],
    dt: float,
    n_steps: int,
    n_skip: int,
    x0: NDArray[np.float64],
    v0: NDArray[np.float64],
    *,
    progress: Callable[[float], None] | None = None,
) -> BatchResult:
    """As :func:`integrate_batch`, with the mesh contact state as well."""
    runs = len(inputs)
    kept = n_steps - n_skip
    out_x = np.empty((runs, kept, 8))
    out_v = np.empty((runs, kept, 8))
    out_open = np.empty((runs, kept), dtype=np.int8)
    out_mesh = np.empty((runs, kept), dtype=np.int8)
    counter = np.zeros((runs, 1), dtype=np.int64)

    def stack(name: str) -> NDArray[np.float64]:
        return np.ascontiguousarray(np.stack([getattr(k, name) for k in inputs]))

    args = (stack("scalars"), stack("torque1"), stack("torque2"), stack("mesh"), stack("load_orders"),
            stack("load_amplitudes"), stack("breathing"), dt, n_steps, n_skip, np.ascontiguousarray(x0),
            np.ascontiguousarray(v0), out_x, out_v, out_open, out_mesh, counter)
    if runs == 1 and progress is None:
        # One run in this thread: the ahead-of-time compiled kernel when it is there, which
        # spares the process numba's import and cache load (~0.5 s); same source, same numbers.
        if _aot.run_single(args):
            return BatchResult(out_x, out_v, out_open, out_mesh)
    from simulator import _kernel

    # One run goes to the serial kernel itself: the parallel layer (thread pool,
    # its cached gufunc) costs more to load and tear down than a run takes.
    target = _kernel.single if runs == 1 else _kernel.batch
    if progress is None:
        target(*args)
        return BatchResult(out_x, out_v, out_open, out_mesh)
    worker = threading.Thread(target=target, args=args, daemon=True)
    worker.start()
    total = float(runs * n_steps)
    while worker.is_alive():
        worker.join(0.1)
        progress(min(float(counter.sum()) / total, 1.0))
    progress(1.0)
    return BatchResult(out_x, out_v, out_open, out_mesh)



def integrate_batch(
    inputs: list[KernelInputs],
    dt: float,
    n_steps: int,
    n_skip: int,
    x0: NDArray[np.float64],
    v0: NDArray[np.float64],
    *,
    progress: Callable[[float], None] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
    """Run several independent integrations in parallel threads.

    Parameters
    ----------
    inputs : list of KernelInputs
        One per run (load harmonics must have the same count in every run).
    dt : float
        Time step, s.
    n_steps, n_skip : int
        Steps to take, and leading steps not stored.
    x0, v0 : ndarray, shape (runs, 8)
        Initial state, rad and rad/s.
    progress : callable, optional
        Called from this thread with the fraction of steps done (0-1) while
        the kernel runs in a worker thread (the kernel releases the GIL).

    Returns
    -------
    x, v : ndarray, shape (runs, n_steps - n_skip, 8)
    crack_open : ndarray, shape (runs, n_steps - n_skip)
    """
    r = integrate_batch_states(inputs, dt, n_steps, n_skip, x0, v0, progress=progress)
    return r.x, r.v, r.crack_open


def integrate_reference(
    model: DrivetrainModel,
    inputs: KernelInputs,
    dt: float,
    n_steps: int,
    x0: NDArray[np.float64],
    v0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
    """The same scheme as a plain per-step Python loop over dense matrices (oracle, baseline).

    Returns x, v of shape (n_steps, 8) and the crack state, for steps 1..n_steps.
    """
    s = inputs.scalars
    omega = s[P_OMEGA]
    assert model.crack is not None
    kd_closed, kd_open = model.crack.healthy, model.crack.open
    teeth = model.params.gearbox.teeth_pinion
    grid_t = np.linspace(0.0, 4.0 * math.pi, TORQUE_POINTS, endpoint=False)
    grid_m = np.linspace(0.0, 1.0, MESH_POINTS, endpoint=False)
    k_gov, c_gov = model.governor()

    def matrices(t: float, x: NDArray[np.float64], kd: float):
        crank1, crank2 = omega * t + x[CYLINDER_1], omega * t + x[CYLINDER_2]
        km = float(np.interp(((omega * t + x[4]) * teeth / (2.0 * math.pi)) % 1.0, grid_m, inputs.mesh, period=1.0))
        f = np.zeros(8)
        f[CYLINDER_1] = np.interp(crank1 % (4 * math.pi), grid_t, inputs.torque1, period=4 * math.pi)
        f[CYLINDER_2] = np.interp((crank2 + CRANK_PHASE[2]) % (4 * math.pi), grid_t, inputs.torque2,
                                  period=4 * math.pi)
        f[DRIVEN] = float(np.sum(inputs.load_amplitudes * np.sin(inputs.load_orders * s[P_WD] * t)))
        k, c = model.stiffness(km, kd), model.damping(omega, crank1, crank2)
        k[FLYWHEEL, FLYWHEEL] += k_gov
        c[FLYWHEEL, FLYWHEEL] += c_gov
        return np.diag(model.mass(crank1, crank2)), c, k, f

    a0c, a1c, a2c = 1 / (BETA * dt * dt), GAMMA / (BETA * dt), 1 / (BETA * dt)
    a3c, a4c, a5c = 1 / (2 * BETA) - 1, GAMMA / BETA - 1, dt * (GAMMA / (2 * BETA) - 1)
    x, v = x0.astype(float).copy(), v0.astype(float).copy()
    is_open = (x[DRIVEN] - x[COUPLING]) < 0
    mm, cc, kk, ff = matrices(0.0, x, kd_open if is_open else kd_closed)
    acc = np.linalg.solve(mm, ff - kk @ x - cc @ v)
    out_x = np.empty((n_steps, 8))
    out_v = np.empty((n_steps, 8))
    out_open = np.empty(n_steps, dtype=np.int8)
    for step in range(1, n_steps + 1):
        t = step * dt
        xp = x + dt * v + 0.5 * dt * dt * acc
        is_open = (xp[DRIVEN] - xp[COUPLING]) < 0
        for _ in range(2):
            mm, cc, kk, ff = matrices(t, xp, kd_open if is_open else kd_closed)
            rhs = ff + mm @ (a0c * x + a2c * v + a3c * acc) + cc @ (a1c * x + a4c * v + a5c * acc)
            xn = np.linalg.solve(kk + a0c * mm + a1c * cc, rhs)
            now_open = (xn[DRIVEN] - xn[COUPLING]) < 0
            if now_open == is_open or kd_open == kd_closed:
                break
            is_open = now_open
        a_new = a0c * (xn - x) - a2c * v - a3c * acc
        v = v + dt * ((1 - GAMMA) * acc + GAMMA * a_new)
        acc, x = a_new, xn
        out_x[step - 1], out_v[step - 1], out_open[step - 1] = x, v, is_open
    return out_x, out_v, out_open


# Over 80 lines on purpose: the test oracle, one closure over the run's scalars written apart from the kernel,
# to be read beside it step by step.
def integrate_reference_states(
    model: DrivetrainModel,
    inputs: KernelInputs,
    dt: float,
    n_steps: int,
    x0: NDArray[np.float64],
    v0: NDArray[np.float64],
) -> BatchResult:
    """The plain per-step loop over dense matrices with the machine of :mod:`simulator.machine` (oracle).

    The same scheme as the kernel, written independently of it on the dense
    M, C, K of :class:`DrivetrainModel`: mean load and governor trim, speed
    set point, backlash with the mesh's contact state, transmission error,
    coupling modulation, twist-sign, rotation-governed or stress-based crack. Slow; for tests.
    :func:`integrate_reference` (without the machine) stays the benchmark's baseline.

    Returns
    -------
    BatchResult
        With a leading run axis of length 1, steps 1..n_steps.
    """
    s = inputs.scalars
    omega, wd = float(s[P_OMEGA]), float(s[P_WD])
    assert model.crack is not None
    kd_closed, kd_open = model.crack.healthy, model.crack.open
    teeth = model.params.gearbox.teeth_pinion
    kc0 = model.params.gearbox.Kc
    grid_t = np.linspace(0.0, 4.0 * math.pi, TORQUE_POINTS, endpoint=False)
    grid_m = np.linspace(0.0, 1.0, MESH_POINTS, endpoint=False)
    grid_b = np.linspace(0.0, 2.0 * math.pi, inputs.breathing.size, endpoint=False)
    k_gov, c_gov = model.governor()
    rp, rg = model.rp, model.rg
    b = float(s[P_BACKLASH])
    rotating = s[P_CRACK_ROT] > 0.5
    stressed = s[P_CRACK_STRESS] > 0.5
    cm = model.mesh_damping
    d = model.params.damping

    def te(t: float, x: NDArray[np.float64]) -> tuple[float, float]:
        ap = omega * t + x[PINION] + s[P_TEP_PH]
        ag = wd * t - x[GEAR] + s[P_TEG_PH]
        return (float(s[P_TEP] * math.sin(ap) + s[P_TEG] * math.sin(ag)),
                float(s[P_TEP] * omega * math.cos(ap) + s[P_TEG] * wd * math.cos(ag)))

    def contact(t: float, x: NDArray[np.float64]) -> int:
        if b <= 0.0:
            return 1
        delta = rp * x[PINION] + rg * x[GEAR] - te(t, x)[0]
        return 1 if delta > b else (-1 if delta < -b else 0)

    def set_point(t: float) -> tuple[float, float, float, float]:
        a, w, ph, r, tc = s[P_HUNT_A], s[P_HUNT_W], s[P_HUNT_PH], s[P_RAMP], s[P_RAMP_TC]
        rel = r * (t - tc) + (a * math.sin(w * t + ph) if a else 0.0)
        ang = r * (0.5 * t * t - tc * t) + (a * (math.cos(ph) - math.cos(w * t + ph)) / w if a else 0.0)
        acc = r + (a * w * math.cos(w * t + ph) if a else 0.0)
        return omega * ang, omega * rel, omega * acc, rel

    def breathing(x: NDArray[np.float64], t: float) -> float:
        psi = (wd * t - x[DRIVEN] + s[P_CRACK_PH]) % (2.0 * math.pi)
        return float(np.interp(psi, grid_b, inputs.breathing, period=2.0 * math.pi))

    def crack_stress(t: float, x: NDArray[np.float64], crack_open: bool) -> float:
        """Normal stress on the slant crack plane at the crack mouth, Pa (sigma_ax/2 - sigma_b cos psi/2 + tau)."""
        psi = wd * t - x[DRIVEN] + s[P_CRACK_PH]
        torque = (kd_open if crack_open else kd_closed) * (x[COUPLING] - x[DRIVEN])
        return float(0.5 * s[P_SIG_AX] - 0.5 * s[P_SIG_B] * math.cos(psi) + s[P_TAU_PER_NM] * torque)

    def matrices(t: float, x: NDArray[np.float64], crack_open: bool, state: int) -> tuple[
            NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        crank1, crank2 = omega * t + x[CYLINDER_1], omega * t + x[CYLINDER_2]
        km = float(np.interp(((omega * t + x[PINION]) * teeth / (2.0 * math.pi)) % 1.0, grid_m, inputs.mesh,
                             period=1.0))
        if state == 0:
            km = 0.0
        if rotating:
            kd = kd_closed - breathing(x, t) * (kd_closed - kd_open)
        else:
            kd = kd_open if crack_open else kd_closed
        f = np.zeros(8)
        f[CYLINDER_1] = np.interp(crank1 % (4 * math.pi), grid_t, inputs.torque1, period=4 * math.pi)
        f[CYLINDER_2] = np.interp((crank2 + CRANK_PHASE[2]) % (4 * math.pi), grid_t, inputs.torque2,
                                  period=4 * math.pi)
        angle = wd * t - x[DRIVEN] if s[P_LOAD_ANGLE] > 0.5 else wd * t
        load = float(np.sum(inputs.load_amplitudes * np.sin(inputs.load_orders * angle)))
        ref_ang, ref_rate, ref_acc, rel = set_point(t)
        extra = s[P_TLOAD] * ((1.0 + rel) ** 2 - 1.0) if s[P_TLOAD_SPEED] > 0.5 else 0.0
        f[DRIVEN] = load + s[P_TLOAD] + extra
        f[FLYWHEEL] = (s[P_TRIM] + k_gov * ref_ang + (c_gov + d.C1 + d.C2) * ref_rate
                       + model.reflected_inertia * ref_acc + wd / omega * extra)
        k, c = model.stiffness(km, kd), model.damping(omega, crank1, crank2)
        dkc = kc0 * s[P_KCMOD] * math.cos(s[P_KCORD] * (wd * t - x[COUPLING]) + s[P_KCPH])
        k[GEAR, GEAR] += dkc
        k[COUPLING, COUPLING] += dkc
        k[GEAR, COUPLING] -= dkc
        k[COUPLING, GEAR] -= dkc
        c_mesh = cm if state != 0 else 0.0
        if state == 0:
            c[PINION, PINION] -= cm * rp * rp
            c[PINION, GEAR] -= cm * rp * rg
            c[GEAR, PINION] -= cm * rp * rg
            c[GEAR, GEAR] -= cm * rg * rg
        e, e_dot = te(t, x)
        offset = e + state * b if state != 0 else 0.0
        f[PINION] = km * rp * offset + c_mesh * rp * e_dot
        f[GEAR] = km * rg * offset + c_mesh * rg * e_dot
        k[FLYWHEEL, FLYWHEEL] += k_gov
        c[FLYWHEEL, FLYWHEEL] += c_gov
        return np.diag(model.mass(crank1, crank2)), c, k, f

    def opened(t: float, x: NDArray[np.float64], crack_open: bool) -> bool:
        if rotating:
            return breathing(x, t) > 0.5
        if stressed:
            return crack_stress(t, x, crack_open) > 0.0
        return bool((x[DRIVEN] - x[COUPLING]) < 0)

    a0c, a1c, a2c = 1 / (BETA * dt * dt), GAMMA / (BETA * dt), 1 / (BETA * dt)
    a3c, a4c, a5c = 1 / (2 * BETA) - 1, GAMMA / BETA - 1, dt * (GAMMA / (2 * BETA) - 1)
    x, v = x0.astype(float).copy(), v0.astype(float).copy()
    is_open = opened(0.0, x, False) if stressed else bool((x[DRIVEN] - x[COUPLING]) < 0)
    mm, cc, kk, ff = matrices(0.0, x, is_open, contact(0.0, x))
    acc = np.linalg.solve(mm, ff - kk @ x - cc @ v)
    out_x = np.empty((n_steps, 8))
    out_v = np.empty((n_steps, 8))
    out_open = np.empty(n_steps, dtype=np.int8)
    out_mesh = np.empty(n_steps, dtype=np.int8)
    for step in range(1, n_steps + 1):
        t = step * dt
        xp = x + dt * v + 0.5 * dt * dt * acc
        is_open = opened(t, xp, is_open)
        state = contact(t, xp)
        for _ in range(int(s[P_ATTEMPTS])):
            mm, cc, kk, ff = matrices(t, xp, is_open, state)
            rhs = ff + mm @ (a0c * x + a2c * v + a3c * acc) + cc @ (a1c * x + a4c * v + a5c * acc)
            xn = np.asarray(np.linalg.solve(kk + a0c * mm + a1c * cc, rhs), dtype=np.float64)
            now_open = is_open if rotating else opened(t, xn, is_open)
            now_state = contact(t, xn)
            if (now_open == is_open or kd_open == kd_closed) and now_state == state:
                break
            is_open, state = now_open, now_state
        a_new = a0c * (xn - x) - a2c * v - a3c * acc
        v = v + dt * ((1 - GAMMA) * acc + GAMMA * a_new)
        acc, x = a_new, xn
        out_x[step - 1], out_v[step - 1], out_open[step - 1], out_mesh[step - 1] = x, v, is_open, state
    return BatchResult(out_x[None], out_v[None], out_open[None], out_mesh[None])
