"""The smallest misfire and crack a baseline can detect at a speed: its simulated signatures against its thresholds.

Definition (docs/diagnosis.md, "Minimum detectable faults"). With a baseline's bands at
the speed and its severity model (the misfire and crack signatures simulated on the
baseline's drivetrain, ideally a model calibrated to the machine), a fault is
*detectable* when its simulated signature crosses the rule's threshold — the band edge
moved by the rule's margin (:class:`diagnostics.rules.Margin`):

- **misfire**: the smallest fraction m of one cylinder's combustion lost that any component
  the misfire rule reads moves past its threshold, each as the rule reads it:

  - the drop of ``misfire_feature`` (``0.5x``): ``band.mean x ratio(m)`` (the simulated
    ``0.5x`` relative to normal against the misfire fraction of cylinder 1) below
    ``band.min - misfire_margin``;
  - each rise feature (``misfire_rise_features``, e.g. ``1x``): the machine's own line and the
    simulated misfire's rise added in quadrature (their phases are unrelated),
    ``hypot(band.mean, v(m) - v(0))`` above ``band.max + misfire_rise_margin``, from the
    simulated values in the model's ``metadata["misfire_signatures"]``;
  - the 0.5x phasor referenced to the 1.5 order (``misfire_order_phasor_change``): the ideal
    change of a misfire (:func:`diagnostics.cylinders.ideal_order_ratio`, the closed form the
    rule's threshold is set from) above ``max(change, 1.25 x the baseline's phasor spread)``
    with the phasor lowered along the healthy one, as :func:`diagnostics.phasor_rules.phasor_check`.

  Linear between the simulated fractions and between the two grid speeds around the speed.
  This is the typical case: about half of such misfires are found, more for larger ones.
- **crack**: the largest open-crack stiffness ratio K_open/Kd0 (the mildest crack) whose
  simulated rise lifts *even the band's lower edge* above ``band.max + crack_margin`` for the
  rule's crack features (any or all, as the rule set says): ``hypot(band.min, rise(r))``, the
  rise being the signature's own above its healthy value (:func:`_crack_rise`). A healthy
  recording lies above the band's lower edge in nearly every case (the edge bounds a tolerance
  interval), which is meant to make the stated crack one found in most recordings; measured on
  drawn machines it is found in about 40-70 % of them and half of it in about 2-11 % (the
  crack's sidebands meet the machine's own imperfection lines in a phase no model holds;
  docs/calibration.md); its depth through the faithful crack model's map, None where the map
  has no depth that soft.

The simulated signature is a noise-free run of the nominal drivetrain; a recording's own
spread sits in the band.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from diagnostics.baseline import Band, Baseline
from diagnostics.cylinders import ORDER_PHASOR_FEATURES, ideal_order_ratio
from diagnostics.rules import RuleConfig, crack_signature
from diagnostics.severity import SeverityModel
from plaindata import PlainData

__all__ = ["CRACK_RATIO_STEP", "MISFIRE_FRACTION_STEP", "Detectability", "baseline_detectability",
           "detectability_fields", "minimum_detectable"]

#: Resolution of the stiffness-ratio scan, K_open/Kd0.
CRACK_RATIO_STEP = 0.01
#: Resolution of the misfire-fraction scan of the order-phasor change (linear between its points).
MISFIRE_FRACTION_STEP = 0.001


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
            misfire = f"no misfire is detectable ({self.misfire_note})"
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


def _crack_rise(model: SeverityModel, feature: str, ratio: float, crank_hz: float) -> float | None:
    """The simulated crack's own rise of ``feature`` above the healthy signature: in quadrature for
    signatures re-based on a commissioned machine (:func:`diagnostics.commission.commissioned_severity`
    adds the rise to the machine's line in quadrature), else the plain difference; None off the tables."""
    sig = crack_signature(model, feature, ratio, crank_hz)
    healthy = crack_signature(model, feature, 1.0, crank_hz)
    if sig is None or healthy is None:
        return None
    if "crack_signatures_basis" in (model.metadata if isinstance(model.metadata, dict) else {}):
        return math.sqrt(max(sig * sig - healthy * healthy, 0.0))
    return max(sig - healthy, 0.0)


def _signature_curve(model: SeverityModel, feature: str, crank_hz: float) -> tuple[list[float], list[float]] | None:
    """(fractions, simulated ``feature``) of a misfire at ``crank_hz`` from ``metadata["misfire_signatures"]``,
    linear between the two table speeds around it; None where the tables do not cover it."""
    raw = model.metadata.get("misfire_signatures", {}) if isinstance(model.metadata, dict) else {}
    tables = raw.get(feature) if isinstance(raw, dict) else None
    if not isinstance(tables, list) or not tables:
        return None
    try:
        rows = sorted((float(t["crank_hz"]), [float(x) for x in t["misfire_fractions"]],
                       [float(x) for x in t["values"]]) for t in tables)
    except (KeyError, TypeError, ValueError):
        return None
    speeds = [r[0] for r in rows]
    if not speeds[0] <= crank_hz <= speeds[-1]:
        return None
    fractions = sorted(set(rows[0][1]))

    def at(i: int) -> list[float]:
        order = np.argsort(rows[i][1])
        return [float(v) for v in np.interp(fractions, np.asarray(rows[i][1])[order], np.asarray(rows[i][2])[order])]

    j = int(np.searchsorted(speeds, crank_hz, side="left"))
    if speeds[j] == crank_hz:
        return fractions, at(j)
    w = (crank_hz - speeds[j - 1]) / (speeds[j] - speeds[j - 1])
    return fractions, [(1.0 - w) * a + w * b for a, b in zip(at(j - 1), at(j), strict=True)]


def _first_rise(xs: Sequence[float], ys: Sequence[float], level: float) -> float | None:
    """Smallest x (xs ascending) where the ys first rise above ``level``, linear between points."""
    if ys and ys[0] > level:
        return float(xs[0])
    for i in range(1, len(xs)):
        if ys[i] > level >= ys[i - 1]:
            return float(xs[i - 1] + (xs[i] - xs[i - 1]) * (level - ys[i - 1]) / (ys[i] - ys[i - 1]))
    return None


def _misfire_by_drop(model: SeverityModel, band: Band | None, rules: RuleConfig, crank_hz: float,
                     signature_hz: float) -> tuple[float | None, str]:
    curve = _misfire_ratio_curve(model, signature_hz) if rules.misfire_feature == "0.5x" else None
    name = rules.misfire_feature
    if band is None or curve is None or band.mean <= 0.0:
        return None, f"the severity tables hold no simulated {name} of a misfire at {crank_hz:.3g} Hz"
    threshold = band.min - rules.misfire_margin.of(band, band.min)
    fractions, ratios = curve
    level = threshold / band.mean
    if ratios[0] < level:
        return 0.0, f"the healthy {name} already sits below the threshold"
    found = _first_crossing(fractions, ratios, level)
    return found, (f"{name} drop: threshold {threshold:.4g} deg/s, {level:.3f} of the band's mean"
                   + ("" if found is not None else f"; a full misfire reads {ratios[-1]:.3f} of it (simulated)"))


def _misfire_by_rise(model: SeverityModel, name: str, band: Band | None, rules: RuleConfig, crank_hz: float,
                     signature_hz: float) -> tuple[float | None, str]:
    curve = _signature_curve(model, name, signature_hz)
    if band is None or curve is None:
        return None, f"the severity tables hold no simulated {name} of a misfire at {crank_hz:.3g} Hz"
    threshold = band.max + rules.misfire_rise_margin.of(band, band.max)
    fractions, values = curve
    healthy = values[fractions.index(0.0)] if 0.0 in fractions else values[0]
    rises = [max(v - healthy, 0.0) for v in values]
    # hypot(band.mean, rise) crosses the threshold where the rise (linear between the fractions) reaches this
    needed = math.sqrt(max(threshold * threshold - band.mean * band.mean, 0.0))
    found = _first_rise(fractions, rises, needed) if needed > 0.0 else 0.0
    return found, (f"{name} rise: threshold {threshold:.4g} deg/s"
                   + ("" if found is not None else
                      f"; a full misfire reads {math.hypot(band.mean, rises[-1]):.4g} (simulated)"))


def _misfire_by_order_phasor(bands: dict[str, Band], rules: RuleConfig) -> tuple[float | None, str] | None:
    change = rules.misfire_order_phasor_change
    re_name, im_name = ORDER_PHASOR_FEATURES
    if change is None or re_name not in bands or im_name not in bands:
        return None
    b_re, b_im = bands[re_name], bands[im_name]
    healthy = complex(b_re.mean, b_im.mean)
    if abs(healthy) == 0.0:
        return None, "the baseline's 0.5x phasor referenced to 1.5x is zero"
    # the rule's threshold (diagnostics.phasor_rules.phasor_check): the change, at least 1.25 x the box's spread
    spread = 0.5 * math.hypot(b_re.width, b_im.width) / abs(healthy)
    threshold = max(change, 1.25 * spread)
    fractions = np.linspace(0.0, 1.0, round(1.0 / MISFIRE_FRACTION_STEP) + 1)
    ratios = [ideal_order_ratio(float(m)) - 1.0 for m in fractions]
    values = [abs(r) if r.real < 0.0 else 0.0 for r in ratios]
    found = _first_rise([float(m) for m in fractions], values, threshold)
    return found, (f"0.5x phasor referenced to 1.5x: change threshold {threshold:.3g} of the healthy phasor"
                   + ("" if found is not None else "; not even a full misfire's ideal change crosses it"))


def _minimum_misfire(model: SeverityModel, bands: dict[str, Band], rules: RuleConfig, crank_hz: float,
                     signature_hz: float) -> tuple[float | None, str]:
    """The smallest misfire fraction any component of the misfire rule detects, and a note naming it."""
    calls = [_misfire_by_drop(model, bands.get(rules.misfire_feature), rules, crank_hz, signature_hz)]
    calls += [_misfire_by_rise(model, name, bands.get(name), rules, crank_hz, signature_hz)
              for name in rules.misfire_rise_features]
    order = _misfire_by_order_phasor(bands, rules)
    if order is not None:
        calls.append(order)
    found = [(m, note) for m, note in calls if m is not None]
    if not found:
        return None, "; ".join(note for _, note in calls)
    m, note = min(found, key=lambda c: c[0])
    return m, f"by the {note}"


def minimum_detectable(baseline: Baseline, rules: RuleConfig, crank_hz: float) -> Detectability | None:
    """The minimum detectable misfire and crack of ``baseline`` judged by ``rules`` at ``crank_hz``.

    None when the baseline has no bands at that speed or no severity model. Bands that are tolerance
    intervals are judged at their edges, as :func:`diagnostics.rules.diagnose` judges them
    (:meth:`~diagnostics.rule_config.RuleConfig.for_tolerance_bands`).
    """
    bands = baseline.bands_at(crank_hz)
    model = baseline.severity
    if bands is None or model is None:
        return None
    if baseline.tolerance_intervals:
        rules = rules.for_tolerance_bands()
    # the bands cover the speed; signatures simulated only at the grid speeds are read at the nearest
    # table speed when the speed lies beyond the outermost ones (a one-speed baseline, its edges)
    table_hz = _table_speeds(model)
    signature_hz = min(max(crank_hz, table_hz[0]), table_hz[-1]) if table_hz else crank_hz
    misfire, misfire_note = _minimum_misfire(model, bands, rules, crank_hz, signature_hz)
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
            sig = {f: _crack_rise(model, f, float(r), signature_hz) for f in feats}
            known = {f: math.hypot(max(bands[f].min, 0.0), s) for f, s in sig.items() if s is not None}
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
