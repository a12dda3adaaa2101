"""Every verdict explained: one plain sentence for the verdict and one per finding.

A diagnosis holds its evidence as numbers (:class:`~diagnostics.findings.Finding`); this module
turns them into the sentences a user reads beside the verdict — on the web page, in the
self-contained report and under the command line's table — so that a red "exceeded" row under a
green ``normal`` verdict always says why it did not count (the crack rule needs the ripple index
too; the crack is not assessable at this speed; a 1x rise without a misfire is a cylinder
imbalance, not a fault). The sentences are built here once and only rendered elsewhere.

:func:`explain` takes anything shaped like :class:`diagnostics.rules.Diagnosis`;
:func:`severity_words` turns a finding's severity estimate into words and units.

>>> from diagnostics.baseline import Band
>>> from diagnostics.findings import check_band, Margin
>>> band = Band(min=104.8, max=120.7, mean=112.0, std=4.0, count=20)
>>> f = check_band("misfire", "0.5x", 73.2, band, Margin(0.25), "below")
>>> finding_sentence(f, verdict="misfire", cylinder=1)  # doctest: +ELLIPSIS
'0.5x is 73.2 deg/s, below its alarm threshold 100.8 deg/s (normal 104.8–120.7 deg/s): the misfire rule fired...'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from diagnostics.baseline import Band
from diagnostics.errors import DiagnosticsError
from diagnostics.features import RIPPLE_FEATURE, feature_unit
from diagnostics.findings import Finding
from diagnostics.phasor_rules import ORDER_CHANGE_FEATURE, PHASOR_CHANGE_FEATURE, SIDEBAND_CHANGE_FEATURE
from diagnostics.sidebands import SIDEBAND_FEATURE
from diagnostics.verdicts import UNJUDGED_VERDICTS, faults_of

__all__ = ["explain", "explain_plain", "finding_sentence", "severity_words", "verdict_sentence"]

#: What the features that are not plain components are, in words.
_FEATURE_WORDS: dict[str, str] = {
    RIPPLE_FEATURE: "the ripple index",
    SIDEBAND_FEATURE: "the sideband index",
    PHASOR_CHANGE_FEATURE: "the change of the TDC-referenced 0.5x phasor",
    ORDER_CHANGE_FEATURE: "the change of the 0.5x phasor referenced to 1.5x",
    SIDEBAND_CHANGE_FEATURE: "the change of the 0.5x+1fd sideband's phasor",
}


class Explained(Protocol):
    """What :func:`explain` reads of a diagnosis (:class:`diagnostics.rules.Diagnosis` has it)."""

    @property
    def verdict(self) -> str: ...
    @property
    def crank_hz(self) -> float: ...
    @property
    def findings(self) -> Sequence[Finding]: ...
    @property
    def reason(self) -> str | None: ...
    @property
    def conditions(self) -> Sequence[str]: ...
    @property
    def notes(self) -> Sequence[str]: ...
    @property
    def crack_assessable(self) -> bool | None: ...
    @property
    def cylinder(self) -> int | None: ...
    @property
    def cylinder_reason(self) -> str | None: ...
    @property
    def caveats(self) -> Sequence[str]: ...


def _num(x: float) -> str:
    """A value as a user reads it: 4 significant digits, no exponent for ordinary sizes."""
    return f"{x:.4g}"


def _with_unit(x: float, unit: str) -> str:
    return _num(x) if unit == "1" else f"{_num(x)} {unit}"


def _name(feature: str) -> str:
    return _FEATURE_WORDS.get(feature, feature)


def _comparison(f: Finding) -> str:
    """``0.5x is 73.2 deg/s, below its alarm threshold 100.8 deg/s (normal 104.8–120.7 deg/s)``."""
    unit = feature_unit(f.feature)
    side = "below" if f.direction == "below" else "above"
    relation = side if f.exceeded else f"not {side}"
    band = (f"{_num(f.band.min)}–{_num(f.band.max)}" + ("" if unit == "1" else f" {unit}"))
    return (f"{_name(f.feature)} is {_with_unit(f.value, unit)}, {relation} its alarm threshold "
            f"{_with_unit(f.threshold, unit)} (normal {band})")


def severity_words(severity: Mapping[str, Any] | None, feature: str) -> str | None:
    """A finding's severity estimate in words and units (None when there is none).

    >>> severity_words({"misfire_fraction": 1.0, "measure": "ratio_to_normal", "x": 0.645,
    ...                 "clamped": "below-table", "cylinder_difference": 2.0, "compensated": None},
    ...                "0.5x")  # doctest: +ELLIPSIS
    'severity: a misfire of about 100 % of one cylinder’s combustion (0.5x at 0.645 of its normal mean; beyond...'
    >>> severity_words({"stiffness_ratio": 0.3, "measure": "value", "x": 4.1, "clamped": None,
    ...                 "depth_mm": 9.5}, "5fd")  # doctest: +ELLIPSIS
    'severity: an open-crack stiffness ratio K_open/Kd0 of about 0.3, a slant crack about 9.5 mm deep (5fd at 4.1...'
    """
    if not severity:
        return None
    if "misfire_fraction" in severity:
        words = f"a misfire of about {100.0 * float(severity['misfire_fraction']):.0f} % of one cylinder’s combustion"
        if severity.get("compensated") is True:
            words += ", refuelled by the governor, so it reads as a cylinder imbalance"
    elif "stiffness_ratio" in severity:
        words = f"an open-crack stiffness ratio K_open/Kd0 of about {float(severity['stiffness_ratio']):.3g}"
        if severity.get("depth_mm") is not None:
            words += f", a slant crack about {float(severity['depth_mm']):.3g} mm deep"
    else:
        named = [(k, v) for k, v in severity.items() if k not in ("measure", "x", "clamped")
                 and isinstance(v, int | float) and not isinstance(v, bool)]
        if not named:
            return None
        words = ", ".join(f"{k.replace('_', ' ')} {_num(float(v))}" for k, v in named)
    x = severity.get("x")
    basis: list[str] = []
    if isinstance(x, int | float):
        if severity.get("measure") == "ratio_to_normal":
            basis.append(f"{feature} at {float(x):.3g} of its normal mean")
        else:
            basis.append(f"{feature} at {_with_unit(float(x), feature_unit(feature))}")
    clamped = severity.get("clamped")
    if clamped in ("below-table", "above-table"):
        basis.append("beyond the simulated severity table, so at least this" if clamped == "below-table"
                     and "misfire_fraction" in severity else "beyond the simulated severity table, so the table's end")
    return f"severity: {words}" + (f" ({'; '.join(basis)})" if basis else "")


def finding_sentence(f: Finding, *, verdict: str, crack_assessable: bool | None = None,
                     conditions: Sequence[str] = (), cylinder: int | None = None,
                     crack_note: str | None = None, ripple: Finding | None = None) -> str:
    """One finding and how it entered the verdict, as a sentence.

    Parameters
    ----------
    f : Finding
        The check.
    verdict : str
        The diagnosis' verdict.
    crack_assessable : bool or None
        Whether the crack rule could see a crack at this speed (None: not gated).
    conditions : sequence of str
        The diagnosis' conditions (``cylinder-imbalance``, ``crack-not-assessable``).
    cylinder : int or None
        The misfiring cylinder, when named.
    crack_note : str or None
        Why the crack is not assessable (the ``crack: not assessable: …`` note).
    ripple : Finding or None
        The crack rule's ripple-index check, when the rule needs it.
    """
    head = _comparison(f)
    faults = faults_of(verdict)
    if f.rule == "misfire":
        if not f.exceeded:
            tail = "no misfire evidence from it"
        elif "misfire" in faults:
            tail = "the misfire rule fired on it" + (f" (cylinder {cylinder})" if cylinder is not None else "")
        else:
            tail = "beyond its threshold, but the verdict makes no fault judgement"
    elif f.rule == "crack":
        tail = ("beyond its threshold, but the verdict makes no fault judgement"
                if f.exceeded and verdict in UNJUDGED_VERDICTS else
                _crack_tail(f, faults, crack_assessable, crack_note, ripple))
    elif f.rule == "imbalance":
        if not f.exceeded:
            tail = "no cylinder imbalance from it"
        elif "cylinder-imbalance" in conditions:
            tail = ("reported as cylinder imbalance: the cylinders' combustion differs more than the baseline's; "
                    "a condition, not a fault, so the verdict stays as the fault rules give it")
        else:
            tail = "part of the misfire's own signature (a misfire raises it), not reported separately"
    elif f.rule == "fit":
        tail = ("departs from its band like the other engine orders: the baseline does not describe this machine"
                if f.exceeded else "consistent with the baseline")
    else:
        tail = "exceeded" if f.exceeded else "not exceeded"
    sentence = f"{head}: {tail}."
    words = severity_words(f.severity, f.feature) if f.exceeded else None
    return sentence if words is None else f"{sentence[:-1]}; {words}."


def _crack_tail(f: Finding, faults: frozenset[str], crack_assessable: bool | None, crack_note: str | None,
                ripple: Finding | None) -> str:
    if not f.exceeded:
        return "no crack evidence from it" + (
            "; the crack is not assessable at this speed anyway (see the note)" if crack_assessable is False else "")
    if "crack" in faults:
        return "the crack rule fired on it"
    if crack_assessable is False:
        why = (crack_note or "").removeprefix("crack: not assessable: ")
        return ("crack rule exceeded, but not assessable at this speed"
                + (f": {why}" if why else "") + "; so it gives no crack verdict")
    if f.feature == RIPPLE_FEATURE:
        return "but the crack components are not above theirs, and the crack rule needs both: no crack verdict"
    if ripple is not None and not ripple.exceeded:
        return ("but the crack rule also needs the ripple index above its threshold, and it is not "
                f"({_num(ripple.value)} against {_num(ripple.threshold)}): no crack verdict")
    if ripple is None:
        return "but the crack rule needs every crack component above its threshold: no crack verdict"
    return "but the verdict makes no crack judgement"


def verdict_sentence(d: Explained) -> str:
    """The verdict in a sentence: what it is and what made it."""
    v = d.verdict
    if v == "no-baseline":
        return f"No verdict (no-baseline): {d.reason or 'no baseline covers this recording'}."
    if v == "baseline-mismatch":
        return f"No fault judgement (baseline-mismatch): {d.reason or 'the baseline does not describe this machine'}."
    fired = [f for f in d.findings if f.exceeded and f.rule in faults_of(v)]
    if v == "normal":
        sentence = f"Normal at {d.crank_hz:.4g} Hz crank speed: no fault rule fired"
        ignored = [f for f in d.findings if f.exceeded and f.rule in ("misfire", "crack")]
        if ignored:
            sentence += (f"; {len(ignored)} check{'s' if len(ignored) > 1 else ''} beyond threshold did not make "
                         "a fault verdict (see below why)")
        return sentence + "."
    names = ", ".join(dict.fromkeys(_name(f.feature) for f in fired)) or "its checks"
    sentence = f"{v.capitalize()} at {d.crank_hz:.4g} Hz crank speed, from {names}"
    if "misfire" in faults_of(v):
        sentence += (f"; cylinder {d.cylinder} misfires" if d.cylinder is not None
                     else f"; the misfiring cylinder is not identifiable: {d.cylinder_reason}"
                     if d.cylinder_reason else "")
    return sentence + "."


def explain(d: Explained) -> tuple[str, ...]:
    """The verdict sentence, then one sentence per finding saying how it entered the verdict.

    The notes, conditions and caveats stay in their own lists (every place that shows the
    verdict shows them too); a finding's sentence refers to them where they decided it.
    """
    crack_note = next((n for n in d.notes if n.startswith("crack: not assessable")), None)
    ripple = next((f for f in d.findings if f.rule == "crack" and f.feature == RIPPLE_FEATURE), None)
    out = [verdict_sentence(d)]
    out += [finding_sentence(f, verdict=d.verdict, crack_assessable=d.crack_assessable, conditions=d.conditions,
                             cylinder=d.cylinder, crack_note=crack_note, ripple=ripple) for f in d.findings]
    return tuple(out)


@dataclass(frozen=True)
class _Plain:
    """A diagnosis read back from its plain-JSON form (what :func:`explain` reads)."""

    verdict: str
    crank_hz: float
    findings: tuple[Finding, ...]
    reason: str | None
    conditions: tuple[str, ...]
    notes: tuple[str, ...]
    crack_assessable: bool | None
    cylinder: int | None
    cylinder_reason: str | None
    caveats: tuple[str, ...]


def explain_plain(diagnosis: Mapping[str, Any], findings: Sequence[Mapping[str, Any]] | None = None) -> tuple[str, ...]:
    """:func:`explain` of a diagnosis in its plain-JSON form (``Diagnosis.to_dict()``).

    Its own ``explanation`` when it carries one; otherwise (a diagnosis stored before the key
    existed) the sentences are built from its findings (``findings`` when given apart). Empty when
    the form cannot be read back.
    """
    if diagnosis.get("explanation"):
        return tuple(str(s) for s in diagnosis["explanation"])
    try:
        rows = findings if findings is not None else diagnosis.get("findings") or ()
        parsed = tuple(Finding(rule=str(f["rule"]), feature=str(f["feature"]), value=float(f["value"]),
                               band=Band.from_dict(f["band"]), margin=float(f["margin"]),
                               threshold=float(f["threshold"]), direction=str(f["direction"]),
                               exceeded=bool(f["exceeded"]), severity=f.get("severity")) for f in rows)
        crank = diagnosis.get("crank_hz")
        plain = _Plain(verdict=str(diagnosis["verdict"]), crank_hz=float(crank) if crank is not None else float("nan"),
                       findings=parsed, reason=diagnosis.get("reason"),
                       conditions=tuple(diagnosis.get("conditions") or ()), notes=tuple(diagnosis.get("notes") or ()),
                       crack_assessable=diagnosis.get("crack_assessable"), cylinder=diagnosis.get("cylinder"),
                       cylinder_reason=diagnosis.get("cylinder_reason"), caveats=tuple(diagnosis.get("caveats") or ()))
    except (KeyError, TypeError, ValueError, DiagnosticsError):
        return ()
    return explain(plain)
