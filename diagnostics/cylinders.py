"""Which cylinder misfires: the 0.5x phasor against a cylinder-1 TDC reference, or against
the record's own 1.5 order.

Amplitudes alone cannot name the misfiring cylinder: an engine with only cylinder 1
firing and one with only cylinder 2 firing differ by a shift in time, which no
amplitude sees. With a reference that places cylinder 1's top dead centre on the
record, the phase of the half order does; without one, its phase against the 1.5
order does (below).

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
phasor, which is why its amplitude drops less than cylinder 1's.

Reference ambiguity. A reference once per *crank revolution* (a TDC mark on the
flywheel) places θ only modulo 360°, i.e. the half order's phase modulo 180°: ``z``
and ``−z`` cannot be told apart by the reference. The healthy phasor resolves it —
a misfire turns 0.5x by less than 90° (the two ideal directions above leave ``H + Δ``
within 45° of ``H`` at m = 1) — so :func:`cycle_phasor_resolved` takes the sign nearest
the baseline's healthy phasor, and either of cylinder 1's two TDCs serves as the
reference.

Without a reference: the half order against the 1.5 order. Time shifts every order's
phasor ``z_k`` by ``exp(i k θ0)``, so ``w = |z_0.5| exp(i (3 arg z_0.5 − arg z_1.5))`` does
not depend on where the record starts: the record is its own reference. At 1.5x cylinder
2's contribution is ``−i`` times cylinder 1's (a shift of 1.5 · 540° = 810°), at 0.5x ``+i``
times, so a misfire turns the two orders opposite ways and ``3 arg z_0.5 − arg z_1.5`` by
four times the half order's own turn: ideally +74° for a half misfire of cylinder 1 and
−74° for one of cylinder 2 (±180° at a full misfire, where compression's share, which
stays, keeps the two apart). ``w`` has no sign ambiguity (θ0 = 360° moves it by 3 · 180° −
540° = 0), and its change against the baseline's healthy ``W`` points the same ways as the
referenced phasor's: ``Im((w − W) / W) > 0`` for cylinder 1 (imperfect simulated machines
at 21–37 Hz, fractions 0.25–1, arg((w − W) / W): ``physical`` set +112…+161° for cylinder 1,
−102…−160° for cylinder 2; ``paper`` set +112…+172° and −108…−174°; docs/diagnosis.md).
:func:`order_phasor` reads it, :func:`name_cylinder` with ``resolve=False`` names from it.
A baseline from recordings holds it too, since it needs no reference; one without its
bands (built before it existed) leaves the cylinder unnamed, and the diagnosis says why.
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
    "ORDER_PHASOR_FEATURES",
    "CylinderCall",
    "cycle_phasor",
    "cycle_phasor_resolved",
    "ideal_order_change",
    "ideal_order_ratio",
    "name_cylinder",
    "order_phasor",
    "order_referenced",
]

#: Feature (index) names of the 0.5x phasor referenced to cylinder 1's TDC: real and
#: imaginary part, °/s (see the module docstring for the convention).
CYCLE_PHASOR_FEATURES: tuple[str, str] = ("0.5x_cycle_re", "0.5x_cycle_im")

#: Feature (index) names of the 0.5x phasor referenced to the record's own 1.5 order,
#: ``w = |z_0.5| exp(i (3 arg z_0.5 − arg z_1.5))``: real and imaginary part, °/s.
ORDER_PHASOR_FEATURES: tuple[str, str] = ("0.5x_1.5x_re", "0.5x_1.5x_im")


def _order_phasors(fluctuation_deg_s: np.ndarray, samples_per_rev: int, crank_ratio: float,
                   gear_ratio: float, needed: tuple[str, ...]) -> dict[str, complex]:
    """Phasors of the components below the sensor's Nyquist limit, at the first sample (°/s)."""
    freqs = component_frequencies(crank_ratio, gear_ratio=gear_ratio)
    nyq = 0.5 * samples_per_rev
    labels = [lab for lab in COMPONENT_LABELS if freqs[lab] < nyq]
    missing = [lab for lab in needed if lab not in labels]
    if missing:
        raise InvalidArgumentError(f"{', '.join(missing)} lie(s) above the sensor's Nyquist limit")
    z = tone_phasors(fluctuation_deg_s, float(samples_per_rev), [freqs[lab] for lab in labels])
    return {lab: complex(v) for lab, v in zip(labels, z, strict=True)}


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
    z = _order_phasors(fluctuation_deg_s, samples_per_rev, crank_ratio, gear_ratio, ("0.5x",))
    q = component_frequencies(crank_ratio, gear_ratio=gear_ratio)["0.5x"]  # cycles per sensor revolution
    shift = 2.0 * math.pi * q * (float(reference_rev) - float(angle_rev[0]))
    return complex(z["0.5x"] * np.exp(1j * shift))


def order_referenced(z_half: complex, z_three_halves: complex) -> complex:
    """``|z_0.5| exp(i (3 arg z_0.5 − arg z_1.5))``: the half order referenced to the 1.5 order
    (°/s), the same whatever instant the phasors are read at; 0 when either is 0.

    >>> w = order_referenced(2.0 * np.exp(0.3j), 5.0 * np.exp(0.5j))
    >>> round(abs(w), 12), round(float(np.angle(w)), 12)
    (2.0, 0.4)
    >>> shift = 0.7  # the same tones read 0.7 rad of crank later
    >>> v = order_referenced(2.0 * np.exp(0.3j + 0.5j * shift), 5.0 * np.exp(0.5j + 1.5j * shift))
    >>> bool(abs(v - w) < 1e-12)
    True
    """
    cube = z_half**3 * z_three_halves.conjugate()
    if cube == 0:
        return 0j
    return complex(abs(z_half) * cube / abs(cube))


def ideal_order_ratio(fraction: float) -> complex:
    """``w / W`` of a misfire of ``fraction`` of cylinder 1 when only combustion differs between the
    cylinders' torques (no compression share): the half order falls from ``z1 (1 + i)`` to
    ``z1 (1 + (1 − m) i)``, and ``w`` turns by four times its turn (cylinder 2: the conjugate).

    >>> r = ideal_order_ratio(1.0)
    >>> round(abs(r), 4), round(float(np.angle(r, deg=True)), 1)
    (0.7071, -180.0)
    """
    m = float(fraction)
    z = (1.0 + (1.0 - m) * 1j) / (1.0 + 1j)
    return complex(abs(z) * np.exp(4j * np.angle(z)))


def ideal_order_change(fraction: float) -> float:
    """``|w − W| / |W|`` of a misfire of ``fraction`` (either cylinder) when only combustion
    differs between the cylinders' torques (:func:`ideal_order_ratio`).

    >>> round(ideal_order_change(0.25), 4), round(ideal_order_change(0.5), 4), round(ideal_order_change(1.0), 4)
    (0.5391, 1.0873, 1.7071)
    """
    return float(abs(ideal_order_ratio(fraction) - 1.0))


def order_phasor(fluctuation_deg_s: np.ndarray, samples_per_rev: int, crank_ratio: float, *,
                 gear_ratio: float) -> complex:
    """The 0.5x phasor of an angle-domain IAS referenced to its own 1.5 order (:func:`order_referenced`).

    Parameters as :func:`cycle_phasor` (no reference needed); °/s.
    """
    z = _order_phasors(fluctuation_deg_s, samples_per_rev, crank_ratio, gear_ratio, ("0.5x", "1.5x"))
    return order_referenced(z["0.5x"], z["1.5x"])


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

#: Largest |arg((w − W) / W)|, degrees, at which an order-referenced change names a cylinder:
#: a full misfire with no compression share turns ``w`` by exactly 180° for either cylinder
#: (simulated full misfires: 147–174°, :mod:`diagnostics.cylinders`).
MAX_ORDER_ANGLE_DEG = 177.0


def name_cylinder(z: complex, healthy: complex, *, resolve: bool = True) -> CylinderCall:
    """Name the misfiring cylinder from a referenced 0.5x phasor ``z`` and the healthy ``H``.

    Cylinder 1 when ``Im((z − H) / H) > 0`` (the change turns ahead of ``H``), cylinder 2
    when it is negative; not identifiable when ``|z − H| < MIN_CHANGE · |H|`` or ``H`` is 0.
    With ``resolve`` (a cycle-referenced ``z``) ``z`` is first resolved against ``H``
    (:func:`cycle_phasor_resolved`); an order-referenced one (:func:`order_referenced`) has no
    sign to resolve and turns by up to 180°: within 180° − :data:`MAX_ORDER_ANGLE_DEG` of
    straight back it names none.
    """
    if abs(healthy) == 0.0 or not math.isfinite(abs(healthy)):
        return CylinderCall(None, None, "the baseline's healthy 0.5x phasor is zero")
    if resolve:
        z = cycle_phasor_resolved(z, healthy)
    ratio = (z - healthy) / healthy
    if abs(ratio) < MIN_CHANGE:
        return CylinderCall(None, None, f"the 0.5x phasor moved only {100 * abs(ratio):.1f} % of the healthy one "
                            f"(< {100 * MIN_CHANGE:g} %): too little to read a direction")
    angle = math.degrees(math.atan2(ratio.imag, ratio.real))
    if not resolve and abs(angle) > MAX_ORDER_ANGLE_DEG:
        return CylinderCall(None, angle, f"the 0.5x phase against 1.5x turned by {abs(angle):.1f}° (> "
                            f"{MAX_ORDER_ANGLE_DEG:g}°): straight back, as a full misfire of either cylinder turns it")
    return CylinderCall(1 if ratio.imag > 0 else 2, angle)
