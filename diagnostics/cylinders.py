"""Which cylinder misfires: the 0.5x phasor against a cylinder-1 TDC reference.

Amplitudes alone cannot name the misfiring cylinder: an engine with only cylinder 1
firing and one with only cylinder 2 firing differ by a shift in time, which no
amplitude sees. With a reference that places cylinder 1's top dead centre on the
record, the phase of the half order does.

Physics (four-stroke twin, 180° crank, firing intervals 540°/180°; crank angle
θ from cylinder 1's firing TDC). Read the half order as ``Re(z exp(i θ / 2))``
(``z`` in °/s). A cylinder's combustion puts the phasor ``z1`` at the sensor; cylinder 2
fires at θ = 540°, a shift of 270° of the half order, so its contribution is
``z1 exp(-i 3π/2) = i z1``. Healthy: ``H ≈ z1 (1 + i)`` (plus what does not depend on
combustion); a misfire of fraction m removes ``m z1`` (cylinder 1) or ``m i z1``
(cylinder 2). Relative to the healthy phasor, the change ``Δ = z − H`` therefore points

* at arg Δ/H ≈ +135° for cylinder 1 (``−z1 = −H (1 − i) / 2``),
* at arg Δ/H ≈ −135° for cylinder 2 (``−i z1 = −H (1 + i) / 2``),

whatever the drivetrain's transfer function (the same factor multiplies both): the
sign of ``Im(Δ / H)`` names the cylinder, with 45° to spare on either side of each
ideal direction for what the simple picture leaves out (compression, the imbalance,
the imperfections). A cylinder 2 misfire moves 0.5x mostly *across* the healthy
phasor, which is why its amplitude drops less than cylinder 1's (issue 12).

Reference ambiguity. A reference once per *crank revolution* (a TDC mark on the
flywheel) places θ only modulo 360°, i.e. the half order's phase modulo 180°: ``z``
and ``−z`` cannot be told apart by the reference. The healthy phasor resolves it —
a misfire turns 0.5x by less than 90° (the two ideal directions above leave ``H + Δ``
within 45° of ``H`` at m = 1) — so :func:`cycle_phasor_resolved` takes the sign nearest
the baseline's healthy phasor, and either of cylinder 1's two TDCs serves as the
reference. Without any reference, or with a baseline holding no referenced phasor,
the cylinder is not identifiable, and the diagnosis says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diagnostics.components import COMPONENT_LABELS, component_frequencies
from diagnostics.errors import InvalidArgumentError
from diagnostics.spectrum import tone_phasors

__all__ = [
    "CYCLE_PHASOR_FEATURES",
    "CylinderCall",
    "cycle_phasor",
    "cycle_phasor_resolved",
    "name_cylinder",
]

#: Feature (index) names of the 0.5x phasor referenced to cylinder 1's TDC: real and
#: imaginary part, °/s (see the module docstring for the convention).
CYCLE_PHASOR_FEATURES: tuple[str, str] = ("0.5x_cycle_re", "0.5x_cycle_im")


def cycle_phasor(fluctuation_deg_s: np.ndarray, samples_per_rev: int, crank_ratio: float,
                 angle_rev: np.ndarray, reference_rev: float, *, gear_ratio: float) -> complex:
    """The 0.5x phasor of an angle-domain IAS, referenced to a cylinder-1 TDC.

    Parameters
    ----------
    fluctuation_deg_s : ndarray, shape (M,)
        IAS fluctuation at uniform (mean) shaft angle, °/s.
    samples_per_rev : int
        Samples per revolution of the sensor shaft.
    crank_ratio : float
        Crankshaft over sensor-shaft speed.
    angle_rev : ndarray, shape (M,)
        Sensor-shaft angle of each sample, revolutions.
    reference_rev : float
        Sensor-shaft angle at which cylinder 1 is at TDC, revolutions (same origin).
    gear_ratio : float
        f_driven / f (the 20 components are fitted jointly, so the close 1fd does not leak).

    Returns
    -------
    complex
        ``z`` with the half order equal to ``Re(z exp(i θ / 2))``, θ the crank angle from
        the reference (°/s).
    """
    freqs = component_frequencies(crank_ratio, gear_ratio=gear_ratio)
    nyq = 0.5 * samples_per_rev
    labels = [lab for lab in COMPONENT_LABELS if freqs[lab] < nyq]
    if "0.5x" not in labels:
        raise InvalidArgumentError("the half order lies above the sensor's Nyquist limit")
    z = tone_phasors(fluctuation_deg_s, float(samples_per_rev), [freqs[lab] for lab in labels])
    q = freqs["0.5x"]  # cycles per sensor revolution
    shift = 2.0 * math.pi * q * (float(reference_rev) - float(angle_rev[0]))
    return complex(z[labels.index("0.5x")] * np.exp(1j * shift))


def cycle_phasor_resolved(z: complex, healthy: complex) -> complex:
    """``z`` or ``−z``, whichever lies nearer the healthy phasor (a once-per-revolution
    reference leaves the half order's sign open; a misfire turns it by less than 90°)."""
    return z if (z * healthy.conjugate()).real >= 0.0 else -z


@dataclass(frozen=True)
class CylinderCall:
    """Which cylinder a misfire's 0.5x change points at.

    Attributes
    ----------
    cylinder : int or None
        1 or 2; None when not identifiable.
    angle_deg : float or None
        arg(Δ / H), degrees: ideally +135 for cylinder 1, −135 for cylinder 2.
    reason : str or None
        Why the cylinder is not identifiable (else None).
    """

    cylinder: int | None
    angle_deg: float | None = None
    reason: str | None = None


#: Least share of the healthy phasor's magnitude the change must have before its
#: direction is read (below it the direction is the healthy spread's, not the misfire's).
MIN_CHANGE = 0.05


def name_cylinder(z: complex, healthy: complex) -> CylinderCall:
    """Name the misfiring cylinder from the referenced 0.5x phasor ``z`` and the healthy ``H``.

    Cylinder 1 when ``Im((z − H) / H) > 0`` (the change turns ahead of ``H``), cylinder 2
    when it is negative; not identifiable when ``|z − H| < MIN_CHANGE · |H|`` or ``H`` is 0.
    ``z`` is first resolved against ``H`` (:func:`cycle_phasor_resolved`).
    """
    if abs(healthy) == 0.0 or not math.isfinite(abs(healthy)):
        return CylinderCall(None, None, "the baseline's healthy 0.5x phasor is zero")
    z = cycle_phasor_resolved(z, healthy)
    ratio = (z - healthy) / healthy
    if abs(ratio) < MIN_CHANGE:
        return CylinderCall(None, None, f"the 0.5x phasor moved only {100 * abs(ratio):.1f} % of the healthy one "
                            f"(< {100 * MIN_CHANGE:g} %): too little to read a direction")
    angle = math.degrees(math.atan2(ratio.imag, ratio.real))
    return CylinderCall(1 if ratio.imag > 0 else 2, angle)
