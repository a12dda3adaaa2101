"""Natural frequencies of the time-varying system (paper Section 3.1.1, Table 5).

``|K - omega^2 M| = 0`` is solved at every point of one period of the
time-varying matrices, and each mode's minimum and maximum over the period
are reported, for:

- the crankshaft system: top-left 4 x 4 of K and M with K3 = 0 (M varies
  with 2 theta through the cylinder inertia, K is constant);
- the gearbox system: bottom-right 4 x 4 with K3 = 0 (K varies with the mesh
  stiffness, M is constant);
- the coupled system: the full 8 x 8, over half a crank revolution, which
  holds both a period of the inertia (pi) and Np/2 mesh periods.

Modes are numbered in ascending order, the rigid-body mode (0 Hz) first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from plaindata import PlainData
from simulator.assembly import DrivetrainModel

__all__ = ["ModalResult", "ModeRange", "modal_analysis", "natural_frequencies"]

#: Relative size below which an eigenvalue is the rigid-body mode's round-off.
_ROUNDOFF = 1e-12


@dataclass(frozen=True)
class ModeRange(PlainData):
    """Range of one natural frequency over a period of the matrices."""

    PLAIN_WHAT = "mode range"

    mode: int
    min_hz: float
    max_hz: float


@dataclass(frozen=True)
class ModalResult(PlainData):
    """Natural-frequency ranges of the three systems of paper Table 5."""

    PLAIN_WHAT = "modal result"

    crankshaft: list[ModeRange]
    gearbox: list[ModeRange]
    coupled: list[ModeRange]


def natural_frequencies(mass_diag: NDArray[np.float64], stiffness: NDArray[np.float64]) -> NDArray[np.float64]:
    """Natural frequencies (Hz, ascending) of ``K phi = omega^2 diag(m) phi``.

    Symmetric scaling ``M^-1/2 K M^-1/2`` keeps the problem a standard
    symmetric one; the rigid-body eigenvalue (round-off of either sign) is
    reported as 0 Hz.
    """
    return _batched_frequencies(np.asarray(mass_diag, float), np.asarray(stiffness, float))


def _ranges(freqs: NDArray[np.float64]) -> list[ModeRange]:
    return [
        ModeRange(mode=i + 1, min_hz=float(freqs[:, i].min()), max_hz=float(freqs[:, i].max()))
        for i in range(freqs.shape[1])
    ]


def _batched_frequencies(mass: NDArray[np.float64], stiffness: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vectorised :func:`natural_frequencies` over a leading batch axis."""
    s = 1.0 / np.sqrt(mass)
    lam = np.linalg.eigvalsh(stiffness * s[..., :, None] * s[..., None, :])
    # Eigenvalues below round-off of the largest are the rigid-body mode: exactly 0 Hz.
    lam = np.where(np.abs(lam) < _ROUNDOFF * lam[..., -1:], 0.0, lam)
    hz: NDArray[np.float64] = np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * math.pi)
    return hz


def modal_analysis(model: DrivetrainModel, *, crank_samples: int = 360, kd: float | None = None) -> ModalResult:
    """Min/max natural frequencies of the crankshaft, gearbox and coupled systems.

    Parameters
    ----------
    model : DrivetrainModel
        The drivetrain.
    crank_samples : int
        Samples over the inertia period (pi of crank angle) for the crankshaft system.
    kd : float, optional
        Driven-shaft stiffness, N m/rad (default: the healthy Kd0).

    Returns
    -------
    ModalResult
    """
    assert model.crack is not None
    kd = model.crack.healthy if kd is None else kd
    mesh = model.mesh
    crank = np.linspace(0.0, math.pi, crank_samples, endpoint=False)

    # Crankshaft system: K constant, M(theta).
    k_split_mean = model.stiffness(mesh.mean, kd, k3=0.0)
    mass_crank = np.array([model.mass(th) for th in crank])
    f_crank = _batched_frequencies(mass_crank[:, :4], np.broadcast_to(k_split_mean[:4, :4], (len(crank), 4, 4)))

    # Gearbox system: M constant, K(Km) over the mesh table.
    km = mesh.stiffness
    k_gear = np.array([model.stiffness(k, kd, k3=0.0)[4:, 4:] for k in km])
    m_gear = np.broadcast_to(model.mass(0.0)[4:], (len(km), 4))
    f_gear = _batched_frequencies(np.ascontiguousarray(m_gear), k_gear)

    # Coupled system: half a revolution holds one inertia period and Np/2 mesh periods.
    teeth = model.params.gearbox.teeth_pinion
    samples = max(crank_samples, 50 * teeth)
    theta = np.linspace(0.0, math.pi, samples, endpoint=False)
    # Add the mesh table points (switch points included) of every mesh period in the half turn.
    extra = (np.arange(math.ceil(teeth / 2))[:, None] + mesh.position[None, :]).ravel() * 2.0 * math.pi / teeth
    theta = np.union1d(theta, extra[extra < math.pi])
    phase = np.mod(theta * teeth / (2.0 * math.pi), 1.0)
    km_c = mesh.at(phase)
    m_c = np.array([model.mass(th) for th in theta])
    k_c = np.array([model.stiffness(k, kd) for k in km_c])
    f_coupled = _batched_frequencies(m_c, k_c)

    return ModalResult(crankshaft=_ranges(f_crank), gearbox=_ranges(f_gear), coupled=_ranges(f_coupled))
