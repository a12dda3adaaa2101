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
  Against a commissioned baseline's tolerance intervals, which hold the
  machine's own imbalance, the misfire rule takes any 1x beyond its interval;
  the condition is then reported beside the verdict, graded as a cylinder
  difference from the 0.5x phase against 1.5x, and the note says that a
  partial misfire and an imbalance of that size read alike there.
- **Crack assessability**: with ``crack_assess_ratio`` set and a severity
  model at hand, the crack rule gives a verdict only where the model's
  simulated crack of that open-crack stiffness ratio would cross the
  threshold at the recording's speed; elsewhere the diagnosis says
  ``crack: not assessable`` and why, and no crack verdict is given.

Both can hold at once. A speed the baseline does not cover gives the verdict
``no-baseline``, never ``normal``. Before any rule, the **baseline fit check**
(:mod:`diagnostics.fit_check`) asks whether the baseline describes this machine at all;
where every engine order departs from the bands by one common factor that no fault
produces, the verdict is ``baseline-mismatch`` (not a fault), with the evidence and the way
out in a note, and no fault rule is applied. Every check is reported as a
:class:`Finding` with its evidence, exceeded or not.

The rule set is a :class:`~diagnostics.rule_config.RuleConfig`; the phasor rules live in
:mod:`diagnostics.phasor_rules`, the crack signature of the assessability gate in
:mod:`diagnostics.severity`, the verdict words in :mod:`diagnostics.verdicts`.
"""

from __future__ import annotations

import cmath
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from diagnostics.baseline import Band, Baseline
from diagnostics.cylinders import CYCLE_PHASOR_FEATURES, ORDER_PHASOR_FEATURES
from diagnostics.errors import ShortRecordWarning
from diagnostics.explain import explain
from diagnostics.features import RIPPLE_FEATURE, Features
from diagnostics.findings import Finding, Margin, check_band
from diagnostics.fit_check import FitCheck, check_fit, of_this_machine
from diagnostics.index_noise import above_index_noise
from diagnostics.phasor_rules import (
    ORDER_CHANGE_FEATURE,
    PHASOR_CHANGE_FEATURE,
    Phasor,
    baseline_phasor,
    crack_phasor_check,
    misfiring_cylinder,
    phasor_check,
)
from diagnostics.rule_config import (
    DEFAULT_RULE_PRESET,
    ORDER_QUARTER_MISFIRE_CHANGE,
    QUARTER_MISFIRE_CHANGE,
    RULE_PRESETS,
    RuleConfig,
    rule_preset,
)
from diagnostics.severity import SeverityModel, crack_signature, signature_speed
from diagnostics.verdicts import VERDICTS, Verdict
from plaindata import PlainData

__all__ = [
    "CONDITIONS",
    "DEFAULT_RULE_PRESET",
    "ORDER_CHANGE_FEATURE",
    "ORDER_QUARTER_MISFIRE_CHANGE",
    "PHASOR_CHANGE_FEATURE",
    "QUARTER_MISFIRE_CHANGE",
    "RULE_PRESETS",
    "SHORT_RECORD_FRACTION",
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


@dataclass(frozen=True)
class Diagnosis(PlainData):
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
    fit : FitCheck or None
        The baseline fit check (None: not made, the rule set turns it off or there is no
        baseline at this speed); the verdict is ``baseline-mismatch`` where it does not fit.
    caveats : tuple of str
        Plain sentences on what limits the verdict itself (a run-up, run-down or unsteady
        speed gives an order-domain verdict, not a steady-state one: the record's
        :attr:`~diagnostics.features.Features.caveats`); empty when none. A caveated verdict
        is shown with them and opens no alarm by default.
    """

    PLAIN_WHAT = "diagnosis"
    #: ``explanation``: the sentences of :attr:`explanation`, written for the reader; reading ignores it.
    PLAIN_DERIVED = ("explanation",)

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
    fit: FitCheck | None = None
    caveats: tuple[str, ...] = ()

    @property
    def explanation(self) -> tuple[str, ...]:
        """The verdict and every finding in plain sentences (:func:`diagnostics.explain.explain`)."""
        return explain(self)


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


def _graded(finding: Finding, model: SeverityModel | None, crank_hz: float) -> Finding:
    if model is None or not finding.exceeded:
        return finding
    est = model.estimate(finding.rule, finding.feature, finding.value, crank_hz,
                         normal_mean=finding.band.mean)
    return Finding(**{**finding.__dict__, "severity": est})


def _assess_crack(cfg: RuleConfig, model: SeverityModel | None, comps: Sequence[Finding],
                  crank_hz: float, raised: Mapping[str, str]) -> tuple[bool | None, str | None]:
    """Whether the crack rule can see a crack of ``cfg.crack_assess_ratio`` here, and why not
    (``raised``: the features whose threshold the record's own noise set)."""
    ratio = cfg.crack_assess_ratio
    if ratio is None or model is None:
        return None, None
    reasons = []
    # past the outermost grid speed the bands still cover, the last grid speed's signature (as the
    # stated minimum detectable crack reads it, diagnostics.detectability)
    table_hz = signature_speed(model, crank_hz)
    for c in comps:
        sig = crack_signature(model, c.feature, ratio, table_hz)
        if sig is None:
            reasons.append(f"the severity tables hold no simulated {c.feature} of a crack of K_open/Kd0 = "
                           f"{ratio:g} at {crank_hz:.3g} Hz")
        elif sig <= c.threshold:
            whose = (f"this record's threshold {c.threshold:.3g}, which its own noise sets" if c.feature in raised
                     else f"this baseline's threshold {c.threshold:.3g}: " + model.hidden_crack_reason(ratio, crank_hz))
            reasons.append(f"a crack of K_open/Kd0 = {ratio:g} raises {c.feature} to {sig:.3g} at {crank_hz:.3g} Hz "
                           f"(simulated), not above {whose}")
        else:
            return True, None
    return False, "crack: not assessable: " + "; ".join(reasons)


def _needed_features(cfg: RuleConfig) -> list[str]:
    """Every feature whose band the rules of ``cfg`` need."""
    return [c.feature for c in cfg.band_checks()]


@dataclass(frozen=True)
class _MisfireOutcome:
    drop: Finding  # the misfire feature's drop below its band
    rises: list[Finding]  # rises above their bands, and the phasor rules' changes
    misfired: bool
    cycle: Phasor | None  # the cycle-referenced 0.5x phasor, if the recording and baseline hold it
    order: Phasor | None  # the 0.5x phasor referenced to 1.5x, likewise


def _misfire_rule(cfg: RuleConfig, features: Features, bands: Mapping[str, Band], model: SeverityModel | None,
                  f_sev: float) -> _MisfireOutcome:
    """The misfire rule: the drop of ``cfg.misfire_feature``, the rises, the phasor changes."""
    drop = _graded(check_band("misfire", cfg.misfire_feature, features.value(cfg.misfire_feature),
                              bands[cfg.misfire_feature], cfg.misfire_margin, "below"), model, f_sev)
    rises = [check_band("misfire", name, features.value(name), bands[name], cfg.misfire_rise_margin, "above")
             for name in cfg.misfire_rise_features]
    cycle = baseline_phasor(features, bands, CYCLE_PHASOR_FEATURES, resolve=True)
    if cfg.misfire_phasor_change is not None and cycle is not None:
        rises.append(phasor_check(cycle, cfg.misfire_phasor_change, PHASOR_CHANGE_FEATURE))
    order = baseline_phasor(features, bands, ORDER_PHASOR_FEATURES, resolve=False)
    if cfg.misfire_order_phasor_change is not None and order is not None:
        rises.append(phasor_check(order, cfg.misfire_order_phasor_change, ORDER_CHANGE_FEATURE))
    misfired = drop.exceeded or any(r.exceeded for r in rises)
    return _MisfireOutcome(drop=drop, rises=rises, misfired=misfired, cycle=cycle, order=order)


def _crack_rule(cfg: RuleConfig, features: Features,
                bands: Mapping[str, Band]) -> tuple[list[Finding], list[Finding], bool, dict[str, str]]:
    """The crack rule: the crack components' rises (any or all) and, if required, the ripple index's;
    and, by feature, the notes of thresholds the record's own noise raised."""
    comps = [check_band("crack", name, features.value(name), bands[name], cfg.crack_margin, "above")
             for name in cfg.crack_features]
    raised: dict[str, str] = {}
    if cfg.crack_index_noise is not None:
        for i, c in enumerate(comps):
            comps[i], note = above_index_noise(c, features, bands, cfg.crack_index_noise)
            if note is not None:
                raised[c.feature] = note
    combine = any if cfg.crack_mode == "any" else all
    crack = combine(c.exceeded for c in comps)
    moved = None if cfg.crack_phasor_noise is None else crack_phasor_check(features, bands, cfg.crack_phasor_noise)
    if moved is not None:
        # the first sideband's phasor: a crack adds its line to the machine's healthy one there
        comps.append(moved)
        crack = crack or moved.exceeded
    ripple: list[Finding] = []
    if cfg.crack_requires_ripple:
        ripple.append(check_band("crack", RIPPLE_FEATURE, features.ripple_index,
                                 bands[RIPPLE_FEATURE], cfg.ripple_margin, "above"))
        crack = crack and ripple[0].exceeded
    return comps, ripple, crack, raised


def _imbalance_rule(cfg: RuleConfig, features: Features, bands: Mapping[str, Band], mis: _MisfireOutcome,
                    intervals: bool) -> tuple[list[Finding], str | None]:
    """Cylinder imbalance: the imbalance components above their bands; its note.

    Against bands that hold other machines' imbalance (a simulated baseline) a 1x rise short of the
    misfire rule's is reported as imbalance, and a larger one is the misfire's own. Against a
    baseline's tolerance intervals (commissioned: the machine's own imbalance is inside them) every
    1x beyond its interval is a change of this machine's combustion balance, so it is reported
    there too, graded (:func:`_cylinder_difference`), beside whatever verdict the misfire rule gives.
    """
    imbalance = [check_band("imbalance", name, features.value(name), bands[name], cfg.imbalance_margin, "above")
                 for name in cfg.imbalance_features]
    hit = [i for i in imbalance if i.exceeded]
    if not hit or (mis.misfired and not intervals):
        return imbalance, None
    rises = ", ".join(f"{i.feature} {i.value:.3g} above its band's {i.band.max:.3g} (threshold {i.threshold:.3g})"
                      for i in hit)
    if not intervals:
        return imbalance, ("cylinder imbalance: " + rises
                           + " without a misfire: the cylinders' combustion differs more than the baseline's")
    turn = None if mis.order is None else abs(math.degrees(cmath.phase(mis.order.z / mis.order.healthy)))
    if turn is None:
        grade = ("not graded: the recording or the baseline lacks the 0.5x phasor referenced to 1.5x, whose turn "
                 "grades it")
    else:
        grade = (f"graded {_cylinder_difference(turn):.0%} (0.5x turned {turn:.0f}° against 1.5x from the "
                 "commissioning records'; compression, which stays, holds the turn back, so the real difference "
                 "is rather larger)")
    if mis.misfired:
        kept = ("the half orders also fell below their intervals, as lost combustion makes them"
                if mis.drop.exceeded else
                "the half orders kept their level, as a governor refuelling the other cylinder keeps them")
        tail = (f"; {kept}. Against this machine's own intervals a partial misfire and a cylinder imbalance of "
                "that size read alike, so the verdict is the misfire rule's; a baseline with the machine's misfire "
                "signatures (iasmon baseline from-recordings --model) grades the misfire itself")
    else:
        tail = " without a misfire"
    return imbalance, (f"cylinder imbalance: {rises}, beyond the commissioning records' spread: the cylinders' "
                       f"combustion now differs by a cylinder difference {grade}{tail}")


def _cylinder_difference(turn_deg: float) -> float:
    """The cylinder difference (the weaker cylinder's combustion lost against the other's, 0-1) a turn
    ``turn_deg`` (degrees) of the 0.5x phasor referenced to 1.5x ideally means: the inverse of
    ``4 (45° - atan(1 - d))`` (:func:`diagnostics.fit_check.ideal_order_turn_deg`, which a cylinder
    imbalance obeys as a misfire does, with ``1 - d`` the cylinders' ratio), ``1 - tan(45° - turn / 4)``;
    1 from 180° on.

    >>> [round(_cylinder_difference(t), 3) for t in (0.0, 32.5, 73.7, 180.0)]
    [0.0, 0.25, 0.5, 1.0]
    """
    t = min(abs(float(turn_deg)), 180.0)
    return max(0.0, 1.0 - math.tan(math.radians(45.0 - t / 4.0)))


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
        ``normal`` when none does, ``baseline-mismatch`` when the fit check finds that the
        baseline does not describe the machine (no rule is applied), ``no-baseline`` when
        the baseline does not cover the recording's speed or lacks a band a rule needs there.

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
    if baseline.tolerance_intervals:
        cfg = cfg.for_tolerance_bands()
    model = severity if severity is not None else baseline.severity
    f = features.crank_hz
    short_notes = record_warnings(features, baseline)
    for message in short_notes:
        warnings.warn(message, ShortRecordWarning, stacklevel=2)

    def result(verdict: Verdict, findings: Sequence[Finding] = (), **kw: Any) -> Diagnosis:
        return Diagnosis(verdict=verdict, crank_hz=f, findings=tuple(findings), components=dict(features.components),
                         ripple_index=features.ripple_index, warnings=short_notes,
                         warning_codes=(ShortRecordWarning.code,) * len(short_notes),
                         caveats=features.caveats, **kw)

    bands = baseline.bands_at(f)
    if bands is None:
        lo, hi = baseline.speed_range_hz
        return result("no-baseline", reason=(
            f"crank speed {f:.3f} Hz is outside the baseline's range {lo:.3f}–{hi:.3f} Hz"))
    missing = [n for n in _needed_features(cfg) if n not in bands]
    if missing:
        return result("no-baseline", reason=(
            f"the baseline has no band for {', '.join(missing)} at {f:.3f} Hz"))
    fit = check_fit(features, bands) if cfg.fit_check else None
    if fit is not None and not fit.fits:
        return result("baseline-mismatch", fit.findings, fit=fit, notes=(fit.note(baseline.asset),), reason=(
            f"the baseline does not describe this machine: its engine orders are all {fit.side} their bands by "
            f"one common factor ({fit.factor:.2f}), which no fault produces; no fault judgement is made"))
    grid = baseline.grid_hz
    foreign = fit is not None and not of_this_machine(baseline)
    verdict, findings, details, crack_unmatched = _apply_rules(
        cfg, features, bands, model, min(max(f, grid[0]), grid[-1]), baseline.tolerance_intervals,
        fit if foreign else None)
    unmatched = (fit.unmatched_misfire() if fit is not None and foreign and "misfire" in verdict
                 else crack_unmatched if verdict == "normal" else None)
    if unmatched is not None:
        fault = "misfire" if "misfire" in verdict else "crack"
        return result("baseline-mismatch", [*findings, *unmatched.findings], fit=unmatched,
                      notes=(unmatched.note(baseline.asset),), reason=(
                          f"the baseline does not describe this machine: the {fault} rule fired, but without "
                          f"a {fault}'s signature (" + str(unmatched.signature) + "); no fault judgement is made"))
    return result(verdict, findings, fit=fit, **details)


def _apply_rules(cfg: RuleConfig, features: Features, bands: Mapping[str, Band], model: SeverityModel | None,
                 f_sev: float, intervals: bool = False, foreign: FitCheck | None = None,
                 ) -> tuple[Verdict, list[Finding], dict[str, Any], FitCheck | None]:
    """The fault rules on a baseline that covers the speed and fits: the verdict, every finding, the
    diagnosis' conditions, notes, crack assessability and misfiring cylinder, and — against a baseline not
    of this machine (``foreign``, its fit check) — the fit check made not fitting when the crack rule fired
    without a crack's signature (:meth:`FitCheck.unmatched_crack`; the crack is then left out of the verdict,
    and beside a misfire reported not assessable)."""
    mis = _misfire_rule(cfg, features, bands, model, f_sev)
    comps, ripple, crack, raised = _crack_rule(cfg, features, bands)
    conditions: list[str] = []
    notes = list(raised.values())
    banded = [c for c in comps if c.feature in cfg.crack_features]  # those the severity tables hold
    assessable, why = _assess_crack(cfg, model, banded, features.crank_hz, raised)
    unmatched = foreign.unmatched_crack(comps) if crack and assessable is not False and foreign is not None else None
    if unmatched is not None:
        assessable = False
        why = f"crack: not assessable: the baseline is not of this machine, and {unmatched.signature}"
    if assessable is False:
        crack = False
        conditions.append("crack-not-assessable")
        notes.append(str(why))
    if crack:  # grade the components only when the crack rule as a whole holds
        comps = [_graded(c, model, f_sev) if c.feature in cfg.crack_features else c for c in comps]
    imbalance, imbalance_note = _imbalance_rule(cfg, features, bands, mis, intervals)
    if imbalance_note is not None:
        conditions.append("cylinder-imbalance")
        notes.append(imbalance_note)
    verdict: Verdict = ("misfire+crack" if mis.misfired and crack else "misfire" if mis.misfired
                        else "crack" if crack else "normal")
    cylinder, cylinder_reason = None, None
    if mis.misfired:
        cylinder, cylinder_reason = misfiring_cylinder(features, mis.cycle, mis.order)
        notes.append(f"misfire: cylinder {cylinder}" if cylinder is not None
                     else f"misfire: cylinder not identifiable: {cylinder_reason}")
    return verdict, [mis.drop, *mis.rises, *comps, *ripple, *imbalance], {
        "conditions": tuple(conditions), "notes": tuple(notes), "crack_assessable": assessable,
        "cylinder": cylinder, "cylinder_reason": cylinder_reason}, unmatched
