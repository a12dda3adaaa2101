"""The smallest misfire and crack a baseline can detect at a speed: its simulated signatures against its thresholds.

Definition (docs/diagnosis.md, "Minimum detectable faults"). With a baseline's bands at
the speed and its severity model (the misfire and crack signatures simulated on the
baseline's drivetrain, ideally a model calibrated to the machine), a fault is
*detectable* when its simulated signature crosses the rule's threshold — the band edge
moved by the rule's margin (:class:`diagnostics.rules.Margin`):

- **misfire**: the fraction m of one cylinder's combustion lost whose simulated ``0.5x``,
  ``band.mean x ratio(m)`` (the relation ``0.5x`` relative to normal against the misfire
  fraction of cylinder 1), falls below ``band.min - misfire_margin``; the smallest such m,
  linear between the simulated fractions and between the two grid speeds around the speed.
  This is the amplitude drop alone: the rise and phasor rules of a rule set may find less.
- **crack**: the largest open-crack stiffness ratio K_open/Kd0 (the mildest crack) whose
  simulated crack feature (:func:`diagnostics.rules.crack_signature`) rises above
  ``band.max + crack_margin`` for the rule's crack features (any or all, as the rule set
  says); its depth through the faithful crack model's map, None where the map has no depth
  that soft.

The simulated signature is a noise-free run of the nominal drivetrain; a recording's own
spread sits in the band. So "minimum detectable" is the fault that *the typical* case
shows above the threshold: about half of such faults are found, more for larger ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from diagnostics.baseline import Baseline
from diagnostics.rules import RuleConfig, crack_signature
from diagnostics.severity import SeverityModel
from plaindata import PlainData

__all__ = ["CRACK_RATIO_STEP", "Detectability", "baseline_detectability", "detectability_fields", "minimum_detectable"]

#: Resolution of the stiffness-ratio scan, K_open/Kd0.
CRACK_RATIO_STEP = 0.01


@dataclass(frozen=True)
class Detectability(PlainData):
    """The minimum detectable misfire and crack of a baseline at one speed.

    Attributes
    ----------
    crank_hz : float
        Speed, Hz.
    misfire_fraction : float or None
        Smallest detectable fraction of one cylinder's combustion lost (0-1); None when
        not even a full misfire crosses the threshold or the tables cannot say.
    misfire_note : str
        How it was found, or why there is none.
    crack_stiffness_ratio : float or None
        Largest detectable K_open/Kd0 (the mildest crack); None when none of the
        simulated ratios crosses the threshold.
    crack_depth_mm : float or None
        Its depth through the faithful crack model; None where the model has no depth
        that soft (or no crack is detectable).
    crack_note : str
        How it was found, or why there is none.
    """

    PLAIN_WHAT = "detectability"

    crank_hz: float
    misfire_fraction: float | None
    misfire_note: str
    crack_stiffness_ratio: float | None
    crack_depth_mm: float | None
    crack_note: str

    def sentence(self) -> str:
        """One sentence for a page, a report or a CLI line."""
        if self.misfire_fraction is None:
            misfire = f"no misfire is detectable by the 0.5x drop ({self.misfire_note})"
        else:
            misfire = f"a misfire of {100 * self.misfire_fraction:.0f} % of one cylinder's combustion"
        if self.crack_stiffness_ratio is None:
            crack = f"no crack ({self.crack_note})"
        else:
            depth = ("no depth of the faithful crack model is that soft" if self.crack_depth_mm is None
                     else f"{self.crack_depth_mm:.1f} mm deep")
            crack = f"a crack of K_open/Kd0 = {self.crack_stiffness_ratio:.2f} ({depth})"
        return f"At {self.crank_hz:.1f} Hz the smallest detectable faults are {misfire} and {crack}."


def _misfire_ratio_curve(model: SeverityModel, crank_hz: float) -> tuple[list[float], list[float]] | None:
    """(fractions, 0.5x relative to normal) at ``crank_hz``, linear between the table speeds around it."""
    rel = model.relation("misfire", "0.5x")
    if rel is None or rel.measure != "ratio_to_normal":
        return None
    curves = sorted(rel.curves, key=lambda c: c.crank_hz)
    speeds = [c.crank_hz for c in curves]
    if not speeds or not speeds[0] <= crank_hz <= speeds[-1]:
        return None
    fractions = sorted(set(curves[0].severities))

    def at(i: int) -> list[float]:
        c = curves[i]
        order = np.argsort(c.severities)
        return [float(v) for v in np.interp(fractions, np.asarray(c.severities)[order], np.asarray(c.measures)[order])]

    j = int(np.searchsorted(speeds, crank_hz, side="left"))
    if speeds[j] == crank_hz:
        return fractions, at(j)
    w = (crank_hz - speeds[j - 1]) / (speeds[j] - speeds[j - 1])
    lo, hi = at(j - 1), at(j)
    return fractions, [(1.0 - w) * a + w * b for a, b in zip(lo, hi, strict=True)]


def _first_crossing(xs: Sequence[float], ys: Sequence[float], level: float) -> float | None:
    """Smallest x (xs ascending) where the falling ys first drop below ``level``, linear between points."""
    for i in range(1, len(xs)):
        if ys[i] < level <= ys[i - 1]:
            return float(xs[i - 1] + (xs[i] - xs[i - 1]) * (ys[i - 1] - level) / (ys[i - 1] - ys[i]))
    return None


def _table_speeds(model: SeverityModel) -> list[float]:
    """Speeds (Hz, ascending) at which ``model`` holds simulated signatures."""
    speeds = {c.crank_hz for r in model.relations for c in r.curves}
    raw = model.metadata.get("crack_signatures", {}) if isinstance(model.metadata, dict) else {}
    for tables in raw.values() if isinstance(raw, dict) else []:
        for t in tables if isinstance(tables, list) else []:
            if isinstance(t, dict) and isinstance(t.get("crank_hz"), int | float):
                speeds.add(float(t["crank_hz"]))
    return sorted(speeds)


def minimum_detectable(baseline: Baseline, rules: RuleConfig, crank_hz: float) -> Detectability | None:
    """The minimum detectable misfire and crack of ``baseline`` judged by ``rules`` at ``crank_hz``.

    None when the baseline has no bands at that speed or no severity model.
    """
    bands = baseline.bands_at(crank_hz)
    model = baseline.severity
    if bands is None or model is None:
        return None
    # the bands cover the speed; signatures simulated only at the grid speeds are read at the nearest
    # table speed when the speed lies beyond the outermost ones (a one-speed baseline, its edges)
    table_hz = _table_speeds(model)
    signature_hz = min(max(crank_hz, table_hz[0]), table_hz[-1]) if table_hz else crank_hz
    misfire: float | None = None
    band = bands.get(rules.misfire_feature)
    curve = _misfire_ratio_curve(model, signature_hz) if rules.misfire_feature == "0.5x" else None
    if band is None or curve is None or band.mean <= 0.0:
        misfire_note = (f"the severity tables hold no simulated {rules.misfire_feature} of a misfire "
                        f"at {crank_hz:.3g} Hz")
    else:
        threshold = band.min - rules.misfire_margin.of(band, band.min)
        fractions, ratios = curve
        level = threshold / band.mean
        if ratios[0] < level:
            misfire, misfire_note = 0.0, "the healthy 0.5x already sits below the threshold"
        else:
            misfire = _first_crossing(fractions, ratios, level)
            misfire_note = (f"threshold {threshold:.4g} deg/s, {level:.3f} of the band's mean"
                            + ("" if misfire is not None else
                               f"; a full misfire reads {ratios[-1]:.3f} of it (simulated)"))
    crack_ratio: float | None = None
    depth: float | None = None
    feats = [f for f in rules.crack_features if f in bands]
    if not feats:
        crack_note = "the baseline has no band for the crack features"
    else:
        thresholds = {f: bands[f].max + rules.crack_margin.of(bands[f], bands[f].max) for f in feats}
        ratios_scan = np.round(np.arange(1.0, 0.0, -CRACK_RATIO_STEP), 6)
        seen = False
        for r in ratios_scan:
            sig = {f: crack_signature(model, f, float(r), signature_hz) for f in feats}
            known = {f: s for f, s in sig.items() if s is not None}
            if not known:
                continue
            seen = True
            above = [known[f] > thresholds[f] for f in known]
            if (all(above) and len(known) == len(feats)) if rules.crack_mode == "all" else any(above):
                crack_ratio = float(r)
                break
        if crack_ratio is not None:
            depth, _ = model.crack_depth.depth_mm(crack_ratio) if model.crack_depth is not None else (None, None)
            crack_note = ", ".join(f"{f} threshold {t:.4g}" for f, t in thresholds.items())
        elif not seen:
            crack_note = f"the severity tables hold no simulated crack at {crank_hz:.3g} Hz"
        else:
            crack_note = ("no simulated stiffness ratio raises " + " or ".join(feats)
                          + " above " + ", ".join(f"{t:.4g}" for t in thresholds.values()))
    return Detectability(crank_hz=float(crank_hz), misfire_fraction=misfire, misfire_note=misfire_note,
                         crack_stiffness_ratio=crack_ratio, crack_depth_mm=depth, crack_note=crack_note)


def detectability_fields(baseline: Baseline, rules: RuleConfig, crank_hz: float) -> dict[str, Any]:
    """The keys a diagnosis carries: ``minimum_detectable`` (:meth:`Detectability.to_dict`, or None
    when the baseline cannot say: no severity model, or no bands at the speed) and
    ``detectability`` (its sentence, or why there is none)."""
    d = minimum_detectable(baseline, rules, crank_hz)
    if d is None:
        why = ("the baseline carries no simulated fault signatures (severity model)" if baseline.severity is None
               else f"the baseline has no bands at {crank_hz:.1f} Hz")
        return {"minimum_detectable": None, "detectability": f"Minimum detectable faults not stated: {why}."}
    return {"minimum_detectable": d.to_dict(), "detectability": d.sentence()}


def baseline_detectability(baseline: Baseline, rules: RuleConfig) -> list[dict[str, Any]]:
    """:func:`minimum_detectable` at every grid speed of ``baseline`` (empty without a severity model)."""
    out = []
    for g in baseline.grid:
        d = minimum_detectable(baseline, rules, g.crank_hz)
        if d is not None:
            out.append(d.to_dict())
    return out
