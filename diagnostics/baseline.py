"""Baselines: the normal range of every feature at each grid speed, as plain data.

A :class:`Baseline` belongs to an asset and a sensor and holds, per grid
crankshaft speed, a :class:`Band` (min, max, mean, std, count) for every
feature. :meth:`Baseline.bands_at` interpolates linearly between grid speeds
and returns ``None`` outside the covered speed range, so a recording at an
uncovered speed never reads as normal.

Bands are built from feature vectors grouped by grid speed
(:func:`build_baseline`, e.g. simulated variants) or from normal recordings
at arbitrary speeds (:func:`baseline_from_features`), which are grouped onto
grid points by nearest speed within a tolerance, with an optional linear
speed correction inside each group. Given a :class:`~diagnostics.tolerance.ToleranceSpec`,
the bands of :func:`baseline_from_features` are two-sided normal tolerance
intervals ``mean ± k(n, ν, p, γ)·s`` that account for the number of records
behind them (commissioning a machine from a few of its own healthy records).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from diagnostics.calibration import HoleCalibration
from diagnostics.cylinders import CYCLE_PHASOR_FEATURES, ORDER_PHASOR_FEATURES
from diagnostics.errors import (
    BaselineError,
    InsufficientDataError,
    NoBaselineError,
)
from diagnostics.features import Features
from diagnostics.severity import SeverityModel
from diagnostics.sidebands import SIDEBAND_PHASOR_FEATURES
from plaindata import PlainData

if TYPE_CHECKING:
    from diagnostics.tolerance import ToleranceSpec

__all__ = [
    "DEFAULT_GRID_HZ",
    "LEVEL_POOLED",
    "LOG_FLOOR_FRACTION",
    "SOURCES",
    "SPEED_FIT_MIN_RECORDS",
    "Band",
    "Baseline",
    "GridPoint",
    "Provenance",
    "baseline_from_features",
    "build_baseline",
    "count_by_grid_speed",
]

#: Default grid of crankshaft speeds, Hz.
DEFAULT_GRID_HZ: tuple[float, ...] = (20.0, 24.0, 28.0, 32.0, 36.0, 40.0)
#: Where a baseline's bands come from.
SOURCES: tuple[str, ...] = ("simulation", "recordings")

#: Fewest records of a grid speed whose tolerance band is read off a straight-line fit against
#: speed: the fit costs a degree of freedom, and with ν = n − 2 < 4 the tolerance factor grows
#: faster than the speed trend it removes (k(4, ν=2) = 12.4 against k(4, ν=3) = 8.2 at p = 0.99,
#: γ = 0.95), so smaller groups get plain statistics.
SPEED_FIT_MIN_RECORDS = 6
#: In a spread pooled in the log domain, a value below this fraction of its grid speed's median
#: enters at that fraction (assumed, not fitted: half the day's typical level). An index with
#: the noise subtracted (the sideband index, ``sqrt(max(excess, 0))``) reads near or at 0 on a
#: day its sidebands sit at the noise floor; its log would widen the upper edge of every speed's
#: band with that one day (a crack then hides under it), and a 0 would leave the feature unpooled,
#: each speed's band from its own few records. The value itself stays inside its band.
LOG_FLOOR_FRACTION = 0.5
#: Features whose spread is pooled relative to another feature's level at each grid speed, in the
#: absolute domain, and held at a smaller exceedance: name → (the level's feature, the factor by
#: which its two-sided exceedance 1 − p is divided). 1x is the two cylinders' cancellation
#: residual, ``|R(f) + G(f) d|``: it moves with the day's cylinder imbalance d by the gas-torque
#: response G, which 0.5x carries, not in proportion to its own level (its log spread varies 3–5
#: times over the speeds where the relative-to-0.5x spread does not; docs/diagnosis.md). Its rise
#: alone calls a misfire, and the false-alarm target is held per machine (none among its ten
#: healthy records), so its interval covers all but a hundredth of the others' exceedance
#: (p = 0.9999 for the others' 0.99; assumed from that target, measured on development sets
#: before a held-out one, docs/diagnosis.md).
LEVEL_POOLED: Mapping[str, tuple[str, float]] = MappingProxyType({"1x": ("0.5x", 100.0)})

FORMAT = "iasmon-baseline"
VERSION = 1


def _number(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise BaselineError(f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise BaselineError(f"{what} must be finite, got {value!r}")
    return v


def _utc_now() -> str:
    return datetime.now(UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


@dataclass(frozen=True)
class Band(PlainData):
    """The normal range of one feature at one speed.

    Parameters
    ----------
    min, max : float
        Lowest and highest normal value (feature units: °/s for components).
    mean : float
        Mean normal value.
    std : float
        Spread: sample standard deviation (ddof = 1; 0 for a single value),
        or of the residuals of a speed fit (see :func:`baseline_from_features`).
    count : int
        Number of recordings behind the band (≥ 1).
    """

    PLAIN_WHAT = "band"
    PLAIN_ERROR = BaselineError

    min: float
    max: float
    mean: float
    std: float
    count: int

    def __post_init__(self) -> None:
        lo = _number("band min", self.min)
        hi = _number("band max", self.max)
        mean = _number("band mean", self.mean)
        std = _number("band std", self.std)
        if isinstance(self.count, bool) or not isinstance(self.count, numbers.Integral):
            raise BaselineError(f"band count must be an integer, got {self.count!r}")
        if self.count < 1:
            raise BaselineError(f"band count must be ≥ 1, got {self.count}")
        if lo > hi:
            raise BaselineError(f"band min {lo} exceeds its max {hi}")
        slack = 1e-9 * max(abs(lo), abs(hi), 1e-300)
        if not lo - slack <= mean <= hi + slack:
            raise BaselineError(f"band mean {mean} lies outside [{lo}, {hi}]")
        if std < 0.0:
            raise BaselineError(f"band std must be ≥ 0, got {std}")
        object.__setattr__(self, "min", lo)
        object.__setattr__(self, "max", hi)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "count", int(self.count))

    @property
    def width(self) -> float:
        """``max - min``."""
        return self.max - self.min

    @classmethod
    def from_values(cls, values: Sequence[float] | np.ndarray) -> Band:
        """Band of a set of normal values (std with ddof = 1)."""
        v = np.asarray(values, dtype=np.float64)
        if v.size == 0:
            raise InsufficientDataError("a band needs at least one value")
        if not np.all(np.isfinite(v)):
            raise BaselineError("band values must be finite")
        std = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
        mean = float(np.clip(np.mean(v), v.min(), v.max()))
        return cls(min=float(v.min()), max=float(v.max()), mean=mean, std=std, count=int(v.size))

    @staticmethod
    def interpolate(a: Band, b: Band, weight: float) -> Band:
        """Linear blend ``(1 - weight) a + weight b`` of min, max, mean and std.

        The count is the smaller of the two: the weaker of the bands behind it.
        """
        w = float(weight)

        def lerp(x: float, y: float) -> float:
            return (1.0 - w) * x + w * y

        lo, hi = lerp(a.min, b.min), lerp(a.max, b.max)
        return Band(min=lo, max=hi, mean=min(max(lerp(a.mean, b.mean), lo), hi),
                    std=lerp(a.std, b.std), count=min(a.count, b.count))


@dataclass(frozen=True)
class Provenance(PlainData):
    """Where a baseline comes from.

    Parameters
    ----------
    source : {"simulation", "recordings"}
    seed : int, optional
        Seed of the simulated variants (None for recordings).
    parameters : dict, optional
        Plain-JSON parameters of the generation (parameter set, variant
        spreads, file hashes, ...).
    created_at : str, optional
        ISO-8601 UTC time stamp, default now (e.g. ``"2026-12-12T05:30:00Z"``).
    """

    PLAIN_WHAT = "provenance"
    PLAIN_ERROR = BaselineError
    PLAIN_REQUIRED = ("source", "created_at")

    source: str
    seed: int | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    created_at: str = field(default_factory=_utc_now)

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise BaselineError(f"baseline source must be one of {SOURCES}, got {self.source!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, numbers.Integral)):
            raise BaselineError(f"baseline seed must be an integer or null, got {self.seed!r}")
        if not isinstance(self.parameters, Mapping):
            raise BaselineError("baseline parameters must be a JSON object")
        if not isinstance(self.created_at, str):
            raise BaselineError(f"created_at must be an ISO-8601 string, got {self.created_at!r}")
        try:
            stamp = datetime.fromisoformat(self.created_at)
        except ValueError:
            raise BaselineError(f"created_at {self.created_at!r} is not ISO-8601") from None
        if stamp.tzinfo is None or stamp.utcoffset() != UTC.utcoffset(None):
            raise BaselineError(f"created_at {self.created_at!r} must be in UTC")
        object.__setattr__(self, "parameters", dict(self.parameters))


@dataclass(frozen=True)
class GridPoint(PlainData):
    """The bands at one grid speed.

    Parameters
    ----------
    crank_hz : float
        Grid crankshaft speed, Hz.
    bands : dict of str to Band
        Band per feature name.
    speed_range_hz : tuple of float, optional
        Lowest and highest measured crank speed of the recordings behind the
        bands, Hz; default ``(crank_hz, crank_hz)``.
    """

    PLAIN_WHAT = "grid point"
    PLAIN_ERROR = BaselineError
    PLAIN_ORDER = ("crank_hz", "speed_range_hz", "bands")  # the file's order, not the fields'

    crank_hz: float
    bands: dict[str, Band]
    speed_range_hz: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        speed = _number("grid speed", self.crank_hz)
        if speed <= 0.0:
            raise BaselineError(f"grid speed must be positive, got {speed}")
        if not isinstance(self.bands, Mapping) or not self.bands:
            raise BaselineError(f"grid point {speed:g} Hz has no bands")
        for name, band in self.bands.items():
            if not isinstance(name, str) or not isinstance(band, Band):
                raise BaselineError(f"grid point {speed:g} Hz: bad band entry {name!r}")
        rng = self.speed_range_hz or (speed, speed)
        if isinstance(rng, str) or not isinstance(rng, Sequence) or len(rng) != 2:
            raise BaselineError(f"grid point {speed:g} Hz: speed_range_hz must be [lo, hi]")
        lo, hi = _number("speed range", rng[0]), _number("speed range", rng[1])
        if not 0.0 < lo <= hi:
            raise BaselineError(f"grid point {speed:g} Hz: bad speed range [{lo}, {hi}]")
        object.__setattr__(self, "crank_hz", speed)
        object.__setattr__(self, "bands", dict(self.bands))
        object.__setattr__(self, "speed_range_hz", (lo, hi))


@dataclass(frozen=True)
class Baseline(PlainData):
    """Normal bands of one asset's sensor over a grid of crankshaft speeds.

    Parameters
    ----------
    asset : str
        The engine + gearbox the baseline belongs to.
    sensor : str
        The sensor (e.g. ``"driven-encoder"``, ``"flywheel-pickup"``).
    grid : sequence of GridPoint
        Strictly increasing grid speeds.
    provenance : Provenance
    metadata : dict, optional
        Free plain-JSON metadata.
    severity : SeverityModel, optional
        Feature–severity relations for the findings.
    record_s : float, optional
        Shortest IAS record behind the bands, s (None when unknown). A simulated
        baseline written before this field existed takes its
        ``provenance.parameters["duration_s"]``.
    encoder_calibration : HoleCalibration, optional
        The sensor's hole spacing estimated from the records behind the bands
        (self-calibration at commissioning); records judged against this
        baseline are extracted with it, as its bands were.
    """

    PLAIN_WHAT = "baseline"
    PLAIN_ERROR = BaselineError
    PLAIN_HEADER = MappingProxyType({"format": FORMAT, "version": VERSION})
    PLAIN_HEADER_READ = "require"
    #: The file's order (provenance and metadata before the grid), not the fields'.
    PLAIN_ORDER = ("asset", "sensor", "provenance", "metadata", "grid", "severity", "record_s",
                   "encoder_calibration")
    PLAIN_JSON = MappingProxyType({"indent": 2, "allow_nan": False})  # strict JSON: no NaN

    asset: str
    sensor: str
    grid: tuple[GridPoint, ...]
    provenance: Provenance
    metadata: dict[str, Any] = field(default_factory=dict)
    severity: SeverityModel | None = None
    record_s: float | None = None
    encoder_calibration: HoleCalibration | None = None

    def __post_init__(self) -> None:
        for name in ("asset", "sensor"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise BaselineError(f"baseline {name} must be a non-empty string")
        grid = tuple(self.grid)
        if not grid:
            raise BaselineError("baseline has no grid point")
        speeds = [g.crank_hz for g in grid]
        if any(b <= a for a, b in itertools.pairwise(speeds)):
            raise BaselineError(f"baseline grid speeds must be strictly increasing: {speeds}")
        if not isinstance(self.provenance, Provenance):
            raise BaselineError("baseline provenance must be a Provenance")
        if not isinstance(self.metadata, Mapping):
            raise BaselineError("baseline metadata must be a JSON object")
        if self.encoder_calibration is not None and not isinstance(self.encoder_calibration, HoleCalibration):
            raise BaselineError("baseline encoder_calibration must be a HoleCalibration or None")
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "metadata", dict(self.metadata))
        legacy = self.provenance.parameters.get("duration_s")
        if (self.record_s is None and self.provenance.source == "simulation" and not isinstance(legacy, bool)
                and isinstance(legacy, int | float) and math.isfinite(legacy) and legacy > 0):
            object.__setattr__(self, "record_s", float(legacy))
        if self.record_s is not None:
            record = _number("baseline record_s", self.record_s)
            if record <= 0.0:
                raise BaselineError(f"baseline record_s must be positive, got {self.record_s!r}")
            object.__setattr__(self, "record_s", record)

    @property
    def grid_hz(self) -> tuple[float, ...]:
        """Grid speeds, Hz."""
        return tuple(g.crank_hz for g in self.grid)

    @property
    def speed_range_hz(self) -> tuple[float, float]:
        """Crank speeds covered, Hz: the grid, widened to the speeds measured at its ends, and, for
        tolerance-interval bands, to the range the baseline states (``metadata["tolerance"]["covered_hz"]``:
        the outermost grid speeds ± the grouping tolerance)."""
        first, last = self.grid[0], self.grid[-1]
        lo = min(first.crank_hz, (first.speed_range_hz or (first.crank_hz,))[0])
        hi = max(last.crank_hz, (last.speed_range_hz or (0.0, last.crank_hz))[1])
        stated = _covered_hz(self.metadata)
        if stated is not None:
            lo, hi = min(lo, stated[0]), max(hi, stated[1])
        return lo, hi

    @property
    def tolerance_intervals(self) -> bool:
        """Whether the bands are statistical tolerance intervals with stated coverage and confidence
        (``metadata["tolerance"]``, a baseline commissioned from recordings): their edges are then the
        rules' decision thresholds (:meth:`diagnostics.rule_config.RuleConfig.for_tolerance_bands`)."""
        return isinstance(self.metadata.get("tolerance"), Mapping)

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Names with a band at every grid speed."""
        common = set(self.grid[0].bands)
        for g in self.grid[1:]:
            common &= set(g.bands)
        return tuple(sorted(common))

    def bands_at(self, crank_hz: float) -> dict[str, Band] | None:
        """Bands at a crank speed, or None outside the covered range.

        Parameters
        ----------
        crank_hz : float
            Measured crankshaft speed, Hz.

        Returns
        -------
        dict of str to Band or None
            At a grid speed, its bands; between two grid speeds, their linear
            interpolation (features present at both only); beyond the first or
            last grid speed but within :attr:`speed_range_hz` (the speeds measured
            for it, or the range a commissioned baseline states), that end's bands
            held flat; otherwise None.
        """
        f = float(crank_hz)
        lo, hi = self.speed_range_hz
        if not math.isfinite(f) or not lo <= f <= hi:
            return None
        speeds = self.grid_hz
        f = min(max(f, speeds[0]), speeds[-1])
        j = int(np.searchsorted(speeds, f, side="left"))
        if speeds[j] == f:
            return dict(self.grid[j].bands)
        a, b = self.grid[j - 1], self.grid[j]
        w = (f - a.crank_hz) / (b.crank_hz - a.crank_hz)
        return {name: Band.interpolate(a.bands[name], b.bands[name], w)
                for name in a.bands if name in b.bands}

    def require_bands_at(self, crank_hz: float) -> dict[str, Band]:
        """As :meth:`bands_at`, but raise :class:`NoBaselineError` outside the range."""
        bands = self.bands_at(crank_hz)
        if bands is None:
            lo, hi = self.speed_range_hz
            raise NoBaselineError(f"crank speed {crank_hz:.3f} Hz is outside the baseline's "
                                  f"range {lo:.3f}–{hi:.3f} Hz")
        return bands

    def save(self, path: str | Path) -> None:
        """Write the baseline as JSON to ``path``."""
        Path(path).write_text(self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> Baseline:
        """Read a baseline written by :meth:`save`; :class:`BaselineError` on any defect."""
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise BaselineError(f"cannot read baseline {path}: {exc.strerror or exc}") from None
        except UnicodeDecodeError:
            raise BaselineError(f"baseline {path} is not a text (JSON) file") from None
        try:
            return cls.from_json(text)
        except BaselineError as exc:
            raise BaselineError(f"baseline {path}: {exc}") from None


def _covered_hz(metadata: Mapping[str, Any]) -> tuple[float, float] | None:
    """The covered speed range a tolerance-interval baseline states, Hz, or None."""
    tol = metadata.get("tolerance")
    rng = tol.get("covered_hz") if isinstance(tol, Mapping) else None
    if not isinstance(rng, Sequence) or isinstance(rng, str) or len(rng) != 2:
        return None
    try:
        lo, hi = _number("covered speed", rng[0]), _number("covered speed", rng[1])
    except BaselineError:
        return None
    return (lo, hi) if 0.0 <= lo <= hi else None


def _shortest_record(features: Sequence[Features]) -> float | None:
    """The shortest ``duration_s`` of ``features``, s; None when any is unknown."""
    durations = [f.duration_s for f in features]
    if not durations or any(d is None for d in durations):
        return None
    return min(d for d in durations if d is not None)


def _bands_plain(group: Sequence[Features], min_count: int) -> dict[str, Band]:
    table = [feat.values() for feat in group]
    names = sorted({n for row in table for n in row})
    bands = {}
    for name in names:
        vals = [row[name] for row in table if name in row]
        if len(vals) >= min_count:
            bands[name] = Band.from_values(vals)
    return bands


def _bands_speed_corrected(group: Sequence[Features], grid_hz: float,
                           min_count: int) -> dict[str, Band]:
    """Bands at ``grid_hz`` from a straight-line fit of each feature against speed."""
    table = [(feat.crank_hz - grid_hz, feat.values()) for feat in group]
    names = sorted({n for _, row in table for n in row})
    bands = {}
    for name in names:
        pairs = [(df, row[name]) for df, row in table if name in row]
        if len(pairs) < min_count:
            continue
        df = np.array([p[0] for p in pairs])
        v = np.array([p[1] for p in pairs])
        if v.size < 3 or np.ptp(df) <= 1e-9 * grid_hz:
            bands[name] = Band.from_values(v)
            continue
        slope, intercept = np.polyfit(df, v, 1)
        resid = v - (intercept + slope * df)
        std = float(np.sqrt(np.sum(resid**2) / (v.size - 2)))
        lo, hi = float(intercept + resid.min()), float(intercept + resid.max())
        bands[name] = Band(min=lo, max=hi, mean=float(min(max(intercept, lo), hi)), std=std,
                           count=int(v.size))
    return bands


def _tolerance_band(values: np.ndarray, offsets_hz: np.ndarray | None, grid_hz: float,
                    spec: ToleranceSpec) -> tuple[Band, float]:
    """Tolerance band ``centre ± k·s`` at ``grid_hz`` of one feature, and its factor k.

    With ``offsets_hz`` (record speed − grid speed, Hz) the centre is a straight-line fit's
    value at the grid speed, s the residual standard deviation (ν = n − 2) and n the effective
    number of records behind that value, ``1 / (1/n + x̄²/Sxx)``; otherwise the plain mean and
    sample standard deviation (ν = n − 1). The band also spans every record it is built from.
    """
    n = values.size
    if offsets_hz is not None:
        slope, centre = np.polyfit(offsets_hz, values, 1)
        resid = values - (centre + slope * offsets_hz)
        dof = float(n - 2)
        std = float(np.sqrt(np.sum(resid**2) / dof))
        sxx = float(np.sum((offsets_hz - offsets_hz.mean()) ** 2))
        n_eff = 1.0 / (1.0 / n + float(offsets_hz.mean()) ** 2 / sxx)
        lo_seen, hi_seen = float(centre + resid.min()), float(centre + resid.max())
    else:
        centre = float(np.mean(values))
        dof = float(n - 1)
        std = float(np.std(values, ddof=1))
        n_eff = float(n)
        lo_seen, hi_seen = float(values.min()), float(values.max())
    k = spec.factor(n_eff, dof)
    lo = min(float(centre) - k * std, lo_seen)
    hi = max(float(centre) + k * std, hi_seen)
    return Band(min=lo, max=hi, mean=float(min(max(centre, lo), hi)), std=std, count=int(n)), k


#: Phasor features read as (real, imaginary) pairs: their spread is pooled relative to the phasor's
#: magnitude at each speed (a signed part has no logarithm).
_PHASOR_PAIRS: tuple[tuple[str, str], ...] = (ORDER_PHASOR_FEATURES, CYCLE_PHASOR_FEATURES,
                                              SIDEBAND_PHASOR_FEATURES)


@dataclass(frozen=True)
class _GroupFit:
    """One feature at one grid speed: its centre, residuals and what they cost (pooling's input)."""

    centre: float
    resid: np.ndarray
    dof: int
    n_eff: float
    fitted: bool


def _group_fit(values: np.ndarray, offsets_hz: np.ndarray, fit: bool) -> _GroupFit:
    """Centre (mean, or a straight-line fit's value at the grid speed) and residuals of one group."""
    n = values.size
    if fit:
        slope, centre = np.polyfit(offsets_hz, values, 1)
        sxx = float(np.sum((offsets_hz - offsets_hz.mean()) ** 2))
        return _GroupFit(float(centre), values - (centre + slope * offsets_hz), n - 2,
                         1.0 / (1.0 / n + float(offsets_hz.mean()) ** 2 / sxx), True)
    centre = float(np.mean(values))
    return _GroupFit(centre, values - centre, n - 1, float(n), False)


# Over 80 lines with its docstring; the body is about 80 lines: one pass that pools each feature's spread
# over the speeds and writes every speed's band from it.
def _pooled_bands(groups: Sequence[tuple[float, Sequence[Features]]], min_count: int, spec: ToleranceSpec,
                  speed_correction: bool,
                  ) -> tuple[dict[float, dict[str, Band]], dict[float, list[float]], dict[str, Any]]:
    """Tolerance bands at every grid speed with one spread per feature pooled over the speeds.

    The healthy spread of a component relative to its level is a property of the machine that
    varies slowly with speed, so the residuals of every speed estimate it together:

    - a positive feature (an amplitude, an index) is pooled in the log domain: at grid speed i the
      band is ``exp(c_i ± k_i s)`` with c_i the mean (or speed fit) of log values there and
      (values below :data:`LOG_FLOOR_FRACTION` of their speed's median, zeros included, entering at
      that fraction)
      ``s² = Σ_i Σ_j r_ij² / ν``, ``ν = Σ_i (n_i − p_i)`` (p_i = 1 for a mean, 2 for a fit: 20 records
      at 5 speeds give ν = 15);
    - a phasor part (:data:`_PHASOR_PAIRS`) is pooled relative to the phasor's magnitude |c_i|:
      ``c_i ± k_i s |c_i|``;
    - a feature of :data:`LEVEL_POOLED` is pooled relative to its level feature's centre L_i at
      each speed, ``c_i ± k_i s L_i``, its k at the smaller exceedance stated there;
    - any other feature keeps its band of its own speed (:func:`_tolerance_band`).

    ``k_i = k(n_i, ν, p, γ)`` is the exact two-sided factor (:func:`diagnostics.tolerance.tolerance_factor`):
    the centre rests on the n_i records of speed i, the spread on all ν degrees of freedom. Every
    band also spans the records it is built from. Returns the bands, the factors per speed (at the
    stated coverage: :data:`LEVEL_POOLED`'s larger ones are stated by their coverage) and what was
    pooled.
    """
    tables = [(g, [(feat.crank_hz - g, feat.values()) for feat in group]) for g, group in groups]
    names = sorted({n for _, table in tables for _, row in table for n in row})
    bands: dict[float, dict[str, Band]] = {g: {} for g, _ in groups}
    factors: dict[float, list[float]] = {g: [] for g, _ in groups}
    fitted: set[float] = set()
    phasor_of = {n: pair for pair in _PHASOR_PAIRS for n in pair}
    pooled: dict[str, int] = {}
    relative_to: dict[str, str] = {}
    coverages: dict[str, float] = {}

    def columns(name: str) -> list[tuple[float, np.ndarray, np.ndarray]] | None:
        out = []
        for g, table in tables:
            pairs = [(df, row[name]) for df, row in table if name in row]
            if len(pairs) < max(min_count, 2):
                return None
            out.append((g, np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])))
        return out

    def fit_of(g: float, df: np.ndarray, y: np.ndarray) -> _GroupFit:
        fit = speed_correction and y.size >= SPEED_FIT_MIN_RECORDS and float(np.ptp(df)) > 1e-9 * g
        return _group_fit(y, df, fit)

    for name in names:
        cols = columns(name)
        if cols is None:
            continue
        pair = phasor_of.get(name)
        partner = None if pair is None else columns(pair[1] if pair[0] == name else pair[0])
        levels: list[float] | None = None
        level_of = LEVEL_POOLED.get(name)
        level_cols = None if level_of is None else columns(level_of[0])
        feature_spec = spec
        if pair is not None and partner is not None:
            fits = [fit_of(g, df, v) for g, df, v in cols]
            other = [fit_of(g, df, v) for g, df, v in partner]
            levels = [math.hypot(a.centre, b.centre) for a, b in zip(fits, other, strict=True)]
            if min(levels) <= 0.0:
                levels, fits = None, []
        elif level_of is not None and level_cols is not None:
            fits = [fit_of(g, df, v) for g, df, v in cols]
            levels = [fit_of(g, df, v).centre for g, df, v in level_cols]
            if min(levels) <= 0.0:
                levels, fits = None, []
            else:
                feature_spec = replace(spec, coverage=1.0 - (1.0 - spec.coverage) / level_of[1])
                relative_to[name], coverages[name] = level_of[0], feature_spec.coverage
        elif pair is None and all(float(v.min()) >= 0.0 and float(np.median(v)) > 0.0 for _, _, v in cols):
            fits = [fit_of(g, df, np.log(np.maximum(v, LOG_FLOOR_FRACTION * float(np.median(v)))))
                    for g, df, v in cols]
        else:
            fits = []
        dof = sum(f.dof for f in fits)
        if not fits or dof < 1:
            for g, df, v in cols:  # this feature's band of its own speed
                fit = speed_correction and v.size >= SPEED_FIT_MIN_RECORDS and float(np.ptp(df)) > 1e-9 * g
                bands[g][name], k = _tolerance_band(v, df if fit else None, g, spec)
                factors[g].append(k)
                if fit:
                    fitted.add(g)
            continue
        rel = [f.resid if levels is None else f.resid / lv for f, lv in zip(fits, levels or [1.0] * len(fits),
                                                                         strict=True)]
        s = math.sqrt(float(sum(np.sum(r * r) for r in rel)) / dof)
        pooled[name] = dof
        for i, ((g, _, v), f) in enumerate(zip(cols, fits, strict=True)):
            k = feature_spec.factor(f.n_eff, float(dof))
            if feature_spec is spec:  # the per-speed k stated is that of the baseline's own coverage
                factors[g].append(k)
            if f.fitted:
                fitted.add(g)
            if levels is None:  # log domain: a relative band about the geometric centre
                centre, lo, hi, std = (math.exp(f.centre), math.exp(f.centre - k * s), math.exp(f.centre + k * s),
                                       math.exp(f.centre) * s)
            else:
                centre, std = f.centre, s * levels[i]
                lo, hi = centre - k * std, centre + k * std
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
            bands[g][name] = Band(min=lo, max=hi, mean=min(max(centre, lo), hi), std=std, count=int(v.size))
    dofs = sorted(set(pooled.values()))
    info = {"method": "spread pooled over the grid speeds (log domain; phasor parts relative to the phasor's "
                      "magnitude; 1x relative to 0.5x's level), centre per speed",
            "features": sorted(pooled), "dof": dofs[0] if len(dofs) == 1 else dofs,
            "relative_to": relative_to, "coverage": coverages,
            "speed_fit": sorted(fitted)}
    return bands, factors, info


def _bands_tolerance(group: Sequence[Features], grid_hz: float, min_count: int, spec: ToleranceSpec,
                     speed_correction: bool) -> tuple[dict[str, Band], dict[str, Any]]:
    """Tolerance-interval bands at ``grid_hz`` and how they were built (records, k, speed fit)."""
    table = [(feat.crank_hz - grid_hz, feat.values()) for feat in group]
    names = sorted({n for _, row in table for n in row})
    bands = {}
    factors = []
    fitted = False
    for name in names:
        pairs = [(df, row[name]) for df, row in table if name in row]
        if len(pairs) < max(min_count, 2):
            continue
        df = np.array([p[0] for p in pairs])
        v = np.array([p[1] for p in pairs])
        fit = (speed_correction and v.size >= SPEED_FIT_MIN_RECORDS and np.ptp(df) > 1e-9 * grid_hz)
        bands[name], k = _tolerance_band(v, df if fit else None, grid_hz, spec)
        factors.append(k)
        fitted |= bool(fit)
    info = {"crank_hz": grid_hz, "records": len(group),
            "k_factor": max(factors) if factors else None, "speed_fit": fitted}
    return bands, info


def build_baseline(
    features_by_speed: Mapping[float, Sequence[Features]],
    *,
    asset: str,
    sensor: str,
    provenance: Provenance,
    metadata: Mapping[str, Any] | None = None,
    severity: SeverityModel | None = None,
    min_count: int = 1,
    max_speed_deviation: float = 0.1,
) -> Baseline:
    """Baseline from feature vectors already grouped by grid speed.

    Parameters
    ----------
    features_by_speed : mapping of float to sequence of Features
        Grid crank speed (Hz) → the normal feature vectors at that speed
        (e.g. simulated variants).
    asset, sensor : str
        Owner of the baseline.
    provenance : Provenance
        Source, seed, parameters, creation time.
    metadata : mapping, optional
        Free plain-JSON metadata.
    severity : SeverityModel, optional
        Severity relations to carry along.
    min_count : int, optional
        Fewest values a band may be built from; a feature with fewer at a
        grid speed gets no band there.
    max_speed_deviation : float, optional
        Largest relative distance between a vector's measured crank speed
        and its grid speed; a larger one is taken as mislabelled input.

    Returns
    -------
    Baseline
        Bands with plain statistics (min, max, mean, std with ddof = 1) per
        grid speed; each grid point's ``speed_range_hz`` spans the measured
        crank speeds of its vectors.

    Raises
    ------
    InsufficientDataError
        A grid speed without vectors, or no band at all at a grid speed.
    BaselineError
        A non-positive grid speed or a vector far from its grid speed.
    """
    if min_count < 1:
        raise BaselineError(f"min_count must be ≥ 1, got {min_count}")
    if not features_by_speed:
        raise InsufficientDataError("no feature vectors to build a baseline from")
    grid = []
    for speed in sorted(features_by_speed):
        g = _number("grid speed", speed)
        if g <= 0.0:
            raise BaselineError(f"grid speed must be positive, got {speed!r}")
        group = list(features_by_speed[speed])
        if not group:
            raise InsufficientDataError(f"no feature vectors at grid speed {g:g} Hz")
        for feat in group:
            if not isinstance(feat, Features):
                raise BaselineError(f"grid speed {g:g} Hz holds a {type(feat).__name__}, "
                                    "not Features")
            if abs(feat.crank_hz - g) > max_speed_deviation * g:
                raise BaselineError(
                    f"a recording at {feat.crank_hz:.3f} Hz is listed under grid speed {g:g} Hz "
                    f"(more than {100 * max_speed_deviation:g} % away)")
        bands = _bands_plain(group, min_count)
        if not bands:
            raise InsufficientDataError(f"fewer than {min_count} vectors at grid speed {g:g} Hz")
        speeds = [feat.crank_hz for feat in group]
        grid.append(GridPoint(crank_hz=g, bands=bands, speed_range_hz=(min(speeds), max(speeds))))
    return Baseline(asset=asset, sensor=sensor, grid=tuple(grid), provenance=provenance,
                    metadata=dict(metadata or {}), severity=severity,
                    record_s=_shortest_record([f for g in features_by_speed.values() for f in g]))


def _auto_grid(speeds: Sequence[float], tolerance_hz: float) -> list[float]:
    """Grid points from sorted speeds: greedy groups spanning ≤ 2 tolerances, midpoints."""
    s = sorted(speeds)
    grid = []
    i = 0
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] - s[i] <= 2.0 * tolerance_hz:
            j += 1
        grid.append(0.5 * (s[i] + s[j]))
        i = j + 1
    return grid


def count_by_grid_speed(speeds_hz: Sequence[float], *, grid_hz: Sequence[float] | None = None,
                        tolerance_hz: float = 1.0) -> dict[float, int]:
    """How many records :func:`baseline_from_features` would group onto each grid speed.

    Parameters
    ----------
    speeds_hz : sequence of float
        The records' crank speeds, Hz.
    grid_hz : sequence of float, optional
        Grid speeds, Hz; default derived from the speeds as :func:`baseline_from_features` does.
    tolerance_hz : float
        Largest distance of a record from its grid speed, Hz (farther records count nowhere).

    Returns
    -------
    dict of float to int
        Grid speed (Hz) → records within ``tolerance_hz`` whose nearest grid speed it is.

    Examples
    --------
    >>> count_by_grid_speed([20.1, 19.8, 20.3, 30.0], grid_hz=[20.0, 30.0, 40.0])
    {20.0: 3, 30.0: 1, 40.0: 0}
    """
    speeds = [_number("crank speed", f) for f in speeds_hz]
    grid = _auto_grid(speeds, tolerance_hz) if grid_hz is None else sorted({_number("grid speed", g) for g in grid_hz})
    counts = dict.fromkeys(grid, 0)
    for f in speeds:
        if not grid:
            break
        g = min(grid, key=lambda x: abs(x - f))
        if abs(g - f) <= tolerance_hz:
            counts[g] += 1
    return counts


def _checked_features(features: Sequence[Features], *, tolerance_hz: float, min_count: int,
                      tolerance: ToleranceSpec | None) -> list[Features]:
    """The arguments of :func:`baseline_from_features` checked; the features as a non-empty list."""
    if not math.isfinite(tolerance_hz) or tolerance_hz <= 0.0:
        raise BaselineError(f"tolerance_hz must be positive, got {tolerance_hz!r}")
    if min_count < 1:
        raise BaselineError(f"min_count must be ≥ 1, got {min_count}")
    if tolerance is not None and min_count < 2:
        raise BaselineError(f"a tolerance band needs at least 2 records: min_count must be ≥ 2, got {min_count}")
    feats = list(features)
    for feat in feats:
        if not isinstance(feat, Features):
            raise BaselineError(f"expected Features, got {type(feat).__name__}")
    if not feats:
        raise InsufficientDataError("no normal recordings to build a baseline from")
    return feats


def _group_by_grid(feats: list[Features], grid: list[float],
                   tolerance_hz: float) -> tuple[dict[float, list[Features]], list[float]]:
    """Each record at its nearest grid speed (Hz) within ``tolerance_hz``; the crank speeds of the others."""
    groups: dict[float, list[Features]] = {g: [] for g in grid}
    dropped = []
    for feat in feats:
        g = min(grid, key=lambda x: abs(x - feat.crank_hz))
        if abs(g - feat.crank_hz) <= tolerance_hz:
            groups[g].append(feat)
        else:
            dropped.append(feat.crank_hz)
    return groups, dropped


def _grid_points(groups: dict[float, list[Features]], *, min_count: int, tolerance: ToleranceSpec | None,
                 speed_correction: bool, pool_speeds: bool
                 ) -> tuple[list[GridPoint], list[float], list[Features], list[dict[str, Any]], dict[str, Any] | None]:
    """The bands at every grid speed with enough records.

    Returns the grid points, the grid speeds left out (Hz), the records behind the
    points, the tolerance intervals' coverage per speed (with ``tolerance``), and how the
    spread was pooled over the speeds (None: each speed's own; :func:`_pooled_bands`).
    """
    points = []
    skipped = []
    used: list[Features] = []
    coverage: list[dict[str, Any]] = []
    dense = [(g, group) for g, group in groups.items() if len(group) >= min_count]
    pooling: dict[str, Any] | None = None
    pooled_bands: dict[float, dict[str, Band]] = {}
    pooled_k: dict[float, list[float]] = {}
    if tolerance is not None and pool_speeds and len(dense) >= 2:
        pooled_bands, pooled_k, pooling = _pooled_bands(dense, min_count, tolerance, speed_correction)
    for g, group in groups.items():
        if len(group) < min_count:
            skipped.append(g)
            continue
        if pooling is not None:
            bands = pooled_bands[g]
            coverage.append({"crank_hz": g, "records": len(group),
                             "k_factor": max(pooled_k[g]) if pooled_k[g] else None,
                             "speed_fit": g in pooling["speed_fit"]})
        elif tolerance is not None:
            bands, info = _bands_tolerance(group, g, min_count, tolerance, speed_correction)
            coverage.append(info)
        else:
            bands = (_bands_speed_corrected(group, g, min_count) if speed_correction
                     else _bands_plain(group, min_count))
        if not bands:
            skipped.append(g)
            continue
        used += group
        gs = [feat.crank_hz for feat in group]
        points.append(GridPoint(crank_hz=g, bands=bands, speed_range_hz=(min(gs), max(gs))))
    return points, skipped, used, coverage, pooling


# Over 80 lines by its numpydoc docstring; the body is about 50 lines of named steps.
def baseline_from_features(
    features: Sequence[Features],
    *,
    asset: str,
    sensor: str,
    provenance: Provenance | None = None,
    grid_hz: Sequence[float] | None = None,
    tolerance_hz: float = 1.0,
    speed_correction: bool = True,
    min_count: int = 3,
    metadata: Mapping[str, Any] | None = None,
    severity: SeverityModel | None = None,
    tolerance: ToleranceSpec | None = None,
    refuse_sparse: bool = False,
    encoder_calibration: HoleCalibration | None = None,
    pool_speeds: bool = True,
) -> Baseline:
    """Baseline from normal recordings at arbitrary speeds.

    Parameters
    ----------
    features : sequence of Features
        Feature vectors of normal recordings.
    asset, sensor : str
        Owner of the baseline.
    provenance : Provenance, optional
        Default: source ``"recordings"``, no seed, created now.
    grid_hz : sequence of float, optional
        Grid speeds, Hz. Default: derived from the data — the sorted speeds
        are cut greedily into groups spanning at most ``2 * tolerance_hz``,
        and each group's grid speed is its midpoint.
    tolerance_hz : float, optional
        A recording joins its nearest grid speed if within this distance, Hz;
        otherwise it is left out (listed in the metadata).
    speed_correction : bool, optional
        Fit each feature against speed with a straight line inside each
        group (≥ 3 recordings spread in speed) and centre the band at the
        fit's value at the grid speed: ``mean`` = fit, ``min``/``max`` = fit
        plus the extreme residuals, ``std`` = residual standard deviation
        (2 fitted parameters). This keeps the speed dependence inside a
        group out of the band's width. Otherwise plain statistics.
    min_count : int, optional
        Fewest recordings a grid point needs; sparser ones are dropped.
    metadata : mapping, optional
        Extra plain-JSON metadata; the grouping is recorded under ``"grouping"``.
    severity : SeverityModel, optional
    tolerance : ToleranceSpec, optional
        Build each band as a two-sided normal tolerance interval
        ``centre ± k(n, ν, p, γ)·s`` covering a proportion p of the healthy
        population with confidence γ (:mod:`diagnostics.tolerance`), widened
        to span every record behind it. The speed fit is then used only for
        groups of at least :data:`SPEED_FIT_MIN_RECORDS` (ν = n − 2, n the
        effective number of records at the grid speed). The coverage (p, γ,
        per grid speed its records and largest k) is recorded under
        ``metadata["tolerance"]``. Default: min/max bands as described above.
    refuse_sparse : bool, optional
        Raise :class:`InsufficientDataError` naming every grid speed with
        fewer than ``min_count`` recordings instead of leaving it out.
    encoder_calibration : HoleCalibration, optional
        Carried by the baseline: the hole spacing the features were extracted with.
    pool_speeds : bool, optional
        With ``tolerance`` and at least two grid speeds: estimate each feature's spread from
        the records of every speed together (:func:`_pooled_bands`: relative to its level, with
        ν = N − number of speeds degrees of freedom), each band centred on its own speed's
        records; ``k(n_i, ν, p, γ)`` then shrinks from k(4, 3) = 8.22 to k(4, 15) = 4.13 for
        4 records at each of 5 speeds (p = 0.99, γ = 0.95). False: each speed's own spread.
        Recorded under ``metadata["tolerance"]["pooled"]``.

    Returns
    -------
    Baseline
        With ``tolerance``, ``metadata["tolerance"]["covered_hz"]`` states the speeds judged:
        the outermost grid speeds ± ``tolerance_hz`` (the bands held flat beyond them,
        :meth:`Baseline.bands_at`).

    Raises
    ------
    InsufficientDataError
        No grid point has ``min_count`` recordings (or, with
        ``refuse_sparse``, any has fewer).
    BaselineError
        Bad arguments.
    """
    feats = _checked_features(features, tolerance_hz=tolerance_hz, min_count=min_count, tolerance=tolerance)
    speeds = [feat.crank_hz for feat in feats]
    grid = (_auto_grid(speeds, tolerance_hz) if grid_hz is None
            else sorted({_number("grid speed", g) for g in grid_hz}))
    if not grid or grid[0] <= 0.0:
        raise BaselineError(f"grid speeds must be positive, got {grid}")
    groups, dropped = _group_by_grid(feats, grid, tolerance_hz)
    sparse = {g: len(groups[g]) for g in grid if len(groups[g]) < min_count}
    if refuse_sparse and sparse:
        counts = ", ".join(f"{g:g} Hz: {c}" for g, c in sparse.items())
        raise InsufficientDataError(
            f"too few healthy recordings at {len(sparse)} grid speed(s) (need {min_count} within "
            f"{tolerance_hz:g} Hz of each): {counts}; record more there or leave those speeds out of the grid")
    points, skipped, used, coverage, pooling = _grid_points(
        groups, min_count=min_count, tolerance=tolerance, speed_correction=speed_correction,
        pool_speeds=pool_speeds)
    if not points:
        raise InsufficientDataError(
            f"no grid speed has {min_count} normal recordings within {tolerance_hz:g} Hz "
            f"(speeds {sorted(round(s, 3) for s in speeds)})")
    meta = dict(metadata or {})
    meta["grouping"] = {
        "method": "nearest-grid",
        "grid": "given" if grid_hz is not None else "auto",
        "tolerance_hz": tolerance_hz,
        "speed_correction": speed_correction,
        "min_count": min_count,
        "dropped_crank_hz": dropped,
        "skipped_grid_hz": skipped,
    }
    if tolerance is not None:
        first, last = points[0].crank_hz, points[-1].crank_hz
        meta["tolerance"] = {**tolerance.to_dict(), "speeds": coverage,
                             "skipped": [{"crank_hz": g, "records": len(groups[g])} for g in skipped],
                             "covered_hz": [max(first - tolerance_hz, 0.0), last + tolerance_hz],
                             "pooled": None if pooling is None else {
                                 k: v for k, v in pooling.items() if k != "speed_fit"}}
    return Baseline(asset=asset, sensor=sensor, grid=tuple(points),
                    provenance=provenance or Provenance(source="recordings"),
                    metadata=meta, severity=severity, record_s=_shortest_record(used),
                    encoder_calibration=encoder_calibration)
