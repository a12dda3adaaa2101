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
- **crack**: the largest open-crack stiffness ratio K_open/Kd0 (the mildest crack) that a
  recording shows above the rule's threshold ``T = band.max + crack_margin`` with probability at
  least :data:`DETECTION_PROBABILITY` (0.9), for the rule's crack features (any or all, as the
  rule set says). The recorded feature is the machine's own line and the crack's rise in
  quadrature, ``sqrt(mean² + R²)``; the rise ``R`` a recording shows is the model's rise
  ``rho(r)`` (:func:`_crack_rise`) times a log-normal factor of log-sd
  ``sigma = hypot(sigma_model, sigma_record)`` (:class:`CrackRiseSpread`): the calibrated
  model's own error in the rise (machine to machine, speed to speed) and the rise's
  record-to-record spread (the day's load, damping and speed). So

      P(r) = Phi((ln rho(r) - ln sqrt(T² - mean²)) / sigma)

  and the stated crack is the mildest with ``P >= p``: ``rho(r) >= sqrt(T² - mean²) exp(z_p sigma)``
  (docs/crack.md, "The stated minimum detectable crack", derives it and says why the target
  "at most 10 % found at half of it" cannot then be met too, by the index alone). Where the rule
  set asks the index to pass the recording's own noise floor (``crack_index_noise``) and the bands
  hold the floor's, ``T`` is the record's, ``max(T, sqrt(k) x floor)``, and ``P`` is averaged over
  the floor, log-normal about the band's typical with the first sideband's noise spread
  (:data:`CRACK_PHASOR_NOISE_SPREADS`: the same day's noise over the 1fd line). The crack
  phasor rule (``crack_phasor_noise``) is read beside it: the simulated crack's move of the first
  crack sideband's phasor W (``metadata["crack_phasor_moves"]``) times a log-normal model error
  (:data:`CRACK_PHASOR_SPREADS`, by sensor), plus the healthy records' scatter of W, past the
  rule's threshold ``max(box radius, k x noise)``: a Rice exceedance
  (:mod:`diagnostics.phasor_detectability`), integrated over the recording's own noise, which sets the
  rule's threshold and the scatter (a log-normal about the baseline's typical,
  :data:`CRACK_PHASOR_NOISE_SPREADS`, by sensor). Per ratio the likelier of the two (a lower bound of
  "either"); none where the crack gate is closed; ``crack_found_by`` names the rule that sets
  the level. A model without the move (built before it was kept) states the index's level.
  Its depth through the faithful crack model's map, None where the map has no depth that soft.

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
from diagnostics.phasor_detectability import crack_phasor_probability
from diagnostics.phasor_rules import SIDEBAND_CHANGE_FEATURE
from diagnostics.rules import RuleConfig, crack_signature
from diagnostics.severity import SeverityModel, crack_phasor_move, signature_speed
from diagnostics.sidebands import (
    SIDEBAND_FEATURE,
    SIDEBAND_INDEX_NOISE_FEATURE,
    SIDEBAND_NOISE_FEATURE,
    SIDEBAND_PHASOR_FEATURES,
)
from plaindata import PlainData

__all__ = ["CRACK_PHASOR_NOISE_SPREAD", "CRACK_PHASOR_NOISE_SPREADS", "CRACK_PHASOR_SPREAD", "CRACK_PHASOR_SPREADS",
           "CRACK_RATIO_FINE_ABOVE", "CRACK_RATIO_FINE_STEP", "CRACK_RATIO_STEP", "CRACK_RISE_SPREAD",
           "DETECTION_PROBABILITY", "MISFIRE_FRACTION_STEP", "CrackPhasorThreshold",
           "CrackRiseSpread", "Detectability", "RecordNoiseSpread", "baseline_detectability", "crack_detection_at",
           "crack_detection_probability", "crack_phasor_noise_spread", "crack_phasor_spread",
           "crack_phasor_threshold", "detectability_fields", "minimum_detectable"]

#: Resolution of the stiffness-ratio scan, K_open/Kd0: in steps of CRACK_RATIO_STEP to the first ratio found;
#: where that is milder than CRACK_RATIO_FINE_ABOVE, in steps of CRACK_RATIO_FINE_STEP back over the last
#: coarse step. The fine step matters near K = 1: the crack phasor rule finds cracks of a few per cent of
#: stiffness loss, where one coarse step is a third of the loss (and of the move of W, which grows in
#: proportion to it), and "half of it" is half a per cent.
CRACK_RATIO_STEP = 0.01
CRACK_RATIO_FINE_STEP = 0.001
CRACK_RATIO_FINE_ABOVE = 0.9
#: Resolution of the misfire-fraction scan of the order-phasor change (linear between its points).
MISFIRE_FRACTION_STEP = 0.001
#: Probability with which a recording of the stated minimum detectable crack crosses the threshold.
DETECTION_PROBABILITY = 0.9


@dataclass(frozen=True)
class CrackRiseSpread(PlainData):
    """How far a recorded crack's rise of a crack feature strays from the model's: log-normal spreads.

    Attributes
    ----------
    model_log_sd : float
        Natural-log standard deviation of the model's error in the rise (the calibrated model
        against the machine, over machines and speeds; dimensionless).
    record_log_sd : float
        Natural-log standard deviation of the rise from recording to recording of one machine at
        one speed and crack (the day's load, damping and speed; dimensionless).
    provenance : str
        Where the figures come from.
    """

    PLAIN_WHAT = "crack rise spread"

    model_log_sd: float
    record_log_sd: float
    provenance: str = ""

    def __post_init__(self) -> None:
        for name in ("model_log_sd", "record_log_sd"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, v)

    @property
    def log_sd(self) -> float:
        """The two spreads together (independent): ``hypot(model_log_sd, record_log_sd)``."""
        return math.hypot(self.model_log_sd, self.record_log_sd)


#: The spreads of the sideband index's crack rise, measured (scripts/crack_rise_spread.py) on the
#: development machines of the off-reference evaluation (seed 2024, machines 0-7, driven encoder;
#: rotation crack at the first version's stated level, half of it and 0.5; 3-4 recordings of 10 s per
#: machine, speed and level), each machine's model calibrated to its commissioning records as in
#: evaluation part (c). Of log(recorded rise / model rise) at the stated level (135 recordings): the
#: spread read from its 10th and 90th percentiles, (p90 - p10) / (2 z_0.9) = 0.41 (its plain standard
#: deviation, 0.72, is inflated by the few recordings whose crack sidebands cancel the machine's own,
#: 1.5 % below -1); the record's part, the spread about each (machine, speed, level) mean, 0.19; the
#: model's part the rest, sqrt(0.41² - 0.19²) = 0.36 (0.34 at K_open/Kd0 = 0.5).
CRACK_RISE_SPREAD = CrackRiseSpread(
    model_log_sd=0.36, record_log_sd=0.19,
    provenance=("measured: log(recorded / modelled crack rise of the sideband index) on calibrated "
                "development machines 0-7 of seed 2024, driven encoder (scripts/crack_rise_spread.py)"))


#: The spread of the crack phasor rule's crack vector by sensor preset: log(recorded |W - H| / the model's move
#: |W(r) - W(1)|), measured (scripts/crack_phasor_spread.py) on development machines of the off-reference
#: evaluation (seed 2024; rotation crack at K_open/Kd0 = 0.98, 0.95, 0.9 (driven encoder, machines 0-5) and
#: 0.95, 0.9 (flywheel pickup, machines 0-3), 2 recordings of 10 s per machine, speed and crack), each
#: machine's model calibrated to its commissioning records as in evaluation part (c). Of the recordings whose
#: model move stands 4 or more times above the healthy scatter of W per part (102 and 60): the 10th
#: percentile of the log ratio, -0.30 and -0.59 (medians +0.00 and -0.11: the lower tail is heavier than the
#: upper), read as a zero-median log-normal's, -p10 / z_0.9 = 0.235 and 0.458, less the healthy scatter's
#: part (held apart by the Rice law), sqrt(mean (s / move)²) = 0.14 and 0.16: 0.185 and 0.43, split into the
#: record's spread beyond its scatter (within machine, speed and crack, at 8 times the scatter: 0.09 against
#: the scatter's 0.08 on the driven encoder), 0.05, and the model's, the rest. The flywheel pickup reads the
#: driven shaft's sideband through the whole drivetrain (its moves a tenth of the encoder's), and the
#: calibrated model's error there is the larger.
CRACK_PHASOR_SPREADS: dict[str, CrackRiseSpread] = {
    "driven-encoder": CrackRiseSpread(
        model_log_sd=0.18, record_log_sd=0.05,
        provenance=("measured: log(recorded |W - H| / modelled move of the first crack sideband's phasor), less "
                    "the healthy scatter, on calibrated development machines 0-5 of seed 2024, driven encoder "
                    "(scripts/crack_phasor_spread.py)")),
    "flywheel-pickup": CrackRiseSpread(
        model_log_sd=0.42, record_log_sd=0.05,
        provenance=("measured: log(recorded |W - H| / modelled move of the first crack sideband's phasor), less "
                    "the healthy scatter, on calibrated development machines 0-3 of seed 2024, flywheel pickup "
                    "(scripts/crack_phasor_spread.py)")),
}
#: The spread for a sensor not measured: the larger of the measured ones.
CRACK_PHASOR_SPREAD = max(CRACK_PHASOR_SPREADS.values(), key=lambda s: s.log_sd)


def crack_phasor_spread(sensor: str) -> CrackRiseSpread:
    """The crack phasor rule's spread measured for ``sensor`` (a preset name), else :data:`CRACK_PHASOR_SPREAD`."""
    return CRACK_PHASOR_SPREADS.get(sensor, CRACK_PHASOR_SPREAD)


@dataclass(frozen=True)
class RecordNoiseSpread(PlainData):
    """How a recording's own noise at the first crack sideband strays from the baseline's typical (the band
    mean of :data:`~diagnostics.sidebands.SIDEBAND_NOISE_FEATURE`): ``ln(own / typical) ~ N(log_median,
    log_sd²)`` from recording to recording (the day's added noise).

    Attributes
    ----------
    log_sd : float
        Natural-log standard deviation of the ratio (dimensionless).
    log_median : float
        Natural log of its median (dimensionless; 0: the typical).
    provenance : str
        Where the figures come from.
    """

    PLAIN_WHAT = "record noise spread"

    log_sd: float
    log_median: float = 0.0
    provenance: str = ""

    def __post_init__(self) -> None:
        for name in ("log_sd", "log_median"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or (name == "log_sd" and v < 0.0):
                raise ValueError(f"{name} must be a finite number{' >= 0' if name == 'log_sd' else ''}, got {v!r}")
            object.__setattr__(self, name, v)


#: The recording's own noise at the first crack sideband over the baseline's typical (the band mean of the
#: commissioning records'), u, by sensor preset: measured (scripts/crack_phasor_spread.py, its noise_spread and
#: noise_check) on development machines of the off-reference evaluation (seed 2024, each commissioned and
#: calibrated as in evaluation part (c); 10 s recordings on other days than the commissioning's, healthy and
#: rotation crack at K_open/Kd0 = 0.95, 0.9): driven encoder machines 0-5, 180 recordings, u p10/p50/p90/p95/p99
#: = 0.68/0.995/1.35/1.52/1.79; flywheel pickup machines 0-7, 360 recordings, 0.20/1.02/2.34/3.27/5.69 (the
#: day's added noise is uniform in volts, so ln u has a long lower tail; the crack does not move it: the
#: healthy and cracked recordings' medians 0.98/1.00 and 1.09/1.01). The rule misses the noisier recordings,
#: so the log-normal is read from the upper tail, the median and the 95th percentile, (ln p95 - ln p50) /
#: z_0.95: 0.257 and 0.71 (from p90 0.24 and 0.65, from p99 0.25 and 0.74; from p10/p90 0.27 and 0.97, whose
#: flywheel lower tail would double-count quiet days). Checked against the measured u themselves (not the
#: log-normal): at the level each statement sets at the 30 and 40 (machine, speed) points, the probability
#: averaged over the measured u is 0.90-0.95 (mean 0.92) and 0.90-0.94 (0.91); the statement at the typical
#: noise alone gave 0.83-0.95 (0.89) and 0.75-0.94 (0.86; 20 of the 40 points below 0.895).
CRACK_PHASOR_NOISE_SPREADS: dict[str, RecordNoiseSpread] = {
    "driven-encoder": RecordNoiseSpread(
        log_sd=0.257, log_median=-0.005,
        provenance=("measured: log(recording's noise at the first crack sideband / the baseline's typical), median "
                    "and 95th percentile, on calibrated development machines 0-5 of seed 2024, driven encoder "
                    "(scripts/crack_phasor_spread.py)")),
    "flywheel-pickup": RecordNoiseSpread(
        log_sd=0.71, log_median=0.019,
        provenance=("measured: log(recording's noise at the first crack sideband / the baseline's typical), median "
                    "and 95th percentile, on calibrated development machines 0-7 of seed 2024, flywheel pickup "
                    "(scripts/crack_phasor_spread.py)")),
}
#: The noise spread for a sensor not measured: the larger of the measured ones.
CRACK_PHASOR_NOISE_SPREAD = max(CRACK_PHASOR_NOISE_SPREADS.values(), key=lambda s: s.log_sd)


def crack_phasor_noise_spread(sensor: str) -> RecordNoiseSpread:
    """The recording noise spread measured for ``sensor`` (a preset name), else :data:`CRACK_PHASOR_NOISE_SPREAD`."""
    return CRACK_PHASOR_NOISE_SPREADS.get(sensor, CRACK_PHASOR_NOISE_SPREAD)


def _signatures_sensor(baseline: Baseline, model: SeverityModel) -> str:
    """The sensor preset the baseline's signatures were simulated for (the severity model's
    ``metadata["sensor"]``), else the baseline's sensor: a service asset's sensor has a name of its own."""
    meta = model.metadata if isinstance(model.metadata, dict) else {}
    preset = meta.get("sensor")
    return preset if isinstance(preset, str) and preset else baseline.sensor


@dataclass(frozen=True)
class CrackPhasorThreshold(PlainData):
    """The crack phasor rule's threshold at a baseline's speed and the healthy scatter about H it is set against.

    Attributes (all dimensionless, W's units: relative to the 0.5x carrier)
    ----------
    threshold : float
        ``max(box radius, k x noise)`` as :func:`diagnostics.phasor_rules.crack_phasor_check` sets it, the
        recording's own noise taken as the baseline's typical (the band mean of
        :data:`~diagnostics.sidebands.SIDEBAND_NOISE_FEATURE`).
    box_radius : float
        Half the diagonal of the baseline's box of W.
    noise : float
        The noise of the move ``W - H``: ``typical x sqrt(1 + 1/n)``.
    scatter : float
        The healthy records' standard deviation of each part of W about H (the RMS of the two parts' stds).
    noise_threshold : float
        The threshold's noise part, ``k x noise``: it scales with the recording's own noise, the box radius
        does not (0: taken as ``threshold``).
    own_share : float
        The recording's own part of the move's noise variance at the typical noise, ``n / (n + 1)`` (the
        rest is H's; dimensionless).
    """

    PLAIN_WHAT = "crack phasor threshold"

    threshold: float
    box_radius: float
    noise: float
    scatter: float
    noise_threshold: float = 0.0
    own_share: float = 1.0


def crack_phasor_threshold(bands: dict[str, Band], rules: RuleConfig) -> CrackPhasorThreshold | None:
    """The crack phasor rule's threshold at these bands (:class:`CrackPhasorThreshold`); None where the rule
    set has no crack phasor rule or the bands lack W or its noise."""
    k = rules.crack_phasor_noise
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    if k is None or re_name not in bands or im_name not in bands or SIDEBAND_NOISE_FEATURE not in bands:
        return None
    b_re, b_im = bands[re_name], bands[im_name]
    if abs(complex(b_re.mean, b_im.mean)) == 0.0:
        return None  # the rule itself reads nothing against a zero healthy phasor
    count = max(min(b_re.count, b_im.count), 1)
    radius = 0.5 * math.hypot(b_re.width, b_im.width)
    noise = bands[SIDEBAND_NOISE_FEATURE].mean * math.sqrt(1.0 + 1.0 / count)
    return CrackPhasorThreshold(threshold=max(radius, k * noise), box_radius=radius, noise=noise,
                                scatter=math.sqrt(0.5 * (b_re.std**2 + b_im.std**2)), noise_threshold=k * noise,
                                own_share=count / (count + 1.0))


def crack_detection_probability(rise: float, threshold: float, mean: float, spread: CrackRiseSpread,
                                std: float = 0.0) -> float:
    """Probability that a recording whose model rise is ``rise`` reads ``sqrt(h² + R²)`` above ``threshold``.

    ``R`` is ``rise`` times a log-normal factor of log-sd ``spread.log_sd``; ``h`` the machine's own
    line, ``mean`` with the record-to-record spread ``std`` (feature units), which moves the rise
    needed, ``sqrt(threshold² - h²)``, by a log-sd of ``mean std / (threshold² - mean²)`` (first
    order) — added in quadrature. 1 when the machine's own line already lies above the threshold;
    with no spread at all, 1 or 0 by the plain comparison.

    >>> round(crack_detection_probability(2.0, 1.0, 0.0, CrackRiseSpread(0.5, 0.0)), 4)  # Phi(ln 2 / 0.5)
    0.9172
    """
    mean = max(mean, 0.0)
    need_sq = threshold * threshold - mean * mean
    if need_sq <= 0.0:
        return 1.0
    if rise <= 0.0:
        return 0.0
    sd = math.hypot(spread.log_sd, mean * std / need_sq)
    x = math.log(rise) - 0.5 * math.log(need_sq)
    if sd == 0.0:
        return 1.0 if x > 0.0 else 0.0
    return 0.5 * (1.0 + math.erf(x / (sd * math.sqrt(2.0))))


#: Gauss-Legendre nodes of the average over the recording's own noise floor of the sideband index, and
#: the standard normal range it covers.
_FLOOR_NODES = np.polynomial.legendre.leggauss(48)
_FLOOR_Z = 8.0


def _over_index_floor(rise: float, threshold: float, band: Band, spread: CrackRiseSpread, k: float,
                      typical: float, noise: RecordNoiseSpread) -> float:
    """:func:`crack_detection_probability` averaged over the recording's own floor of the sideband index,
    ``typical`` times a log-normal factor ``noise`` (the same day's noise as the first sideband's: the floor is
    its RMS over the 1fd line instead of the 0.5x carrier), the record's threshold being
    ``max(threshold, sqrt(k) x floor)`` (:func:`diagnostics.index_noise.above_index_noise`).

    Below the floor ``z*`` that starts to raise it the threshold is the band's, so the average is
    ``Phi(z*) p(threshold)`` plus the integral of ``phi(z) p(sqrt(k) floor(z))`` above ``z*``, whose
    integrand is smooth (Gauss-Legendre)."""
    def chance(t: float) -> float:
        return crack_detection_probability(rise, t, band.mean, spread, band.std)

    scale = math.sqrt(k) * typical * math.exp(noise.log_median)
    if noise.log_sd == 0.0:
        return chance(max(threshold, scale))
    z_star = math.log(threshold / scale) / noise.log_sd if threshold > 0.0 else -_FLOOR_Z
    if z_star >= _FLOOR_Z:
        return chance(threshold)
    lo = max(z_star, -_FLOOR_Z)
    x, w = _FLOOR_NODES
    z = lo + 0.5 * (_FLOOR_Z - lo) * (x + 1.0)
    density = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    raised = [chance(scale * math.exp(noise.log_sd * float(zi))) for zi in z]
    below = 0.5 * (1.0 + math.erf(lo / math.sqrt(2.0)))
    return below * chance(threshold) + 0.5 * (_FLOOR_Z - lo) * float(np.dot(w * density, raised))


def _crack_chance(model: SeverityModel, bands: dict[str, Band], rules: RuleConfig, ratio: float,
                  signature_hz: float, spread: CrackRiseSpread, noise: RecordNoiseSpread | None = None) -> float | None:
    """Probability that the rule's crack features call a crack of ``ratio``: "any" the likeliest feature's
    (a lower bound), "all" their product (taken as independent); None off the tables. With ``noise`` and a
    rule set that asks the sideband index to pass the record's own noise floor (``crack_index_noise``, the
    floor's band at hand), the index's probability is averaged over the recording's floor."""
    feats = [f for f in rules.crack_features if f in bands]
    floor = bands.get(SIDEBAND_INDEX_NOISE_FEATURE)
    chance = []
    for f in feats:
        rise = _crack_rise(model, f, ratio, signature_hz)
        if rise is None:
            continue
        b = bands[f]
        threshold = b.max + rules.crack_margin.of(b, b.max)
        k = rules.crack_index_noise
        if f == SIDEBAND_FEATURE and k is not None and noise is not None and floor is not None and floor.mean > 0.0:
            chance.append(_over_index_floor(rise, threshold, b, spread, k, floor.mean, noise))
        else:
            chance.append(crack_detection_probability(rise, threshold, b.mean, spread, b.std))
    if not chance:
        return None
    if rules.crack_mode == "all":
        return math.prod(chance) if len(chance) == len(feats) else 0.0
    return max(chance)


def _phasor_chance(model: SeverityModel, phasor: CrackPhasorThreshold | None, ratio: float, signature_hz: float,
                   spread: CrackRiseSpread, noise: RecordNoiseSpread) -> float | None:
    """Probability that the crack phasor rule calls a crack of ``ratio``
    (:func:`~diagnostics.phasor_detectability.crack_phasor_probability`, over the recording's own noise
    ``noise``); None without the rule, the bands of W, or the model's move of W (a model built before it
    was kept)."""
    if phasor is None:
        return None
    move = crack_phasor_move(model, ratio, signature_hz)
    if move is None:
        return None
    if phasor.noise_threshold <= 0.0:
        return crack_phasor_probability(move, phasor.threshold, phasor.scatter, spread.log_sd)
    return crack_phasor_probability(move, phasor.noise_threshold, phasor.scatter, spread.log_sd,
                                    noise_log_sd=noise.log_sd, noise_log_median=noise.log_median,
                                    floor=phasor.box_radius, own_share=phasor.own_share)


def _any_chance(model: SeverityModel, bands: dict[str, Band], rules: RuleConfig, ratio: float, signature_hz: float,
                spread: CrackRiseSpread, phasor: CrackPhasorThreshold | None,
                phasor_spread: CrackRiseSpread, noise: RecordNoiseSpread) -> tuple[float | None, float | None]:
    """(the crack features' probability, the crack phasor rule's) for a crack of ``ratio``; either None
    where it cannot be said."""
    return (_crack_chance(model, bands, rules, ratio, signature_hz, spread, noise),
            _phasor_chance(model, phasor, ratio, signature_hz, phasor_spread, noise))


def _either(chances: tuple[float | None, float | None]) -> float | None:
    """The likelier of the two rules' probabilities (a lower bound of their union); None if neither says."""
    known = [c for c in chances if c is not None]
    return max(known) if known else None


def _judged_at(baseline: Baseline, rules: RuleConfig,
               crank_hz: float) -> tuple[SeverityModel, dict[str, Band], RuleConfig] | None:
    """The severity model, the bands at ``crank_hz`` and the rules as they judge them (tolerance
    intervals at their edges, :meth:`~diagnostics.rule_config.RuleConfig.for_tolerance_bands`); None
    without bands there or without a severity model."""
    bands = baseline.bands_at(crank_hz)
    model = baseline.severity
    if bands is None or model is None:
        return None
    return model, bands, rules.for_tolerance_bands() if baseline.tolerance_intervals else rules


def crack_detection_at(baseline: Baseline, rules: RuleConfig, crank_hz: float, ratio: float, *,
                       spread: CrackRiseSpread = CRACK_RISE_SPREAD,
                       phasor_spread: CrackRiseSpread | None = None,
                       noise_spread: RecordNoiseSpread | None = None) -> float | None:
    """Predicted probability that a recording at ``crank_hz`` of a crack of K_open/Kd0 ``ratio`` is called
    a crack by ``rules`` against ``baseline`` (the model of :func:`minimum_detectable`: the likelier of the
    crack features and the crack phasor rule, the spreads as there); None where the baseline cannot say (no
    bands or signatures there)."""
    judged = _judged_at(baseline, rules, crank_hz)
    if judged is None:
        return None
    model, bands, rules = judged
    signature_hz = signature_speed(model, crank_hz)
    feats = [f for f in rules.crack_features if f in bands]
    if not feats:
        return None
    if _gate_closed(model, rules, {f: bands[f].max + rules.crack_margin.of(bands[f], bands[f].max) for f in feats},
                    signature_hz):
        return 0.0  # the rule withholds every crack verdict here
    sensor = _signatures_sensor(baseline, model)
    return _either(_any_chance(model, bands, rules, float(ratio), signature_hz, spread,
                               crack_phasor_threshold(bands, rules), phasor_spread or crack_phasor_spread(sensor),
                               noise_spread or crack_phasor_noise_spread(sensor)))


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
    crack_found_by : str or None
        The rule that sets the stated crack: the crack features (e.g. ``"sideband_index"``) or the
        crack phasor rule (``"0.5x+1fd_change"``); None where no crack is stated (or a statement made
        before this was kept).
    """

    PLAIN_WHAT = "detectability"

    crank_hz: float
    misfire_fraction: float | None
    misfire_note: str
    crack_stiffness_ratio: float | None
    crack_depth_mm: float | None
    crack_note: str
    crack_found_by: str | None = None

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
            r = self.crack_stiffness_ratio
            crack = f"a crack of K_open/Kd0 = {r:.2f} ({depth})" if round(r, 2) == r else \
                f"a crack of K_open/Kd0 = {r:.3f} ({depth})"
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


def minimum_detectable(baseline: Baseline, rules: RuleConfig, crank_hz: float, *,
                       spread: CrackRiseSpread = CRACK_RISE_SPREAD,
                       probability: float = DETECTION_PROBABILITY,
                       phasor_spread: CrackRiseSpread | None = None,
                       noise_spread: RecordNoiseSpread | None = None) -> Detectability | None:
    """The minimum detectable misfire and crack of ``baseline`` judged by ``rules`` at ``crank_hz``.

    ``spread``: how far a recorded crack's rise strays from the model's; ``phasor_spread``: how far a
    recorded crack's vector at the first crack sideband strays from the model's move (default the one
    measured for the baseline's sensor, :func:`crack_phasor_spread`); ``noise_spread``: how far a
    recording's own noise at that sideband strays from the baseline's typical (default the one measured
    for the sensor, :func:`crack_phasor_noise_spread`); ``probability``: with which the stated crack is
    found (module docstring).

    None when the baseline has no bands at that speed or no severity model. Bands that are tolerance
    intervals are judged at their edges, as :func:`diagnostics.rules.diagnose` judges them
    (:meth:`~diagnostics.rule_config.RuleConfig.for_tolerance_bands`).
    """
    judged = _judged_at(baseline, rules, crank_hz)
    if judged is None:
        return None
    model, bands, rules = judged
    sensor = _signatures_sensor(baseline, model)
    phasor_spread = phasor_spread or crack_phasor_spread(sensor)
    noise_spread = noise_spread or crack_phasor_noise_spread(sensor)
    # the bands cover the speed; signatures simulated only at the grid speeds are read at the nearest
    # table speed when the speed lies beyond the outermost ones (a one-speed baseline, its edges)
    signature_hz = signature_speed(model, crank_hz)
    misfire, misfire_note = _minimum_misfire(model, bands, rules, crank_hz, signature_hz)
    crack_ratio: float | None = None
    depth: float | None = None
    found_by: str | None = None
    feats = [f for f in rules.crack_features if f in bands]
    phasor = crack_phasor_threshold(bands, rules)
    if not feats:
        crack_note = "the baseline has no band for the crack features"
    else:
        thresholds = {f: bands[f].max + rules.crack_margin.of(bands[f], bands[f].max) for f in feats}
        gate = rules.crack_assess_ratio
        closed = _gate_closed(model, rules, thresholds, signature_hz)
        seen, crack_ratio, chances = (False, None, (None, None)) if closed else _scan_crack(
            model, bands, rules, signature_hz, spread, phasor, phasor_spread, noise_spread, probability)
        if crack_ratio is not None:
            depth, _ = model.crack_depth.depth_mm(crack_ratio) if model.crack_depth is not None else (None, None)
            by_index, by_phasor = chances
            phasor_leads = by_phasor is not None and (by_index is None or by_phasor > by_index)
            found_by = SIDEBAND_CHANGE_FEATURE if phasor_leads else " or ".join(feats)
            index_note = (", ".join(f"{f} threshold {t:.4g}" for f, t in thresholds.items())
                          + ("" if by_index is None else
                             f" (found in {100 * by_index:.0f} % of recordings by the model's rise with a"
                             f" log-normal spread of {spread.log_sd:.2f} (model {spread.model_log_sd:.2f},"
                             f" record {spread.record_log_sd:.2f}) and the band's own)"))
            phasor_note = _phasor_note(phasor, by_phasor, phasor_spread, noise_spread)
            lead = ("set by the first crack sideband's phasor (crack phasor rule)" if phasor_leads
                    else "set by " + " or ".join(feats))
            crack_note = f"{lead}: " + "; ".join(n for n in (index_note, phasor_note) if n)
            crack_note += f"; found in {100 * max(c for c in chances if c is not None):.0f} % of recordings"
        elif closed:
            crack_note = (f"the rule withholds crack verdicts here: a crack of K_open/Kd0 = {gate:g} does not raise "
                          + " or ".join(feats) + " above " + ", ".join(f"{t:.4g}" for t in thresholds.values())
                          + " (simulated)")
        elif not seen:
            crack_note = f"the severity tables hold no simulated crack at {crank_hz:.3g} Hz"
        else:
            crack_note = ("no simulated stiffness ratio raises " + " or ".join(feats)
                          + " above " + ", ".join(f"{t:.4g}" for t in thresholds.values())
                          + ("" if phasor is None else
                             f" nor moves the first crack sideband's phasor beyond {phasor.threshold:.3g}")
                          + f" in {100 * probability:.0f} % of recordings")
        if closed:
            pass  # the gate withholds the phasor rule's verdicts too
        elif phasor is None and rules.crack_phasor_noise is not None:
            crack_note += "; the crack phasor rule's own detectability not stated (the baseline has no band of W)"
        elif phasor is not None and crack_phasor_move(model, 1.0, signature_hz) is None:
            crack_note += ("; the crack phasor rule's own detectability not stated (the severity model holds no "
                           "simulated move of W: rebuild the signatures)")
    return Detectability(crank_hz=float(crank_hz), misfire_fraction=misfire, misfire_note=misfire_note,
                         crack_stiffness_ratio=crack_ratio, crack_depth_mm=depth, crack_note=crack_note,
                         crack_found_by=found_by)


def _gate_closed(model: SeverityModel, rules: RuleConfig, thresholds: dict[str, float], signature_hz: float) -> bool:
    """Whether the rule's crack gate (diagnostics.rules) withholds every crack verdict here: a crack of its
    ratio does not cross the crack features' thresholds noise-free. No crack is detectable there, by any rule."""
    gate = rules.crack_assess_ratio
    if gate is None:
        return False
    sigs = {f: crack_signature(model, f, gate, signature_hz) for f in thresholds}
    return not any(v is not None and v > thresholds[f] for f, v in sigs.items())


def _scan_crack(model: SeverityModel, bands: dict[str, Band], rules: RuleConfig, signature_hz: float,
                spread: CrackRiseSpread, phasor: CrackPhasorThreshold | None, phasor_spread: CrackRiseSpread,
                noise: RecordNoiseSpread,
                probability: float) -> tuple[bool, float | None, tuple[float | None, float | None]]:
    """The mildest ratio either rule finds with ``probability``: (whether the tables said anything, the ratio or
    None, the two rules' probabilities there). Coarse steps from K = 1, then fine steps back over the last."""

    def chances(r: float) -> tuple[float | None, float | None]:
        return _any_chance(model, bands, rules, r, signature_hz, spread, phasor, phasor_spread, noise)

    seen = False
    for r in np.round(np.arange(1.0, 0.0, -CRACK_RATIO_STEP), 6):
        c = chances(float(r))
        p = _either(c)
        if p is None:
            continue
        seen = True
        if p >= probability and r < CRACK_RATIO_FINE_ABOVE:
            return True, float(r), c
        if p >= probability:
            top = min(1.0, float(r) + CRACK_RATIO_STEP)
            for fine in np.round(np.arange(top - CRACK_RATIO_FINE_STEP, float(r), -CRACK_RATIO_FINE_STEP), 6):
                cf = chances(float(fine))
                pf = _either(cf)
                if pf is not None and pf >= probability:
                    return True, float(fine), cf
            return True, float(r), c
    return seen, None, (None, None)


def _phasor_note(phasor: CrackPhasorThreshold | None, chance: float | None, spread: CrackRiseSpread,
                 noise: RecordNoiseSpread) -> str:
    """What the crack phasor rule's part of the statement read, or "" without it."""
    if phasor is None or chance is None:
        return ""
    own = ("" if noise.log_sd == 0.0 and noise.log_median == 0.0 else
           f" and the recording's own noise a log-normal {math.exp(noise.log_median):.2f} x the typical"
           f" (log-sd {noise.log_sd:.2f})")
    return (f"first crack sideband's phasor: threshold {phasor.threshold:.3g} (box radius {phasor.box_radius:.3g},"
            f" noise {phasor.noise:.3g}), healthy scatter {phasor.scatter:.3g} per part, found in"
            f" {100 * chance:.0f} % of recordings by the model's move with a log-normal spread of {spread.log_sd:.2f}"
            + own)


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
