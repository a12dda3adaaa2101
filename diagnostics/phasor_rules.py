"""The phasor rules: a misfire's 0.5x phasor, a crack's first sideband, against the baseline's healthy ones.

Two phasors of the half order are checked (:mod:`diagnostics.cylinders` holds the physics):

- referenced to cylinder 1's TDC (:data:`~diagnostics.cylinders.CYCLE_PHASOR_FEATURES`, with a
  cycle reference): a misfire moves it by ``m/sqrt(2)`` of the healthy ``|H|``;
- referenced to the record's own 1.5 order (:data:`~diagnostics.cylinders.ORDER_PHASOR_FEATURES`,
  no reference needed): a misfire turns it by four times the half order's own turn.

:func:`phasor_check` makes the rule's :class:`~diagnostics.findings.Finding`;
:func:`misfiring_cylinder` names the cylinder from whichever phasor tells it best.

The crack's phasor rule (:func:`crack_phasor_check`) reads the first crack sideband's phasor
W (0.5x + 1fd referred to its carriers, :mod:`diagnostics.sidebands`): a crack adds its own
vector to the machine's healthy one, in whatever direction, so the rule asks only how far W
moved.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from diagnostics.baseline import Band
from diagnostics.cylinders import (
    CYCLE_PHASOR_FEATURES,
    ORDER_PHASOR_FEATURES,
    cycle_phasor_resolved,
    name_cylinder,
)
from diagnostics.features import Features
from diagnostics.findings import Finding
from diagnostics.sidebands import SIDEBAND_NOISE_FEATURE, SIDEBAND_PHASOR_FEATURES

__all__ = ["ORDER_CHANGE_FEATURE", "PHASOR_CHANGE_FEATURE", "SIDEBAND_CHANGE_FEATURE", "Phasor", "baseline_phasor",
           "crack_phasor_check", "misfiring_cylinder", "phasor_check"]


def _side_margin_deg(angle_deg: float | None) -> float:
    """How far a change's direction lies from the line between the cylinders (0° or 180°), degrees."""
    a = abs(angle_deg) if angle_deg is not None else 0.0
    return min(a, 180.0 - a)


#: Feature name of the phasor rule's finding: |z − H| / |H| of the cycle-referenced 0.5x.
PHASOR_CHANGE_FEATURE = "0.5x_cycle_change"
#: Feature name of the order-phasor rule's finding: |w − W| / |W| of the 0.5x referenced to 1.5x.
ORDER_CHANGE_FEATURE = "0.5x_1.5x_change"
#: Feature name of the crack phasor rule's finding: |W − H| of the first crack sideband's phasor
#: (dimensionless, relative to the 0.5x carrier).
SIDEBAND_CHANGE_FEATURE = "0.5x+1fd_change"


@dataclass(frozen=True)
class Phasor:
    """A recording's 0.5x phasor beside the baseline's healthy one (°/s)."""

    z: complex
    healthy: complex
    spread: float  # radius of the baseline's phasor box (half its diagonal), relative to |H|
    count: int
    resolve: bool  # a cycle-referenced phasor, whose sign a once-per-revolution mark leaves open


def baseline_phasor(features: Features, bands: Mapping[str, Band], names: tuple[str, str], *,
                     resolve: bool) -> Phasor | None:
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
    return Phasor(z=z, healthy=healthy, spread=spread, count=min(b_re.count, b_im.count), resolve=resolve)


def phasor_check(p: Phasor, change: float, feature: str) -> Finding:
    """Misfire when the phasor moves by more than ``change`` of |H| (and 1.25 times the
    baseline's own spread), lowering it along ``H`` (a misfire removes combustion)."""
    ratio = (p.z - p.healthy) / p.healthy
    threshold = max(change, 1.25 * p.spread)
    band = Band(min=0.0, max=p.spread, mean=0.0, std=0.0, count=p.count)
    return Finding(rule="misfire", feature=feature, value=abs(ratio), band=band,
                   margin=threshold - p.spread, threshold=threshold, direction="above",
                   exceeded=bool(abs(ratio) > threshold and ratio.real < 0.0))


def crack_phasor_check(features: Features, bands: Mapping[str, Band], noise_factor: float) -> Finding | None:
    """The crack phasor rule: whether the first crack sideband's phasor W moved from the baseline's
    healthy H by more than the radius of the baseline's own spread (half its box's diagonal) and
    ``noise_factor`` times the noise of the move; None when the recording or the baseline lacks it.

    The noise of the move ``W − H`` is the recording's own noise at the sideband
    (:data:`~diagnostics.sidebands.SIDEBAND_NOISE_FEATURE`, RMS) and the noise of H's mean over the
    baseline's n records (the baseline's typical noise over n), added in quadrature.
    """
    p = baseline_phasor(features, bands, SIDEBAND_PHASOR_FEATURES, resolve=False)
    values = features.values()
    if p is None or SIDEBAND_NOISE_FEATURE not in values:
        return None
    own = values[SIDEBAND_NOISE_FEATURE]
    typical = bands[SIDEBAND_NOISE_FEATURE].mean if SIDEBAND_NOISE_FEATURE in bands else own
    noise = math.sqrt(own**2 + typical**2 / max(p.count, 1))
    spread = p.spread * abs(p.healthy)
    threshold = max(spread, noise_factor * noise)
    change = abs(p.z - p.healthy)
    band = Band(min=0.0, max=spread, mean=0.0, std=0.0, count=p.count)
    return Finding(rule="crack", feature=SIDEBAND_CHANGE_FEATURE, value=change, band=band,
                   margin=threshold - spread, threshold=threshold, direction="above",
                   exceeded=bool(change > threshold))


def misfiring_cylinder(features: Features, phasor: Phasor | None,
                        order: Phasor | None) -> tuple[int | None, str | None]:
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
