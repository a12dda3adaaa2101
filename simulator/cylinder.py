"""Crank-slider kinematics of one cylinder: variable inertia and cylinder torques.

Crank angle convention: ``theta = 0`` at top dead centre (piston farthest
from the crank axis), so that the piston position is
``x_p = r cos(theta) + L cos(beta)`` with ``sin(beta) = (r / L) sin(theta)``
(paper Section 2.2). The firing TDC of a cylinder is at ``theta = 0 mod 4 pi``.

Notes
-----
Equivalent inertia (paper Eqs. (4)-(5))::

    IE(theta) = Ie (1 - eps cos 2 theta)
    Ie  = Icrank + Iwi + mc (h r)^2 + (1 - j) mr r^2 + (j mr + mp) r^2 / 2
    eps = (j mr + mp) r^2 / (2 Ie)

Cylinder torques (paper Eqs. (11)-(13))::

    Mnc = -1/2 IE'(theta) omega^2
    Mre = -(j mr + mp) r^2 omega^2 (cos theta + (r/L) cos 2 theta) sin(theta + beta) / cos beta
    Mp  = (pi Dc^2 / 4) r Pg(theta) sin(theta + beta) / cos beta

The velocity-dependent part IE'(theta) omega phi_dot of the variable-inertia
term enters the damping matrix (see :mod:`simulator.assembly`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from simulator.parameters import CylinderParameters

__all__ = ["CylinderKinematics"]


@dataclass(frozen=True)
class CylinderKinematics:
    """Inertia and torque functions of one crank-slider mechanism.

    Parameters
    ----------
    params : CylinderParameters
        Geometry and masses (SI units).
    """

    params: CylinderParameters

    @property
    def reciprocating_mass(self) -> float:
        """Mass lumped at the piston, j mr + mp, kg."""
        p = self.params
        return p.j * p.m_rod + p.m_piston

    @property
    def mean_inertia(self) -> float:
        """Ie, the mean equivalent inertia of the cylinder, kg m^2."""
        p = self.params
        r = p.crank_radius
        return (
            p.I_crank
            + p.I_counterweight
            + p.m_crank * (p.h * r) ** 2
            + (1.0 - p.j) * p.m_rod * r**2
            + 0.5 * self.reciprocating_mass * r**2
        )

    @property
    def epsilon(self) -> float:
        """eps = (j mr + mp) r^2 / (2 Ie), dimensionless."""
        return self.reciprocating_mass * self.params.crank_radius**2 / (2.0 * self.mean_inertia)

    @property
    def piston_area(self) -> float:
        """pi Dc^2 / 4, m^2."""
        return 0.25 * math.pi * self.params.bore**2

    @property
    def swept_volume(self) -> float:
        """Swept volume of one cylinder, pi Dc^2/4 * 2 r, m^3."""
        return self.piston_area * 2.0 * self.params.crank_radius

    def inertia(self, theta: ArrayLike) -> NDArray[np.float64]:
        """IE(theta), kg m^2."""
        return self.mean_inertia * (1.0 - self.epsilon * np.cos(2.0 * np.asarray(theta, dtype=np.float64)))

    def inertia_derivative(self, theta: ArrayLike) -> NDArray[np.float64]:
        """dIE/dtheta = 2 Ie eps sin 2 theta, kg m^2/rad."""
        return 2.0 * self.mean_inertia * self.epsilon * np.sin(2.0 * np.asarray(theta, dtype=np.float64))

    def obliquity(self, theta: ArrayLike) -> NDArray[np.float64]:
        """Connecting-rod angle beta, rad, from sin(beta) = (r/L) sin(theta)."""
        p = self.params
        beta: NDArray[np.float64] = np.arcsin(p.crank_radius / p.rod_length
                                              * np.sin(np.asarray(theta, dtype=np.float64)))
        return beta

    def torque_arm(self, theta: ArrayLike) -> NDArray[np.float64]:
        """r sin(theta + beta) / cos(beta) = -dx_p/dtheta, m (torque per unit piston force)."""
        th = np.asarray(theta, dtype=np.float64)
        beta = self.obliquity(th)
        arm: NDArray[np.float64] = self.params.crank_radius * np.sin(th + beta) / np.cos(beta)
        return arm

    def piston_displacement(self, theta: ArrayLike) -> NDArray[np.float64]:
        """Piston travel from TDC, r + L - x_p, m."""
        p = self.params
        theta = np.asarray(theta, dtype=np.float64)
        beta = self.obliquity(theta)
        x: NDArray[np.float64] = p.crank_radius + p.rod_length - (p.crank_radius * np.cos(theta)
                                                                  + p.rod_length * np.cos(beta))
        return x

    def non_constant_inertia_torque(self, theta: ArrayLike, omega: float) -> NDArray[np.float64]:
        """Mnc = -1/2 IE'(theta) omega^2, N m (omega in rad/s)."""
        return -0.5 * self.inertia_derivative(theta) * omega**2

    def reciprocating_torque(self, theta: ArrayLike, omega: float) -> NDArray[np.float64]:
        """Mre, N m (omega in rad/s)."""
        p = self.params
        theta = np.asarray(theta, dtype=np.float64)
        accel = np.cos(theta) + p.crank_radius / p.rod_length * np.cos(2.0 * theta)
        torque: NDArray[np.float64] = (
            -self.reciprocating_mass * p.crank_radius * omega**2 * accel * self.torque_arm(theta)
        )
        return torque

    def gas_torque(self, theta: ArrayLike, gauge_pressure_pa: ArrayLike) -> NDArray[np.float64]:
        """Mp = (pi Dc^2/4) Pg r sin(theta+beta)/cos(beta), N m, for a gauge pressure in Pa."""
        return self.piston_area * np.asarray(gauge_pressure_pa, dtype=np.float64) * self.torque_arm(theta)
