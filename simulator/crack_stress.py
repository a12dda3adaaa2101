"""Stresses at the cracked section of the driven shaft, for the stress-based breathing of the slant crack.

The 45-degree slant crack opens when the normal stress on its plane at the
crack mouth is tensile::

    sigma_n = sigma_ax / 2 - sigma_b cos(psi) / 2 + tau > 0

the axial stress ``sigma_ax`` and the bending stress ``-sigma_b cos psi`` at the
mouth resolved on the 45-degree plane (``sigma_x cos^2 45 = sigma_x / 2``), and
the torsional shear ``tau`` (``tau sin 90 = tau``) of the torque the shaft
carries; ``psi`` is the crack mouth's angle from the bending's compression side
(as the rotation-governed crack's phase, :mod:`simulator.machine`), so that the
mouth is in tension for ``cos psi < 0``. The shear counts positive in the sense
that opens the paper's crack (the twist ``phi_d - phi_c < 0``).

Limits: without bending and thrust (``sigma_b = sigma_ax = 0``) the crack opens
with the sign of the twist, the paper's model; without torsion it opens while
its mouth passes the tension side, Gasch's switching crack.

What loads the section (all non-rotating, from the operating point's mean
driven torque ``T`` and the parameters of :class:`DrivenShaftParameters`):

- gravity of the overhung propeller, ``M_g = m g L_g`` (vertical plane);
- the mesh force ``F = T / Rg`` on the line of action at ``mesh_force_angle_deg``
  from the vertical, at arm ``L_m``: ``M_m = F L_m``;
- the propeller thrust ``T_h = k T`` (``k = (K_T/K_Q) / D``, the open-water
  coefficients' ratio of a fixed-pitch propeller over its diameter; Carlton,
  *Marine Propellers and Propulsion*, Butterworth-Heinemann, 2nd ed. 2007, Ch. 6),
  axial compression ``sigma_ax = -T_h / (pi R^2)`` (the crack lies between the
  propeller and the thrust bearing) and a moment ``T_h e`` from the thrust
  centre's eccentricity ``e`` (vertical plane).

``sigma_b = |M| / (pi R^3 / 4)`` of the resultant moment; shear ``tau = 2 T / (pi R^3)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simulator.parameters import DrivenShaftParameters, GearboxParameters

__all__ = ["GRAVITY_M_S2", "SectionStresses", "section_stresses"]

#: Standard gravity, m/s^2.
GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class SectionStresses:
    """Static stresses at the cracked section under a mean driven torque.

    Attributes
    ----------
    bending_pa : float
        Amplitude sigma_b of the bending stress at the surface, Pa.
    axial_pa : float
        Axial stress from the thrust, Pa (negative: compression).
    shear_per_nm : float
        Surface shear stress per N m of shaft torque, R / Jp = 2 / (pi R^3), Pa/(N m).
    mean_torque_nm : float
        The mean driven torque the stresses are for, N m.
    bending_moment_nm : float
        Resultant bending moment |M|, N m.
    """

    bending_pa: float
    axial_pa: float
    shear_per_nm: float
    mean_torque_nm: float
    bending_moment_nm: float

    @property
    def mean_shear_pa(self) -> float:
        """Shear stress of the mean torque, Pa (positive opens the crack)."""
        return self.shear_per_nm * self.mean_torque_nm

    def stays_closed(self, torque_nm: float) -> bool:
        """True when under a steady shaft torque ``torque_nm`` (N m, negative closes) no angle opens the crack.

        The closed form of ``max over psi of sigma_n <= 0``:
        ``sigma_ax / 2 + sigma_b / 2 + tau <= 0``.
        """
        return 0.5 * self.axial_pa + 0.5 * self.bending_pa + self.shear_per_nm * torque_nm <= 0.0


def section_stresses(shaft: DrivenShaftParameters, gearbox: GearboxParameters,
                     mean_torque_nm: float) -> SectionStresses:
    """Bending, axial and torsional stress factors at the crack section under ``mean_torque_nm``.

    Parameters
    ----------
    shaft : DrivenShaftParameters
        Radius and the loads' arms, mass and propeller coefficient.
    gearbox : GearboxParameters
        The gear's pitch radius Rg for the mesh force.
    mean_torque_nm : float
        Mean torque the driven shaft transmits, N m, signed in the crack's opening sense
        (negative closes it); its magnitude sets the mesh force and the thrust; 0 unloaded.

    Examples
    --------
    Unloaded, only the overhung mass bends the shaft:

    >>> from simulator.parameters import DrivenShaftParameters, GearboxParameters
    >>> s = section_stresses(DrivenShaftParameters(), GearboxParameters(), 0.0)
    >>> round(s.bending_moment_nm, 4), abs(s.axial_pa)
    (4.9033, 0.0)
    """
    load = abs(mean_torque_nm)
    gravity = shaft.overhung_mass * GRAVITY_M_S2 * shaft.gravity_arm
    thrust = shaft.thrust_per_torque * load
    mesh = load / gearbox.pitch_radius_gear * shaft.mesh_force_arm
    angle = math.radians(shaft.mesh_force_angle_deg)
    vertical = gravity + thrust * shaft.thrust_offset + mesh * math.cos(angle)
    horizontal = mesh * math.sin(angle)
    moment = math.hypot(vertical, horizontal)
    return SectionStresses(
        bending_pa=moment / shaft.bending_modulus,
        axial_pa=-thrust / (math.pi * shaft.radius**2),
        shear_per_nm=2.0 / (math.pi * shaft.radius**3),
        mean_torque_nm=mean_torque_nm,
        bending_moment_nm=moment,
    )
