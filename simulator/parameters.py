"""Physical parameters of a drivetrain, in SI units, each with its provenance.

Every parameter is a dataclass field whose metadata carry its unit and the
source of its default value (``paper Table 1``, ``identified``,
``assumed: …``). A :class:`DrivetrainParameters` instance keeps a per-value
provenance map, so a value that is changed (by identification, calibration or
a user's file) carries its own source. Parameters save to and load from plain
JSON::

    {"name": "beta14-tmc40p",
     "crankshaft": {"I0": {"value": 0.181, "unit": "kg m^2", "source": "paper Table 1"}, ...},
     ...}

A file may also give a bare number instead of the ``{"value", ...}`` object,
and may omit any parameter (the default is then used, with its provenance).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, ClassVar

from simulator.errors import ParameterError

__all__ = [
    "CrankshaftParameters",
    "CylinderParameters",
    "DampingParameters",
    "DrivenShaftParameters",
    "DrivetrainParameters",
    "GasPressureParameters",
    "GearboxParameters",
    "LoadParameters",
]


def _p(value: Any, unit: str, source: str) -> Any:
    return field(default=value, metadata={"unit": unit, "source": source})


def _tuple_p(value: tuple[float, ...], unit: str, source: str) -> Any:
    return field(default_factory=lambda: tuple(value), metadata={"unit": unit, "source": source})


@dataclass
class CrankshaftParameters:
    """Lumped inertias and shaft stiffnesses of the crankshaft (paper Table 1)."""

    I0: float = _p(0.181, "kg m^2", "paper Table 1 (1.81e5 kg mm^2)")
    I3: float = _p(0.300, "kg m^2", "paper Table 1 (3e5 kg mm^2)")
    K0: float = _p(515.0, "N m/rad", "paper Table 1 (5.15e5 N mm/rad)")
    K1: float = _p(2.055e4, "N m/rad", "paper Table 1 (2.055e7 N mm/rad)")
    K2: float = _p(2.055e4, "N m/rad", "paper Table 1 (2.055e7 N mm/rad)")
    K3: float = _p(2.03e4, "N m/rad", "paper Table 1 (2.03e7 N mm/rad)")


@dataclass
class CylinderParameters:
    """Crank-slider mechanism of one cylinder (paper Table 2)."""

    I_crank: float = _p(1.78e-2, "kg m^2", "paper Table 2 (1.78e4 kg mm^2)")
    I_counterweight: float = _p(1.0e-2, "kg m^2", "paper Table 2 (1e4 kg mm^2)")
    m_rod: float = _p(1.14, "kg", "paper Table 2")
    m_piston: float = _p(1.2078, "kg", "paper Table 2")
    m_crank: float = _p(2.6478, "kg", "paper Table 2")
    rod_length: float = _p(0.118, "m", "paper Table 2")
    crank_radius: float = _p(0.034, "m", "paper Table 2")
    h: float = _p(0.1039, "1", "paper Table 2 (OA/OG)")
    j: float = _p(0.29, "1", "paper Table 2 (AG'/AB)")
    bore: float = _p(0.067, "m", "paper Table 2")


@dataclass
class GasPressureParameters:
    """Cylinder gas pressure model (single-zone, Wiebe heat release).

    The paper used measured pressure curves that it does not give. The Beta 14
    is a Kubota Z482-based two-cylinder indirect-injection (IDI) diesel, bore
    67 mm x stroke 68 mm (479 cm^3); IDI diesels of this family run a
    compression ratio of about 23 (Kubota Z482 data sheet), which puts the
    motored peak near 63 bar; 345 J of net heat release per cycle gives an
    IMEP of 7.4 bar (typical full load of a naturally aspirated IDI engine of
    this size: about 10 kW at 3600 rpm) and a firing peak of 64 bar a few
    degrees after TDC (IDI combustion is slow and late).
    ``shape = "measured"`` replaces the Wiebe curve by the digitised diesel
    curve of ``shared/data/cylinder-pressure`` rescaled to the same peak.
    ``scale`` multiplies the combustion part (firing minus motored) of the
    pressure: 1 for the physical engine, other values for a fitted set.
    """

    compression_ratio: float = _p(23.0, "1", "assumed: Kubota Z482 IDI data sheet")
    intake_pressure: float = _p(1.0e5, "Pa", "assumed: naturally aspirated")
    exhaust_pressure: float = _p(1.1e5, "Pa", "assumed: naturally aspirated")
    polytropic_index: float = _p(1.32, "1", "assumed: typical diesel compression/expansion")
    heat_release: float = _p(345.0, "J", "assumed: net heat release giving IMEP 7.4 bar, peak 64 bar")
    combustion_start_deg: float = _p(-5.0, "deg", "assumed: IDI start of combustion before TDC")
    combustion_duration_deg: float = _p(60.0, "deg", "assumed: typical IDI burn duration")
    wiebe_a: float = _p(5.0, "1", "assumed: Wiebe efficiency parameter (99.3 % burnt)")
    wiebe_m: float = _p(1.5, "1", "assumed: Wiebe form factor")
    scale: float = _p(1.0, "1", "assumed: physical engine")
    shape: str = _p("wiebe", "-", "assumed: parametric model")


@dataclass
class GearboxParameters:
    """Spur gear stage and the gearbox-side inertias (paper Table 3 and identified)."""

    teeth_pinion: int = _p(22, "1", "paper Table 3")
    teeth_gear: int = _p(47, "1", "paper Table 3")
    module: float = _p(2.0e-3, "m", "paper Table 3")
    pressure_angle_deg: float = _p(20.0, "deg", "paper Table 3")
    addendum_coefficient: float = _p(1.0, "1", "assumed: standard full-depth tooth")
    dedendum_coefficient: float = _p(1.25, "1", "assumed: standard full-depth tooth")
    rack_tip_radius_coefficient: float = _p(0.38, "1", "assumed: standard rack tip radius")
    face_width: float = _p(0.020923, "m", "identified: Table 5 (iasmon identify)")
    youngs_modulus: float = _p(2.1e11, "Pa", "assumed: steel, as paper Table 4")
    poisson_ratio: float = _p(0.3, "1", "assumed: steel, as paper Table 4")
    bore_radius_pinion: float = _p(0.009, "m", "assumed: hub bore of the pinion (18 mm input shaft)")
    bore_radius_gear: float = _p(0.015, "m", "assumed: hub bore of the gear")
    Ip: float = _p(0.02282, "kg m^2", "identified: Table 5 (iasmon identify); pinion + clutch")
    Ig: float = _p(0.1091, "kg m^2", "identified: Table 5 (iasmon identify); gear + output flange")
    Ic: float = _p(0.0049013, "kg m^2", "identified: Table 5 (iasmon identify)")
    Id: float = _p(0.15273, "kg m^2", "identified: Table 5 (iasmon identify); shaft + propeller")
    Kc: float = _p(598.45, "N m/rad", "identified: Table 5 (iasmon identify)")
    clutch_damper_stiffness: float = _p(
        0.0, "N m/rad", "assumed: none, the rig's rigid clutch disc (0); a damper plate's springs in series with K3")
    clutch_damper_damping: float = _p(
        0.0, "N m s/rad", "assumed: friction damping across the clutch damper plate (with its stiffness only)")

    @property
    def pitch_radius_pinion(self) -> float:
        """Pitch radius Rp of the pinion, m."""
        return 0.5 * self.module * self.teeth_pinion

    @property
    def pitch_radius_gear(self) -> float:
        """Pitch radius Rg of the gear, m."""
        return 0.5 * self.module * self.teeth_gear

    @property
    def ratio(self) -> float:
        """Speed ratio f_driven / f = Np / Ng."""
        return self.teeth_pinion / self.teeth_gear


@dataclass
class DrivenShaftParameters:
    """The driven (output) shaft that may carry the breathing slant crack (paper Table 4)."""

    youngs_modulus: float = _p(2.1e11, "Pa", "paper Table 4")
    poisson_ratio: float = _p(0.3, "1", "paper Table 4")
    length: float = _p(0.150, "m", "paper Table 4")
    radius: float = _p(0.015, "m", "paper Table 4")
    plane_strain: bool = _p(True, "-", "assumed: plane strain E' = E/(1-nu^2)")
    # Static bending and axial load at the crack section (stress-based breathing, simulator.crack_stress).
    overhung_mass: float = _p(5.0, "kg", "assumed: propeller and hub overhung beyond the last bearing")
    gravity_arm: float = _p(0.10, "m", "assumed: overhung mass's centre from the crack section")
    mesh_force_arm: float = _p(
        0.03, "m", "assumed: crack section's distance from the bearing that takes the mesh force's reaction")
    mesh_force_angle_deg: float = _p(
        20.0, "deg", "assumed: gear centres level, the line of action at the pressure angle from the vertical")
    thrust_per_torque: float = _p(
        40.0, "1/m", "assumed: fixed-pitch propeller, thrust/torque = (K_T/K_Q)/D with K_T/K_Q = 8 "
        "(Wageningen B-series at low advance) and D = 0.2 m")
    thrust_offset: float = _p(0.005, "m", "assumed: eccentricity of the thrust's centre from the shaft axis")

    @property
    def bending_modulus(self) -> float:
        """Section modulus in bending pi R^3 / 4, m^3 (surface stress = moment / it)."""
        return 0.25 * math.pi * self.radius**3

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)), Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def polar_moment(self) -> float:
        """Jp = pi R^4 / 2, m^4."""
        return 0.5 * math.pi * self.radius**4

    @property
    def stiffness(self) -> float:
        """Healthy torsional stiffness Kd0 = G Jp / l, N m/rad."""
        return self.shear_modulus * self.polar_moment / self.length


@dataclass
class DampingParameters:
    """Damping of the drivetrain.

    Internal shaft damping follows the paper: C_{i,i+1} = loss_factor K_i /
    (pi omega0), with omega0 the first natural frequency of the crankshaft
    taken in **rad/s** (paper Table 1 gives it as 10.2127 Hz). The paper does
    not give the damping of the gear stage, the elastic coupling or the
    driven shaft; their values are assumed here and calibrated later.

    The engine's speed governor holds the mean speed at its set point: it is
    modelled as a soft spring and damper on the rigid-body rotation (at the
    flywheel) whose bandwidth lies far below every order of interest, so it
    removes the slow drift of the mean speed that the response-dependent
    excitation would otherwise cause, and changes the 0.5x response at 5 Hz
    and above by < 0.5 %.
    """

    C1: float = _p(0.1, "N m s/rad", "paper Table 1 (100 N mm s/rad)")
    C2: float = _p(0.1, "N m s/rad", "paper Table 1 (100 N mm s/rad)")
    omega0_hz: float = _p(10.2127, "Hz", "paper Table 1")
    loss_factor: float = _p(0.02, "1", "paper Section 2.2.2")
    absorber_damping: float = _p(0.0, "N m s/rad", "assumed: none beyond the internal damping of K0")
    mesh_damping_ratio: float = _p(0.05, "1", "assumed: typical spur-gear mesh damping ratio")
    coupling_damping: float = _p(0.5, "N m s/rad", "assumed: elastic (rubber) coupling")
    driven_damping: float = _p(0.05, "N m s/rad", "assumed: steel shaft internal damping")
    governor_bandwidth_hz: float = _p(0.3, "Hz", "assumed: slow speed governor holding the mean speed")
    governor_damping_ratio: float = _p(0.7, "1", "assumed: well-damped governor loop")

    def internal(self, stiffness: float) -> float:
        """Internal damping 0.02 K / (pi omega0) of a shaft of ``stiffness`` N m/rad, N m s/rad."""
        omega0 = 2.0 * math.pi * self.omega0_hz
        return self.loss_factor * stiffness / (math.pi * omega0)


@dataclass
class LoadParameters:
    """Fluctuating propeller torque on the driven shaft, T = sum_k A_k sin(k 2 pi f_driven t)."""

    harmonics: tuple[float, ...] = _tuple_p((1.0, 2.0, 3.0), "1", "paper Eq. (22)")
    amplitudes: tuple[float, ...] = _tuple_p(
        (1.0, 0.6, 0.4), "N m", "assumed: ~2 % of the mean propeller torque at 20 Hz, falling with order"
    )
    amplitudes_scale_with_speed_squared: bool = _p(
        True, "-", "assumed: propeller torque ~ n^2, amplitudes given at 20 Hz crank speed"
    )
    reference_crank_hz: float = _p(20.0, "Hz", "assumed: speed at which amplitudes are given")
    rated_crank_hz: float = _p(60.0, "Hz", "assumed: Kubota Z482 rated speed 3600 rpm (data sheet)")
    rated_torque_nm: float = _p(
        0.0, "N m", "assumed: propeller matched to the engine, whose full-fuel mean torque at the rated "
        "speed (through the gear) it absorbs there (0); a value > 0 is the driven shaft's rated torque")


_GROUPS: dict[str, type] = {
    "crankshaft": CrankshaftParameters,
    "cylinder": CylinderParameters,
    "pressure": GasPressureParameters,
    "gearbox": GearboxParameters,
    "shaft": DrivenShaftParameters,
    "damping": DampingParameters,
    "load": LoadParameters,
}


@dataclass
class DrivetrainParameters:
    """All parameters of one drivetrain (engine + gearbox + driven shaft + load)."""

    name: str = "beta14-tmc40p"
    crankshaft: CrankshaftParameters = field(default_factory=CrankshaftParameters)
    cylinder: CylinderParameters = field(default_factory=CylinderParameters)
    pressure: GasPressureParameters = field(default_factory=GasPressureParameters)
    gearbox: GearboxParameters = field(default_factory=GearboxParameters)
    shaft: DrivenShaftParameters = field(default_factory=DrivenShaftParameters)
    damping: DampingParameters = field(default_factory=DampingParameters)
    load: LoadParameters = field(default_factory=LoadParameters)
    #: Provenance of values that differ from a field's default source: "group.field" -> source.
    sources: dict[str, str] = field(default_factory=dict)
    description: str = ""

    GROUPS: ClassVar[dict[str, type]] = _GROUPS

    # -- provenance ---------------------------------------------------------
    def source(self, key: str) -> str:
        """Provenance of parameter ``"group.field"``."""
        if key in self.sources:
            return self.sources[key]
        group, name = key.split(".", 1)
        return str(_field(self.GROUPS[group], name).metadata["source"])

    def unit(self, key: str) -> str:
        """Unit of parameter ``"group.field"``."""
        group, name = key.split(".", 1)
        return str(_field(self.GROUPS[group], name).metadata["unit"])

    def get(self, key: str) -> Any:
        """Value of parameter ``"group.field"``."""
        group, name = key.split(".", 1)
        return getattr(getattr(self, group), name)

    def with_values(self, values: dict[str, Any], source: str) -> DrivetrainParameters:
        """A copy with ``{"group.field": value}`` replaced, each marked with ``source``."""
        new = self.copy()
        for key, value in values.items():
            group, name = key.split(".", 1)
            if group not in self.GROUPS:
                raise ParameterError(f"unknown parameter group {group!r} in {key!r}")
            _field(self.GROUPS[group], name)
            setattr(getattr(new, group), name, value)
            new.sources[key] = source
        return new

    def copy(self) -> DrivetrainParameters:
        """A deep copy."""
        return DrivetrainParameters.from_dict(self.to_dict())

    # -- JSON ---------------------------------------------------------------
    # Kept by hand, not on plaindata: the parameter file is a published format (hand-edited files,
    # calibrations stored per asset) that nests every parameter of a group as {"value", "unit",
    # "source"}, the unit from the field's metadata and the source from this set's `sources` or
    # the field's; reading takes a bare value too and keeps a source only where it differs.
    # The fields hold the values alone, so no field-driven form can write or read this.
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form with value, unit and source of every parameter."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for group in self.GROUPS:
            obj = getattr(self, group)
            entries = {}
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if isinstance(value, tuple):
                    value = list(value)
                entries[f.name] = {
                    "value": value,
                    "unit": f.metadata["unit"],
                    "source": self.source(f"{group}.{f.name}"),
                }
            out[group] = entries
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DrivetrainParameters:
        """Build from the JSON form; missing parameters keep their defaults."""
        if not isinstance(data, dict):
            raise ParameterError("a parameter file must hold a JSON object")
        unknown = set(data) - set(cls.GROUPS) - {"name", "description"}
        if unknown:
            raise ParameterError(f"unknown parameter groups: {', '.join(sorted(unknown))}")
        params = cls(name=str(data.get("name", "custom")), description=str(data.get("description", "")))
        for group, gcls in cls.GROUPS.items():
            entries = data.get(group, {})
            if not isinstance(entries, dict):
                raise ParameterError(f"parameter group {group!r} must be an object")
            obj = getattr(params, group)
            for name, entry in entries.items():
                f = _field(gcls, name)
                if isinstance(entry, dict):
                    if "value" not in entry:
                        raise ParameterError(f"{group}.{name}: missing 'value'")
                    value, source = entry["value"], entry.get("source")
                else:
                    value, source = entry, None
                setattr(obj, name, _coerce(f, value, f"{group}.{name}"))
                if source is not None and source != f.metadata["source"]:
                    params.sources[f"{group}.{name}"] = str(source)
        params.validate()
        return params

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON form to ``path``."""
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=2)
            fh.write("\n")

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> DrivetrainParameters:
        """Read a parameter file written by :meth:`save` (or by hand)."""
        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except json.JSONDecodeError as exc:
            raise ParameterError(f"{os.fspath(path)}: not valid JSON ({exc})") from exc
        return cls.from_dict(data)

    def validate(self) -> None:
        """Raise :class:`ParameterError` for physically impossible values."""
        for group in self.GROUPS:
            obj = getattr(self, group)
            for f in dataclasses.fields(obj):
                value = getattr(obj, f.name)
                if isinstance(value, bool | str):
                    continue
                values = value if isinstance(value, tuple) else (value,)
                for v in values:
                    if not math.isfinite(v):
                        raise ParameterError(f"{group}.{f.name} must be finite, got {v}")
        positive = [
            "crankshaft.I0", "crankshaft.I3", "crankshaft.K0", "crankshaft.K1", "crankshaft.K2",
            "crankshaft.K3", "gearbox.Ip", "gearbox.Ig", "gearbox.Ic", "gearbox.Id", "gearbox.Kc",
            "gearbox.face_width", "gearbox.module", "shaft.length", "shaft.radius",
            "cylinder.rod_length", "cylinder.crank_radius", "cylinder.bore",
            "pressure.compression_ratio", "pressure.intake_pressure",
        ]
        for key in positive:
            if not self.get(key) > 0:
                raise ParameterError(f"{key} must be positive, got {self.get(key)}")
        if self.cylinder.crank_radius >= self.cylinder.rod_length:
            raise ParameterError("cylinder.crank_radius must be shorter than cylinder.rod_length")
        if len(self.load.harmonics) != len(self.load.amplitudes):
            raise ParameterError("load.harmonics and load.amplitudes must have the same length")
        nonnegative = ["gearbox.clutch_damper_stiffness", "gearbox.clutch_damper_damping", "shaft.overhung_mass",
                       "shaft.gravity_arm", "shaft.mesh_force_arm", "shaft.thrust_per_torque",
                       "shaft.thrust_offset", "load.rated_torque_nm"]
        for key in nonnegative:
            if not self.get(key) >= 0:
                raise ParameterError(f"{key} must be >= 0, got {self.get(key)}")
        if not self.load.rated_crank_hz > 0:
            raise ParameterError(f"load.rated_crank_hz must be positive, got {self.load.rated_crank_hz}")
        if self.pressure.shape not in ("wiebe", "measured"):
            raise ParameterError(f"pressure.shape must be 'wiebe' or 'measured', got {self.pressure.shape!r}")


def _field(gcls: type, name: str) -> dataclasses.Field[Any]:
    for f in dataclasses.fields(gcls):
        if f.name == name:
            return f
    raise ParameterError(f"unknown parameter {name!r} in group {gcls.__name__}")


def _coerce(f: dataclasses.Field[Any], value: Any, key: str) -> Any:
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
    try:
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise TypeError
            return value
        if isinstance(default, int):
            if float(value) != int(value):
                raise TypeError
            return int(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, tuple):
            return tuple(float(v) for v in value)
        if isinstance(default, str):
            return str(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{key}: invalid value {value!r}") from exc
    return value
