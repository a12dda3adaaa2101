"""The crack phasor rule's detectability against Monte-Carlo draws written here and closed forms.

Truth: ``|C e^{i theta} + n| > thr`` drawn directly (C the model's move times a log-normal factor, theta
uniform, n a complex Gaussian), the noise-only exceedance ``exp(-b²/2)``, scipy's non-central chi-square
where scipy is installed, and for a baseline built by hand (moves linear in the stiffness loss, no healthy
scatter) the log-normal crossing ``r* = 1 - thr exp(z_0.9 sigma) / c``. Over the recording's own noise: draws
of the recording's noise level u (log-normal) too, the rule's threshold written out as the rule sets it
(``max(box radius, k sqrt((u typical)² + typical² / n))``) and the scatter scaled with the move's noise.
"""

from __future__ import annotations

import dataclasses
import math
import statistics

import numpy as np
import pytest

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.commission import commissioned_severity
from diagnostics.detectability import (
    CRACK_PHASOR_NOISE_SPREAD,
    CRACK_PHASOR_NOISE_SPREADS,
    CRACK_PHASOR_SPREAD,
    CRACK_PHASOR_SPREADS,
    CRACK_RATIO_FINE_ABOVE,
    CRACK_RATIO_FINE_STEP,
    CrackRiseSpread,
    RecordNoiseSpread,
    crack_detection_at,
    crack_phasor_noise_spread,
    crack_phasor_spread,
    crack_phasor_threshold,
    minimum_detectable,
)
from diagnostics.phasor_detectability import crack_phasor_probability, marcum_q1
from diagnostics.phasor_rules import SIDEBAND_CHANGE_FEATURE
from diagnostics.rules import rule_preset
from diagnostics.severity import CRACK_PHASOR_MOVES, DepthMap, SeverityModel, crack_phasor_move
from diagnostics.sidebands import SIDEBAND_FEATURE, SIDEBAND_NOISE_FEATURE, SIDEBAND_PHASOR_FEATURES

RATIOS = (1.0, 0.9, 0.7, 0.5, 0.3, 0.1)
Z90 = statistics.NormalDist().inv_cdf(0.9)
#: No spread of the recording's own noise: the statement at the baseline's typical noise.
TYPICAL = RecordNoiseSpread(log_sd=0.0)


def _draw(move: float, threshold: float, scatter: float, log_sd: float, n: int, seed: int) -> float:
    """Share of draws of |C e^{i theta} + n| above ``threshold`` (the rule's test), written out."""
    rng = np.random.default_rng(seed)
    c = move * np.exp(log_sd * rng.standard_normal(n))
    theta = rng.uniform(0.0, 2.0 * np.pi, n)
    noise = scatter * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return float(np.mean(np.abs(c * np.exp(1j * theta) + noise) > threshold))


def _draw_noisy(move: float, box: float, k_noise: float, scatter: float, log_sd: float, noise_log_median: float,
                noise_log_sd: float, count: int, n: int, seed: int) -> float:
    """Share of draws above the rule's threshold when each recording has its own noise u x the typical.

    ``k_noise``: k x the typical noise (the rule's noise threshold of a recording at the typical noise,
    H's own noise left out); the recording's threshold is ``max(box, k sqrt((u typ)² + typ² / count))``
    as the rule sets it, and its scatter about H grows as the move's noise does."""
    rng = np.random.default_rng(seed)
    u = np.exp(noise_log_median + noise_log_sd * rng.standard_normal(n))
    noise_of_move = np.sqrt(u * u + 1.0 / count)  # over the typical noise
    threshold = np.maximum(box, k_noise * noise_of_move)
    s = scatter * noise_of_move / math.sqrt(1.0 + 1.0 / count)
    c = move * np.exp(log_sd * rng.standard_normal(n))
    theta = rng.uniform(0.0, 2.0 * np.pi, n)
    noise = s * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return float(np.mean(np.abs(c * np.exp(1j * theta) + noise) > threshold))


class TestRiceExceedance:
    @pytest.mark.parametrize(("a", "b"), [(0.0, 1.0), (0.0, 3.0), (1.0, 2.0), (3.0, 3.0), (5.0, 4.0), (2.0, 6.0)])
    def test_marcum_q1_against_a_draw(self, a: float, b: float) -> None:
        n = 400_000
        share = _draw(a, b, 1.0, 0.0, n, seed=int(10 * a + b))
        se = math.sqrt(max(share * (1 - share), 1e-6) / n)
        assert marcum_q1(a, b) == pytest.approx(share, abs=5 * se + 1e-5)

    def test_noise_alone_is_the_rayleigh_tail(self) -> None:
        for b in (0.5, 2.0, 4.0):
            assert marcum_q1(0.0, b) == pytest.approx(math.exp(-0.5 * b * b), rel=1e-12)

    def test_against_scipy_noncentral_chi_square(self) -> None:
        stats = pytest.importorskip("scipy.stats")
        for a, b in ((0.3, 0.5), (4.0, 6.0), (12.0, 10.0), (25.0, 27.0), (60.0, 58.0)):
            assert marcum_q1(a, b) == pytest.approx(float(stats.ncx2.sf(b * b, 2, a * a)), abs=2e-4)

    @pytest.mark.parametrize(("move", "threshold", "scatter", "log_sd"),
                             [(1.0, 1.2, 0.2, 0.4), (2.0, 1.0, 0.3, 0.3), (0.5, 1.0, 0.3, 0.6), (1.0, 1.0, 0.05, 0.2)])
    def test_with_a_lognormal_model_error_against_a_draw(self, move: float, threshold: float, scatter: float,
                                                         log_sd: float) -> None:
        n = 400_000
        share = _draw(move, threshold, scatter, log_sd, n, seed=7)
        se = math.sqrt(max(share * (1 - share), 1e-6) / n)
        assert crack_phasor_probability(move, threshold, scatter, log_sd) == pytest.approx(share, abs=5 * se + 1e-4)

    @pytest.mark.parametrize(("move", "box", "k_noise", "scatter", "log_sd", "median", "noise_sd"),
                             [(1.5, 0.0, 1.0, 0.25, 0.2, 0.0, 0.4),     # the noise's threshold throughout
                              (1.5, 1.0, 1.0, 0.25, 0.2, 0.1, 0.4),     # the box binds below the typical noise
                              (0.8, 0.9, 0.6, 0.2, 0.43, -0.1, 0.6),   # mostly the box, wide noise
                              (3.0, 0.5, 1.2, 0.3, 0.19, 0.05, 0.12)])  # a strong crack, narrow noise
    def test_over_the_recordings_noise_against_a_draw(self, move: float, box: float, k_noise: float,
                                                      scatter: float, log_sd: float, median: float,
                                                      noise_sd: float) -> None:
        n, count = 400_000, 4
        share = _draw_noisy(move, box, k_noise, scatter, log_sd, median, noise_sd, count, n, seed=11)
        se = math.sqrt(max(share * (1 - share), 1e-6) / n)
        # the typical noise's threshold, H's part included: k sqrt(1 + 1/n)
        p = crack_phasor_probability(move, k_noise * math.sqrt(1.0 + 1.0 / count), scatter, log_sd,
                                     noise_log_sd=noise_sd, noise_log_median=median, floor=box,
                                     own_share=count / (count + 1.0))
        assert p == pytest.approx(share, abs=5 * se + 2e-4)

    def test_the_noise_spread_lowers_the_rate_of_a_crack_found_often(self) -> None:
        # a crack found in ~90 % at the typical noise is missed where the recording's noise is high,
        # and the misses outweigh the finds where it is low (the threshold is crossed on the slope's top)
        at_typical = crack_phasor_probability(2.0, 1.0, 0.2, 0.19)
        over_noise = crack_phasor_probability(2.0, 1.0, 0.2, 0.19, noise_log_sd=0.38)
        assert at_typical > 0.9 and over_noise < at_typical - 0.02
        assert over_noise == pytest.approx(_draw_noisy(2.0, 0.0, 1.0, 0.2, 0.19, 0.0, 0.38, 10**9, 400_000, 12),
                                           abs=4e-3)

    def test_no_noise_spread_is_todays_formula(self) -> None:
        # at the typical noise (u = 1) the threshold is max(box, k noise) and the scatter the band's
        for move, thr, box, scatter, sd in ((1.5, 1.0, 0.7, 0.25, 0.2), (1.0, 0.8, 1.1, 0.3, 0.43),
                                            (2.0, 1.0, 0.0, 0.0, 0.3)):
            today = crack_phasor_probability(move, max(box, thr), scatter, sd)
            assert crack_phasor_probability(move, thr, scatter, sd, noise_log_sd=0.0, floor=box,
                                            own_share=0.8) == today
            # and the integral tends to it as the spread vanishes
            assert crack_phasor_probability(move, thr, scatter, sd, noise_log_sd=1e-4, floor=box,
                                            own_share=0.8) == pytest.approx(today, abs=1e-4)

    def test_without_scatter_it_is_the_lognormal_crossing(self) -> None:
        p = crack_phasor_probability(1.5, 1.0, 0.0, 0.4)
        assert p == pytest.approx(statistics.NormalDist().cdf(math.log(1.5) / 0.4), rel=1e-12)


#: The hand-built baseline: healthy W = 0.01 + 0i, box 0.004 x 0.004 (radius 0.00283), noise at the
#: sideband 0.001 (the rule's threshold 3 x 0.001 x sqrt(1 + 1/20) = 0.003074), moves c (1 - r).
_W_HEALTHY = 0.01
_BOX = 0.004
_NOISE = 0.001
_COUNT = 20


def _threshold() -> float:
    return max(0.5 * math.hypot(_BOX, _BOX), 3.0 * _NOISE * math.sqrt(1.0 + 1.0 / _COUNT))


def _baseline(move_slope: float, *, scatter: float, index_slope: float = 0.015, moves: bool = True) -> Baseline:
    """Sideband index rising ``index_slope (1 - r)`` (by default just enough to open the crack gate at 0.3,
    never found in 90 % of recordings), W's move ``move_slope (1 - r)``."""
    signatures = {SIDEBAND_FEATURE: [{"crank_hz": s, "stiffness_ratios": list(RATIOS),
                                      "values": [0.005 + index_slope * (1.0 - r) for r in RATIOS]}
                                     for s in (20.0, 40.0)]}
    meta: dict[str, object] = {"crack_signatures": signatures}
    if moves:
        meta[CRACK_PHASOR_MOVES] = [{"crank_hz": s, "stiffness_ratios": list(RATIOS),
                                     "moves": [move_slope * (1.0 - r) for r in RATIOS]} for s in (20.0, 40.0)]
    depth = DepthMap(stiffness_ratios=(0.8, 0.9, 1.0), depths_mm=(20.0, 10.0, 0.0))
    model = SeverityModel(relations=(), crack_depth=depth, metadata=meta)
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    bands = {"0.5x": Band(min=95.0, max=105.0, mean=100.0, std=3.0, count=_COUNT),
             SIDEBAND_FEATURE: Band(min=0.0, max=0.01, mean=0.005, std=0.002, count=_COUNT),
             re_name: Band(min=_W_HEALTHY - _BOX / 2, max=_W_HEALTHY + _BOX / 2, mean=_W_HEALTHY, std=scatter,
                           count=_COUNT),
             im_name: Band(min=-_BOX / 2, max=_BOX / 2, mean=0.0, std=scatter, count=_COUNT),
             SIDEBAND_NOISE_FEATURE: Band(min=0.0, max=2 * _NOISE, mean=_NOISE, std=0.0, count=_COUNT)}
    grid = tuple(GridPoint(crank_hz=s, bands=bands) for s in (20.0, 40.0))
    return Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=Provenance(source="simulation"),
                    severity=model)


class TestStatedCrack:
    def test_threshold_is_the_rules(self) -> None:
        bl = _baseline(0.05, scatter=0.0005)
        bands = bl.bands_at(20.0)
        assert bands is not None
        th = crack_phasor_threshold(bands, rule_preset("sideband"))
        assert th is not None
        assert th.threshold == pytest.approx(_threshold(), rel=1e-12)
        assert th.scatter == pytest.approx(0.0005, rel=1e-12)
        assert crack_phasor_threshold(bands, rule_preset("paper")) is None  # no crack phasor rule there

    def test_without_scatter_the_lognormal_crossing_of_the_move(self) -> None:
        sd = 0.3
        bl = _baseline(0.05, scatter=0.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, phasor_spread=CrackRiseSpread(sd, 0.0),
                               noise_spread=TYPICAL)
        assert d is not None and d.crack_stiffness_ratio is not None
        # 0.05 (1 - r) >= thr exp(z_0.9 sd): r <= 1 - thr e^(z sd) / 0.05, read on the fine steps near K = 1
        crossing = 1.0 - _threshold() * math.exp(Z90 * sd) / 0.05
        assert crossing - CRACK_RATIO_FINE_STEP - 1e-12 < d.crack_stiffness_ratio <= crossing + 1e-12
        assert d.crack_found_by == SIDEBAND_CHANGE_FEATURE
        assert "set by the first crack sideband's phasor" in d.crack_note
        assert f"{d.crack_stiffness_ratio:.3f}" in d.sentence()

    def test_with_scatter_the_stated_level_is_found_in_90_percent_of_draws(self) -> None:
        sd, scatter, slope = 0.35, 0.0006, 0.05
        bl = _baseline(slope, scatter=scatter)
        spread = CrackRiseSpread(sd, 0.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, phasor_spread=spread, noise_spread=TYPICAL)
        assert d is not None and d.crack_stiffness_ratio is not None
        r = d.crack_stiffness_ratio
        at = _draw(slope * (1.0 - r), _threshold(), scatter, sd, 200_000, seed=3)
        milder = _draw(slope * (1.0 - (r + CRACK_RATIO_FINE_STEP)), _threshold(), scatter, sd, 200_000, seed=4)
        assert at >= 0.9 - 0.004 and milder < 0.9 + 0.004
        # the predicted rate at half the stiffness loss, against a draw of it
        half = 0.5 * (1.0 + r)
        predicted = crack_detection_at(bl, rule_preset("sideband"), 20.0, half, phasor_spread=spread,
                                       noise_spread=TYPICAL)
        assert predicted == pytest.approx(_draw(slope * (1.0 - half), _threshold(), scatter, sd, 200_000, seed=5),
                                          abs=0.006)

    def test_over_the_recordings_noise_the_stated_level_is_found_in_90_percent_of_draws(self) -> None:
        # the threshold is the noise's (3 x 0.001 x sqrt(1 + 1/20) over the box's 0.00283), so a recording
        # noisier than the typical needs a larger move: the level stated over the noise is found in 90 %
        # of recordings whose noise is drawn, the one stated at the typical noise in fewer
        sd, scatter, slope = 0.19, 0.0006, 0.1
        noise = RecordNoiseSpread(log_sd=0.38, log_median=0.05)
        bl = _baseline(slope, scatter=scatter)
        spread = CrackRiseSpread(sd, 0.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0, phasor_spread=spread, noise_spread=noise)
        typical = minimum_detectable(bl, rule_preset("sideband"), 20.0, phasor_spread=spread, noise_spread=TYPICAL)
        assert d is not None and d.crack_stiffness_ratio is not None
        assert typical is not None and typical.crack_stiffness_ratio is not None
        r, r_typical = d.crack_stiffness_ratio, typical.crack_stiffness_ratio
        assert CRACK_RATIO_FINE_ABOVE < r < r_typical  # a stronger crack, read on the fine steps

        def drawn(ratio: float, seed: int) -> float:
            return _draw_noisy(slope * (1.0 - ratio), 0.5 * math.hypot(_BOX, _BOX), 3.0 * _NOISE, scatter, sd,
                               noise.log_median, noise.log_sd, _COUNT, 200_000, seed)

        assert drawn(r, 3) >= 0.9 - 0.004 and drawn(r + CRACK_RATIO_FINE_STEP, 4) < 0.9 + 0.004
        assert drawn(r_typical, 5) < 0.9 - 0.01  # the typical noise's statement falls short over the noise
        half = 0.5 * (1.0 + r)
        predicted = crack_detection_at(bl, rule_preset("sideband"), 20.0, half, phasor_spread=spread,
                                       noise_spread=noise)
        assert predicted == pytest.approx(drawn(half, 6), abs=0.006)
        assert "recording's own noise a log-normal 1.05 x the typical (log-sd 0.38)" in d.crack_note

    def test_a_closed_crack_gate_states_no_crack_whatever_the_phasor(self) -> None:
        # index 0.005 + 0.01 x 0.7 = 0.012 at the gate's K = 0.3, below the threshold 0.0135: gate closed
        bl = _baseline(0.5, scatter=0.0005, index_slope=0.01)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None and d.crack_stiffness_ratio is None and d.crack_found_by is None
        assert "withholds crack verdicts" in d.crack_note
        assert crack_detection_at(bl, rule_preset("sideband"), 20.0, 0.5) == 0.0

    def test_a_strong_index_keeps_setting_the_level(self) -> None:
        bl = _baseline(0.001, scatter=0.0005, index_slope=1.0)
        d = minimum_detectable(bl, rule_preset("sideband"), 20.0)
        assert d is not None and d.crack_found_by == SIDEBAND_FEATURE

    def test_a_model_without_moves_states_what_the_index_says(self) -> None:
        old = _baseline(0.05, scatter=0.0005, index_slope=0.1, moves=False)
        d = minimum_detectable(old, rule_preset("sideband"), 20.0)
        index_only = minimum_detectable(old, dataclasses.replace(rule_preset("sideband"), crack_phasor_noise=None),
                                        20.0)
        assert d is not None and index_only is not None
        assert d.crack_stiffness_ratio == index_only.crack_stiffness_ratio
        assert d.crack_found_by == SIDEBAND_FEATURE
        assert "no simulated move of W" in d.crack_note


def test_the_spread_is_the_sensors_and_the_largest_for_others() -> None:
    assert crack_phasor_spread("driven-encoder") is CRACK_PHASOR_SPREADS["driven-encoder"]
    assert crack_phasor_spread("an-unmeasured-sensor").log_sd == max(s.log_sd for s in CRACK_PHASOR_SPREADS.values())
    assert crack_phasor_noise_spread("flywheel-pickup") is CRACK_PHASOR_NOISE_SPREADS["flywheel-pickup"]
    assert crack_phasor_noise_spread("an-unmeasured-sensor") is CRACK_PHASOR_NOISE_SPREAD
    assert CRACK_PHASOR_NOISE_SPREAD.log_sd == max(s.log_sd for s in CRACK_PHASOR_NOISE_SPREADS.values())
    with pytest.raises(ValueError, match="log_sd"):
        RecordNoiseSpread(log_sd=-0.1)


class TestSignatures:
    def test_commissioning_keeps_the_simulated_moves(self) -> None:
        bl = _baseline(0.05, scatter=0.0005)
        assert bl.severity is not None
        rebased = commissioned_severity(bl.severity, bl)
        assert crack_phasor_move(rebased, 0.95, 30.0) == pytest.approx(0.05 * 0.05, rel=1e-12)

    def test_moves_interpolate_in_ratio_and_speed(self) -> None:
        model = SeverityModel(relations=(), metadata={CRACK_PHASOR_MOVES: [
            {"crank_hz": 20.0, "stiffness_ratios": [1.0, 0.9], "moves": [0.0, 1.0]},
            {"crank_hz": 30.0, "stiffness_ratios": [1.0, 0.9], "moves": [0.0, 3.0]}]})
        assert crack_phasor_move(model, 0.95, 25.0) == pytest.approx(1.0, rel=1e-12)
        assert crack_phasor_move(model, 0.5, 25.0) is None
        assert crack_phasor_move(SeverityModel(relations=()), 0.95, 25.0) is None


def test_the_spread_follows_the_preset_the_signatures_were_simulated_for() -> None:
    # a service asset's sensor has a name of its own ("Hl1"); its signatures' model names the preset
    named = _baseline(0.05, scatter=0.0005)
    assert named.severity is not None
    simulated_for = dataclasses.replace(named.severity,
                                        metadata={**named.severity.metadata, "sensor": "driven-encoder"})
    as_preset = minimum_detectable(named, rule_preset("sideband"), 20.0)
    with_name = minimum_detectable(dataclasses.replace(named, sensor="Hl1", severity=simulated_for),
                                   rule_preset("sideband"), 20.0)
    unknown = minimum_detectable(dataclasses.replace(named, sensor="Hl1"), rule_preset("sideband"), 20.0)
    larger = minimum_detectable(named, rule_preset("sideband"), 20.0, phasor_spread=CRACK_PHASOR_SPREAD,
                                noise_spread=CRACK_PHASOR_NOISE_SPREAD)
    assert as_preset is not None and with_name is not None and unknown is not None and larger is not None
    assert with_name.crack_stiffness_ratio == as_preset.crack_stiffness_ratio
    assert unknown.crack_stiffness_ratio == larger.crack_stiffness_ratio
    assert unknown.crack_stiffness_ratio != as_preset.crack_stiffness_ratio  # the spreads differ enough to tell
