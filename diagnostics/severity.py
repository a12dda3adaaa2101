"""Severity estimates from simulated feature–severity tables.

A :class:`SeverityModel` is plain data: for each fault a
:class:`SeverityRelation` holds, per grid speed, a monotone table (a
:class:`SeverityCurve`) from a feature measure to a severity — misfire
fraction against the ratio of ``0.5x`` to its normal value, open-crack
stiffness ratio against the ``5fd`` amplitude — and a :class:`DepthMap`
from stiffness ratio to the crack depth the faithful crack model gives.
The tables are filled from simulation by the service; here they are only
stored, checked and interpolated.

Interpolation is piecewise linear in the measure (monotone tables stay
monotone) and linear in speed between the two neighbouring grid speeds; a
measure beyond a table is clamped to the table's end and flagged; a speed
outside the tables' range gives no estimate.

:func:`crack_signature` reads the simulated crack feature of a crack of a given
open-crack stiffness ratio at a speed (the crack rule's assessability gate).
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from diagnostics.errors import SeverityModelError
from plaindata import PlainData

__all__ = ["CLOSED_OPEN_FRACTION", "CRACK_PHASOR_MOVES", "FAULTS", "MEASURES", "CrackBreathing", "DepthMap",
           "SeverityCurve", "SeverityModel", "SeverityRelation", "crack_phasor_move", "crack_signature",
           "signature_speed", "signature_speeds"]

Fault = Literal["misfire", "crack"]
Measure = Literal["value", "ratio_to_normal"]
#: Faults a severity relation can belong to.
FAULTS: tuple[str, ...] = ("misfire", "crack")
#: How a relation's table reads the feature: the value itself, or value / normal mean.
MEASURES: tuple[str, ...] = ("value", "ratio_to_normal")

#: Open fraction (of the record) below which a simulated crack counts as staying closed.
CLOSED_OPEN_FRACTION = 0.005

_FORMAT = "iasmon-severity"
_VERSION = 1


def _floats(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise SeverityModelError(f"{name} must be a list of numbers")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise SeverityModelError(f"{name} holds a non-number {v!r}")
        if not math.isfinite(v):
            raise SeverityModelError(f"{name} holds a non-finite value {v!r}")
        out.append(float(v))
    return tuple(out)


def _direction(name: str, ys: tuple[float, ...]) -> int:
    """+1 non-decreasing, -1 non-increasing, 0 constant; error if neither."""
    d = np.diff(ys)
    if np.all(d >= 0) and np.any(d > 0):
        return 1
    if np.all(d <= 0) and np.any(d < 0):
        return -1
    if np.all(d == 0):
        return 0
    raise SeverityModelError(f"{name} is not monotone: {list(ys)}")


@dataclass(frozen=True)
class SeverityCurve(PlainData):
    """A monotone table measure → severity at one grid speed.

    Parameters
    ----------
    crank_hz : float
        Grid speed of the table, Hz.
    measures : sequence of float
        Feature measures (value in °/s, or a ratio), strictly monotone, ≥ 2 points.
    severities : sequence of float
        Severity at each measure, monotone in the measure.

    Raises
    ------
    SeverityModelError
        Fewer than 2 points, unequal lengths, non-finite or non-monotone values.
    """

    PLAIN_WHAT = "severity curve"
    PLAIN_ERROR = SeverityModelError

    crank_hz: float
    measures: tuple[float, ...]
    severities: tuple[float, ...]

    def __post_init__(self) -> None:
        (speed,) = _floats("crank_hz", [self.crank_hz])
        if speed <= 0.0:
            raise SeverityModelError(f"severity curve speed must be positive, got {speed}")
        xs = _floats("measures", self.measures)
        ys = _floats("severities", self.severities)
        if len(xs) != len(ys) or len(xs) < 2:
            raise SeverityModelError(
                f"severity curve at {speed:g} Hz needs ≥ 2 (measure, severity) pairs of equal "
                f"length, got {len(xs)} and {len(ys)}")
        order = np.argsort(xs)
        xs = tuple(xs[i] for i in order)
        ys = tuple(ys[i] for i in order)
        if np.any(np.diff(xs) <= 0):
            raise SeverityModelError(f"severity curve at {speed:g} Hz repeats a measure: {xs}")
        _direction(f"severities of the curve at {speed:g} Hz", ys)
        object.__setattr__(self, "crank_hz", speed)
        object.__setattr__(self, "measures", xs)
        object.__setattr__(self, "severities", ys)

    def estimate(self, measure: float) -> tuple[float, str | None]:
        """Severity at ``measure`` and a clamp flag (``"below-table"``/``"above-table"``)."""
        flag = ("below-table" if measure < self.measures[0]
                else "above-table" if measure > self.measures[-1] else None)
        return float(np.interp(measure, self.measures, self.severities)), flag


@dataclass(frozen=True)
class SeverityRelation(PlainData):
    """The simulated relation between one feature and one fault's severity.

    Parameters
    ----------
    fault : {"misfire", "crack"}
        The rule whose findings this relation grades.
    feature : str
        Feature name, e.g. ``"0.5x"`` or ``"5fd"``.
    severity : str
        Name of the severity, e.g. ``"misfire_fraction"`` or ``"stiffness_ratio"``.
    measure : {"value", "ratio_to_normal"}
        The tables' abscissa: the feature value, or the value divided by the
        normal mean at that speed (taken from the baseline band).
    curves : sequence of SeverityCurve
        One table per grid speed, distinct speeds; all monotone the same way.
    """

    PLAIN_WHAT = "severity relation"
    PLAIN_ERROR = SeverityModelError
    PLAIN_REQUIRED = ("fault", "feature", "severity", "measure", "curves")

    fault: str
    feature: str
    severity: str
    measure: str
    curves: tuple[SeverityCurve, ...]

    def __post_init__(self) -> None:
        if self.fault not in FAULTS:
            raise SeverityModelError(f"fault must be one of {FAULTS}, got {self.fault!r}")
        if self.measure not in MEASURES:
            raise SeverityModelError(f"measure must be one of {MEASURES}, got {self.measure!r}")
        for name in ("feature", "severity"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise SeverityModelError(f"severity relation {name} must be a non-empty string")
        curves = tuple(sorted(self.curves, key=lambda c: c.crank_hz))
        if not curves:
            raise SeverityModelError(f"severity relation {self.severity!r} has no curve")
        speeds = [c.crank_hz for c in curves]
        if len(set(speeds)) != len(speeds):
            raise SeverityModelError(f"severity relation {self.severity!r} repeats a speed: "
                                     f"{speeds}")
        dirs = {_direction("severities", c.severities) for c in curves} - {0}
        if len(dirs) > 1:
            raise SeverityModelError(
                f"severity relation {self.severity!r}: curves disagree on the direction")
        object.__setattr__(self, "curves", curves)

    @property
    def speeds_hz(self) -> tuple[float, ...]:
        """Grid speeds of the tables, Hz, ascending."""
        return tuple(c.crank_hz for c in self.curves)

    def estimate(self, value: float, crank_hz: float, *,
                 normal_mean: float | None = None) -> dict[str, Any] | None:
        """Severity for a measured feature value at a crank speed.

        Parameters
        ----------
        value : float
            Measured feature value (°/s for components).
        crank_hz : float
            Crank speed, Hz.
        normal_mean : float, optional
            Normal mean of the feature at this speed; required when
            ``measure == "ratio_to_normal"``.

        Returns
        -------
        dict or None
            ``{severity: s, "measure": kind, "x": abscissa, "clamped": flag}``;
            None when the speed is outside the tables or the normal mean is
            missing or not positive.
        """
        if self.measure == "ratio_to_normal":
            if normal_mean is None or not normal_mean > 0.0:
                return None
            x = value / normal_mean
        else:
            x = value
        speeds = self.speeds_hz
        if not speeds[0] <= crank_hz <= speeds[-1]:
            return None
        j = int(np.searchsorted(speeds, crank_hz, side="left"))
        if speeds[j] == crank_hz:
            s, flag = self.curves[j].estimate(x)
        else:
            lo, hi = self.curves[j - 1], self.curves[j]
            w = (crank_hz - lo.crank_hz) / (hi.crank_hz - lo.crank_hz)
            s_lo, f_lo = lo.estimate(x)
            s_hi, f_hi = hi.estimate(x)
            s = (1.0 - w) * s_lo + w * s_hi
            flag = f_lo or f_hi
        return {self.severity: s, "measure": self.measure, "x": x, "clamped": flag}


@dataclass(frozen=True)
class DepthMap(PlainData):
    """Open-crack stiffness ratio → crack depth of the faithful crack model.

    Parameters
    ----------
    stiffness_ratios : sequence of float
        Open-crack stiffness ratios K_open/K_d0 in (0, 1], strictly monotone.
    depths_mm : sequence of float
        Crack depth (mm, ≥ 0) giving each ratio; monotone (deeper → lower ratio).
    """

    PLAIN_WHAT = "depth map"
    PLAIN_ERROR = SeverityModelError

    stiffness_ratios: tuple[float, ...]
    depths_mm: tuple[float, ...]

    def __post_init__(self) -> None:
        rs = _floats("stiffness_ratios", self.stiffness_ratios)
        ds = _floats("depths_mm", self.depths_mm)
        if len(rs) != len(ds) or len(rs) < 2:
            raise SeverityModelError("depth map needs ≥ 2 (stiffness ratio, depth) pairs of "
                                     f"equal length, got {len(rs)} and {len(ds)}")
        if any(not 0.0 < r <= 1.0 for r in rs) or any(d < 0.0 for d in ds):
            raise SeverityModelError("depth map: ratios must lie in (0, 1] and depths be ≥ 0")
        order = np.argsort(rs)
        rs = tuple(rs[i] for i in order)
        ds = tuple(ds[i] for i in order)
        if np.any(np.diff(rs) <= 0):
            raise SeverityModelError(f"depth map repeats a stiffness ratio: {rs}")
        if _direction("depth map depths", ds) > 0:
            raise SeverityModelError("depth map: a deeper crack must give a lower stiffness ratio")
        object.__setattr__(self, "stiffness_ratios", rs)
        object.__setattr__(self, "depths_mm", ds)

    def depth_mm(self, stiffness_ratio: float) -> tuple[float | None, str | None]:
        """Depth for a stiffness ratio, and a note when it is outside the table.

        A ratio below the table (a softer crack than the deepest tabulated)
        gives ``None``: the faithful model has no depth for it.
        """
        rs, ds = self.stiffness_ratios, self.depths_mm
        if stiffness_ratio < rs[0]:
            return None, (f"stiffness ratio {stiffness_ratio:.3g} is below what the faithful "
                          f"crack model reaches (deepest {ds[0]:g} mm gives {rs[0]:.4g})")
        if stiffness_ratio > rs[-1]:
            return ds[-1], (f"stiffness ratio {stiffness_ratio:.4g} is above the table; "
                            f"shallowest tabulated depth {ds[-1]:g} mm")
        return float(np.interp(stiffness_ratio, rs, ds)), None


@dataclass(frozen=True)
class CrackBreathing(PlainData):
    """How the severity tables' simulated cracks breathed at one grid speed.

    Parameters
    ----------
    crank_hz : float
        Grid speed, Hz.
    crack_model : str
        Breathing model of the simulation (``"stress"``, ``"twist"``, ``"rotation"``).
    stiffness_ratios : sequence of float
        Open-crack stiffness ratios K_open/Kd0 simulated.
    open_fractions : sequence of float
        Fraction of the record each crack was open, 0-1.
    mean_torque_nm : float
        Mean torque the driven shaft carried, N m (0 unloaded).
    """

    PLAIN_WHAT = "crack breathing"
    PLAIN_ERROR = SeverityModelError
    PLAIN_REQUIRED = ("crank_hz", "crack_model", "stiffness_ratios", "open_fractions", "mean_torque_nm")

    crank_hz: float
    crack_model: str
    stiffness_ratios: tuple[float, ...]
    open_fractions: tuple[float, ...]
    mean_torque_nm: float

    def __post_init__(self) -> None:
        (speed, torque) = _floats("crank_hz, mean_torque_nm", [self.crank_hz, self.mean_torque_nm])
        rs = _floats("stiffness_ratios", self.stiffness_ratios)
        fs = _floats("open_fractions", self.open_fractions)
        if len(rs) != len(fs) or not rs:
            raise SeverityModelError("crack breathing needs equal, non-empty lists of stiffness ratios and "
                                     f"open fractions, got {len(rs)} and {len(fs)}")
        if any(not 0.0 <= f <= 1.0 for f in fs):
            raise SeverityModelError(f"crack open fractions must lie in [0, 1], got {list(fs)}")
        if not isinstance(self.crack_model, str) or not self.crack_model:
            raise SeverityModelError("crack breathing needs the name of its crack model")
        object.__setattr__(self, "crank_hz", speed)
        object.__setattr__(self, "mean_torque_nm", torque)
        object.__setattr__(self, "stiffness_ratios", rs)
        object.__setattr__(self, "open_fractions", fs)

    def open_fraction(self, stiffness_ratio: float) -> float:
        """Open fraction of the simulated crack nearest in stiffness ratio to ``stiffness_ratio``."""
        cracked = [(abs(r - stiffness_ratio), f) for r, f in zip(self.stiffness_ratios, self.open_fractions,
                                                                  strict=True) if r < 1.0]
        return min(cracked)[1] if cracked else 0.0

    def hidden_reason(self, stiffness_ratio: float) -> str:
        """Why a crack of ``stiffness_ratio`` leaves the crack features inside the bands, as a clause.

        ``"under 145 N m mean torque this crack stays closed"`` where the simulated crack
        did not open; else ``"the healthy machine's own spread hides it"``.

        >>> b = CrackBreathing(20.0, "stress", (1.0, 0.3), (0.0, 0.0), 144.9)
        >>> b.hidden_reason(0.3)
        'under 145 N m mean torque this crack stays closed (open 0 % of the time, stress model)'
        """
        opened = self.open_fraction(stiffness_ratio)
        if opened < CLOSED_OPEN_FRACTION:
            load = (f"under {self.mean_torque_nm:.3g} N m mean torque" if abs(self.mean_torque_nm) > 0.0
                    else "without a mean torque")
            return (f"{load} this crack stays closed (open {100.0 * opened:.2g} % of the time, "
                    f"{self.crack_model} model)")
        return (f"the healthy machine's own spread hides it (the crack is open {100.0 * opened:.3g} % of the "
                f"time, {self.crack_model} model)")


@dataclass(frozen=True)
class SeverityModel(PlainData):
    """Severity relations for the faults, with the crack depth map.

    Parameters
    ----------
    relations : sequence of SeverityRelation
        At most one per (fault, feature).
    crack_depth : DepthMap, optional
        Applied to a relation whose severity is ``"stiffness_ratio"``.
    metadata : dict, optional
        Free provenance (simulation seed, parameter set, ...), plain JSON.
    """

    PLAIN_WHAT = "severity model"
    PLAIN_ERROR = SeverityModelError
    PLAIN_HEADER = MappingProxyType({"format": _FORMAT, "version": _VERSION})
    PLAIN_HEADER_READ = "check"  # a model nested in a baseline may omit format and version

    relations: tuple[SeverityRelation, ...] = ()
    crack_depth: DepthMap | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        keys = [(r.fault, r.feature) for r in self.relations]
        if len(set(keys)) != len(keys):
            raise SeverityModelError(f"severity model repeats a (fault, feature): {keys}")
        if not isinstance(self.metadata, Mapping):
            raise SeverityModelError("severity model metadata must be a JSON object")
        object.__setattr__(self, "relations", tuple(self.relations))

    def relation(self, fault: str, feature: str) -> SeverityRelation | None:
        """The relation grading ``fault`` from ``feature``, if any."""
        for r in self.relations:
            if r.fault == fault and r.feature == feature:
                return r
        return None

    def estimate(self, fault: str, feature: str, value: float, crank_hz: float, *,
                 normal_mean: float | None = None) -> dict[str, Any] | None:
        """Severity for a finding; adds ``depth_mm`` (and a note) for a stiffness ratio.

        Returns None when no relation covers ``(fault, feature)`` at this speed.
        """
        rel = self.relation(fault, feature)
        if rel is None:
            return None
        est = rel.estimate(value, crank_hz, normal_mean=normal_mean)
        if est is None:
            return None
        if rel.severity == "misfire_fraction":
            est.update(self.cylinder_difference(est["misfire_fraction"], crank_hz))
        if rel.severity == "stiffness_ratio" and self.crack_depth is not None:
            depth, note = self.crack_depth.depth_mm(est["stiffness_ratio"])
            est["depth_mm"] = depth
            if note is not None:
                est["depth_note"] = note
        return est

    def cylinder_difference(self, misfire_fraction: float, crank_hz: float) -> dict[str, Any]:
        """The cylinder difference a misfire of ``misfire_fraction`` makes, and whether it was compensated.

        ``cylinder_difference = m / (1 - m/2)``: the misfiring cylinder's combustion below the other's,
        relative to their mean (a compensated misfire and a cylinder imbalance of that size run the same
        cycle). ``compensated`` (where the model recorded ``misfire_compensation``, at the grid speed
        nearest ``crank_hz`` and the tabulated fraction nearest ``misfire_fraction``): True where the
        governor refuelled the simulated misfire, so the mean torque is restored and the fault reads as a
        cylinder imbalance; False where it could not (full fuel, or no mean load); None when unknown.

        >>> SeverityModel().cylinder_difference(0.25, 20.0)
        {'cylinder_difference': 0.2857142857142857, 'compensated': None}
        """
        m = min(max(float(misfire_fraction), 0.0), 1.0)
        out: dict[str, Any] = {"cylinder_difference": m / (1.0 - 0.5 * m), "compensated": None}
        raw = self.metadata.get("misfire_compensation") if isinstance(self.metadata, Mapping) else None
        try:
            rows = [(float(r["crank_hz"]), [float(x) for x in r["misfire_fractions"]], [bool(x) for x in
                                                                                       r["compensated"]])
                    for r in raw or ()]
        except (KeyError, TypeError, ValueError):
            rows = []
        rows = [r for r in rows if r[1] and len(r[1]) == len(r[2])]
        if rows and m > 0.0:
            _hz, fractions, flags = min(rows, key=lambda r: abs(r[0] - crank_hz))
            out["compensated"] = min(zip(fractions, flags, strict=True), key=lambda p: abs(p[0] - m))[1]
        return out

    def crack_breathing(self, crank_hz: float) -> CrackBreathing | None:
        """How the simulated cracks breathed at the grid speed nearest ``crank_hz``, if recorded.

        Read from the metadata's ``crack_breathing`` list; None for a model without it
        (one built before the record was kept) or a malformed entry.
        """
        raw = self.metadata.get("crack_breathing") if isinstance(self.metadata, Mapping) else None
        if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
            return None
        try:
            rows = [CrackBreathing.from_dict(r) for r in raw]
        except SeverityModelError:
            return None
        return min(rows, key=lambda r: abs(r.crank_hz - crank_hz))

    def hidden_crack_reason(self, stiffness_ratio: float, crank_hz: float) -> str:
        """Why a crack of ``stiffness_ratio`` at ``crank_hz`` stays inside the bands, as a clause.

        The simulated breathing's reason (:meth:`CrackBreathing.hidden_reason`) where the model
        recorded it; else the healthy machine's spread.
        """
        breathing = self.crack_breathing(crank_hz)
        if breathing is None:
            return "the healthy machine's own spread hides it"
        return breathing.hidden_reason(stiffness_ratio)

    def save(self, path: str | Path) -> None:
        """Write the model as JSON to ``path``."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False))

    @classmethod
    def load(cls, path: str | Path) -> SeverityModel:
        """Read a model written by :meth:`save`."""
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise SeverityModelError(f"cannot read severity model {path}: "
                                     f"{exc.strerror or exc}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SeverityModelError(f"severity model {path} is not valid JSON: {exc}") from None
        return cls.from_dict(data)


def signature_speeds(model: SeverityModel) -> list[float]:
    """Speeds (Hz, ascending) at which ``model`` holds simulated fault signatures (its relations' curves
    and the raw crack tables of its metadata)."""
    speeds = {c.crank_hz for r in model.relations for c in r.curves}
    raw = model.metadata.get("crack_signatures", {}) if isinstance(model.metadata, Mapping) else {}
    for tables in raw.values() if isinstance(raw, Mapping) else []:
        for t in tables if isinstance(tables, Sequence) else []:
            if isinstance(t, Mapping) and isinstance(t.get("crank_hz"), int | float):
                speeds.add(float(t["crank_hz"]))
    return sorted(speeds)


def signature_speed(model: SeverityModel, crank_hz: float) -> float:
    """The speed ``model``'s signatures are read at for a recording at ``crank_hz`` (Hz): ``crank_hz``
    itself, or the nearest table speed beyond the outermost. A baseline whose bands cover a recording
    a few tenths of a hertz past its last grid speed has signatures simulated only at the grid speeds;
    its crack gate and its stated minimum detectable faults then read the last grid speed's."""
    speeds = signature_speeds(model)
    return min(max(crank_hz, speeds[0]), speeds[-1]) if speeds else crank_hz


def crack_signature(model: SeverityModel, feature: str, ratio: float, crank_hz: float) -> float | None:
    """The severity model's simulated ``feature`` of a crack with K_open/Kd0 = ``ratio`` at ``crank_hz``.

    Read from the raw tables in the model's metadata (``crack_signatures``: per speed the
    simulated ratios and values) where present, else from the crack relation's monotone
    curves; interpolated in the ratio within each speed's table and linearly between the two
    table speeds around ``crank_hz``. None where the tables do not cover the speed or the ratio.
    """
    tables: list[tuple[float, list[float], list[float]]] = []
    raw = model.metadata.get("crack_signatures", {}).get(feature) if isinstance(model.metadata, Mapping) else None
    if isinstance(raw, Sequence) and raw:
        try:
            tables = [(float(t["crank_hz"]), [float(x) for x in t["stiffness_ratios"]],
                       [float(x) for x in t["values"]]) for t in raw]
        except (KeyError, TypeError, ValueError):
            tables = []
    if not tables:
        rel = model.relation("crack", feature)
        if rel is None or rel.measure != "value":
            return None
        tables = [(c.crank_hz, list(c.severities), list(c.measures)) for c in rel.curves]
    return _table_value(tables, ratio, crank_hz)


#: Key of the severity model's metadata holding the simulated crack's move of the first crack sideband's
#: phasor: per speed the simulated K_open/Kd0 and ``|W(r) - W(1)|`` (``stiffness_ratios``, ``moves``;
#: dimensionless, relative to the 0.5x carrier, as the crack phasor rule's change).
CRACK_PHASOR_MOVES = "crack_phasor_moves"


def crack_phasor_move(model: SeverityModel, ratio: float, crank_hz: float) -> float | None:
    """The simulated crack's move ``|W(r) - W(1)|`` of the first crack sideband's phasor W at K_open/Kd0
    ``ratio`` and ``crank_hz`` (dimensionless, the units of :func:`diagnostics.phasor_rules.crack_phasor_check`'s
    change), from ``metadata["crack_phasor_moves"]``, interpolated as :func:`crack_signature`; None where the
    model holds no such table (one built before it was kept) or it does not cover the speed or the ratio."""
    raw = model.metadata.get(CRACK_PHASOR_MOVES) if isinstance(model.metadata, Mapping) else None
    if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
        return None
    try:
        tables = [(float(t["crank_hz"]), [float(x) for x in t["stiffness_ratios"]],
                   [float(x) for x in t["moves"]]) for t in raw]
    except (KeyError, TypeError, ValueError):
        return None
    return _table_value(tables, ratio, crank_hz)


def _table_value(tables: list[tuple[float, list[float], list[float]]], ratio: float,
                 crank_hz: float) -> float | None:
    """Per-speed tables (speed, ratios, values) read at ``ratio`` and ``crank_hz``: linear in the ratio
    within a speed's table, linear between the two table speeds around ``crank_hz``; None off them."""
    tables = sorted(tables, key=lambda t: t[0])
    speeds = [t[0] for t in tables]
    if not speeds or not speeds[0] <= crank_hz <= speeds[-1]:
        return None

    def at(sev: list[float], meas: list[float]) -> float | None:
        order = np.argsort(sev)
        xs = np.asarray(sev, float)[order]
        ys = np.asarray(meas, float)[order]
        if xs.size < 2 or not xs[0] <= ratio <= xs[-1]:
            return None
        return float(np.interp(ratio, xs, ys))

    j = int(np.searchsorted(speeds, crank_hz, side="left"))
    if speeds[j] == crank_hz:
        return at(tables[j][1], tables[j][2])
    lo, hi = at(tables[j - 1][1], tables[j - 1][2]), at(tables[j][1], tables[j][2])
    if lo is None or hi is None:
        return None
    w = (crank_hz - speeds[j - 1]) / (speeds[j] - speeds[j - 1])
    return (1.0 - w) * lo + w * hi
