"""One rule check and its evidence: the margin beyond a band's edge, and the finding.

:class:`Margin` says how far beyond a band's edge a value must lie to count;
:func:`check_band` compares one feature with its band and returns a :class:`Finding`,
exceeded or not. Every rule of :mod:`diagnostics.rules` (and the baseline fit check of
:mod:`diagnostics.fit_check`) reports its checks this way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from diagnostics.baseline import Band
from diagnostics.errors import RuleConfigError
from plaindata import PlainData

__all__ = ["Finding", "Margin", "check_band"]


def _nonneg(what: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RuleConfigError(f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise RuleConfigError(f"{what} must be finite and ≥ 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Margin(PlainData):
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

    Examples
    --------
    >>> Margin(0.25, 0.02).of(Band(min=100.0, max=110.0, mean=105.0, std=2.5, count=20), 100.0)
    2.5
    """

    PLAIN_WHAT = "margin"
    PLAIN_ERROR = RuleConfigError
    PLAIN_UNKNOWN = "refuse"  # a rule file's misspelt key is refused, not silently left at its default

    width_fraction: float = 0.25
    edge_fraction: float = 0.0
    absolute: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _nonneg(f"margin {f.name}", getattr(self, f.name)))

    def of(self, band: Band, edge: float) -> float:
        """The margin for ``band`` at its edge ``edge``."""
        return max(self.width_fraction * band.width, self.edge_fraction * abs(edge),
                   self.absolute)

    def beyond_interval(self) -> Margin:
        """This margin for a band that is a statistical tolerance interval: only its absolute floor.

        A tolerance interval already holds the healthy spread at its stated coverage and
        confidence, so the interval's edge is the decision threshold; a share of its width or of its
        edge added on top would only hide faults (a quarter misfire lowers 0.5x by about 12 %, inside
        a quarter of a commissioned band's width). The ratios that tell a misfire's 1x rise from a
        fleet's cylinder imbalance (twice the edge) are ratios to bands that hold other machines'
        imbalance; a machine's own tolerance interval already holds its own, so a 1x beyond it is a
        change of this machine's combustion balance. The absolute floor (a feature's resolution) stays.

        >>> Margin(0.25, 1.0, 0.001).beyond_interval()
        Margin(width_fraction=0.0, edge_fraction=0.0, absolute=0.001)
        """
        return Margin(0.0, 0.0, self.absolute)


@dataclass(frozen=True)
class Finding(PlainData):
    """One rule check with its evidence.

    Attributes
    ----------
    rule : {"misfire", "crack", "imbalance", "fit"}
        The rule that made the check (``fit``: the baseline fit check,
        :mod:`diagnostics.fit_check`).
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

    PLAIN_WHAT = "finding"
    PLAIN_ERROR = RuleConfigError

    rule: str
    feature: str
    value: float
    band: Band
    margin: float
    threshold: float
    direction: str
    exceeded: bool
    severity: dict[str, Any] | None = None


def check_band(rule: str, feature: str, value: float, band: Band, margin: Margin,
               direction: str) -> Finding:
    """Whether ``value`` lies beyond ``band``'s edge on ``direction``'s side by more than ``margin``.

    >>> b = Band(min=100.0, max=110.0, mean=105.0, std=2.5, count=20)
    >>> f = check_band("misfire", "0.5x", 97.0, b, Margin(0.25, 0.02), "below")
    >>> f.threshold, f.exceeded
    (97.5, True)
    """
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
