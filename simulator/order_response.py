"""Steady order response of the time-averaged linear drivetrain (harmonic balance), fast enough to fit.

The IAS phasor of a node at engine harmonic h (order h/2 of the crank speed f)
solves ``(K - w^2 M + i w C) x = F_h`` with the time-averaged M, C, K of
:func:`simulator.response.mean_matrices` (mean cylinder inertia, mean mesh
stiffness, healthy driven shaft, governor) and ``w = h pi f``; the IAS is
``i w x`` (deg/s after conversion, gear-side nodes in their own sense of
rotation). The propeller-load lines ``k f_driven`` solve the same system
driven at the driven shaft.

What makes it cheap enough for a least-squares fit of a machine's parameters
(:mod:`service.pipeline.calibration`): the cylinder torques are linear in the
gas pressure, and the pressure's combustion part is ``scale x (fired - motored)``
(:mod:`simulator.pressure`), so the force phasors of any gas-torque scale are
``F_motored + (scale / scale0) (F_fired - F_motored)`` from one tabulation at the
starting scale ``scale0`` (:class:`OrderExcitation`); likewise the load lines
are proportional to the load amplitudes. Only the 8 x 8 solves depend on the
inertias, stiffnesses and damping.

This is the linear, time-averaged picture: the variable cylinder inertia's
parametric terms, the mesh stiffness variation and the sensor chain are left
out, and a fit corrects for them with the time-domain response through the
sensor chain (output space mapping, :mod:`service.pipeline.calibration`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from simulator.assembly import DRIVEN, GEAR, NODE_NAMES, DrivetrainModel
from simulator.response import Condition, engine_force_phasors, mean_matrices

__all__ = ["OrderExcitation", "mean_matrices", "order_excitation", "order_phasors"]


@dataclass(frozen=True)
class OrderExcitation:
    """Force phasors of one speed, split into the parts a fit scales.

    Attributes
    ----------
    speed_hz : float
        Crank speed f, Hz.
    harmonics : tuple of int
        Engine harmonics h (order h/2).
    motored : ndarray, complex, shape (len(harmonics), 8)
        Cylinder torques without combustion (inertia, reciprocating and motored gas torque), N m.
    combustion : ndarray, complex, shape (len(harmonics), 8)
        Combustion part at the tabulation's gas-torque scale ``scale0``, N m.
    scale0 : float
        Gas-torque scale (``pressure.scale``) the combustion part was tabulated at.
    load_orders : tuple of float
        Propeller-load harmonics k (lines at k f_driven).
    load_nm : ndarray, shape (len(load_orders),)
        Their amplitudes at this speed for the tabulation's load, N m.
    ratio : float
        f_driven / f.
    """

    speed_hz: float
    harmonics: tuple[int, ...]
    motored: NDArray[np.complex128]
    combustion: NDArray[np.complex128]
    scale0: float
    load_orders: tuple[float, ...]
    load_nm: NDArray[np.float64]
    ratio: float


def order_excitation(model: DrivetrainModel, speed_hz: float, harmonics: Sequence[int]) -> OrderExcitation:
    """Tabulate the force phasors of ``model`` at ``speed_hz`` (Hz) for engine ``harmonics``.

    Both cylinders fire equally (no imbalance, no misfire); ``model.params.pressure.scale``
    must be positive (the combustion part is tabulated at it).
    """
    scale0 = float(model.params.pressure.scale)
    if not scale0 > 0.0:
        raise ValueError(f"the gas-torque scale must be positive to tabulate its combustion part, got {scale0}")
    hs = [int(h) for h in harmonics]
    fired = engine_force_phasors(model, Condition(speed_hz), hs)
    motored = engine_force_phasors(model, Condition(speed_hz, misfire_cylinder=1, misfire_fraction=1.0), hs)
    # a misfire of cylinder 1 leaves cylinder 2 firing: take cylinder 2's motored part from a cylinder-2 misfire
    motored2 = engine_force_phasors(model, Condition(speed_hz, misfire_cylinder=2, misfire_fraction=1.0), hs)
    motored[:, 2] = motored2[:, 2]
    return OrderExcitation(speed_hz=float(speed_hz), harmonics=tuple(hs), motored=motored,
                           combustion=fired - motored, scale0=scale0,
                           load_orders=tuple(float(k) for k in model.params.load.harmonics),
                           load_nm=np.asarray(model.load_amplitudes(speed_hz), float), ratio=model.ratio)


def order_phasors(
    matrices: tuple[NDArray[np.float64], ...],
    excitation: OrderExcitation,
    node: str,
    *,
    scale: float | None = None,
    load_factor: float = 1.0,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """IAS phasors (deg/s, complex) of ``node`` at the engine harmonics and the load lines.

    Parameters
    ----------
    matrices : tuple of ndarray
        Mean M (diagonal), C, K of the drivetrain (:func:`simulator.response.mean_matrices`):
        its inertias, stiffnesses and damping.
    excitation : OrderExcitation
        Force phasors tabulated by :func:`order_excitation` (possibly for another model of
        the same engine: only the cylinder torques are taken from it).
    node : str
        Node name (``flywheel``, ``driven``, ...).
    scale : float, optional
        Gas-torque scale; default the tabulation's.
    load_factor : float
        Multiplies the tabulated load amplitudes.

    Returns
    -------
    engine, load : ndarray, complex
        Phasors ``z`` of the IAS ``Re(z exp(i w t))`` at each engine harmonic and each load line.
    """
    i = NODE_NAMES.index(node)
    sign = -1.0 if i >= GEAR else 1.0
    m, c, k = matrices
    s = excitation.scale0 if scale is None else float(scale)
    forces = excitation.motored + (s / excitation.scale0) * excitation.combustion
    omega = 2.0 * math.pi * excitation.speed_hz
    ws = 0.5 * omega * np.asarray(excitation.harmonics, float)
    engine = np.empty(len(ws), complex)
    for j, w in enumerate(ws):
        x = np.linalg.solve(k - w * w * m + 1j * w * c, forces[j])
        engine[j] = sign * math.degrees(1.0) * 1j * w * x[i]
    load = np.empty(len(excitation.load_orders), complex)
    wd = omega * excitation.ratio
    for j, (order, a) in enumerate(zip(excitation.load_orders, excitation.load_nm, strict=True)):
        w = order * wd
        f = np.zeros(8, complex)
        f[DRIVEN] = -1j * a * load_factor  # a sin(w t) = Re(-i a e^{i w t})
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        load[j] = sign * math.degrees(1.0) * 1j * w * x[i]
    return engine, load
