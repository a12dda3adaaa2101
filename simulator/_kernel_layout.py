"""Layout of the Newmark kernel's inputs: scheme constants, table sizes and the scalar vector's indices.

Shared by the kernel (:mod:`simulator._kernel`), the code that fills its inputs
(:mod:`simulator.newmark`, :mod:`simulator.machine`) and the ahead-of-time build
(:mod:`simulator._aot`), so that none of them imports another to learn it.
Numba freezes these integers into the compiled kernel.
"""

from __future__ import annotations

__all__ = [
    "BETA",
    "BREATHING_POINTS",
    "GAMMA",
    "MESH_POINTS",
    "N_SCALARS",
    "TORQUE_POINTS",
]

#: Newmark's constants: average acceleration (beta = 1/4, gamma = 1/2).
BETA = 0.25
GAMMA = 0.5
#: Uniform table sizes handed to the kernel.
TORQUE_POINTS = 7200
MESH_POINTS = 4096
#: Points of the breathing table over one driven-shaft revolution.
BREATHING_POINTS = 4096

# Indices into the scalar parameter vector of the kernel: inertias, stiffnesses, dampings, speed.
(P_I0, P_I3, P_IP, P_IG, P_IC, P_ID, P_IE, P_EPS, P_K0, P_K1, P_K2, P_K3, P_KC, P_KD0, P_KDO,
 P_RP, P_RG, P_C1, P_C2, P_C01, P_C12, P_C23, P_C3P, P_CM, P_CC, P_CD, P_OMEGA, P_WD, P_TEETH,
 P_KGOV, P_CGOV) = range(31)
# The machine as it runs (simulator.machine); zero leaves the kernel as it was.
(P_TLOAD, P_TRIM, P_BACKLASH, P_TEP, P_TEP_PH, P_TEG, P_TEG_PH, P_KCMOD, P_KCORD, P_KCPH,
 P_CRACK_ROT, P_CRACK_PH, P_HUNT_A, P_HUNT_W, P_HUNT_PH, P_RAMP, P_RAMP_TC, P_JRIG, P_ATTEMPTS,
 P_LOAD_ANGLE, P_TLOAD_SPEED) = range(31, 52)
# Stress-based breathing of the slant crack (simulator.machine): flag; normal stress on the crack
# plane from the axial thrust (Pa, uniform) and the bending amplitude at the crack mouth (Pa); shear
# stress at the surface per N m of shaft torque (Pa/(N m)).
(P_CRACK_STRESS, P_SIG_AX, P_SIG_B, P_TAU_PER_NM) = range(52, 56)
#: Length of the scalar vector.
N_SCALARS = 56
