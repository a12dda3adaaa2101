"""Minimum detectable misfire and crack against closed forms.

The baseline here is built by hand: bands with known edges and severity tables linear in the
severity, so the threshold crossing has a closed form (misfire: the fraction where
``mean x (1 - a m)`` meets ``min - margin``; crack: the first scanned ratio where the rise
``b (1 - r)`` reaches ``sqrt(T² - mean²) exp(z_0.9 sigma)``, T = ``max + margin``, with the normal
quantile from :mod:`statistics` and, for the probability itself, a Monte-Carlo draw written here).
"""

from __future__ import annotations

import cmath
import dataclasses
import itertools
import math
import statistics
from collections.abc import Callable

import numpy as np
import pytest

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.commission import commissioned_severity
from diagnostics.cylinders import ORDER_PHASOR_FEATURES
from diagnostics.detectability import (
    CRACK_RATIO_STEP,
    CRACK_RISE_SPREAD,
    CrackRiseSpread,
    RecordNoiseSpread,
    crack_detection_at,
    crack_detection_probability,
    minimum_detectable,
)
from diagnostics.features import Features
from diagnostics.rules import RuleConfig, diagnose, rule_preset
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation
from diagnostics.sidebands import SIDEBAND_FEATURE, SIDEBAND_INDEX_NOISE_FEATURE

FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: The log-sd the sideband band's own std (0.002, mean 0.005) adds to the rise needed over 0.0135.
_BAND_LOG_SD = 0.005 * 0.002 / (0.0135**2 - 0.005**2)
RATIOS = (1.0, 0.9, 0.7, 0.5, 0.3, 0.1)


def _baseline(drop_per_fraction: dict[float, float], sideband_slope: float) -> Baseline:
    curves = tuple(SeverityCurve(crank_hz=s, measures=tuple(1.0 - a * m for m in FRACTIONS), severities=FRACTIONS)
                   for s, a in drop_per_fraction.items())
    misfire = SeverityRelation(fault="misfire", feature="0.5x", severity="misfire_fraction",
                               measure="ratio_to_normal", curves=curves)
    signatures = {SIDEBAND_FEATURE: [{"crank_hz": s, "stiffness_ratios": list(RATIOS),
                                      "values": [sideband_slope * (1.0 - r) for r in RATIOS]}
                                     for s in drop_per_fraction]}
    depth = DepthMap(stiffness_ratios=(0.8, 0.9, 1.0), depths_mm=(20.0, 10.0, 0.0))
    model = SeverityModel(relations=(misfire,), crack_depth=depth, metadata={"crack_signatures": signatures})
    bands = {"0.5x": Band(min=95.0, max=105.0, mean=100.0, std=3.0, count=20),
             SIDEBAND_FEATURE: Band(min=0.0, max=0.01, mean=0.005, std=0.002, count=20),
             "5fd": Band(min=0.1, max=0.2, mean=0.15, std=0.02, count=20)}
    grid = tuple(GridPoint(crank_hz=s, bands=bands) for s in drop_per_fraction)
    return Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=Provenance(source="simulation"),
                    severity=model)


class TestMinimumDetectable:
    def test_misfire_fraction_is_the_threshold_crossing(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        rules = rule_preset("sideband")
        d = minimum_detectable(bl, rules, 20.0)
        assert d is not None
        # threshold 95 - max(0.25 * 10, 0.02 * 95) = 92.5 -> ratio 0.925 = 1 - 0.4 m
        assert d.misfire_fraction == pytest.approx(0.075 / 0.4, rel=1e-9)

    def test_misfire_between_grid_speeds_interpolates_the_tables(self) -> None:
        bl = _baseline({20.0: 0.2, 40.0: 0.6}, 0.1)
        d = minimum_detectable(bl, rule_preset("sideband"), 30.0)
        assert d is not None
        # at 30 Hz the ratio is 1 - 0.4 m (linear between the speeds, and linear in m)
        assert d.misfire_fraction == pytest.approx(0.075 / 0.4, rel=1e-9)

    def test_crack_ratio_and_depth(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None
        # threshold 0.01 + max(0.35 * 0.01, 0.001) = 0.0135; found in 90 % of recordings where the rise
        # 0.1 (1 - r) reaches sqrt(0.0135² - 0.005²) exp(z_0.9 sigma), sigma the rise's two spreads
        # and the band's own std 0.002 moving the rise needed, 0.005 x 0.002 / (0.0135² - 0.005²), together
        z = statistics.NormalDist().inv_cdf(0.9)
        sd = math.hypot(CRACK_RISE_SPREAD.model_log_sd, CRACK_RISE_SPREAD.record_log_sd, _BAND_LOG_SD)
        need = math.sqrt(0.0135**2 - 0.005**2) * math.exp(z * sd)
        crossing = 1.0 - need / 0.1
        assert d.crack_stiffness_ratio is not None
        assert crossing - CRACK_RATIO_STEP < d.crack_stiffness_ratio <= crossing + 1e-12
        # the depth map (linear 0.9 -> 10 mm, 0.8 -> 20 mm) ends above 0.79: no depth that soft
        assert crossing < 0.8 and d.crack_depth_mm is None
        assert "no depth of the faithful crack model is that soft" in d.sentence()
        assert f"K_open/Kd0 = {d.crack_stiffness_ratio:.2f}" in d.sentence()
        assert "found in 9" in d.crack_note

    def test_crack_without_the_rise_spread_keeps_the_bands_own(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, spread=CrackRiseSpread(0.0, 0.0))
        assert d is not None and d.crack_stiffness_ratio is not None
        # hypot(0.005, 0.1 (1 - r)) > 0.0135 at its 90 % point: r < 1 - sqrt(0.0135² - 0.005²) e^(z sd) / 0.1
        z = statistics.NormalDist().inv_cdf(0.9)
        crossing = 1.0 - math.sqrt(0.0135**2 - 0.005**2) * math.exp(z * _BAND_LOG_SD) / 0.1
        assert crossing - CRACK_RATIO_STEP < d.crack_stiffness_ratio < crossing

    def test_without_any_spread_it_is_the_plain_crossing(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        grid = tuple(GridPoint(crank_hz=g.crank_hz, bands={**g.bands, SIDEBAND_FEATURE: Band(
            min=0.0, max=0.01, mean=0.005, std=0.0, count=20)}) for g in bl.grid)
        bl = Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=bl.provenance, severity=bl.severity)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, spread=CrackRiseSpread(0.0, 0.0))
        assert d is not None and d.crack_stiffness_ratio is not None
        # hypot(0.005, 0.1 (1 - r)) > 0.0135  <=>  r < 1 - sqrt(0.0135² - 0.005²) / 0.1 = 0.87460
        crossing = 1.0 - math.sqrt(0.0135**2 - 0.005**2) / 0.1
        assert crossing - CRACK_RATIO_STEP < d.crack_stiffness_ratio < crossing

    def test_a_larger_spread_states_a_larger_crack(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        ratios = [minimum_detectable(bl, rule_preset("sideband"), 20.0, spread=CrackRiseSpread(sd, 0.0))
                  for sd in (0.0, 0.2, 0.5)]
        found = [d.crack_stiffness_ratio for d in ratios if d is not None and d.crack_stiffness_ratio is not None]
        assert len(found) == 3 and found[0] > found[1] > found[2]

    def test_nothing_detectable_is_said(self) -> None:
        bl = _baseline({20.0: 0.05, 40.0: 0.05}, 0.001)  # a full misfire reads 0.95, a crack at most 0.0009
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None
        assert d.misfire_fraction is None and d.crack_stiffness_ratio is None
        assert "no misfire" in d.sentence() and "no crack" in d.sentence()

    def test_no_severity_model_or_speed_outside(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        assert minimum_detectable(bl, RuleConfig(), 55.0) is None
        bare = Baseline(asset="a", sensor="driven-encoder", grid=bl.grid, provenance=bl.provenance)
        assert minimum_detectable(bare, RuleConfig(), 20.0) is None

    def test_paper_rules_read_5fd_without_tables(self) -> None:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        d = minimum_detectable(bl, rule_preset("paper"), 20.0)
        assert d is not None
        assert d.crack_stiffness_ratio is None and "no simulated crack" in d.crack_note


def _ideal_change(m: float) -> complex:
    """The order-referenced phasor's change of a misfire of fraction m, relative to the healthy one,
    written out here: half order z1 (1 + i) -> z1 (1 + (1 - m) i), the 1.5-order reference turns
    the phasor by four times the half order's turn."""
    z = complex(1.0, 1.0 - m) / complex(1.0, 1.0)
    return abs(z) * cmath.exp(4j * cmath.phase(z)) - 1.0


def _bisect(f: Callable[[float], float], lo: float, hi: float) -> float:
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def _with_misfire_components(bl: Baseline, *, phasor_width: float, one_x: tuple[float, float, float] | None,
                             one_x_slope: float) -> Baseline:
    """``bl`` with order-phasor bands (healthy phasor 10 + 0i, box ``phasor_width`` wide each way), a 1x
    band (min, mean, max) and simulated 1x values ``one_x_slope x m`` of a misfire."""
    re_name, im_name = ORDER_PHASOR_FEATURES
    extra = {re_name: Band(min=10.0 - phasor_width / 2, max=10.0 + phasor_width / 2, mean=10.0, std=0.1, count=20),
             im_name: Band(min=-phasor_width / 2, max=phasor_width / 2, mean=0.0, std=0.1, count=20)}
    if one_x is not None:
        lo, mean, hi = one_x
        extra["1x"] = Band(min=lo, max=hi, mean=mean, std=0.1, count=20)
    grid = tuple(GridPoint(crank_hz=g.crank_hz, bands={**g.bands, **extra}) for g in bl.grid)
    assert bl.severity is not None
    meta = {**bl.severity.metadata, "misfire_signatures": {"1x": [
        {"crank_hz": g.crank_hz, "misfire_fractions": list(FRACTIONS), "values": [one_x_slope * m for m in FRACTIONS]}
        for g in bl.grid]}}
    model = SeverityModel(relations=bl.severity.relations, crack_depth=bl.severity.crack_depth, metadata=meta)
    return Baseline(asset=bl.asset, sensor=bl.sensor, grid=grid, provenance=bl.provenance, severity=model)


class TestMinimumDetectableMisfireComponents:
    """Every component the misfire rule reads: the 0.5x drop, the 1x rise, the order-referenced phasor."""

    def test_order_phasor_gives_the_quarter_misfire_its_threshold_was_set_from(self) -> None:
        # the 0.5x drop alone needs m = 0.1875 x 4 = 0.75 (a = 0.1); a narrow phasor box leaves the rule's
        # own threshold, the ideal change of a quarter misfire: the stated fraction is 0.25
        bl = _with_misfire_components(_baseline({20.0: 0.1, 40.0: 0.1}, 0.1), phasor_width=0.1, one_x=None,
                                      one_x_slope=0.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None and d.misfire_fraction is not None
        assert d.misfire_fraction == pytest.approx(0.25, abs=2e-3)
        assert "phasor" in d.misfire_note

    def test_a_wide_phasor_box_moves_the_threshold_to_its_spread(self) -> None:
        width = 8.0  # spread = 0.5 hypot(8, 8) / 10 = 0.566; threshold 1.25 x that = 0.707
        threshold = 1.25 * 0.5 * math.hypot(width, width) / 10.0
        truth = _bisect(lambda m: abs(_ideal_change(m)) - threshold, 0.0, 1.0)
        bl = _with_misfire_components(_baseline({20.0: 0.1, 40.0: 0.1}, 0.1), phasor_width=width, one_x=None,
                                      one_x_slope=0.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None and d.misfire_fraction is not None
        assert d.misfire_fraction == pytest.approx(truth, abs=2e-3)

    def test_the_1x_rise_in_quadrature_with_the_machine_line(self) -> None:
        # 1x band (1, 2, 3) deg/s, margin max(0.25 x 2, 1.0 x 3) = 3: threshold 6; simulated rise 20 m deg/s
        # on the machine's own 2 deg/s: hypot(2, 20 m) = 6 at m = sqrt(32) / 20
        bl = _with_misfire_components(_baseline({20.0: 0.1, 40.0: 0.1}, 0.1), phasor_width=16.0,
                                      one_x=(1.0, 2.0, 3.0), one_x_slope=20.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None and d.misfire_fraction is not None
        assert d.misfire_fraction == pytest.approx(math.sqrt(32.0) / 20.0, rel=1e-9)
        assert "1x rise" in d.misfire_note

    def test_the_smallest_of_the_components_wins(self) -> None:
        # the 0.5x drop (a = 0.4: m = 0.1875) beats the phasor (0.25) and a weak 1x (slope 1: never)
        bl = _with_misfire_components(_baseline({20.0: 0.4, 40.0: 0.4}, 0.1), phasor_width=0.1,
                                      one_x=(1.0, 2.0, 3.0), one_x_slope=1.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None
        assert d.misfire_fraction == pytest.approx(0.075 / 0.4, rel=1e-9)
        assert "0.5x drop" in d.misfire_note

    def test_paper_rules_read_only_the_drop(self) -> None:
        bl = _with_misfire_components(_baseline({20.0: 0.1, 40.0: 0.1}, 0.1), phasor_width=0.1,
                                      one_x=(1.0, 2.0, 3.0), one_x_slope=20.0)
        d = minimum_detectable(bl, rule_preset("paper"), 20.0)
        assert d is not None
        assert d.misfire_fraction == pytest.approx(0.75, rel=1e-9)


class TestMinimumDetectableCrackOnACommissionedMachine:
    def test_the_rise_is_found_in_nine_recordings_of_ten(self) -> None:
        """Signatures re-based on the machine (quadrature). Band (0.004, 0.005, 0.01): threshold
        0.01 + max(0.35 x 0.006, 0.001) = 0.0121. The re-based table holds hypot(0.005, 0.1 (1 - r)) at
        the simulated ratios (linear between them); the rise read back from it, sqrt(table² - 0.005²),
        must reach sqrt(0.0121² - 0.005²) exp(z_0.9 sigma)."""
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        assert bl.severity is not None
        band = Band(min=0.004, max=0.01, mean=0.005, std=0.002, count=20)
        grid = tuple(GridPoint(crank_hz=g.crank_hz, bands={**g.bands, SIDEBAND_FEATURE: band}) for g in bl.grid)
        bands_bl = Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=Provenance(source="recordings"))
        model = commissioned_severity(bl.severity, bands_bl)
        spread = CrackRiseSpread(0.25, 0.1)
        d = minimum_detectable(Baseline(asset="a", sensor="driven-encoder", grid=grid,
                                        provenance=Provenance(source="recordings"), severity=model),
                               rule_preset("sideband"), 20.0, spread=spread)
        assert d is not None and d.crack_stiffness_ratio is not None
        z = statistics.NormalDist().inv_cdf(0.9)
        band_sd = 0.005 * 0.002 / (0.0121**2 - 0.005**2)  # the band's own std moving the rise needed
        need = math.sqrt(0.0121**2 - 0.005**2) * math.exp(z * math.hypot(0.25, 0.1, band_sd))
        target = math.hypot(0.005, need)  # the table value whose rise is the one needed
        table = [math.hypot(0.005, 0.1 * (1.0 - r)) for r in RATIOS]  # RATIOS descend from 1.0
        lo, hi = next((a, b) for a, b in itertools.pairwise(RATIOS)
                      if table[RATIOS.index(a)] <= target < table[RATIOS.index(b)])
        ta, tb = table[RATIOS.index(lo)], table[RATIOS.index(hi)]
        crossing = lo + (hi - lo) * (target - ta) / (tb - ta)
        assert crossing - CRACK_RATIO_STEP < d.crack_stiffness_ratio < crossing


class TestCrackDetectionProbability:
    @pytest.mark.parametrize(("rise", "threshold", "mean", "sd"), [(0.02, 0.0135, 0.005, 0.37),
                                                                    (0.01, 0.0135, 0.005, 0.2),
                                                                    (0.05, 0.03, 0.02, 0.6)])
    def test_against_a_monte_carlo_draw(self, rise: float, threshold: float, mean: float, sd: float) -> None:
        """Recordings drawn here: the machine's line and a log-normal rise in quadrature, counted above T."""
        rng = np.random.default_rng(7)
        draws = rise * np.exp(sd * rng.standard_normal(400_000))
        share = float(np.mean(np.hypot(mean, draws) > threshold))
        p = crack_detection_probability(rise, threshold, mean, CrackRiseSpread(sd, 0.0))
        assert p == pytest.approx(share, abs=0.003)

    def test_the_bands_own_spread_against_a_monte_carlo_draw(self) -> None:
        """The machine's line drawn too (normal, mean 0.005, std 0.0015): its first-order term holds."""
        rng = np.random.default_rng(11)
        h = 0.005 + 0.0015 * rng.standard_normal(400_000)
        draws = 0.02 * np.exp(0.3 * rng.standard_normal(400_000))
        share = float(np.mean(np.hypot(h, draws) > 0.0135))
        p = crack_detection_probability(0.02, 0.0135, 0.005, CrackRiseSpread(0.3, 0.0), std=0.0015)
        assert p == pytest.approx(share, abs=0.005)

    def test_spreads_add_in_quadrature(self) -> None:
        a = crack_detection_probability(0.02, 0.0135, 0.005, CrackRiseSpread(0.3, 0.4))
        b = crack_detection_probability(0.02, 0.0135, 0.005, CrackRiseSpread(0.5, 0.0))
        assert a == pytest.approx(b, rel=1e-12)

    def test_the_machines_own_line_above_the_threshold_is_always_found(self) -> None:
        assert crack_detection_probability(0.0, 0.01, 0.02, CRACK_RISE_SPREAD) == 1.0
        assert crack_detection_probability(0.0, 0.02, 0.01, CRACK_RISE_SPREAD) == 0.0

    def test_negative_spread_is_refused(self) -> None:
        with pytest.raises(ValueError, match="model_log_sd"):
            CrackRiseSpread(-0.1, 0.0)


class TestTheIndexOverTheRecordsNoiseFloor:
    """The sideband index's threshold for a recording is ``max(T, sqrt(10) x its own floor)`` in the
    ``sideband`` preset; the stated probability averages over the floor, log-normal about the baseline's
    typical. Truth: recordings drawn here (the machine's line 0.005 and a log-normal rise in quadrature, a
    log-normal floor), counted above their own thresholds. T = 0.01 + max(0.35 x 0.01, 0.001) = 0.0135;
    the rise at K_open/Kd0 = 0.9 is 0.1 x (1 - 0.9) = 0.01 (the tables of ``_baseline``)."""

    @staticmethod
    def baseline(typical_floor: float | None) -> Baseline:
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        extra = {} if typical_floor is None else {
            SIDEBAND_INDEX_NOISE_FEATURE: Band(min=0.5 * typical_floor, max=2.0 * typical_floor, mean=typical_floor,
                                               std=0.3 * typical_floor, count=20)}
        index = Band(min=0.0, max=0.01, mean=0.005, std=0.0, count=20)
        grid = tuple(GridPoint(crank_hz=g.crank_hz, bands={**g.bands, SIDEBAND_FEATURE: index, **extra})
                     for g in bl.grid)
        return dataclasses.replace(bl, grid=grid)

    @pytest.mark.parametrize(("typical", "noise_sd"), [(0.002, 0.7), (0.005, 0.7), (0.005, 0.25)])
    def test_against_a_monte_carlo_draw(self, typical: float, noise_sd: float) -> None:
        rng = np.random.default_rng(5)
        n = 400_000
        rise = 0.01 * np.exp(0.3 * rng.standard_normal(n))
        floor = typical * np.exp(noise_sd * rng.standard_normal(n))
        share = float(np.mean(np.hypot(0.005, rise) > np.maximum(0.0135, math.sqrt(10.0) * floor)))
        p = crack_detection_at(self.baseline(typical), rule_preset("sideband"), 20.0, 0.9,
                               spread=CrackRiseSpread(0.3, 0.0), noise_spread=RecordNoiseSpread(noise_sd))
        assert p == pytest.approx(share, abs=0.004)

    def test_a_quiet_machine_keeps_the_bands_threshold(self) -> None:
        quiet = crack_detection_at(self.baseline(1e-6), rule_preset("sideband"), 20.0, 0.9,
                                   spread=CrackRiseSpread(0.3, 0.0), noise_spread=RecordNoiseSpread(0.7))
        plain = crack_detection_at(self.baseline(None), rule_preset("sideband"), 20.0, 0.9,
                                   spread=CrackRiseSpread(0.3, 0.0))
        assert quiet == pytest.approx(plain, abs=1e-12)

    def test_a_noisy_machine_is_stated_a_larger_crack(self) -> None:
        spread = CrackRiseSpread(0.3, 0.0)
        loud = minimum_detectable(self.baseline(0.005), rule_preset("sideband"), 20.0, spread=spread)
        plain = minimum_detectable(self.baseline(None), rule_preset("sideband"), 20.0, spread=spread)
        assert loud is not None and plain is not None
        assert loud.crack_stiffness_ratio is not None and plain.crack_stiffness_ratio is not None
        assert loud.crack_stiffness_ratio < plain.crack_stiffness_ratio


class TestBeyondTheLastGridSpeed:
    def test_the_last_grid_speeds_signatures_are_read(self) -> None:
        """A recording 0.3 Hz past the last grid speed that the bands still cover (a commissioned baseline
        states the speeds it was measured over) is judged with that grid speed's signatures: the stated
        crack is the grid speed's, not none (the tables hold no speed beyond it)."""
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        grid = (bl.grid[0], GridPoint(crank_hz=40.0, bands=bl.grid[-1].bands, speed_range_hz=(39.6, 40.4)))
        covered = Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=bl.provenance,
                           severity=bl.severity)
        assert covered.bands_at(40.3) is not None
        at_end = minimum_detectable(covered, rule_preset("sideband"), 40.0)
        beyond = minimum_detectable(covered, rule_preset("sideband"), 40.3)
        assert at_end is not None and beyond is not None
        assert at_end.crack_stiffness_ratio is not None
        assert beyond.crack_stiffness_ratio == at_end.crack_stiffness_ratio

    def test_the_crack_gate_reads_them_too(self) -> None:
        """The rule's crack gate (a crack of K_open/Kd0 = 0.3 must be able to cross the threshold) at 40.3 Hz
        reads the 40 Hz tables, as the stated crack does: a sideband index far above the threshold
        (0.05 against 0.0135) is a crack there, not "not assessable" for want of a table speed."""
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.1)
        grid = (bl.grid[0], GridPoint(crank_hz=40.0, bands=bl.grid[-1].bands, speed_range_hz=(39.6, 40.4)))
        covered = Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=bl.provenance,
                           severity=bl.severity)
        feats = Features(crank_hz=40.3, components={"0.5x": 100.0, "5fd": 0.15}, ripple_index=0.001,
                         indices={SIDEBAND_FEATURE: 0.05})
        # the sideband preset's crack rule and gate; its misfire rules read bands this baseline has not
        cfg = dataclasses.replace(rule_preset("sideband"), misfire_rise_features=(), imbalance_features=(),
                                  misfire_order_phasor_change=None, misfire_phasor_change=None)
        d = diagnose(feats, covered, rules=cfg)
        assert d.crack_assessable is True, (d.verdict, d.notes)
        assert d.verdict == "crack"

    def test_no_crack_is_stated_where_the_gate_withholds_the_verdict(self) -> None:
        """Simulated sideband index 0.018 (1 - r): the gate compares the table's value at K_open/Kd0 = 0.3,
        0.0126, with the threshold 0.0135 and withholds every crack verdict at this speed. A stronger crack
        would cross (K 0.1: hypot(0.005, 0.0162) = 0.0170), but the statement must say none, as the rule does."""
        bl = _baseline({20.0: 0.4, 40.0: 0.4}, 0.018)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, spread=CrackRiseSpread(0.0, 0.0))
        assert d is not None and d.crack_stiffness_ratio is None
        assert "withholds crack verdicts" in d.crack_note
