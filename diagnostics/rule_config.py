"""Configuration of the rules: which features, which margins, which optional rules; the presets.

:class:`RuleConfig` is validated once, on construction, field by field from its own
declaration (a :class:`~diagnostics.findings.Margin` field must hold a margin, a list of
feature names must hold names); its JSON form is read and written from the same
declaration, so a new field needs no further code. :data:`RULE_PRESETS` holds the named
rule sets, :func:`rule_preset` looks one up.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import cache
from typing import Any

from diagnostics.cylinders import ideal_order_change
from diagnostics.errors import RuleConfigError
from diagnostics.features import RIPPLE_FEATURE
from diagnostics.findings import Margin
from plaindata import PlainData

__all__ = [
    "DEFAULT_RULE_PRESET",
    "ORDER_QUARTER_MISFIRE_CHANGE",
    "QUARTER_MISFIRE_CHANGE",
    "RULE_PRESETS",
    "BandCheck",
    "RuleConfig",
    "rule_preset",
]


@dataclass(frozen=True)
class BandCheck:
    """One comparison of a feature with its band that a rule makes (:meth:`RuleConfig.band_checks`).

    Attributes
    ----------
    rule : str
        ``misfire``, ``imbalance`` or ``crack``.
    feature : str
        The feature (``0.5x``, ``5fd``, ``ripple_index``…); its unit is the feature's.
    margin : Margin
        How far beyond the band's edge the value must lie.
    direction : {"below", "above"}
        Which edge: a drop below ``min`` or a rise above ``max``.
    """

    rule: str
    feature: str
    margin: Margin
    direction: str


def _feature_names(name: str, value: Any, *, non_empty: bool) -> tuple[str, ...]:
    """``value`` as a tuple of feature names; :class:`RuleConfigError` naming ``name`` otherwise."""
    what = "a non-empty list of feature names" if non_empty else "a list of feature names"
    if (isinstance(value, str) or not isinstance(value, Sequence)
            or not all(isinstance(f, str) and f for f in value) or (non_empty and not value)):
        raise RuleConfigError(f"{name} must be {what}, got {value!r}")
    return tuple(value)


def _fraction(name: str, value: Any, upper: float) -> float | None:
    """``value`` as a float in (0, ``upper``), or None."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 < float(value) < upper:
        raise RuleConfigError(f"{name} must be a fraction in (0, {upper:g}) or null, got {value!r}")
    return float(value)


def _names(**meta: Any) -> Any:
    """Metadata of a field holding feature names (``non_empty``: at least one)."""
    return {"kind": "names", **meta}


@dataclass(frozen=True)
class RuleConfig(PlainData):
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
    crack_phasor_noise : float or None
        A crack also when the first crack sideband's phasor (0.5x + 1fd referred to its carriers,
        :data:`~diagnostics.sidebands.SIDEBAND_PHASOR_FEATURES`) moves from the baseline's
        healthy one ``H`` by more than the radius of the baseline's own spread and by more than
        this many times the record's noise at it (:data:`~diagnostics.sidebands.SIDEBAND_NOISE_FEATURE`,
        with the noise of ``H``'s own records): :func:`diagnostics.phasor_rules.crack_phasor_check`.
        None (default): no such rule.
    crack_index_noise : float or None
        The sideband index's threshold for a record is also at least the index that this many
        standard deviations of the record's own noise-only excess give
        (:func:`diagnostics.index_noise.above_index_noise`): a noisy day does not read as a crack.
        None (default): the band's threshold alone.
    fit_check : bool
        Check, before any fault verdict, that the baseline describes the machine
        (:func:`diagnostics.fit_check.check_fit`); where it does not, the verdict is
        ``baseline-mismatch``. Default True.
    """

    PLAIN_WHAT = "rules"
    PLAIN_ERROR = RuleConfigError
    PLAIN_UNKNOWN = "refuse"  # a rule file's misspelt key is refused, not silently left at its default

    misfire_feature: str = "0.5x"
    misfire_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    misfire_rise_features: tuple[str, ...] = field(default=(), metadata=_names())
    misfire_rise_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    crack_features: tuple[str, ...] = field(default=("5fd",), metadata=_names(non_empty=True))
    crack_mode: str = "any"
    crack_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    ripple_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.0))
    crack_requires_ripple: bool = True
    imbalance_features: tuple[str, ...] = field(default=(), metadata=_names())
    imbalance_margin: Margin = field(default_factory=lambda: Margin(0.25, 0.02))
    crack_assess_ratio: float | None = None
    misfire_phasor_change: float | None = None
    misfire_order_phasor_change: float | None = None
    crack_phasor_noise: float | None = None
    crack_index_noise: float | None = None
    fit_check: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.metadata.get("kind") == "names":
                object.__setattr__(self, f.name, _feature_names(f.name, value,
                                                                non_empty=bool(f.metadata.get("non_empty"))))
            elif f.name in _margin_fields() and not isinstance(value, Margin):
                raise RuleConfigError(f"{f.name} must be a Margin")
            elif f.name in _flag_fields() and not isinstance(value, bool):
                raise RuleConfigError(f"{f.name} must be true or false, got {value!r}")
        if not isinstance(self.misfire_feature, str) or not self.misfire_feature:
            raise RuleConfigError("misfire_feature must be a feature name")
        if RIPPLE_FEATURE in self.crack_features:
            raise RuleConfigError("the ripple index is its own crack condition, not a component")
        if self.crack_mode not in ("any", "all"):
            raise RuleConfigError(f"crack_mode must be 'any' or 'all', got {self.crack_mode!r}")
        r = self.crack_assess_ratio
        if r is not None:
            if isinstance(r, bool) or not isinstance(r, int | float) or not 0.0 < float(r) < 1.0:
                raise RuleConfigError(f"crack_assess_ratio must be a stiffness ratio in (0, 1) or null, got {r!r}")
            object.__setattr__(self, "crack_assess_ratio", float(r))
        # a full misfire turns the order-referenced phasor by up to 180°: its change reaches 2
        object.__setattr__(self, "misfire_phasor_change",
                           _fraction("misfire_phasor_change", self.misfire_phasor_change, 1.0))
        object.__setattr__(self, "misfire_order_phasor_change",
                           _fraction("misfire_order_phasor_change", self.misfire_order_phasor_change, 2.0))
        for name, what in (("crack_phasor_noise", "noise RMS"), ("crack_index_noise", "standard deviations")):
            k = getattr(self, name)
            if k is not None:
                if isinstance(k, bool) or not isinstance(k, int | float) or not 0.0 < float(k) < math.inf:
                    raise RuleConfigError(f"{name} must be a positive number of {what} or null, got {k!r}")
                object.__setattr__(self, name, float(k))

    def band_checks(self) -> tuple[BandCheck, ...]:
        """Every comparison of a feature with its band these rules make, in the order they need the bands.

        The threshold a value is judged against is ``band.min - margin.of(band, band.min)`` for
        ``below``, ``band.max + margin.of(band, band.max)`` for ``above``
        (:func:`diagnostics.findings.check_band`).

        Examples
        --------
        >>> [(c.rule, c.feature, c.direction) for c in RuleConfig().band_checks()]
        [('misfire', '0.5x', 'below'), ('crack', '5fd', 'above'), ('crack', 'ripple_index', 'above')]
        """
        checks = [BandCheck("misfire", self.misfire_feature, self.misfire_margin, "below")]
        checks += [BandCheck("misfire", n, self.misfire_rise_margin, "above") for n in self.misfire_rise_features]
        checks += [BandCheck("imbalance", n, self.imbalance_margin, "above") for n in self.imbalance_features]
        checks += [BandCheck("crack", n, self.crack_margin, "above") for n in self.crack_features]
        if self.crack_requires_ripple:
            checks.append(BandCheck("crack", RIPPLE_FEATURE, self.ripple_margin, "above"))
        return tuple(checks)

    def for_tolerance_bands(self) -> RuleConfig:
        """This configuration for a baseline whose bands are tolerance intervals (commissioned):
        every margin's width part dropped (:meth:`~diagnostics.findings.Margin.beyond_interval`),
        so the decision threshold is the interval's edge, at the coverage and confidence the
        baseline states."""
        return dataclasses.replace(self, **{name: getattr(self, name).beyond_interval() for name in _margin_fields()})


@cache
def _margin_fields() -> frozenset[str]:
    return frozenset(f.name for f in fields(RuleConfig) if f.type in ("Margin", Margin))


@cache
def _flag_fields() -> frozenset[str]:
    return frozenset(f.name for f in fields(RuleConfig) if f.type in ("bool", bool))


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

#: How far (in RMS of the record's own noise at it) the first crack sideband's phasor must move from the
#: healthy one for the ``sideband`` preset's crack phasor rule: noise alone adds a complex Gaussian
#: vector whose squared size is exponentially distributed about its mean square, so it passes 3 RMS in
#: exp(-9) = 1 in 8100 records (the rule also needs the baseline's own spread passed). From the noise's
#: statistics, not fitted; on the development machines (seed 48213, 8 flywheel-pickup machines, 80
#: healthy records against their commissioned baselines) the largest healthy move was 0.42 of its
#: threshold and the smallest K_open/Kd0 = 0.5 rotation crack's 1.3 times it.
CRACK_PHASOR_NOISE = 3.0

#: How many standard deviations of the record's own noise-only excess the sideband index must pass for
#: the ``sideband`` preset (:mod:`diagnostics.index_noise`). Under noise alone each squared amplitude is
#: exponential about the noise's mean square, and the excess over its standard deviation as the record
#: estimates it is (G_s - (N_s/N_c) G_c) / ((G_c/N_c) sqrt(N_s + N_s^2/N_c)), G ~ Gamma(N): with the
#: N_s = 5 sidebands and N_c = 11 control frequencies of the commissioning speeds it passes 10 in about
#: 1 in 7,000 noise-only records (Monte Carlo, 4 million draws; tests/diagnostics/test_sidebands.py
#: checks the law against the index), near the crack phasor rule's 1 in 8,100. From the noise's
#: statistics; on the development machines (seed 2024, 24 a sensor, 480 healthy records and 240 rotation
#: cracks each against their commissioned baselines) 5 and 7 kept 2 and 1 of the flywheel pickup's two
#: healthy `crack` verdicts, 10 none, and no crack was lost at any of them.
CRACK_INDEX_NOISE = 10.0

#: Named rule sets. ``paper``: the paper's rule (Section 3.4), 5 f_driven above its band and
#: the ripple index above its band — also ``RuleConfig()``. ``sideband``: the crack sideband
#: index (:mod:`diagnostics.sidebands`) above its band by 0.35 of the band's width (at least
#: 0.001, the index's resolution on a 10 s record of the driven encoder); the rule
#: that detects a breathing crack in the faithful model, where 5 f_driven does not move (see
#: ``iasmon evaluate`` and docs/diagnosis.md); it also calls a misfire when 1x rises to more than
#: twice its band's upper edge (a misfire of cylinder 2 lowers 0.5x less than one of cylinder 1;
#: a half misfire raises 1x 2.6-7x above a baseline holding +/-8 % imbalance), and reports a
#: smaller 1x rise as cylinder imbalance, not misfire. A crack verdict only where a crack of
#: K_open/Kd0 = 0.3 would cross the threshold at that speed (the severity tables), else
#: ``crack: not assessable``. It calls a misfire when the 0.5x phasor referenced to the record's
#: own 1.5 order moves by more than a quarter misfire's ideal change
#: (:data:`ORDER_QUARTER_MISFIRE_CHANGE`; a misfire of cylinder 2 turns 0.5x more than it lowers
#: it) and, with a cycle reference, when the referenced 0.5x phasor does
#: (:data:`QUARTER_MISFIRE_CHANGE`); either names the misfiring cylinder (:mod:`diagnostics.cylinders`).
#: It also calls a crack when the first crack sideband's phasor (0.5x + 1fd referred to its carriers)
#: moves beyond the baseline's spread and :data:`CRACK_PHASOR_NOISE` noise RMS: a crack opening with the
#: shaft's rotation adds its own line to the machine's healthy one there, which the index, an amplitude,
#: sees only once it outgrows the healthy line and the day's noise (:mod:`diagnostics.sidebands`).
#: The index's threshold is raised to :data:`CRACK_INDEX_NOISE` standard deviations of the record's
#: own noise where that lies above the band's (:mod:`diagnostics.index_noise`).
RULE_PRESETS: dict[str, RuleConfig] = {
    "paper": RuleConfig(),
    "sideband": RuleConfig(crack_features=("sideband_index",), crack_requires_ripple=False,
                           crack_margin=Margin(0.35, 0.0, 0.001), misfire_rise_features=("1x",),
                           misfire_rise_margin=Margin(0.25, 1.0), imbalance_features=("1x",),
                           crack_assess_ratio=0.3, misfire_phasor_change=QUARTER_MISFIRE_CHANGE,
                           misfire_order_phasor_change=ORDER_QUARTER_MISFIRE_CHANGE,
                           crack_phasor_noise=CRACK_PHASOR_NOISE, crack_index_noise=CRACK_INDEX_NOISE),
}
#: The rule set the service and ``iasmon diagnose`` use unless told otherwise.
DEFAULT_RULE_PRESET = "sideband"


def rule_preset(name: str) -> RuleConfig:
    """The named rule set of :data:`RULE_PRESETS`; :class:`RuleConfigError` for another name."""
    try:
        return RULE_PRESETS[name]
    except KeyError:
        raise RuleConfigError(f"unknown rule set {name!r}; one of {', '.join(RULE_PRESETS)}") from None
