"""The compiled Newmark kernel of :mod:`simulator.newmark` (numba source).

:func:`integrate_kernel` takes one run of the 8-DOF drivetrain through the
average-acceleration Newmark scheme described in :mod:`simulator.newmark`
(the step, the within-step resolution of the crack's and the mesh's states,
the machine's options); :func:`batch` runs several in numba's parallel
threads, :func:`single` one without them. The arrays are those of
:class:`simulator.newmark.KernelInputs`, stacked with a leading run axis.

Its layout (scalar indices, table sizes, Newmark's constants) comes from
:mod:`simulator._kernel_layout`, so that this module imports nothing of the
package that imports it.

This module and :mod:`simulator._encoder_kernel` (the sensor synthesis) are the only
ones of the package that import numba, and only :mod:`simulator.newmark` imports this
one, when a run needs the JIT: a single run
without a progress callback takes the ahead-of-time compiled copy of
:func:`integrate_kernel` (:mod:`simulator._aot`, built from this source) and
never loads numba, whose import and cache load cost a process ~0.5 s.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from simulator._kernel_layout import (
    BETA,
    GAMMA,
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
)
from simulator.assembly import COUPLING, DRIVEN

__all__ = ["batch", "integrate_kernel", "single"]


@numba.njit(cache=True, inline="always")
def _lookup(table: NDArray[np.float64], x: float, period: float) -> float:
    n = table.shape[0]
    u = (x / period) % 1.0 * n
    i = int(u)
    w = u - i
    if i >= n:
        i = n - 1
        w = 0.0
    j = i + 1 if i + 1 < n else 0
    return table[i] * (1.0 - w) + table[j] * w


@numba.njit(cache=True, inline="always")
def _transmission_error(s: NDArray[np.float64], t: float, x: NDArray[np.float64]) -> tuple[float, float]:
    """Transmission error of pinion and gear eccentricity along the line of action (m) and its rate (m/s)."""
    if s[P_TEP] == 0.0 and s[P_TEG] == 0.0:
        return 0.0, 0.0
    omega, wd = s[P_OMEGA], s[P_WD]
    ap = omega * t + x[4] + s[P_TEP_PH]
    ag = wd * t - x[5] + s[P_TEG_PH]
    te = s[P_TEP] * math.sin(ap) + s[P_TEG] * math.sin(ag)
    te_dot = s[P_TEP] * omega * math.cos(ap) + s[P_TEG] * wd * math.cos(ag)
    return te, te_dot


@numba.njit(cache=True, inline="always")
def _mesh_state(s: NDArray[np.float64], t: float, x: NDArray[np.float64]) -> int:
    """Contact state of the mesh: 1 drive flank, 0 inside the backlash, -1 coast flank (1 without backlash)."""
    b = s[P_BACKLASH]
    if b <= 0.0:
        return 1
    te, _ = _transmission_error(s, t, x)
    delta = s[P_RP] * x[4] + s[P_RG] * x[5] - te
    if delta > b:
        return 1
    if delta < -b:
        return -1
    return 0


@numba.njit(cache=True, inline="always")
def _speed_reference(s: NDArray[np.float64], t: float) -> tuple[float, float, float, float]:
    """Set-point deviation of the rigid-body rotation: angle (rad), rate (rad/s), acceleration, relative speed."""
    a, r = s[P_HUNT_A], s[P_RAMP]
    if a == 0.0 and r == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    omega, w, ph, tc = s[P_OMEGA], s[P_HUNT_W], s[P_HUNT_PH], s[P_RAMP_TC]
    rel = r * (t - tc)
    ang = r * (0.5 * t * t - tc * t)
    acc = r
    if a != 0.0:
        rel += a * math.sin(w * t + ph)
        ang += a * (math.cos(ph) - math.cos(w * t + ph)) / w
        acc += a * w * math.cos(w * t + ph)
    return omega * ang, omega * rel, omega * acc, rel


@numba.njit(cache=True, inline="always")
def _crack_normal_stress(s: NDArray[np.float64], t: float, x: NDArray[np.float64], crack_open: bool) -> float:
    """Normal stress on the 45-degree crack plane at the crack mouth, Pa (the crack opens where it is > 0).

    ``sigma_n = sigma_ax / 2 - sigma_b cos(psi) / 2 + tau``: the axial and bending stresses
    resolved on the slant plane, psi the crack's angle from the bending's compression side, and the
    torsional shear ``tau`` of the torque the shaft carries, ``Kd (phi_c - phi_d)``, with the
    stiffness of the state ``crack_open`` (the twist that opens the paper's crack is positive here).
    """
    psi = s[P_WD] * t - x[DRIVEN] + s[P_CRACK_PH]
    kd = s[P_KDO] if crack_open else s[P_KD0]
    tau = s[P_TAU_PER_NM] * kd * (x[COUPLING] - x[DRIVEN])
    return 0.5 * s[P_SIG_AX] - 0.5 * s[P_SIG_B] * math.cos(psi) + tau


# Over 80 lines on purpose: numba-compiled; one pass fills the diagonal M, tridiagonal K and C and T of a step
# from the scalars of _kernel_layout, read in the order the oracle (newmark) reads them.
@numba.njit(cache=True)
def _assemble(s, t, x, torque1, torque2, mesh, load_k, load_a, breathing, crack_open, mesh_state, plain,
              m, kdiag, koff, cdiag, coff, f):
    """Fill diagonal M, tridiagonal K and C, and T at time t for predicted state x.

    ``crack_open`` is the twist-sign crack's state, ``mesh_state`` the mesh contact state
    (see :func:`_mesh_state`); ``plain`` skips the machine (:func:`_is_plain`).
    """
    omega = s[P_OMEGA]
    wd = s[P_WD]
    th1 = omega * t + x[1]
    th2 = omega * t + x[2] + math.pi
    ie, eps = s[P_IE], s[P_EPS]
    m[0] = s[P_I0]
    m[1] = ie * (1.0 - eps * math.cos(2.0 * th1))
    m[2] = ie * (1.0 - eps * math.cos(2.0 * th2))
    m[3] = s[P_I3]
    m[4] = s[P_IP]
    m[5] = s[P_IG]
    m[6] = s[P_IC]
    m[7] = s[P_ID]
    km = _lookup(mesh, (omega * t + x[4]) * s[P_TEETH] / (2.0 * math.pi), 1.0)
    kd = s[P_KDO] if crack_open else s[P_KD0]
    kc = s[P_KC]
    if not plain:
        if mesh_state == 0:
            km = 0.0
        if s[P_CRACK_ROT] > 0.5:
            beta = _lookup(breathing, wd * t - x[7] + s[P_CRACK_PH], 2.0 * math.pi)
            kd = s[P_KD0] - beta * (s[P_KD0] - s[P_KDO])
        if s[P_KCMOD] != 0.0:
            kc = kc * (1.0 + s[P_KCMOD] * math.cos(s[P_KCORD] * (wd * t - x[6]) + s[P_KCPH]))
    rp, rg = s[P_RP], s[P_RG]
    for i in range(8):
        kdiag[i] = 0.0
        cdiag[i] = 0.0
        f[i] = 0.0
    springs = (s[P_K0], s[P_K1], s[P_K2], s[P_K3])
    dampers = (s[P_C01], s[P_C12], s[P_C23], s[P_C3P])
    for i in range(4):
        kdiag[i] += springs[i]
        kdiag[i + 1] += springs[i]
        koff[i] = -springs[i]
        cdiag[i] += dampers[i]
        cdiag[i + 1] += dampers[i]
        coff[i] = -dampers[i]
    kdiag[4] += km * rp * rp
    kdiag[5] += km * rg * rg
    koff[4] = km * rp * rg
    cm = s[P_CM] if mesh_state != 0 else 0.0
    cdiag[4] += cm * rp * rp
    cdiag[5] += cm * rg * rg
    coff[4] = cm * rp * rg
    kdiag[5] += kc
    kdiag[6] += kc
    koff[5] = -kc
    cdiag[5] += s[P_CC]
    cdiag[6] += s[P_CC]
    coff[5] = -s[P_CC]
    kdiag[6] += kd
    kdiag[7] += kd
    koff[6] = -kd
    cdiag[6] += s[P_CD]
    cdiag[7] += s[P_CD]
    coff[6] = -s[P_CD]
    kdiag[3] += s[P_KGOV]
    cdiag[3] += s[P_CGOV]
    two_ie_eps_omega = 2.0 * ie * eps * omega
    cdiag[1] += s[P_C1] + two_ie_eps_omega * math.sin(2.0 * th1)
    cdiag[2] += s[P_C2] + two_ie_eps_omega * math.sin(2.0 * th2)
    f[1] = _lookup(torque1, th1, 4.0 * math.pi)
    f[2] = _lookup(torque2, th2, 4.0 * math.pi)
    tl = 0.0
    if plain:
        for k in range(load_k.shape[0]):
            tl += load_a[k] * math.sin(load_k[k] * wd * t)
        f[7] = tl
        return
    if s[P_LOAD_ANGLE] > 0.5:
        for k in range(load_k.shape[0]):
            tl += load_a[k] * math.sin(load_k[k] * (wd * t - x[7]))
    else:
        for k in range(load_k.shape[0]):
            tl += load_a[k] * math.sin(load_k[k] * wd * t)
    ref_ang, ref_rate, ref_acc, rel = _speed_reference(s, t)
    mean_load = s[P_TLOAD]
    extra = 0.0
    if s[P_TLOAD_SPEED] > 0.5:
        extra = mean_load * ((1.0 + rel) ** 2 - 1.0)
    f[7] = tl + mean_load + extra
    # governor: spring and damper toward the set point, feed-forward of the rigid-body inertia and
    # absolute (cylinder) damping torques and of the propeller law's speed dependence
    f[3] = (s[P_TRIM] + s[P_KGOV] * ref_ang + (s[P_CGOV] + s[P_C1] + s[P_C2]) * ref_rate + s[P_JRIG] * ref_acc
            + s[P_WD] / omega * extra)
    if s[P_BACKLASH] > 0.0 or s[P_TEP] != 0.0 or s[P_TEG] != 0.0:
        te, te_dot = _transmission_error(s, t, x)
        offset = te + mesh_state * s[P_BACKLASH] if mesh_state != 0 else 0.0
        f[4] = km * rp * offset + cm * rp * te_dot
        f[5] = km * rg * offset + cm * rg * te_dot


@numba.njit(cache=True)
def _is_plain(s: NDArray[np.float64]) -> bool:
    """True when every option of the machine is off (the kernel as it was)."""
    for i in (P_TLOAD, P_TRIM, P_BACKLASH, P_TEP, P_TEG, P_KCMOD, P_CRACK_ROT, P_HUNT_A, P_RAMP, P_LOAD_ANGLE,
              P_TLOAD_SPEED, P_CRACK_STRESS):
        if s[i] != 0.0:
            return False
    return True


@numba.njit(cache=True)
def _tridiag_matvec(diag, off, x, out):
    n = diag.shape[0]
    for i in range(n):
        v = diag[i] * x[i]
        if i > 0:
            v += off[i - 1] * x[i - 1]
        if i < n - 1:
            v += off[i] * x[i + 1]
        out[i] = v


@numba.njit(cache=True)
def _thomas(diag, off, rhs, work, out):
    """Solve a symmetric tridiagonal system (diag, off) x = rhs."""
    n = diag.shape[0]
    c = work
    c[0] = off[0] / diag[0]
    out[0] = rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - off[i - 1] * c[i - 1]
        if i < n - 1:
            c[i] = off[i] / denom
        out[i] = (rhs[i] - off[i - 1] * out[i - 1]) / denom
    for i in range(n - 2, -1, -1):
        out[i] -= c[i] * out[i + 1]


# Over 80 lines on purpose: the numba-compiled step loop (also compiled ahead of time, _aot); kept as one
# function, step by step beside the oracle it is tested against bit for bit.
@numba.njit(cache=True, nogil=True)
def integrate_kernel(s, torque1, torque2, mesh, load_k, load_a, breathing, dt, n_steps, n_skip, x0, v0,
                     out_x, out_v, out_open, out_mesh, progress):
    """Integrate ``n_steps`` Newmark steps from (x0, v0) at t = 0.

    Steps after the first ``n_skip`` are written to ``out_x``, ``out_v``
    (rad, rad/s; shape (n_steps - n_skip, 8)), ``out_open`` (1 where the
    crack is open) and ``out_mesh`` (mesh contact state: 1 drive flank, 0 out
    of mesh, -1 coast flank). ``progress[0]`` is advanced every 1000 steps, so
    that a caller in another thread can report progress.
    """
    n = 8
    a0c = 1.0 / (BETA * dt * dt)
    a1c = GAMMA / (BETA * dt)
    a2c = 1.0 / (BETA * dt)
    a3c = 1.0 / (2.0 * BETA) - 1.0
    a4c = GAMMA / BETA - 1.0
    a5c = dt * (GAMMA / (2.0 * BETA) - 1.0)
    m = np.empty(n)
    kdiag = np.empty(n)
    koff = np.empty(n - 1)
    cdiag = np.empty(n)
    coff = np.empty(n - 1)
    f = np.empty(n)
    tmp = np.empty(n)
    tmp2 = np.empty(n)
    work = np.empty(n)
    rhs = np.empty(n)
    ediag = np.empty(n)
    eoff = np.empty(n - 1)
    xp = np.empty(n)
    xn = np.empty(n)
    x = x0.copy()
    v = v0.copy()
    acc = np.empty(n)
    kd_closed, kd_open = s[P_KD0], s[P_KDO]
    rotating = s[P_CRACK_ROT] > 0.5
    stressed = s[P_CRACK_STRESS] > 0.5
    plain = _is_plain(s)
    attempts = int(s[P_ATTEMPTS])
    wd = s[P_WD]
    # Initial acceleration from the equation of motion.
    is_open = (x[DRIVEN] - x[COUPLING]) < 0.0
    if stressed:
        is_open = _crack_normal_stress(s, 0.0, x, False) > 0.0
    state = _mesh_state(s, 0.0, x)
    _assemble(s, 0.0, x, torque1, torque2, mesh, load_k, load_a, breathing, is_open, state, plain,
              m, kdiag, koff, cdiag, coff, f)
    _tridiag_matvec(kdiag, koff, x, tmp)
    _tridiag_matvec(cdiag, coff, v, tmp2)
    for i in range(n):
        acc[i] = (f[i] - tmp[i] - tmp2[i]) / m[i]
    for step in range(1, n_steps + 1):
        t = step * dt
        for i in range(n):
            xp[i] = x[i] + dt * v[i] + 0.5 * dt * dt * acc[i]
        if rotating:
            is_open = _lookup(breathing, wd * t - xp[DRIVEN] + s[P_CRACK_PH], 2.0 * math.pi) > 0.5
        elif stressed:
            is_open = _crack_normal_stress(s, t, xp, is_open) > 0.0
        else:
            is_open = (xp[DRIVEN] - xp[COUPLING]) < 0.0
        state = 1 if plain else _mesh_state(s, t, xp)
        for _attempt in range(attempts):
            _assemble(s, t, xp, torque1, torque2, mesh, load_k, load_a, breathing, is_open, state, plain,
                      m, kdiag, koff, cdiag, coff, f)
            for i in range(n):
                tmp[i] = a1c * x[i] + a4c * v[i] + a5c * acc[i]
            _tridiag_matvec(cdiag, coff, tmp, tmp2)
            for i in range(n):
                rhs[i] = f[i] + m[i] * (a0c * x[i] + a2c * v[i] + a3c * acc[i]) + tmp2[i]
                ediag[i] = kdiag[i] + a0c * m[i] + a1c * cdiag[i]
            for i in range(n - 1):
                eoff[i] = koff[i] + a1c * coff[i]
            _thomas(ediag, eoff, rhs, work, xn)
            if rotating:
                now_open = is_open
            elif stressed:
                now_open = _crack_normal_stress(s, t, xn, is_open) > 0.0
            else:
                now_open = (xn[DRIVEN] - xn[COUPLING]) < 0.0
            now_state = 1 if plain else _mesh_state(s, t, xn)
            if (now_open == is_open or kd_open == kd_closed) and now_state == state:
                break
            is_open = now_open
            state = now_state
        for i in range(n):
            a_new = a0c * (xn[i] - x[i]) - a2c * v[i] - a3c * acc[i]
            v[i] = v[i] + dt * ((1.0 - GAMMA) * acc[i] + GAMMA * a_new)
            acc[i] = a_new
            x[i] = xn[i]
        if step % 1000 == 0:
            progress[0] += 1000
        if step > n_skip:
            j = step - n_skip - 1
            for i in range(n):
                out_x[j, i] = x[i]
                out_v[j, i] = v[i]
            out_open[j] = 1 if is_open else 0
            out_mesh[j] = state


@numba.njit(cache=True, parallel=True, nogil=True)
def batch(s, torque1, torque2, mesh, load_k, load_a, breathing, dt, n_steps, n_skip, x0, v0,
           out_x, out_v, out_open, out_mesh, progress):
    for r in numba.prange(s.shape[0]):
        integrate_kernel(s[r], torque1[r], torque2[r], mesh[r], load_k[r], load_a[r], breathing[r], dt, n_steps,
                         n_skip, x0[r], v0[r], out_x[r], out_v[r], out_open[r], out_mesh[r], progress[r])


def single(s: NDArray[np.float64], torque1: NDArray[np.float64], torque2: NDArray[np.float64],
            mesh: NDArray[np.float64], load_k: NDArray[np.float64], load_a: NDArray[np.float64],
            breathing: NDArray[np.float64], dt: float, n_steps: int, n_skip: int, x0: NDArray[np.float64],
            v0: NDArray[np.float64], out_x: NDArray[np.float64], out_v: NDArray[np.float64],
            out_open: NDArray[np.int8], out_mesh: NDArray[np.int8], progress: NDArray[np.int64]) -> None:
    """:func:`batch` for one run, without numba's parallel layer (same kernel, same numbers)."""
    integrate_kernel(s[0], torque1[0], torque2[0], mesh[0], load_k[0], load_a[0], breathing[0], dt, n_steps,
                     n_skip, x0[0], v0[0], out_x[0], out_v[0], out_open[0], out_mesh[0], progress[0])
