"""The rule engine: a recording's features against the baseline bands at its speed.

- **Misfire**: the ``0.5x`` component falls below its band's lower edge by
  more than the misfire margin.
- **Crack**: the chosen n·f_driven components (default ``5fd``) rise above
  their bands' upper edges by more than the crack margin *and* the ripple
  index rises above its band by more than the ripple margin.

- **Cylinder imbalance** (not a fault): a component that a cylinder-to-
  cylinder difference raises (``1x``) lies above its band while the misfire
  rule does not fire. Healthy 1x is the cancellation residual of the two
  cylinders' phasors, 180° apart, so any imbalance beyond the baseline's
  raises it; only a rise far beyond the healthy range (the misfire rise
  margin) is a misfire. Reported as an ``imbalance`` finding and the
  condition ``cylinder-imbalance``; the verdict stays as the fault rules say.
- **Crack assessability**: with ``crack_assess_ratio`` set and a severity
  model at hand, the crack rule gives a verdict only where the model's
  simulated crack of that open-crack stiffness ratio would cross the
  threshold at the recording's speed; elsewhere the diagnosis says
  ``crack: not assessable`` and why, and no crack verdict is given.

Both can hold at once. A speed the baseline does not cover gives the verdict
``no-baseline``, never ``normal``. Every check is reported as a
:class:`Finding` with its evidence, exceeded or not.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from diagnostics.baseline import Band, Baseline
from diagnostics.cylinders import (
    CYCLE_PHASOR_FEATURES,
    ORDER_PHASOR_FEATURES,
    cycle_phasor_resolved,
    ideal_order_change,
    name_cylinder,
)
from diagnostics.errors import RuleConfigError, ShortRecordWarning
from diagnostics.features import RIPPLE_FEATURE, Features
from diagnostics.severity import SeverityModel
from diagnostics.verdicts import VERDICTS, Verdict

__all__ = [
    "CONDITIONS",
    "DEFAULT_RULE_PRESET",
    "RULE_PRESETS",
    "VERDICTS",
    "Diagnosis",
    "Finding",
    "Margin",
    "RuleConfig",
    "crack_signature",
    "diagnose",
    "record_warnings",
    "rule_preset",
]

#: Conditions a diagnosis can report beside its verdict (not faults): see :attr:`Diagnosis.conditions`.
CONDITIONS: tuple[str, ...] = ("cylinder-imbalance", "crack-not-assessable")


def _nonneg(what: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RuleConfigError(f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise RuleConfigError(f"{what} must be finite and ≥ 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Margin:
    """How far beyond a band's edge a value must lie to count.

    The margin is the largest of ``width_fraction * (max - min)``,
    ``edge_fraction * |edge|`` and ``absolute`` (feature units), so it stays
    positive for a band of zero width and scales with the band otherwise.

    Parameters
    ----------
    width_fraction : float
        Fraction of the band's width.
    edge_fraction : float
        Fraction of the edge's magnitude (a relative margin).
    absolute : float
        Floor in the feature's units (°/s for components).
    """

    width_fraction: float = 0.25
    edge_fraction: float = 0.0
    absolute: float = 0.0

    def __post_init__(self) -> None:
        for name in ("width_fraction", "edge_fraction", "absolute"):
            object.__setattr__(self, name, _nonneg(f"margin {name}", getattr(self, name)))

    def of(self, band: Band, edge: float) -> float:
        """The margin for ``band`` at its edge ``edge``."""
        return max(self.width_fraction * band.width, self.edge_fraction * abs(edge),
                   self.absolute)

    def to_dict(self) -> dict[str, float]:
        """Plain-JSON form."""
        return {"width_fraction": self.width_fraction, "edge_fraction": self.edge_fraction,
                "absolute": self.absolute}

    @classmethod
    def from_dict(cls, data: Any) -> Margin:
        """Inverse of :meth:`to_dict`; missing keys take their defaults."""
        if not isinstance(data, Mapping):
            raise RuleConfigError(f"a margin must be a JSON object, got {type(data).__name__}")
        unknown = set(data) - {"width_fraction", "edge_fraction", "absolute"}
        if unknown:
            raise RuleConfigError(f"unknown margin field(s) {sorted(unknown)}")
        return cls(**data)


@dataclass(frozen=True)
class RuleConfig:
    """Configuration of the misfire and crack rules.

    Parameters
    ----------
    misfire_feature : str
        Component whose drop signals misfire (``"0.5x"``).
    misfire_margin : Margin
        Default: a quarter of the band width, at least 2 % of the lower edge.
    misfire_rise_features : sequence of str
        Components whose *rise* also signals misfire (default none). A misfiring
        cylinder of a two-cylinder engine unbalances the two firings and raises
        the 1x order many times over; which way 0.5x moves depends on the
        cylinder.
    misfire_rise_margin : Margin
        Default: a quarter of the band width, at least 2 % of the upper edge.
    crack_features : sequence of str
        n·f_driven components whose rise signals a crack (``("5fd",)``).
    crack_mode : {"any", "all"}
        Whether any or all of ``crack_features`` must rise.
    crack_margin : Margin
        Default: a quarter of the band width, at least 2 % of the upper edge.
    ripple_margin : Margin
        Default: a quarter of the ripple band's width.
    crack_requires_ripple : bool
        The crack rule needs the ripple index too (the paper's rule); False
        uses the components alone.
    imbalance_features : sequence of str
        Components whose rise above the band, without a misfire, is reported
        as cylinder imbalance (default none).
    imbalance_margin : Margin
        Default: a quarter of the band width, at least 2 % of the upper edge.
    crack_assess_ratio : float or None
        Open-crack stiffness ratio K_open/Kd0 of the mildest crack the rule
        must be able to see for a crack verdict: with a severity model, a
        speed where that crack's simulated crack features stay below their
        thresholds is ``crack: not assessable``. None (default) does not gate.
    misfire_phasor_change : float or None
        With a cycle reference (the recording's 0.5x phasor referenced to cylinder 1's
        TDC, :data:`~diagnostics.cylinders.CYCLE_PHASOR_FEATURES`, and the baseline's
        healthy one): a misfire also when the phasor's change ``|z − H|`` exceeds this
        fraction of ``|H|`` (and 1.25 times the radius of the baseline's own spread)
        while lowering the 0.5x along ``H``. None (default): no phasor rule.
    misfire_order_phasor_change : float or None
        Without any reference: a misfire also when the 0.5x phasor referenced to the
        record's own 1.5 order (:data:`~diagnostics.cylinders.ORDER_PHASOR_FEATURES`)
        moves from the baseline's healthy one ``W`` by more than this fraction of ``|W|``
        (and 1.25 times the radius of the baseline's spread) while lowering it along
        ``W``; the direction of the move names the cylinder. None (default): no such rule.
    """

    misfire_feature: str = "0.5x"
    misfire_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    misfire_rise_features: tuple[str, ...] = ()
    misfire_rise_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    crack_features: tuple[str, ...] = ("5fd",)
    crack_mode: str = "any"
    crack_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    ripple_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.0))
    crack_requires_ripple: bool = True
    imbalance_features: tuple[str, ...] = ()
    imbalance_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    crack_assess_ratio: float | None = None
    misfire_phasor_change: float | None = None
    misfire_order_phasor_change: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.misfire_feature, str) or not self.misfire_feature:
            raise RuleConfigError("misfire_feature must be a feature name")
        feats = self.crack_features
        if isinstance(feats, str) or not isinstance(feats, Sequence) or not feats:
            raise RuleConfigError("crack_features must be a non-empty list of feature names")
        if not all(isinstance(f, str) and f for f in feats):
            raise RuleConfigError(f"crack_features must be feature names, got {feats!r}")
        if RIPPLE_FEATURE in feats:
            raise RuleConfigError("the ripple index is its own crack condition, not a component")
        if self.crack_mode not in ("any", "all"):
            raise RuleConfigError(f"crack_mode must be 'any' or 'all', got {self.crack_mode!r}")
        for name in ("misfire_margin", "misfire_rise_margin", "crack_margin", "ripple_margin"):
            if not isinstance(getattr(self, name), Margin):
                raise RuleConfigError(f"{name} must be a Margin")
        rise = self.misfire_rise_features
        if isinstance(rise, str) or not isinstance(rise, Sequence) or not all(isinstance(f, str) and f for f in rise):
            raise RuleConfigError(f"misfire_rise_features must be a list of feature names, got {rise!r}")
        object.__setattr__(self, "crack_features", tuple(feats))
        object.__setattr__(self, "misfire_rise_features", tuple(rise))
        imb = self.imbalance_features
        if isinstance(imb, str) or not isinstance(imb, Sequence) or not all(isinstance(f, str) and f for f in imb):
            raise RuleConfigError(f"imbalance_features must be a list of feature names, got {imb!r}")
        object.__setattr__(self, "imbalance_features", tuple(imb))
        if not isinstance(self.imbalance_margin, Margin):
            raise RuleConfigError("imbalance_margin must be a Margin")
        r = self.crack_assess_ratio
        if r is not None:
            if isinstance(r, bool) or not isinstance(r, int | float) or not 0.0 < float(r) < 1.0:
                raise RuleConfigError(f"crack_assess_ratio must be a stiffness ratio in (0, 1) or null, got {r!r}")
            object.__setattr__(self, "crack_assess_ratio", float(r))
        # a full misfire turns the order-referenced phasor by up to 180°: its change reaches 2
        for name, upper in (("misfire_phasor_change", 1.0), ("misfire_order_phasor_change", 2.0)):
            c = getattr(self, name)
            if c is not None:
                if isinstance(c, bool) or not isinstance(c, int | float) or not 0.0 < float(c) < upper:
                    raise RuleConfigError(f"{name} must be a fraction in (0, {upper:g}) or null, got {c!r}")
                object.__setattr__(self, name, float(c))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (for reports)."""
        return {"misfire_feature": self.misfire_feature,
                "misfire_margin": self.misfire_margin.to_dict(),
                "misfire_rise_features": list(self.misfire_rise_features),
                "misfire_rise_margin": self.misfire_rise_margin.to_dict(),
                "crack_features": list(self.crack_features), "crack_mode": self.crack_mode,
                "crack_margin": self.crack_margin.to_dict(),
                "ripple_margin": self.ripple_margin.to_dict(),
                "crack_requires_ripple": self.crack_requires_ripple,
                "imbalance_features": list(self.imbalance_features),
                "imbalance_margin": self.imbalance_margin.to_dict(),
                "crack_assess_ratio": self.crack_assess_ratio,
                "misfire_phasor_change": self.misfire_phasor_change,
                "misfire_order_phasor_change": self.misfire_order_phasor_change}

    @classmethod
    def from_dict(cls, data: Any) -> RuleConfig:
        """Inverse of :meth:`to_dict`; missing keys take their defaults."""
        if not isinstance(data, Mapping):
            raise RuleConfigError(f"rules must be a JSON object, got {type(data).__name__}")
        known = {"misfire_feature", "misfire_margin", "misfire_rise_features", "misfire_rise_margin",
                 "crack_features", "crack_mode", "crack_margin", "ripple_margin", "crack_requires_ripple",
                 "imbalance_features", "imbalance_margin", "crack_assess_ratio", "misfire_phasor_change",
                 "misfire_order_phasor_change"}
        unknown = set(data) - known
        if unknown:
            raise RuleConfigError(f"unknown rule field(s) {sorted(unknown)}")
        kw = dict(data)
        for name in ("misfire_margin", "misfire_rise_margin", "crack_margin", "ripple_margin", "imbalance_margin"):
            if name in kw:
                kw[name] = Margin.from_dict(kw[name])
        if "misfire_rise_features" in kw:
            rise = kw["misfire_rise_features"]
            if isinstance(rise, str) or not isinstance(rise, Sequence):
                raise RuleConfigError("misfire_rise_features must be a list of feature names")
            kw["misfire_rise_features"] = tuple(rise)
        if "imbalance_features" in kw:
            imb = kw["imbalance_features"]
            if isinstance(imb, str) or not isinstance(imb, Sequence):
                raise RuleConfigError("imbalance_features must be a list of feature names")
            kw["imbalance_features"] = tuple(imb)
        if "crack_features" in kw:
            feats = kw["crack_features"]
            if isinstance(feats, str) or not isinstance(feats, Sequence):
                raise RuleConfigError("crack_features must be a non-empty list of feature names")
            kw["crack_features"] = tuple(feats)
        if not isinstance(kw.get("crack_requires_ripple", True), bool):
            raise RuleConfigError("crack_requires_ripple must be true or false")
        return cls(**kw)


#: The ideal change of the cycle-referenced 0.5x phasor, relative to the healthy one, of a
#: misfire of fraction 0.25: one cylinder's phasor is 1/sqrt(2) of the healthy sum, so a
#: fraction m moves it by m/sqrt(2) of |H| (:mod:`diagnostics.cylinders`). The phasor rule of
#: the ``sideband`` preset fires above it: from physics, not fitted.
QUARTER_MISFIRE_CHANGE = 0.25 / math.sqrt(2.0)

#: The ideal change of the 0.5x phasor referenced to the 1.5 order of a misfire of fraction
#: 0.25 (:func:`diagnostics.cylinders.ideal_order_change`, 0.539): the order-phasor rule of the
#: ``sideband`` preset fires above it, from physics, not fitted. On a development set (held-out
#: seed 91, both parameter sets, 900 healthy imperfect machines each) thresholds 0.25-0.3 gave
#: 0.9-1.2 % misfire false alarms (8 % cylinder imbalance), 0.4 0.2-0.3 %, 0.5-0.6 the preset's
#: own 0-0.2 %; half misfires of cylinder 2 were found in 100 % from 0.25 to 0.6.
ORDER_QUARTER_MISFIRE_CHANGE = ideal_order_change(0.25)

#: Named rule sets. ``paper``: the paper's rule (Section 3.4), 5 f_driven above its band and
#: the ripple index above its band — also ``RuleConfig()``. ``sideband``: the crack sideband
#: index (:mod:`diagnostics.sidebands`) above its band by 0.35 of the band's width (at least
#: 0.001, the index's resolution on a 10 s record of the driven encoder); the rule
#: that detects a breathing crack in the faithful model, where 5 f_driven does not move (see
#: ``iasmon evaluate`` and docs/diagnosis.md); it also calls a misfire when 1x rises to more than
#: twice its band's upper edge (a misfire of cylinder 2 lowers 0.5x less than one of cylinder 1;
#: a half misfire raises 1x 2.6-7x above a baseline holding +/-8 % imbalance, issue 12), and reports a
#: smaller 1x rise as cylinder imbalance, not misfire. A crack verdict only where a crack of
#: K_open/Kd0 = 0.3 would cross the threshold at that speed (the severity tables), else
#: ``crack: not assessable``. It calls a misfire when the 0.5x phasor referenced to the record's
#: own 1.5 order moves by more than a quarter misfire's ideal change
#: (:data:`ORDER_QUARTER_MISFIRE_CHANGE`; a misfire of cylinder 2 turns 0.5x more than it lowers
#: it) and, with a cycle reference, when the referenced 0.5x phasor does
#: (:data:`QUARTER_MISFIRE_CHANGE`); either names the misfiring cylinder (:mod:`diagnostics.cylinders`).
RULE_PRESETS: dict[str, RuleConfig] = {
    "paper": RuleConfig(),
    "sideband": RuleConfig(crack_features=("sideband_index",), crack_requires_ripple=False,
                           crack_margin=Margin(0.35, 0.0, 0.001), misfire_rise_features=("1x",),
                           misfire_rise_margin=Margin(0.25, 1.0), imbalance_features=("1x",),
                           crack_assess_ratio=0.3, misfire_phasor_change=QUARTER_MISFIRE_CHANGE,
                           misfire_order_phasor_change=ORDER_QUARTER_MISFIRE_CHANGE),
}
#: The rule set the service and ``iasmon diagnose`` use unless told otherwise.
DEFAULT_RULE_PRESET = "sideband"


def rule_preset(name: str) -> RuleConfig:
    """The named rule set of :data:`RULE_PRESETS`; :class:`RuleConfigError` for another name."""
    try:
        return RULE_PRESETS[name]
    except KeyError:
        raise RuleConfigError(f"unknown rule set {name!r}; one of {', '.join(RULE_PRESETS)}") from None


@dataclass(frozen=True)
class Finding:
    """One rule check with its evidence.

    Attributes
    ----------
    rule : {"misfire", "crack", "imbalance"}
    feature : str
        Feature checked.
    value : float
        Measured value (°/s for components).
    band : Band
        Normal band at the recording's speed.
    margin : float
        Margin beyond the edge, feature units.
    threshold : float
        ``band.min - margin`` (direction "below") or ``band.max + margin`` ("above").
    direction : {"below", "above"}
        Which side of the band the fault drives the feature to.
    exceeded : bool
        The value lies beyond the threshold.
    severity : dict or None
        Severity estimate for an exceeded check where a relation exists.
    """

    rule: str
    feature: str
    value: float
    band: Band
    margin: float
    threshold: float
    direction: str
    exceeded: bool
    severity: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {"rule": self.rule, "feature": self.feature, "value": self.value,
                "band": self.band.to_dict(), "margin": self.margin,
                "threshold": self.threshold, "direction": self.direction,
                "exceeded": self.exceeded, "severity": self.severity}


@dataclass(frozen=True)
class Diagnosis:
    """The verdict on one recording with its evidence.

    Attributes
    ----------
    verdict : Verdict
        One of :data:`~diagnostics.verdicts.VERDICTS`.
    crank_hz : float
        Measured crank speed, Hz.
    findings : tuple of Finding
        Every check made (empty for ``no-baseline``).
    components : dict of str to float
        The recording's component amplitudes, °/s.
    ripple_index : float
        The recording's ripple index.
    reason : str or None
        Why there is no verdict (``no-baseline``), else None.
    warnings : tuple of str
        What makes the verdict less reliable than the baseline's bands imply
        (a record shorter than the baseline's).
    warning_codes : tuple of str
        The machine-readable code of each warning, in the same order
        (``short-record``: :class:`~diagnostics.errors.ShortRecordWarning`).
    conditions : tuple of str
        Of :data:`CONDITIONS`: ``cylinder-imbalance`` (a 1x rise without a
        misfire) and ``crack-not-assessable`` (no crack verdict at this
        operating point).
    notes : tuple of str
        Plain sentences on those conditions (``crack: not assessable: …``).
    crack_assessable : bool or None
        Whether the crack rule can see a crack here; None when not gated
        (no ``crack_assess_ratio`` or no severity model).
    cylinder : int or None
        The misfiring cylinder (1 or 2) where the cycle-referenced 0.5x phase tells it;
        None without a misfire or when not identifiable.
    cylinder_reason : str or None
        With a misfire and no ``cylinder``: why the cylinder is not identifiable.
    """

    verdict: Verdict
    crank_hz: float
    findings: tuple[Finding, ...] = ()
    components: dict[str, float] = field(default_factory=dict)
    ripple_index: float = 0.0
    reason: str | None = None
    warnings: tuple[str, ...] = ()
    warning_codes: tuple[str, ...] = ()
    conditions: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    crack_assessable: bool | None = None
    cylinder: int | None = None
    cylinder_reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """``{"verdict", "crank_hz", "findings", "components", "ripple_index", "reason", "warnings",
        "warning_codes", "conditions", "notes", "crack_assessable", "cylinder", "cylinder_reason"}``."""
        return {"verdict": self.verdict, "crank_hz": self.crank_hz,
                "findings": [f.to_dict() for f in self.findings],
                "components": dict(self.components), "ripple_index": self.ripple_index,
                "reason": self.reason, "warnings": list(self.warnings),
                "warning_codes": list(self.warning_codes),
                "conditions": list(self.conditions), "notes": list(self.notes),
                "crack_assessable": self.crack_assessable,
                "cylinder": self.cylinder, "cylinder_reason": self.cylinder_reason}


#: A recording shorter than this fraction of the baseline's records is flagged: its
#: amplitudes carry more noise than the bands were made with (docs/diagnosis.md,
#: "Record length").
SHORT_RECORD_FRACTION = 0.9


def record_warnings(features: Features, baseline: Baseline) -> tuple[str, ...]:
    """Warnings on the recording's length against the records behind ``baseline``.

    Returns
    -------
    tuple of str
        Empty, or the message of a :class:`~diagnostics.errors.ShortRecordWarning`
        (code ``short-record``) when the recording spans less than
        :data:`SHORT_RECORD_FRACTION` of the baseline's ``record_s``. Nothing is
        issued here; :func:`diagnose` issues it.
    """
    record = baseline.record_s
    if record is None or features.duration_s is None or features.duration_s >= SHORT_RECORD_FRACTION * record:
        return ()
    return (f"the recording's IAS spans {features.duration_s:.3g} s, the records behind the baseline "
            f"{record:.3g} s: its components and indices carry about "
            f"{math.sqrt(record / features.duration_s):.2g} times the noise the bands allow for, "
            "so a finding near its threshold may be noise; record longer, or use a baseline built "
            f"from records this short (iasmon baseline simulate --duration-s {features.duration_s:.3g})",)


def _check(rule: str, feature: str, value: float, band: Band, margin: Margin,
           direction: str) -> Finding:
    if direction == "below":
        m = margin.of(band, band.min)
        threshold = band.min - m
        exceeded = value < threshold
    else:
        m = margin.of(band, band.max)
        threshold = band.max + m
        exceeded = value > threshold
    return Finding(rule=rule, feature=feature, value=value, band=band, margin=m,
                   threshold=threshold, direction=direction, exceeded=exceeded)


def _graded(finding: Finding, model: SeverityModel | None, crank_hz: float) -> Finding:
    if model is None or not finding.exceeded:
        return finding
    est = model.estimate(finding.rule, finding.feature, finding.value, crank_hz,
                         normal_mean=finding.band.mean)
    return Finding(**{**finding.__dict__, "severity": est})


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
    tables.sort(key=lambda t: t[0])
    speeds = [t[0] for t in tables]
    if not speeds[0] <= crank_hz <= speeds[-1]:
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


def _assess_crack(cfg: RuleConfig, model: SeverityModel | None, comps: Sequence[Finding],
                  crank_hz: float) -> tuple[bool | None, str | None]:
    """Whether the crack rule can see a crack of ``cfg.crack_assess_ratio`` here, and why not."""
    ratio = cfg.crack_assess_ratio
    if ratio is None or model is None:
        return None, None
    reasons = []
    for c in comps:
        sig = crack_signature(model, c.feature, ratio, crank_hz)
        if sig is None:
            reasons.append(f"the severity tables hold no simulated {c.feature} of a crack of K_open/Kd0 = "
                           f"{ratio:g} at {crank_hz:.3g} Hz")
        elif sig <= c.threshold:
            reasons.append(f"a crack of K_open/Kd0 = {ratio:g} raises {c.feature} to {sig:.3g} at {crank_hz:.3g} Hz "
                           f"(simulated), not above this baseline's threshold {c.threshold:.3g}: the healthy "
                           "machine's own spread hides it")
        else:
            return True, None
    return False, "crack: not assessable: " + "; ".join(reasons)


def diagnose(features: Features, baseline: Baseline, *, rules: RuleConfig | None = None,
             severity: SeverityModel | None = None) -> Diagnosis:
    """Diagnose one recording against a baseline.

    Parameters
    ----------
    features : Features
        The recording's features.
    baseline : Baseline
        Normal bands of the same asset and sensor.
    rules : RuleConfig, optional
        Features and margins of the rules; default :class:`RuleConfig()`.
    severity : SeverityModel, optional
        Severity relations; default the baseline's own, if any.

    Returns
    -------
    Diagnosis
        ``misfire`` / ``crack`` / ``misfire+crack`` when the rules fire,
        ``normal`` when none does, ``no-baseline`` when the baseline does not
        cover the recording's speed or lacks a band a rule needs there.

    Raises
    ------
    FeatureError
        The recording lacks a feature a rule needs.

    Warns
    -----
    ShortRecordWarning
        (code ``short-record``) The recording spans less than
        :data:`SHORT_RECORD_FRACTION` of the records behind the baseline: its
        amplitudes carry more noise than the bands allow for. The verdict is
        left as the rules give it; the message and code are also kept in
        :attr:`Diagnosis.warnings` and :attr:`Diagnosis.warning_codes`.
    """
    cfg = rules if rules is not None else RuleConfig()
    model = severity if severity is not None else baseline.severity
    f = features.crank_hz
    short_notes = record_warnings(features, baseline)
    for message in short_notes:
        warnings.warn(message, ShortRecordWarning, stacklevel=2)

    def result(verdict: Verdict, findings: Sequence[Finding] = (), reason: str | None = None,
               conditions: Sequence[str] = (), notes: Sequence[str] = (),
               crack_assessable: bool | None = None, cylinder: int | None = None,
               cylinder_reason: str | None = None) -> Diagnosis:
        return Diagnosis(verdict=verdict, crank_hz=f, findings=tuple(findings),
                         components=dict(features.components),
                         ripple_index=features.ripple_index, reason=reason,
                         warnings=short_notes, warning_codes=(ShortRecordWarning.code,) * len(short_notes),
                         conditions=tuple(conditions), notes=tuple(notes), crack_assessable=crack_assessable,
                         cylinder=cylinder, cylinder_reason=cylinder_reason)

    bands = baseline.bands_at(f)
    if bands is None:
        lo, hi = baseline.speed_range_hz
        return result("no-baseline", reason=(
            f"crank speed {f:.3f} Hz is outside the baseline's range {lo:.3f}–{hi:.3f} Hz"))
    needed = [cfg.misfire_feature, *cfg.misfire_rise_features, *cfg.imbalance_features, *cfg.crack_features]
    if cfg.crack_requires_ripple:
        needed.append(RIPPLE_FEATURE)
    missing = [n for n in needed if n not in bands]
    if missing:
        return result("no-baseline", reason=(
            f"the baseline has no band for {', '.join(missing)} at {f:.3f} Hz"))
    grid = baseline.grid_hz
    f_sev = min(max(f, grid[0]), grid[-1])

    misfire = _graded(_check("misfire", cfg.misfire_feature,
                             features.value(cfg.misfire_feature), bands[cfg.misfire_feature],
                             cfg.misfire_margin, "below"), model, f_sev)
    rises = [_check("misfire", name, features.value(name), bands[name], cfg.misfire_rise_margin, "above")
             for name in cfg.misfire_rise_features]
    phasor = _baseline_phasor(features, bands, CYCLE_PHASOR_FEATURES, resolve=True)
    if cfg.misfire_phasor_change is not None and phasor is not None:
        rises.append(_phasor_check(phasor, cfg.misfire_phasor_change, PHASOR_CHANGE_FEATURE))
    order = _baseline_phasor(features, bands, ORDER_PHASOR_FEATURES, resolve=False)
    if cfg.misfire_order_phasor_change is not None and order is not None:
        rises.append(_phasor_check(order, cfg.misfire_order_phasor_change, ORDER_CHANGE_FEATURE))
    misfired = misfire.exceeded or any(r.exceeded for r in rises)
    comps = [_check("crack", name, features.value(name), bands[name], cfg.crack_margin, "above")
             for name in cfg.crack_features]
    combine = any if cfg.crack_mode == "any" else all
    crack = combine(c.exceeded for c in comps)
    ripple: list[Finding] = []
    if cfg.crack_requires_ripple:
        ripple.append(_check("crack", RIPPLE_FEATURE, features.ripple_index,
                             bands[RIPPLE_FEATURE], cfg.ripple_margin, "above"))
        crack = crack and ripple[0].exceeded
    conditions: list[str] = []
    notes: list[str] = []
    assessable, why = _assess_crack(cfg, model, comps, f)
    if assessable is False:
        crack = False
        conditions.append("crack-not-assessable")
        notes.append(str(why))
    if crack:  # grade the components only when the crack rule as a whole holds
        comps = [_graded(c, model, f_sev) for c in comps]
    imbalance = [_check("imbalance", name, features.value(name), bands[name], cfg.imbalance_margin, "above")
                 for name in cfg.imbalance_features]
    if not misfired and any(i.exceeded for i in imbalance):
        conditions.append("cylinder-imbalance")
        hit = [i for i in imbalance if i.exceeded]
        notes.append("cylinder imbalance: " + ", ".join(
            f"{i.feature} {i.value:.3g} above its band's {i.band.max:.3g} (threshold {i.threshold:.3g})"
            for i in hit) + " without a misfire: the cylinders' combustion differs more than the baseline's")
    verdict: Verdict = ("misfire+crack" if misfired and crack else "misfire" if misfired
                        else "crack" if crack else "normal")
    cylinder, cylinder_reason = None, None
    if misfired:
        cylinder, cylinder_reason = _misfiring_cylinder(features, phasor, order)
        notes.append(f"misfire: cylinder {cylinder}" if cylinder is not None
                     else f"misfire: cylinder not identifiable: {cylinder_reason}")
    return result(verdict, [misfire, *rises, *comps, *ripple, *imbalance], conditions=conditions, notes=notes,
                  crack_assessable=assessable, cylinder=cylinder, cylinder_reason=cylinder_reason)


def _side_margin_deg(angle_deg: float | None) -> float:
    """How far a change's direction lies from the line between the cylinders (0° or 180°), degrees."""
    a = abs(angle_deg) if angle_deg is not None else 0.0
    return min(a, 180.0 - a)


#: Feature name of the phasor rule's finding: |z − H| / |H| of the cycle-referenced 0.5x.
PHASOR_CHANGE_FEATURE = "0.5x_cycle_change"
#: Feature name of the order-phasor rule's finding: |w − W| / |W| of the 0.5x referenced to 1.5x.
ORDER_CHANGE_FEATURE = "0.5x_1.5x_change"


@dataclass(frozen=True)
class _Phasor:
    z: complex
    healthy: complex
    spread: float  # radius of the baseline's phasor box (half its diagonal), relative to |H|
    count: int
    resolve: bool  # a cycle-referenced phasor, whose sign a once-per-revolution mark leaves open


def _baseline_phasor(features: Features, bands: Mapping[str, Band], names: tuple[str, str], *,
                     resolve: bool) -> _Phasor | None:
    """The recording's phasor ``names`` (re, im) with the baseline's healthy one; None when
    either lacks it. ``resolve``: take the sign nearest the healthy one (cycle reference)."""
    re_name, im_name = names
    values = features.values()
    if re_name not in values or im_name not in values or re_name not in bands or im_name not in bands:
        return None
    b_re, b_im = bands[re_name], bands[im_name]
    healthy = complex(b_re.mean, b_im.mean)
    if abs(healthy) == 0.0:
        return None
    z = complex(values[re_name], values[im_name])
    if resolve:
        z = cycle_phasor_resolved(z, healthy)
    spread = 0.5 * math.hypot(b_re.width, b_im.width) / abs(healthy)
    return _Phasor(z=z, healthy=healthy, spread=spread, count=min(b_re.count, b_im.count), resolve=resolve)


def _phasor_check(p: _Phasor, change: float, feature: str) -> Finding:
    """Misfire when the phasor moves by more than ``change`` of |H| (and 1.25 times the
    baseline's own spread), lowering it along ``H`` (a misfire removes combustion)."""
    ratio = (p.z - p.healthy) / p.healthy
    threshold = max(change, 1.25 * p.spread)
    band = Band(min=0.0, max=p.spread, mean=0.0, std=0.0, count=p.count)
    return Finding(rule="misfire", feature=feature, value=abs(ratio), band=band,
                   margin=threshold - p.spread, threshold=threshold, direction="above",
                   exceeded=bool(abs(ratio) > threshold and ratio.real < 0.0))


def _misfiring_cylinder(features: Features, phasor: _Phasor | None,
                        order: _Phasor | None) -> tuple[int | None, str | None]:
    """The cylinder named by the phasor referenced to 1.5x or by the cycle-referenced one; else
    None and every reason why not.

    When both name one, the change that points further from the line between the cylinders
    (``Im(Δ / H) = 0``) names it. On the development set (held-out seed 91, both parameter
    sets, 240 misfires) the cycle-referenced change of a quarter misfire of cylinder 1 came
    within 5° of that line and the order-referenced one of a full misfire within 6°, while the
    other kept 24° or more at every fraction (docs/diagnosis.md).
    """
    values = features.values()
    reasons: list[str] = []
    calls = []
    for p, names, what in ((order, ORDER_PHASOR_FEATURES, "referenced to 1.5x (one built before that phasor "
                            "existed: rebuild it)"),
                           (phasor, CYCLE_PHASOR_FEATURES, "referenced to cylinder 1's TDC (a simulated baseline "
                            "holds it; one from recordings without a cycle reference does not)")):
        if p is not None:
            call = name_cylinder(p.z, p.healthy, resolve=p.resolve)
            if call.cylinder is not None:
                calls.append(call)
            else:
                reasons.append(str(call.reason))
        elif names[0] in values:
            reasons.append(f"the baseline holds no healthy 0.5x phasor {what}")
    if calls:
        best = max(calls, key=lambda c: _side_margin_deg(c.angle_deg))
        return best.cylinder, None
    if not reasons:
        return None, ("the recording holds neither a cycle reference (an instant of cylinder 1's TDC, e.g. from "
                      "a TDC or cam sensor) nor the 0.5x phase against 1.5x (it needs the angle-domain IAS and "
                      "a 1.5 order below the sensor's Nyquist limit): amplitudes alone cannot tell the cylinders "
                      "apart, since an engine with only one cylinder firing differs from one with only the other "
                      "by a shift in time")
    return None, "; ".join(reasons)
