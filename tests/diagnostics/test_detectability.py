"""Minimum detectable misfire and crack against closed forms.

The baseline here is built by hand: bands with known edges and severity tables linear in the
severity, so the threshold crossing has a closed form (misfire: the fraction where
``mean x (1 - a m)`` meets ``min - margin``; crack: the first scanned ratio where
``b (1 - r)`` exceeds ``max + margin``).
"""

from __future__ import annotations

import pytest

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.detectability import CRACK_RATIO_STEP, minimum_detectable
from diagnostics.rules import RuleConfig, rule_preset
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation
from diagnostics.sidebands import SIDEBAND_FEATURE

FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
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
        # threshold 0.01 + max(0.35 * 0.01, 0.001) = 0.0135 < 0.1 (1 - r)  <=>  r < 0.865
        assert d.crack_stiffness_ratio == pytest.approx(0.86, abs=1e-9)
        assert 0.865 - d.crack_stiffness_ratio < CRACK_RATIO_STEP + 1e-12
        # depth map linear 0.9 -> 10 mm, 0.8 -> 20 mm
        assert d.crack_depth_mm == pytest.approx(14.0, rel=1e-9)
        assert "K_open/Kd0 = 0.86" in d.sentence()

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
