"""The baseline fit check: does this baseline describe this machine at all?

A baseline is one drivetrain's healthy response. Another engine of the same type — other
combustion pressure, damping, inertia, load — moves **every** engine order together; read
against the reference's bands that looks like a misfire in every record. A fault has a
pattern of its own, and the check asks whether the record's departure from the bands is one
that no fault makes (docs/diagnosis.md, "Baseline fit check").

Physics (four-stroke twin, 180° crank, firing intervals 540°/180°; :mod:`diagnostics.cylinders`):

- The **half orders** 0.5x, 1.5x, 2.5x (:data:`FIT_ORDERS`) carry gas torque only. Cylinder 2's
  contribution is ``±i`` times cylinder 1's, so they add up (``|H| = sqrt(2) |z1|``), and the
  reciprocating inertia torque, at integer orders only, does not reach them. Their common
  factor against the bands' means (the geometric mean of their ratios) measures how much
  more or less combustion this machine makes than the baseline's.
- **1x** is a cancellation residual (:data:`RESIDUAL_ORDER`): cylinder 2's gas torque is
  ``−1`` times cylinder 1's there, and the inertia torques of the two cylinders cancel as
  well. A machine with s times the combustion has s times that residual; a misfire of
  fraction m breaks the cancellation and raises 1x to about ``m |z1|``, far above the healthy
  residual of a few per cent of ``|z1|``.
- The 0.5x phasor **referenced to the 1.5 order** (:data:`~diagnostics.cylinders.ORDER_PHASOR_FEATURES`)
  does not turn when every cylinder's torque is scaled alike; a misfire turns it by four
  times the half order's own turn, ``4 (45° − atan(1 − m))``: 32.5° for a quarter misfire,
  73.7° for a half, 180° for a full one (:func:`ideal_order_turn_deg`).

- A misfire scales the three half orders' magnitudes alike too, by ``|1 − m (1 ∓ i) / 2|``
  (at most down to ``1/sqrt(2)``, a full misfire): a common drop s is the drop of a misfire of
  fraction ``m(s) = 1 − sqrt(2 s² − 1)`` (:func:`misfire_fraction_of_drop`), which would turn
  the referenced phasor by ``ideal_order_turn_deg(m(s))``. A weaker engine drops the half
  orders without that turn; a drop below ``1/sqrt(2)`` is more than any misfire makes.

So the baseline **does not fit** (:attr:`FitCheck.fits` False, the verdict
``baseline-mismatch``) when every half order lies beyond its band on the same side by more
than the misfire rule's margin (:data:`FIT_MARGIN`), *and* no misfire witness holds: 1x stays
within :data:`RESIDUAL_RISE` times its band's upper edge scaled by the common factor, and — for
a drop — the order-referenced 0.5x has turned by less than :func:`turn_threshold_deg` of the
common factor: :data:`TURN_FRACTION` of the ideal turn of the misfire that drop would mean
(at least a quarter misfire's). No misfire raises every half order, so a rise has only the 1x
witness. A misfire on a baseline that fits keeps its witnesses and its verdict; the check does
not look at the driven-shaft components, so a crack on a fitting baseline is judged by the
crack rule as before.

Against a baseline **not of this machine** (:func:`of_this_machine`: not commissioned from its
recordings, no calibrated model) a misfire verdict also needs the misfire's own signature, the 1x
residual risen (:meth:`FitCheck.unmatched_misfire`), and how far it must rise follows the fit
check's evidence, not the baseline's source. Where the half orders show what no misfire on a
fitting baseline does (:attr:`FitCheck.mismatch`: a half order above its band, a common drop
deeper than a full misfire's ``1/sqrt(2)``, a half order more than :data:`COHERENCE_LIMIT` of its
band's half-widths off their common factor, which a misfire moves them all by), 1x must exceed
:data:`RESIDUAL_RISE` times its band's edge scaled by the common factor. Where they move as one
misfire moves them, the baseline may well describe the machine, and 1x a quarter beyond that
scaled edge (:data:`RESIDUAL_EDGE`, beyond the residual's healthy spread) suffices: half orders a
little down alike are what a quarter misfire does and what a somewhat weaker engine does too,
and only the cancellation residual tells them apart.

Against a baseline not of this machine a **crack** verdict needs a signature too
(:meth:`FitCheck.unmatched_crack`): the half orders say nothing of the driven shaft, and a simulated
baseline holds another machine's crack sideband, made by its own imperfections through its own damping
and stiffness. A finding of :data:`CRACK_SIGNATURE_FEATURES` beyond :data:`CRACK_SIGNATURE_FACTOR` times
its threshold is that signature; without it a crack alone is ``baseline-mismatch``, and beside a misfire
the crack is reported not assessable.

Parameters and their provenance:

- :data:`FIT_MARGIN`: the misfire rule's own default margin (a quarter of the band's width,
  at least 2 % of its edge) — assumed, so that "beyond the band" means what it means for a
  misfire.
- :data:`RESIDUAL_RISE` = 2: the ``sideband`` preset's misfire rise threshold (twice the 1x
  band's upper edge), here applied to the band scaled by the common factor — assumed from
  the rule.
- :data:`TURN_FRACTION` = 0.5: **chosen** on a development set (held-out seed 5151, driven
  encoder and flywheel pickup, 250 and 150 healthy imperfect machines of each of the ``paper``
  and ``physical`` parameter sets, 20 misfires per fraction and set): compression, which a
  misfire leaves, holds the real turn back (half misfires of cylinder 1 turned 0.6–0.8 of the
  ideal 73.7°), while the ``physical`` machines, whose drop (0.52–0.65) no misfire makes,
  turned by themselves up to 44.7°; 0.4 and 0.5 kept every half and full misfire, 0.6 lost
  quarter misfires.
- :data:`RESIDUAL_EDGE` = 1.25 and :data:`COHERENCE_LIMIT` = 2.5: **chosen** on development sets
  (the reference machine, ``iasmon evaluate`` held-out seed 1207: 2 healthy records per speed and 4
  misfires per fraction and speed, driven encoder, against the shipped reference baseline; 12
  off-reference machines each of seeds 2024 and 31337, 4 healthy records at each of 5 speeds, 480
  records). The reference machine's misfires departed from their common factor by at most 2.2
  (half), 1.9 (quarter) and 3.1 (full) half-widths, the off-reference records the misfire rule
  fired on by 0.2-5.7; limits 2.0-3.0 gave the same verdicts. Of the off-reference records without
  that evidence one machine (seed 31337, gas-torque scale 0.84) had 1x at 1.02-1.15 of its scaled
  edge: 1.0 let 6 of them through as silent misfires, 1.1 two, 1.2-1.3 none; the reference
  machine's half misfires kept 36 / 40 there (38 at 1.0, 33 at 1.4; 24 / 40 with
  :data:`RESIDUAL_RISE` asked of every record), quarter misfires 13 / 40 (1 / 40). Without any 1x
  witness on records without the evidence, 18-34 of seed 2024's 240 records would have been
  silent misfires.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from diagnostics.baseline import Band, Baseline
from diagnostics.cylinders import ORDER_PHASOR_FEATURES
from diagnostics.features import Features
from diagnostics.findings import Finding, Margin, check_band
from diagnostics.phasor_rules import SIDEBAND_CHANGE_FEATURE
from diagnostics.sidebands import SIDEBAND_FEATURE
from plaindata import PlainData

__all__ = [
    "COHERENCE_LIMIT",
    "CRACK_SIGNATURE_FACTOR",
    "CRACK_SIGNATURE_FEATURES",
    "FIT_MARGIN",
    "FIT_ORDERS",
    "FULL_MISFIRE_DROP",
    "RESIDUAL_EDGE",
    "RESIDUAL_ORDER",
    "RESIDUAL_RISE",
    "TURN_FEATURE",
    "TURN_FRACTION",
    "FitCheck",
    "check_fit",
    "ideal_order_turn_deg",
    "misfire_fraction_of_drop",
    "of_this_machine",
    "turn_threshold_deg",
]

#: The engine orders whose common factor is measured: the half orders, gas torque only.
FIT_ORDERS: tuple[str, ...] = ("0.5x", "1.5x", "2.5x")
#: How far beyond its band each half order must lie (the misfire rule's default margin; assumed).
FIT_MARGIN = Margin(0.25, 0.02)
#: The cancellation residual a misfire raises.
RESIDUAL_ORDER = "1x"
#: A misfire witness: 1x above this many times its band's upper edge scaled by the common factor
#: (the ``sideband`` preset's misfire rise threshold; assumed from the rule).
RESIDUAL_RISE = 2.0
#: A misfire witness: the order-referenced 0.5x phasor turned by more than this fraction of the
#: ideal turn of the misfire the common drop would mean (chosen on a development set, see the
#: module docstring).
TURN_FRACTION = 0.5
#: The misfire signature asked of a record whose fit check shows no evidence of a mismatch: 1x above
#: this many times its band's upper edge scaled by the common factor, a quarter beyond the healthy
#: spread of the cancellation residual (chosen with :data:`COHERENCE_LIMIT` on a development set, see the module
#: docstring).
RESIDUAL_EDGE = 1.25
#: Evidence of a mismatch: a half order departing from the half orders' common factor by more than this
#: many times its band's own half-width (log domain; a misfire moves them by one factor). Chosen on a
#: development set (module docstring): the reference machine's misfires departed up to 2.2 (half) and
#: 3.1 (full) half-widths, the off-reference records the misfire rule fired on 0.5-5.7; 2.0-3.0 gave the
#: same verdicts there.
COHERENCE_LIMIT = 2.5
#: A crack's signature against a baseline not of this machine: a crack finding beyond this many times
#: its rule's threshold (value over threshold). **Chosen** on development seed 2024 (24 off-reference
#: machines of each sensor, 4 healthy records and one rotation crack of K_open/Kd0 0.5 and 0.3 at each
#: of 5 speeds, against the shipped reference baseline): the healthy records' crack findings reached
#: 1.13 (driven encoder) and 1.69 (flywheel pickup) times their thresholds (1.10 where the crack rule
#: is assessable, two of them beyond 1.0 there), the cracks where it is assessable 4.33 at least.
CRACK_SIGNATURE_FACTOR = 2.0
#: The crack findings :data:`CRACK_SIGNATURE_FACTOR` was measured on and is asked of: the ``sideband``
#: rule's sideband index and the move of the first sideband's phasor. Others (the ``paper`` rule's 5fd)
#: were not measured between machines and are asked no signature.
CRACK_SIGNATURE_FEATURES: tuple[str, ...] = (SIDEBAND_FEATURE, SIDEBAND_CHANGE_FEATURE)
#: The deepest common drop of the half orders a misfire makes (a full one): ``1/sqrt(2)``.
FULL_MISFIRE_DROP = 1.0 / math.sqrt(2.0)
#: The mildest misfire the witness threshold is set for (the rules' quarter misfire).
MILDEST_MISFIRE = 0.25
#: Feature name of the turn's finding: |arg(w / W)| of the 0.5x referenced to 1.5x, degrees.
TURN_FEATURE = "0.5x_1.5x_turn_deg"
#: Fewest half orders the check needs.
MIN_ORDERS = 2
#: A half order whose healthy band is wider than this fraction of its mean is no steady engine
#: order here (noise, or a record without that order) and is left out of the check (assumed:
#: the reference bands span 0.10-0.16 of their means).
MAX_RELATIVE_WIDTH = 0.5


def ideal_order_turn_deg(fraction: float) -> float:
    """The turn of the 0.5x phasor referenced to 1.5x of a misfire of ``fraction`` (either
    cylinder), degrees, when only combustion differs between the cylinders: the half order
    turns from ``z1 (1 + i)`` to ``z1 (1 + (1 − m) i)``, and the referenced phasor by four times that.

    >>> [round(ideal_order_turn_deg(m), 1) for m in (0.25, 0.5, 1.0)]
    [32.5, 73.7, 180.0]
    """
    m = float(fraction)
    return 4.0 * (45.0 - math.degrees(math.atan2(1.0 - m, 1.0)))


def misfire_fraction_of_drop(factor: float) -> float:
    """The misfire fraction m whose ideal drop of the half orders, ``|1 − m (1 ∓ i) / 2|``, is
    ``factor``: ``1 − sqrt(2 factor² − 1)``; 0 for no drop, 1 for a drop to ``1/sqrt(2)`` or more.

    >>> [round(misfire_fraction_of_drop(abs(1 - m * (1 - 1j) / 2)), 12) for m in (0.25, 0.5, 1.0)]
    [0.25, 0.5, 1.0]
    """
    f = float(factor)
    if f >= 1.0:
        return 0.0
    root = 2.0 * f * f - 1.0
    if root <= 1e-12:  # a full misfire's drop, 1/sqrt(2), up to rounding
        return 1.0
    return 1.0 - math.sqrt(root)


def turn_threshold_deg(factor: float) -> float:
    """The turn (degrees) of the order-referenced 0.5x above which a common drop ``factor`` of the
    half orders counts as a misfire's: :data:`TURN_FRACTION` of the ideal turn of the misfire of
    that drop, at least of a quarter misfire's.

    >>> round(turn_threshold_deg(abs(1 - 0.5 * (1 - 1j) / 2)), 2), turn_threshold_deg(0.5)
    (36.87, 90.0)
    """
    m = max(misfire_fraction_of_drop(factor), MILDEST_MISFIRE)
    return TURN_FRACTION * ideal_order_turn_deg(m)


@dataclass(frozen=True)
class FitCheck(PlainData):
    """Whether the baseline describes the machine, with the evidence.

    Attributes
    ----------
    checked : bool
        The check ran (the recording and the baseline hold at least two half orders).
    fits : bool
        The baseline describes the machine (also True when not checked).
    factor : float or None
        Common factor of the half orders against the bands' means (geometric mean), or None.
    factors : dict of str to float
        Each half order's value over its band's mean.
    side : {"below", "above"} or None
        All half orders lie beyond their bands on this side (None: not all on one side).
    residual_ratio : float or None
        1x over its band's upper edge scaled by ``factor`` (a misfire witness above
        :data:`RESIDUAL_RISE`); None where not measured.
    turn_deg : float or None
        Turn of the order-referenced 0.5x phasor from the baseline's healthy one, degrees
        (a misfire witness above :func:`turn_threshold_deg` of ``factor``, for a drop); None
        where not measured.
    findings : tuple of Finding
        The checks (rule ``fit``): each half order beyond its band, 1x against its band
        scaled by the common factor, the turn.
    reason : str or None
        Why the check did not run.
    coherence : float or None
        The largest departure of a half order from the common factor, in its band's half-widths
        (``|log(r_k / factor)| / log(max_k / mean_k)``, the half-width at least
        :data:`FIT_MARGIN`'s edge share); None where not measured.
    mismatch : tuple of str
        The evidence that the baseline does not describe this machine, even where the check
        passes: what no misfire on a fitting baseline does (a half order above its band, a common
        drop deeper than a full misfire's, half orders departing from their common factor by more
        than :data:`COHERENCE_LIMIT` half-widths). Empty: none, the record's half orders move as a
        misfire on a fitting baseline moves them.
    signature : str or None
        Set by :meth:`unmatched_misfire`: why a misfire verdict lacks the misfire's signature.
    """

    PLAIN_WHAT = "fit check"

    checked: bool
    fits: bool = True
    factor: float | None = None
    factors: dict[str, float] = field(default_factory=dict)
    side: Literal["below", "above"] | None = None
    residual_ratio: float | None = None
    turn_deg: float | None = None
    findings: tuple[Finding, ...] = ()
    reason: str | None = None
    signature: str | None = None
    coherence: float | None = None
    mismatch: tuple[str, ...] = ()

    @property
    def residual_needed(self) -> float:
        """The 1x witness a misfire verdict against a baseline not of this machine needs: :data:`RESIDUAL_RISE`
        with evidence of a mismatch (:attr:`mismatch`), :data:`RESIDUAL_EDGE` without."""
        return RESIDUAL_RISE if self.mismatch else RESIDUAL_EDGE

    def unmatched_misfire(self) -> FitCheck | None:
        """For a misfire verdict against a baseline not of this machine: this check, not fitting, when
        the evidence lacks the misfire's modelled signature; None when it has it (or the check did not run).

        The signature (module docstring): a misfire breaks the 1x cancellation, raising 1x above its
        band's edge scaled by the common factor — by :data:`RESIDUAL_RISE` where the half orders show
        evidence that the baseline does not describe the machine (:attr:`mismatch`), by
        :data:`RESIDUAL_EDGE` (a quarter beyond the residual's healthy spread) where they move as a misfire on a
        fitting baseline moves them. A drop of 0.5x or a turn of its order-referenced phasor alone is what
        a reshaped response does too: another machine's damping and inertia give each order its own
        resonance factor, lowering one order and turning its phase without any cylinder losing
        combustion, while the cancellation residual stays a residual.
        """
        if not self.checked or self.factor is None or self.residual_ratio is None:
            return None
        needed = self.residual_needed
        if self.residual_ratio > needed:
            return None
        evidence = (f" (asked for because {', '.join(self.mismatch)})" if self.mismatch else
                    " (its band's edge: the half orders move as a misfire moves them, and as a somewhat weaker "
                    "engine's do)")
        why = (f"1x, the cancellation residual a misfire raises, is {self.residual_ratio:.2f} times its band's edge "
               f"scaled by the common factor, not above {needed:g}{evidence}: the drop or turn of the half orders "
               "alone is what another machine's damping and inertia make too")
        return dataclasses.replace(self, fits=False, signature=why)

    def unmatched_crack(self, crack: Sequence[Finding]) -> FitCheck | None:
        """For a crack verdict against a baseline not of this machine: this check, not fitting, when the
        crack rule fired on findings of :data:`CRACK_SIGNATURE_FEATURES` (of ``crack``, its findings) and
        none of them lies beyond :data:`CRACK_SIGNATURE_FACTOR` times its threshold; None otherwise.

        A baseline simulated on another machine holds that machine's driven-shaft lines: its sideband
        phasor and index come from its own imperfections (coupling, transmission error, encoder
        geometry) passed through its own damping and stiffness. Another healthy machine of the type
        reads them a little beyond the rule's thresholds now and then; a crack the rule can see there
        moves them several times further (the factor's provenance). The half orders are not needed:
        this holds whether or not the fit check ran.
        """
        fired = [f for f in crack if f.rule == "crack" and f.exceeded and f.feature in CRACK_SIGNATURE_FEATURES
                 and f.threshold > 0.0]
        if not fired or any(f.value > CRACK_SIGNATURE_FACTOR * f.threshold for f in fired):
            return None
        each = ", ".join(f"{f.feature} {f.value / f.threshold:.2f}" for f in fired)
        why = (f"the crack rule's findings lie only {each} times their thresholds, not beyond "
               f"{CRACK_SIGNATURE_FACTOR:g}: another healthy machine of the type reads its driven-shaft lines "
               "that far from a baseline not of it, through its own imperfections, damping and stiffness")
        return dataclasses.replace(self, fits=False, signature=why)

    def evidence(self) -> str:
        """One sentence: which orders moved, by what factor, and the witnesses' values."""
        if self.signature is not None:
            each = ", ".join(f"{k} {v:.2f}" for k, v in self.factors.items())
            return (f"the engine orders read {each} of the bands' means; " if each else "") + self.signature
        if not self.checked or self.factor is None:
            return f"baseline fit not checked: {self.reason}"
        each = ", ".join(f"{k} {v:.2f}" for k, v in self.factors.items())
        where = {"below": "below", "above": "above"}.get(self.side or "", "not all on one side of")
        residual = ("not measured" if self.residual_ratio is None
                    else f"{self.residual_ratio:.2f} times its band's edge scaled by that factor")
        turn = "not measured" if self.turn_deg is None else f"{self.turn_deg:.0f}°"
        drop = (f"a misfire that drops them so far turns it more than {turn_threshold_deg(self.factor):.0f}°"
                if self.factor < 1.0 else "no misfire raises them")
        return (f"the engine orders {', '.join(self.factors)} are {where} their bands, by a common factor "
                f"{self.factor:.2f} of the bands' means ({each}); 1x is {residual} (a misfire raises it above "
                f"{RESIDUAL_RISE:g}), and 0.5x has turned {turn} against 1.5x ({drop})")

    def note(self, asset: str) -> str:
        """The sentence a user reads on a mismatch: the evidence and the way out."""
        why = (". A fault gives these findings only with its signature; another engine of the type (its "
               "combustion, damping, inertia, load or imperfections) gives them too, so no fault verdict is given. "
               if self.signature is not None else
               ". No fault moves every engine order together without these witnesses; another engine "
               "of the type (its combustion, damping, inertia or load) does, so no fault verdict is given. ")
        return ("baseline-mismatch: this baseline does not describe this machine: " + self.evidence() + why
                + "Commission a baseline from this machine's own healthy recordings (iasmon baseline "
                f"from-recordings, or POST /api/v1/assets/{asset}/commission), or calibrate the model to it "
                "(iasmon model calibrate) and simulate its baseline")


def of_this_machine(baseline: Baseline) -> bool:
    """Whether ``baseline`` was made of the machine it judges: commissioned from its own recordings
    (source ``recordings``, or tolerance-interval bands) or simulated on a model calibrated to it
    (``metadata["calibration"]`` set). Against any other baseline (the shipped reference) a fault verdict
    needs the fault's modelled signature (:meth:`FitCheck.unmatched_misfire`, :meth:`FitCheck.unmatched_crack`)."""
    return (baseline.provenance.source == "recordings" or baseline.tolerance_intervals
            or bool(baseline.metadata.get("calibration")))


def _scaled(band: Band, factor: float) -> Band:
    return Band(min=band.min * factor, max=band.max * factor, mean=band.mean * factor,
                std=band.std * factor, count=band.count)


def _ratios(values: Mapping[str, float], bands: Mapping[str, Band]) -> dict[str, float]:
    """Each half order's value over its band's mean, where both are positive and the band is a steady
    order's (no wider than :data:`MAX_RELATIVE_WIDTH` of its mean)."""
    out: dict[str, float] = {}
    for k in FIT_ORDERS:
        v, b = values.get(k), bands.get(k)
        if (v is not None and b is not None and v > 0.0 and b.mean > 0.0 and math.isfinite(v)
                and b.width <= MAX_RELATIVE_WIDTH * b.mean):
            out[k] = v / b.mean
    return out


def _residual_finding(values: Mapping[str, float], bands: Mapping[str, Band], factor: float) -> Finding | None:
    """1x against its band scaled by the common factor, above ``RESIDUAL_RISE`` times the edge."""
    v, b = values.get(RESIDUAL_ORDER), bands.get(RESIDUAL_ORDER)
    if v is None or b is None or not math.isfinite(v) or b.max <= 0.0:
        return None
    return check_band("fit", RESIDUAL_ORDER, v, _scaled(b, factor), Margin(0.0, RESIDUAL_RISE - 1.0), "above")


def _turn_finding(values: Mapping[str, float], bands: Mapping[str, Band], factor: float) -> Finding | None:
    """The turn of the order-referenced 0.5x phasor from the baseline's healthy one, degrees, against
    the turn a misfire of the common drop ``factor`` would make."""
    re_name, im_name = ORDER_PHASOR_FEATURES
    if re_name not in values or im_name not in values or re_name not in bands or im_name not in bands:
        return None
    healthy = complex(bands[re_name].mean, bands[im_name].mean)
    w = complex(values[re_name], values[im_name])
    if healthy == 0 or w == 0:
        return None
    turn = abs(math.degrees(cmath.phase(w / healthy)))
    band = Band(min=0.0, max=0.0, mean=0.0, std=0.0, count=min(bands[re_name].count, bands[im_name].count))
    threshold = turn_threshold_deg(factor)
    return Finding(rule="fit", feature=TURN_FEATURE, value=turn, band=band, margin=threshold, threshold=threshold,
                   direction="above", exceeded=factor < 1.0 and turn > threshold)


def check_fit(features: Features, bands: Mapping[str, Band]) -> FitCheck:
    """Whether the baseline's ``bands`` at the recording's speed describe this machine.

    Parameters
    ----------
    features : Features
        The recording's features.
    bands : mapping of str to Band
        The baseline's bands at the recording's speed.

    Returns
    -------
    FitCheck
        ``fits`` False when every half order lies beyond its band on one side (by
        :data:`FIT_MARGIN`) and neither misfire witness (1x, the order-referenced turn) holds.

    Examples
    --------
    Every half order at 0.6 times a band of ±5 %, 1x and the phase as healthy:

    >>> b = lambda m: Band(min=0.95 * m, max=1.05 * m, mean=m, std=0.025 * m, count=20)
    >>> bands = {"0.5x": b(80.0), "1.5x": b(11.0), "2.5x": b(7.0), "1x": b(1.5)}
    >>> f = Features(crank_hz=30.0, components={"0.5x": 48.0, "1.5x": 6.6, "2.5x": 4.2, "1x": 0.9})
    >>> fit = check_fit(f, bands)
    >>> fit.fits, round(fit.factor, 6), fit.side
    (False, 0.6, 'below')
    """
    values = features.values()
    ratios = _ratios(values, bands)
    if len(ratios) < MIN_ORDERS:
        return FitCheck(checked=False, reason=(
            f"the recording and the baseline share fewer than {MIN_ORDERS} of the half orders "
            f"{', '.join(FIT_ORDERS)}"))
    factor = math.exp(sum(math.log(r) for r in ratios.values()) / len(ratios))
    side: Literal["below", "above"] | None = None
    orders: list[Finding] = []
    for direction in ("below", "above"):
        checks = [check_band("fit", k, values[k], bands[k], FIT_MARGIN, direction) for k in ratios]
        if all(c.exceeded for c in checks):
            side, orders = direction, checks
    witnesses = [w for w in (_residual_finding(values, bands, factor), _turn_finding(values, bands, factor))
                 if w is not None]
    residual = next((w for w in witnesses if w.feature == RESIDUAL_ORDER), None)
    turn = next((w for w in witnesses if w.feature == TURN_FEATURE), None)
    fits = side is None or any(w.exceeded for w in witnesses)
    coherence = _coherence(ratios, bands, factor)
    return FitCheck(checked=True, fits=fits, factor=factor, factors=ratios, side=side,
                    residual_ratio=None if residual is None else residual.value / residual.band.max,
                    turn_deg=None if turn is None else turn.value, findings=(*orders, *witnesses),
                    coherence=coherence, mismatch=_mismatch(values, bands, ratios, factor, coherence))


def _half_width(band: Band) -> float:
    """A band's upper half-width in the log domain, ``log(max / mean)``, at least :data:`FIT_MARGIN`'s edge share."""
    return max(math.log(band.max / band.mean) if band.max > band.mean else 0.0, FIT_MARGIN.edge_fraction)


def _coherence(ratios: Mapping[str, float], bands: Mapping[str, Band], factor: float) -> float:
    """The largest departure of a half order's ratio from the common ``factor``, in its band's half-widths."""
    return max(abs(math.log(r / factor)) / _half_width(bands[k]) for k, r in ratios.items())


def _mismatch(values: Mapping[str, float], bands: Mapping[str, Band], ratios: Mapping[str, float], factor: float,
              coherence: float) -> tuple[str, ...]:
    """What the half orders do that no misfire on a fitting baseline does (module docstring)."""
    out = [f"{k} above its band" for k in ratios
           if check_band("fit", k, values[k], bands[k], FIT_MARGIN, "above").exceeded]
    if out:
        out[-1] += " (no misfire raises a half order)"
    if factor < FULL_MISFIRE_DROP:
        out.append(f"the half orders' common factor {factor:.2f} below a full misfire's {FULL_MISFIRE_DROP:.2f}")
    if coherence > COHERENCE_LIMIT:
        out.append(f"a half order {coherence:.1f} of its band's half-widths off their common factor "
                   f"(a misfire moves them by one factor; above {COHERENCE_LIMIT:g})")
    return tuple(out)
