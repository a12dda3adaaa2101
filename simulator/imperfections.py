"""Imperfections of a healthy drivetrain, as options with their provenance.

Every real machine has them; none is a fault. :class:`Imperfections` holds
them all (each off by default, which leaves the simulation as it was) and
round-trips through plain JSON:

- encoder disc eccentricity and random hole-position errors, applied in the
  sensor synthesis (:func:`encoder_geometric_errors` feeds
  :func:`simulator.encoder.synthesize_trace`);
- pinion and gear eccentricity, a once-per-revolution transmission error
  (TE) along the line of action; :func:`eccentricity_te_um` ties its size to
  an ISO 1328 accuracy grade;
- gear backlash (:func:`recommended_backlash_um` gives the ISO/TR 10064-2
  minimum), with tooth contact loss;
- coupling misalignment, a stiffness of the elastic coupling modulated once
  per driven revolution;
- governor hunting (a sinusoidal speed set point) and slow speed wander (a
  ramp of the set point over the record);
- cylinder imbalance (a combustion-strength difference between cylinders,
  added to :attr:`simulator.response.Condition.combustion_imbalance`).

Notes
-----
Eccentric encoder disc (first order in E1 = e / R, exact form used): hole
``j`` at angle ``a_j`` on a disc whose centre is offset by ``e`` at angle
``phi_e`` from the rotation axis lies at ``atan2(R sin a_j + e sin phi_e,
R cos a_j + e cos phi_e)``; its error is that minus ``a_j``, about
``E1 sin(phi_e - a_j)``.

Gear eccentricity: a centre offset ``e`` displaces the involute flank along
the line of action by the projection of the rotating offset, a TE of
amplitude ``e`` once per revolution of that gear. The radial runout ``F_r``
of ISO 1328 (a ball probe in the tooth spaces) reads ``2 e`` for a pure
eccentricity, so ``e = F_r / 2``. Runout tolerance (ISO 1328-2:1997, Annex B):
``F_r = 0.8 F_p`` with the total cumulative pitch tolerance of grade 5
``F_p = 0.3 m + 1.25 sqrt(d) + 7`` µm (ISO 1328-1:1995; m and d in mm, each
the geometric mean of its interval of the standard), times ``sqrt(2)`` per
grade above 5 (without the standard's rounding).

Minimum backlash (ISO/TR 10064-2:1996, the AGMA 2002 recommendation)::

    j_bn,min = 2/3 (0.06 + 0.0005 a + 0.03 m_n)   mm   (a, m_n in mm)

normal backlash on the line of action.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from plaindata import PlainData
from simulator.errors import ConditionError

__all__ = [
    "IMPERFECTION_SOURCES",
    "MODELLED_RANGES",
    "Imperfections",
    "beyond_modelled_ranges",
    "eccentricity_te_um",
    "encoder_geometric_errors",
    "iso1328_runout_um",
    "recommended_backlash_um",
]


#: The imperfections of a healthy drivetrain the model is built for: field -> (low, high). The simulated
#: baselines draw every variant uniformly from these ranges (``service.pipeline.simulated``). Ranges from
#: the design review's "at least": encoder eccentricity <= 50 um at the 40 mm read radius, random hole
#: errors sigma <= 0.1 deg (3D-printed disc), pinion/gear TE <= 25 um (ISO 1328 grade 7 runout / 2 of the
#: 47-tooth gear is 29 um, 14.7 um at grade 5), coupling stiffness modulation <= 2 % once per driven
#: revolution, governor hunting <= 0.3 % at 0.2-0.6 Hz, a speed ramp within +/-0.3 % over the record,
#: cylinder imbalance within +/-8 %.
MODELLED_RANGES: dict[str, tuple[float, float]] = {
    "encoder_eccentricity_um": (0.0, 50.0),
    "hole_error_deg": (0.0, 0.1),
    "pinion_te_um": (0.0, 25.0),
    "gear_te_um": (0.0, 25.0),
    "coupling_modulation": (0.0, 0.02),
    "hunting": (0.0, 0.003),
    "hunting_hz": (0.2, 0.6),
    "speed_ramp": (-0.003, 0.003),
    "cylinder_imbalance": (-0.08, 0.08),
}


def beyond_modelled_ranges(imperfections: Imperfections) -> list[str]:
    """Sentences naming each imperfection beyond :data:`MODELLED_RANGES` (empty when all are within).

    Only imperfections that are on count (hunting_hz without hunting is not read).

    >>> beyond_modelled_ranges(Imperfections(pinion_te_um=60.0))
    ['pinion_te_um = 60 is beyond the modelled range 0-25']
    >>> beyond_modelled_ranges(Imperfections(pinion_te_um=20.0))
    []
    """
    out = []
    for name, (lo, hi) in MODELLED_RANGES.items():
        if name == "hunting_hz" and imperfections.hunting == 0.0:
            continue
        value = float(getattr(imperfections, name))
        if not lo - 1e-12 <= value <= hi + 1e-12:
            out.append(f"{name} = {value:g} is beyond the modelled range {lo:g}-{hi:g}")
    return out


def _opt(default: Any, unit: str, source: str) -> Any:
    return field(default=default, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class Imperfections(PlainData):
    """The imperfections of a healthy drivetrain (every one off by default).

    Attributes
    ----------
    encoder_eccentricity_um : float
        Offset of the driven encoder's disc centre from the rotation axis, µm.
    encoder_eccentricity_phase_deg : float
        Direction of that offset from hole 0, deg.
    encoder_read_radius_mm : float
        Radius at which the sensor reads the holes, mm.
    hole_error_deg : float
        RMS of random, independent hole-position errors of the driven encoder, deg.
    hole_error_seed : int
        Seed of those errors.
    pinion_te_um, gear_te_um : float
        Amplitude of the once-per-revolution transmission error of pinion
        (at 1x) and gear (at 1 f_driven) eccentricity, µm along the line of action.
    pinion_te_phase_deg, gear_te_phase_deg : float
        Their phases, deg.
    backlash_um : float
        Total normal backlash of the mesh on the line of action, µm (0: the
        linear, backlash-free mesh of the paper).
    coupling_modulation : float
        Relative amplitude of the coupling stiffness modulation (0.01 = ±1 %).
    coupling_order : int
        Its order per driven revolution.
    coupling_phase_deg : float
        Its phase, deg.
    hunting : float
        Relative amplitude of governor hunting of the speed (0.003 = ±0.3 %).
    hunting_hz : float
        Its frequency, Hz.
    hunting_phase_deg : float
        Its phase, deg.
    speed_ramp : float
        Relative change of the speed set point over the kept record (slow
        wander), linear, centred on the record (0.005 = +0.5 %).
    cylinder_imbalance : float
        Combustion strength of cylinder 1 less cylinder 2, relative (0.08 = 8 %).
    """

    PLAIN_WHAT = "imperfections"
    PLAIN_ERROR = ConditionError
    PLAIN_UNKNOWN = "refuse"  # a misspelt imperfection is refused, not silently left off
    PLAIN_NONE_IS_DEFAULT = True  # a run without imperfections stores None

    encoder_eccentricity_um: float = _opt(
        0.0, "um", "option; healthy range (imperfection review): <= 50 um at a 40 mm read radius")
    encoder_eccentricity_phase_deg: float = _opt(0.0, "deg", "option")
    encoder_read_radius_mm: float = _opt(40.0, "mm", "assumed: read radius of the rig's 3D-printed encoder")
    hole_error_deg: float = _opt(
        0.0, "deg", "option; healthy range (imperfection review): sigma <= 0.1 deg (3D-printed holes)")
    hole_error_seed: int = _opt(0, "-", "option")
    pinion_te_um: float = _opt(0.0, "um", "option; eccentricity_te_um(): ISO 1328 runout F_r / 2")
    pinion_te_phase_deg: float = _opt(0.0, "deg", "option")
    gear_te_um: float = _opt(0.0, "um", "option; eccentricity_te_um(): ISO 1328 runout F_r / 2")
    gear_te_phase_deg: float = _opt(0.0, "deg", "option")
    backlash_um: float = _opt(0.0, "um", "option; recommended_backlash_um(): ISO/TR 10064-2 minimum, 103 um")
    coupling_modulation: float = _opt(
        0.0, "1", "assumed: misaligned elastic coupling loads its elements unevenly once per revolution")
    coupling_order: int = _opt(1, "1", "assumed: once per driven revolution (a misaligned coupling)")
    coupling_phase_deg: float = _opt(0.0, "deg", "option")
    hunting: float = _opt(0.0, "1", "option; healthy range (imperfection review): +/-0.3 % at 0.4 Hz")
    hunting_hz: float = _opt(0.4, "Hz", "assumed: governor hunting below the governor bandwidth's double")
    hunting_phase_deg: float = _opt(0.0, "deg", "option")
    speed_ramp: float = _opt(0.0, "1", "option; healthy range (imperfection review): 0.5 % over the record")
    cylinder_imbalance: float = _opt(0.0, "1", "option; healthy range (imperfection review): <= +/-8 %")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ConditionError(f"imperfection {f.name} must be a finite number, got {value!r}")
        for name in ("encoder_eccentricity_um", "hole_error_deg", "pinion_te_um", "gear_te_um", "backlash_um",
                     "coupling_modulation", "hunting", "hunting_hz"):
            if getattr(self, name) < 0:
                raise ConditionError(f"imperfection {name} must be >= 0, got {getattr(self, name)}")
        if not self.encoder_read_radius_mm > 0:
            raise ConditionError(f"encoder_read_radius_mm must be > 0, got {self.encoder_read_radius_mm}")
        if self.encoder_eccentricity_um * 1e-3 >= 0.1 * self.encoder_read_radius_mm:
            raise ConditionError("encoder eccentricity must stay below a tenth of the read radius")
        if self.hole_error_deg > 1.0:
            raise ConditionError(f"hole_error_deg must be <= 1 deg, got {self.hole_error_deg}")
        if self.pinion_te_um > 500 or self.gear_te_um > 500:
            raise ConditionError("transmission error amplitudes must be <= 500 um")
        if self.backlash_um > 2000:
            raise ConditionError(f"backlash_um must be <= 2000 um, got {self.backlash_um}")
        if self.coupling_modulation >= 0.5:
            raise ConditionError(f"coupling_modulation must be < 0.5, got {self.coupling_modulation}")
        if not (isinstance(self.coupling_order, int) and self.coupling_order >= 1):
            raise ConditionError(f"coupling_order must be a positive integer, got {self.coupling_order!r}")
        if not (isinstance(self.hole_error_seed, int) and self.hole_error_seed >= 0):
            raise ConditionError(f"hole_error_seed must be a non-negative integer, got {self.hole_error_seed!r}")
        if self.hunting >= 0.05 or abs(self.speed_ramp) >= 0.05:
            raise ConditionError("hunting and speed_ramp must stay below 5 % of the speed")
        if self.hunting > 0 and not self.hunting_hz > 0:
            raise ConditionError("hunting_hz must be > 0 when hunting is on")
        if not abs(self.cylinder_imbalance) < 0.5:
            raise ConditionError(f"cylinder_imbalance must be within +/-0.5, got {self.cylinder_imbalance}")

    # -- what is on -------------------------------------------------------
    @property
    def active(self) -> tuple[str, ...]:
        """Names of the imperfections that are on."""
        on = {
            "encoder-eccentricity": self.encoder_eccentricity_um > 0,
            "hole-errors": self.hole_error_deg > 0,
            "pinion-te": self.pinion_te_um > 0,
            "gear-te": self.gear_te_um > 0,
            "backlash": self.backlash_um > 0,
            "coupling-modulation": self.coupling_modulation > 0,
            "hunting": self.hunting > 0,
            "speed-ramp": self.speed_ramp != 0,
            "cylinder-imbalance": self.cylinder_imbalance != 0,
        }
        return tuple(name for name, is_on in on.items() if is_on)

    @property
    def varies_speed(self) -> bool:
        """True when the speed set point is not constant (hunting or ramp)."""
        return self.hunting > 0 or self.speed_ramp != 0

    @property
    def any_mechanical(self) -> bool:
        """True when an imperfection changes the drivetrain's dynamics (not only the encoder)."""
        return bool(set(self.active) - {"encoder-eccentricity", "hole-errors"})

    # -- provenance -------------------------------------------------------
    @classmethod
    def sources(cls) -> dict[str, dict[str, str]]:
        """Unit and provenance of every field."""
        return {f.name: {"unit": f.metadata["unit"], "source": f.metadata["source"]} for f in dataclasses.fields(cls)}


#: Unit and provenance of each imperfection (for reports).
IMPERFECTION_SOURCES = Imperfections.sources()


def encoder_geometric_errors(imperfections: Imperfections, pulses_per_rev: int) -> NDArray[np.float64] | None:
    """Angular position error of each hole of the driven encoder, rad (None when there is none).

    Parameters
    ----------
    imperfections : Imperfections
        Eccentricity (exact geometry, see the module notes) and random hole errors.
    pulses_per_rev : int
        Number of holes N.

    Returns
    -------
    ndarray, shape (N,), or None
        Error of hole ``j``; pass as ``geometric_error_rad`` to
        :func:`simulator.encoder.synthesize_trace`.

    Examples
    --------
    >>> e = encoder_geometric_errors(Imperfections(encoder_eccentricity_um=40.0), 60)
    >>> round(float(abs(e).max()) * 40e-3 / 40e-6, 4)  # amplitude E1 = e / R
    1.0
    """
    n = int(pulses_per_rev)
    if imperfections.encoder_eccentricity_um == 0 and imperfections.hole_error_deg == 0:
        return None
    alpha = 2.0 * math.pi * np.arange(n) / n
    err = np.zeros(n)
    if imperfections.encoder_eccentricity_um > 0:
        r = imperfections.encoder_read_radius_mm * 1e-3
        e = imperfections.encoder_eccentricity_um * 1e-6
        phi = math.radians(imperfections.encoder_eccentricity_phase_deg)
        pos = np.arctan2(r * np.sin(alpha) + e * math.sin(phi), r * np.cos(alpha) + e * math.cos(phi))
        err += np.angle(np.exp(1j * (pos - alpha)))
    if imperfections.hole_error_deg > 0:
        rng = np.random.default_rng(imperfections.hole_error_seed)
        err += np.radians(imperfections.hole_error_deg) * rng.standard_normal(n)
    limit = 0.99 * math.pi / n
    if np.any(np.abs(err) >= limit):
        raise ConditionError("encoder hole errors reach half a hole pitch; reduce hole_error_deg or the eccentricity")
    return err


_MODULE_BOUNDS = (0.5, 2.0, 3.5, 6.0, 10.0, 16.0, 25.0, 40.0, 70.0)
_DIAMETER_BOUNDS = (5.0, 20.0, 50.0, 125.0, 280.0, 560.0, 1000.0, 1600.0, 2500.0, 4000.0, 6000.0, 8000.0, 10000.0)


def _interval_mean(value: float, bounds: tuple[float, ...], name: str) -> float:
    for lo, hi in itertools.pairwise(bounds):
        if lo < value <= hi:
            return math.sqrt(lo * hi)
    raise ConditionError(f"{name} {value:g} mm is outside the range of ISO 1328 ({bounds[0]:g}-{bounds[-1]:g} mm)")


def iso1328_runout_um(grade: int, module_mm: float, diameter_mm: float) -> float:
    """Radial runout tolerance F_r of ISO 1328-2:1997 Annex B, µm.

    ``F_r = 0.8 F_p``, ``F_p = (0.3 m + 1.25 sqrt(d) + 7) sqrt(2)^(grade - 5)``
    with m and d the geometric means of their intervals in ISO 1328-1:1995
    (unrounded).

    Parameters
    ----------
    grade : int
        Accuracy grade 0-12 (lower is finer).
    module_mm : float
        Normal module, mm (0.5-70).
    diameter_mm : float
        Reference diameter, mm (5-10000).

    Examples
    --------
    >>> round(iso1328_runout_um(5, 2.0, 94.0), 2)  # the 47-tooth gear, module 2
    14.73
    """
    if isinstance(grade, bool) or not isinstance(grade, int) or not 0 <= grade <= 12:
        raise ConditionError(f"ISO 1328 accuracy grade must be an integer 0-12, got {grade!r}")
    m = _interval_mean(float(module_mm), _MODULE_BOUNDS, "module")
    d = _interval_mean(float(diameter_mm), _DIAMETER_BOUNDS, "reference diameter")
    f_p = (0.3 * m + 1.25 * math.sqrt(d) + 7.0) * math.sqrt(2.0) ** (grade - 5)
    return 0.8 * f_p


def eccentricity_te_um(grade: int, module_mm: float, teeth: int) -> float:
    """TE amplitude (µm) of an eccentricity at the runout tolerance of ``grade``: e = F_r / 2."""
    return 0.5 * iso1328_runout_um(grade, module_mm, module_mm * teeth)


def recommended_backlash_um(center_distance_mm: float, module_mm: float) -> float:
    """Minimum normal backlash j_bn,min of ISO/TR 10064-2:1996, µm.

    Examples
    --------
    >>> round(recommended_backlash_um(69.0, 2.0), 1)  # the TMC40P stage: a = 2 (22 + 47) / 2
    103.0
    """
    if not (center_distance_mm > 0 and module_mm > 0):
        raise ConditionError("centre distance and module must be > 0")
    return 1e3 * 2.0 / 3.0 * (0.06 + 0.0005 * center_distance_mm + 0.03 * module_mm)
