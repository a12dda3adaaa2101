"""Tests of diagnostics.rules on constructed feature vectors and baselines.

Thresholds are computed here from the documented margins (docs/diagnosis.md):
misfire below ``min - max(0.25 width, 0.02 |min|)``, a crack component above
``max + max(0.25 width, 0.02 |max|)``, the ripple index above
``max + 0.25 width``.
"""

from __future__ import annotations

import cmath
import dataclasses
import json
import math
import warnings
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.cylinders import order_referenced
from diagnostics.errors import BaselineError, FeatureError, RuleConfigError, ShortRecordWarning
from diagnostics.features import Features
from diagnostics.rules import VERDICTS, Finding, Margin, RuleConfig, diagnose
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation


def band(lo: float, hi: float, count: int = 20) -> Band:
    return Band(min=lo, max=hi, mean=0.5 * (lo + hi), std=(hi - lo) / 4, count=count)


def make_baseline(severity: SeverityModel | None = None) -> Baseline:
    """Bands of this machine (source ``recordings``): the rules' thresholds hold as they are, with no
    fault signature asked beyond them (``TestForeignBaselineCrack`` asks it of a simulated baseline)."""
    grid = (
        GridPoint(20.0, {"0.5x": band(100.0, 110.0), "5fd": band(1.8, 2.0),
                         "6fd": band(1.0, 1.2), "ripple_index": band(-0.002, 0.004)}),
        GridPoint(40.0, {"0.5x": band(40.0, 44.0), "5fd": band(3.0, 3.4),
                         "6fd": band(2.0, 2.2), "ripple_index": band(-0.002, 0.004)}),
    )
    return Baseline(asset="beta14-tmc40p#1", sensor="driven-encoder", grid=grid,
                    provenance=Provenance(source="recordings", created_at="2026-12-12T05:00:00Z"),
                    severity=severity)


# thresholds at 20 Hz from the documented margins
MISFIRE_20 = 100.0 - max(0.25 * 10.0, 0.02 * 100.0)  # 97.5
CRACK_20 = 2.0 + max(0.25 * 0.2, 0.02 * 2.0)  # 2.05
RIPPLE_20 = 0.004 + 0.25 * 0.006  # 0.0055
EPS = 1e-6


def feats(crank_hz: float = 20.0, half: float = 105.0, fd5: float = 1.9,
          ripple: float = 0.001, fd6: float = 1.1) -> Features:
    return Features(crank_hz=crank_hz, components={"0.5x": half, "5fd": fd5, "6fd": fd6},
                    ripple_index=ripple)


class TestMisfire:
    def test_inside_band_is_normal(self) -> None:
        d = diagnose(feats(), make_baseline())
        assert d.verdict == "normal"
        assert not any(f.exceeded for f in d.findings)

    def test_just_inside_the_margin(self) -> None:
        d = diagnose(feats(half=MISFIRE_20 + EPS), make_baseline())
        assert d.verdict == "normal"
        m = d.findings[0]
        assert (m.rule, m.feature, m.direction) == ("misfire", "0.5x", "below")
        assert_allclose([m.margin, m.threshold], [2.5, MISFIRE_20], rtol=1e-12)
        assert m.value < m.band.min and not m.exceeded

    def test_just_outside_the_margin(self) -> None:
        d = diagnose(feats(half=MISFIRE_20 - EPS), make_baseline())
        assert d.verdict == "misfire"
        assert d.findings[0].exceeded

    def test_edge_fraction_governs_a_narrow_band(self) -> None:
        bl = Baseline(asset="a", sensor="s", provenance=Provenance(source="recordings"),
                      grid=(GridPoint(20.0, {"0.5x": band(100.0, 100.0, 1), "5fd": band(2, 2, 1),
                                             "ripple_index": band(0.0, 0.0, 1)}),))
        assert diagnose(feats(half=98.0 + EPS, fd5=2.0), bl).verdict == "normal"
        assert diagnose(feats(half=98.0 - EPS, fd5=2.0), bl).verdict == "misfire"


class TestToleranceIntervalThreshold:
    """Bands that are tolerance intervals (a commissioned baseline) are their own decision thresholds:
    the margins' width and edge shares are dropped, their absolute floors kept."""

    @staticmethod
    def commissioned(tolerance: bool) -> Baseline:
        grid = make_baseline().grid
        meta = {"tolerance": {"method": "normal-tolerance-interval", "coverage": 0.99, "confidence": 0.95}}
        return Baseline(asset="a", sensor="driven-encoder", grid=grid, provenance=Provenance(source="recordings"),
                        metadata=meta if tolerance else {})

    def test_the_interval_edge_is_the_threshold(self) -> None:
        assert self.commissioned(True).tolerance_intervals and not self.commissioned(False).tolerance_intervals
        # 0.5x just below the band's lower edge 100: beyond a tolerance interval, inside a plain band's margin
        d = diagnose(feats(half=100.0 - EPS), self.commissioned(True))
        assert d.verdict == "misfire"
        m = d.findings[0]
        assert_allclose([m.margin, m.threshold], [0.0, 100.0], rtol=1e-12)
        assert diagnose(feats(half=100.0 - EPS), self.commissioned(False)).verdict == "normal"
        assert diagnose(feats(half=100.0 + EPS), self.commissioned(True)).verdict == "normal"

    def test_the_absolute_floor_stays(self) -> None:
        cfg = RuleConfig(crack_margin=Margin(0.35, 0.0, 0.01), crack_requires_ripple=False)
        assert cfg.for_tolerance_bands().crack_margin == Margin(0.0, 0.0, 0.01)
        # 5fd band at 20 Hz tops at 2.0: the crack threshold is 2.0 + 0.01 on the interval
        assert diagnose(feats(fd5=2.01 - EPS), self.commissioned(True), rules=cfg).verdict == "normal"
        assert diagnose(feats(fd5=2.01 + EPS), self.commissioned(True), rules=cfg).verdict == "crack"

class TestCrack:
    def test_components_and_ripple_above(self) -> None:
        d = diagnose(feats(fd5=CRACK_20 + EPS, ripple=RIPPLE_20 + EPS), make_baseline())
        assert d.verdict == "crack"
        by = {f.feature: f for f in d.findings}
        assert_allclose(by["5fd"].threshold, CRACK_20, rtol=1e-12)
        assert_allclose(by["ripple_index"].threshold, RIPPLE_20, rtol=1e-12)
        assert by["5fd"].exceeded and by["ripple_index"].exceeded

    @pytest.mark.parametrize(("fd5", "ripple"), [
        (CRACK_20 - EPS, RIPPLE_20 + EPS),  # ripple alone
        (CRACK_20 + EPS, RIPPLE_20 - EPS),  # components alone
        (CRACK_20 - EPS, RIPPLE_20 - EPS),  # both just inside
    ])
    def test_needs_both(self, fd5: float, ripple: float) -> None:
        assert diagnose(feats(fd5=fd5, ripple=ripple), make_baseline()).verdict == "normal"

    def test_ripple_not_required(self) -> None:
        rules = RuleConfig(crack_requires_ripple=False)
        d = diagnose(feats(fd5=CRACK_20 + EPS, ripple=0.0), make_baseline(), rules=rules)
        assert d.verdict == "crack"
        assert [f.feature for f in d.findings] == ["0.5x", "5fd"]

    def test_several_components_any_or_all(self) -> None:
        crack6 = 1.2 + max(0.25 * 0.2, 0.02 * 1.2)
        f = feats(fd5=CRACK_20 + EPS, fd6=crack6 - EPS, ripple=1.0)
        any_rule = RuleConfig(crack_features=("5fd", "6fd"), crack_mode="any")
        all_rule = RuleConfig(crack_features=("5fd", "6fd"), crack_mode="all")
        assert diagnose(f, make_baseline(), rules=any_rule).verdict == "crack"
        assert diagnose(f, make_baseline(), rules=all_rule).verdict == "normal"
        f2 = feats(fd5=CRACK_20 + EPS, fd6=crack6 + EPS, ripple=1.0)
        assert diagnose(f2, make_baseline(), rules=all_rule).verdict == "crack"

    def test_default_component_is_5fd(self) -> None:
        # 6fd far above its band does not matter to the default rule
        d = diagnose(feats(fd6=50.0, ripple=1.0), make_baseline())
        assert d.verdict == "normal"


class TestBoth:
    def test_misfire_and_crack(self) -> None:
        d = diagnose(feats(half=MISFIRE_20 - EPS, fd5=CRACK_20 + EPS, ripple=RIPPLE_20 + EPS),
                     make_baseline())
        assert d.verdict == "misfire+crack"
        assert [f.exceeded for f in d.findings] == [True, True, True]


class TestSpeed:
    def test_interpolated_thresholds_between_grid_speeds(self) -> None:
        # 30 Hz: 0.5x band [70, 77], 5fd band [2.4, 2.7], ripple band [-0.002, 0.004]
        mis = 70.0 - max(0.25 * 7.0, 0.02 * 70.0)
        cr = 2.7 + max(0.25 * 0.3, 0.02 * 2.7)
        bl = make_baseline()
        assert diagnose(feats(30.0, half=mis + EPS, fd5=2.5), bl).verdict == "normal"
        assert diagnose(feats(30.0, half=mis - EPS, fd5=2.5), bl).verdict == "misfire"
        assert diagnose(feats(30.0, half=73.0, fd5=cr + EPS, ripple=RIPPLE_20 + EPS),
                        bl).verdict == "crack"
        assert diagnose(feats(30.0, half=73.0, fd5=cr - EPS, ripple=RIPPLE_20 + EPS),
                        bl).verdict == "normal"
        d = diagnose(feats(30.0, half=mis - EPS, fd5=2.5), bl)
        assert_allclose([d.findings[0].band.min, d.findings[0].band.max], [70.0, 77.0],
                        rtol=1e-12)

    @pytest.mark.parametrize("crank_hz", [19.99, 40.01, 10.0, 60.0])
    def test_out_of_grid_is_no_baseline(self, crank_hz: float) -> None:
        # a recording with an obvious misfire is still not called: there is no band
        d = diagnose(feats(crank_hz, half=1.0), make_baseline())
        assert d.verdict == "no-baseline"
        assert d.findings == ()
        assert d.reason is not None and "outside the baseline's range" in d.reason

    def test_missing_band_is_no_baseline(self) -> None:
        rules = RuleConfig(crack_features=("7fd",))
        d = diagnose(feats(), make_baseline(), rules=rules)
        assert d.verdict == "no-baseline"
        assert d.reason is not None and "7fd" in d.reason

    def test_missing_feature_in_recording(self) -> None:
        f = Features(crank_hz=20.0, components={"0.5x": 105.0}, ripple_index=0.0)
        with pytest.raises(FeatureError, match="'5fd'"):
            diagnose(f, make_baseline())


def severity_model() -> SeverityModel:
    mis = SeverityRelation("misfire", "0.5x", "misfire_fraction", "ratio_to_normal",
                           (SeverityCurve(20.0, (0.72, 1.0), (1.0, 0.0)),
                            SeverityCurve(40.0, (0.70, 1.0), (1.0, 0.0))))
    crk = SeverityRelation("crack", "5fd", "stiffness_ratio", "value",
                           (SeverityCurve(20.0, (2.0, 13.0), (1.0, 0.3)),))
    return SeverityModel(relations=(mis, crk),
                         crack_depth=DepthMap((0.3, 1.0), (8.0, 0.0)))


class TestSeverity:
    def test_misfire_fraction(self) -> None:
        # 0.5x = 0.86 of the normal mean 105: halfway down the 20 Hz table
        d = diagnose(feats(half=0.86 * 105.0), make_baseline(severity_model()))
        assert d.verdict == "misfire"
        sev = d.findings[0].severity
        assert sev is not None
        assert_allclose(sev["misfire_fraction"], 0.5, rtol=1e-9)
        assert_allclose(sev["x"], 0.86, rtol=1e-12)

    def test_crack_stiffness_ratio_and_depth(self) -> None:
        d = diagnose(feats(fd5=7.5, ripple=0.01), make_baseline(severity_model()))
        assert d.verdict == "crack"
        sev = d.findings[1].severity
        assert sev is not None
        assert_allclose(sev["stiffness_ratio"], 0.65, rtol=1e-12)  # 7.5 is halfway 2 → 13
        assert_allclose(sev["depth_mm"], 4.0, rtol=1e-12)  # 0.65 is halfway 1.0 → 0.3
        assert d.findings[2].severity is None  # the ripple finding carries no severity

    def test_no_severity_when_not_exceeded_or_no_table(self) -> None:
        model = severity_model()
        d = diagnose(feats(), make_baseline(model))
        assert all(f.severity is None for f in d.findings)
        # 5fd above its band but no ripple: the crack rule does not hold, no crack grade
        d = diagnose(feats(fd5=7.5), make_baseline(model))
        assert d.verdict == "normal" and d.findings[1].exceeded and d.findings[1].severity is None
        # crack at 30 Hz: the crack table only covers 20 Hz
        d = diagnose(feats(30.0, half=73.0, fd5=9.0, ripple=0.01), make_baseline(model))
        assert d.verdict == "crack" and d.findings[1].severity is None

    def test_model_beside_the_baseline(self) -> None:
        d = diagnose(feats(half=0.86 * 105.0), make_baseline(), severity=severity_model())
        assert d.findings[0].severity is not None


class TestContract:
    def test_to_dict(self) -> None:
        d = diagnose(feats(half=MISFIRE_20 - 1.0), make_baseline(severity_model()))
        out = json.loads(json.dumps(d.to_dict(), allow_nan=False))
        assert {"verdict", "crank_hz", "findings", "components"} <= set(out)
        assert out["verdict"] in VERDICTS and out["verdict"] == "misfire"
        assert out["components"] == {"0.5x": MISFIRE_20 - 1.0, "5fd": 1.9, "6fd": 1.1}
        f0 = out["findings"][0]
        assert {"rule", "feature", "value", "band", "margin", "exceeded", "severity"} <= set(f0)
        assert {"min", "max"} <= set(f0["band"])

    def test_no_baseline_to_dict(self) -> None:
        out = diagnose(feats(80.0), make_baseline()).to_dict()
        assert out["verdict"] == "no-baseline" and out["findings"] == []


class TestConfig:
    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"crack_features": ()}, "non-empty"),
            ({"crack_features": "5fd"}, "non-empty list"),
            ({"crack_features": ("ripple_index",)}, "its own crack condition"),
            ({"crack_mode": "most"}, "crack_mode"),
            ({"misfire_feature": ""}, "misfire_feature"),
            ({"misfire_margin": 0.1}, "must be a Margin"),
        ],
    )
    def test_invalid(self, kwargs: dict, message: str) -> None:
        with pytest.raises(RuleConfigError, match=message):
            RuleConfig(**kwargs)

    @pytest.mark.parametrize("kwargs", [{"width_fraction": -0.1}, {"absolute": float("inf")},
                                        {"edge_fraction": "x"}])
    def test_bad_margin(self, kwargs: dict) -> None:
        with pytest.raises(RuleConfigError, match="margin"):
            Margin(**kwargs)

    def test_absolute_margin_floor(self) -> None:
        m = Margin(width_fraction=0.25, edge_fraction=0.0, absolute=0.5)
        assert m.of(band(1.8, 2.0), 2.0) == 0.5


class TestConfigJson:
    def test_round_trip(self) -> None:
        cfg = RuleConfig(crack_features=("5fd", "6fd"), crack_mode="all",
                         misfire_margin=Margin(0.3, 0.05, 1.0), crack_requires_ripple=False)
        assert RuleConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
        assert RuleConfig.from_dict({}) == RuleConfig()

    @pytest.mark.parametrize(("data", "message"), [
        ({"crack_featurs": ["5fd"]}, r"unknown rules field\(s\) \[.crack_featurs.\]"),
        ({"ripple_margin": {"width": 1}}, "unknown margin field"),
        ({"ripple_margin": 0.2}, "margin must be a JSON object"),
        ({"crack_requires_ripple": "yes"}, "true or false"),
        ([], "JSON object"),
    ])
    def test_bad(self, data: object, message: str) -> None:
        with pytest.raises(RuleConfigError, match=message):
            RuleConfig.from_dict(data)


class TestProperties:
    @settings(max_examples=60, deadline=None)
    @given(speed=st.floats(20.0, 40.0), a=st.floats(0.0, 200.0), b=st.floats(0.0, 200.0))
    def test_lower_half_order_never_clears_a_misfire(self, speed: float, a: float,
                                                     b: float) -> None:
        lo, hi = sorted((a, b))
        bl = make_baseline()
        if diagnose(feats(speed, half=hi), bl).verdict in ("misfire", "misfire+crack"):
            assert diagnose(feats(speed, half=lo), bl).verdict in ("misfire", "misfire+crack")

    @settings(max_examples=60, deadline=None)
    @given(speed=st.floats(20.0, 40.0), fd5=st.floats(0.0, 10.0), up=st.floats(0.0, 5.0),
           ripple=st.floats(-0.01, 0.02), rup=st.floats(0.0, 0.01))
    def test_more_5fd_or_ripple_never_clears_a_crack(self, speed: float, fd5: float, up: float,
                                                     ripple: float, rup: float) -> None:
        bl = make_baseline()
        base = diagnose(feats(speed, half=73.0 if speed > 25 else 105.0, fd5=fd5,
                              ripple=ripple), bl)
        more = diagnose(feats(speed, half=73.0 if speed > 25 else 105.0, fd5=fd5 + up,
                              ripple=ripple + rup), bl)
        if "crack" in base.verdict:
            assert "crack" in more.verdict

    @settings(max_examples=60, deadline=None)
    @given(speed=st.floats(20.0, 40.0))
    def test_interpolated_band_lies_between_its_neighbours(self, speed: float) -> None:
        b = make_baseline().bands_at(speed)
        assert b is not None
        for name, (lo20, hi20, lo40, hi40) in {"0.5x": (100, 110, 40, 44),
                                               "5fd": (1.8, 2.0, 3.0, 3.4)}.items():
            assert min(lo20, lo40) - 1e-9 <= b[name].min <= max(lo20, lo40) + 1e-9
            assert min(hi20, hi40) - 1e-9 <= b[name].max <= max(hi20, hi40) + 1e-9


class TestPresets:
    """The named rule sets: the paper's rule and the sideband rule (with the 1x rise for misfire)."""

    @staticmethod
    def baseline() -> Baseline:
        bands = {"0.5x": band(100.0, 110.0), "1x": band(0.5, 1.5), "5fd": band(1.8, 2.0),
                 "ripple_index": band(-0.002, 0.004), "sideband_index": band(0.001, 0.005)}
        return Baseline(asset="a", sensor="driven-encoder", grid=(GridPoint(20.0, bands), GridPoint(40.0, bands)),
                        provenance=Provenance(source="recordings", created_at="2026-12-12T05:00:00Z"))

    @staticmethod
    def features(one_x: float = 1.0, side: float = 0.003) -> Features:
        return Features(crank_hz=30.0, components={"0.5x": 105.0, "1x": one_x, "5fd": 1.9},
                        ripple_index=0.001, indices={"sideband_index": side})

    def test_paper_preset_is_the_default_config(self) -> None:
        from diagnostics.rules import RULE_PRESETS

        assert RULE_PRESETS["paper"] == RuleConfig()

    def test_one_x_rise_is_a_misfire_only_in_the_sideband_rule(self) -> None:
        from diagnostics.rules import rule_preset

        # misfire rise threshold: 1.5 + max(0.25 * 1.0, 1.0 * 1.5) = 3.0 (twice the upper edge)
        high = self.features(one_x=3.0 + EPS)
        just = self.features(one_x=3.0 - EPS)
        assert diagnose(high, self.baseline(), rules=rule_preset("sideband")).verdict == "misfire"
        assert diagnose(just, self.baseline(), rules=rule_preset("sideband")).verdict == "normal"
        assert diagnose(high, self.baseline(), rules=rule_preset("paper")).verdict == "normal"

    def test_a_smaller_one_x_rise_is_cylinder_imbalance_not_misfire(self) -> None:
        from diagnostics.rules import rule_preset

        # imbalance threshold: 1.5 + max(0.25 * 1.0, 0.02 * 1.5) = 1.75; misfire only above 3.0
        cfg = rule_preset("sideband")
        above = diagnose(self.features(one_x=1.75 + EPS), self.baseline(), rules=cfg)
        below = diagnose(self.features(one_x=1.75 - EPS), self.baseline(), rules=cfg)
        assert above.verdict == "normal" and above.conditions == ("cylinder-imbalance",)
        assert "cylinder imbalance" in above.notes[0]
        imb = [f for f in above.findings if f.rule == "imbalance"]
        assert len(imb) == 1 and imb[0].exceeded and imb[0].threshold == pytest.approx(1.75)
        assert below.conditions == () and below.verdict == "normal"
        misfire = diagnose(self.features(one_x=3.0 + EPS), self.baseline(), rules=cfg)
        assert misfire.verdict == "misfire" and "cylinder-imbalance" not in misfire.conditions
        assert diagnose(self.features(one_x=3.0 + EPS), self.baseline(),
                        rules=rule_preset("paper")).conditions == ()
        d = above.to_dict()
        assert d["conditions"] == ["cylinder-imbalance"] and d["crack_assessable"] is None

    @staticmethod
    def gated_baseline() -> Baseline:
        """Severity tables: a crack of K_open/Kd0 = 0.3 gives sideband_index 0.004 at 20 Hz, 0.02 at 40 Hz."""
        curves = (SeverityCurve(20.0, (0.001, 0.004, 0.006), (1.0, 0.3, 0.1)),
                  SeverityCurve(40.0, (0.002, 0.02, 0.03), (1.0, 0.3, 0.1)))
        model = SeverityModel(relations=(SeverityRelation("crack", "sideband_index", "stiffness_ratio", "value",
                                                          curves),))
        b = TestPresets.baseline()
        return Baseline(asset=b.asset, sensor=b.sensor, grid=b.grid, provenance=b.provenance, severity=model)

    def test_crack_not_assessable_where_the_tabulated_crack_stays_below_the_threshold(self) -> None:
        from diagnostics.rules import crack_signature, rule_preset

        cfg = rule_preset("sideband")
        bl = self.gated_baseline()
        assert bl.severity is not None
        # the signature at 0.3 interpolates linearly between the grid speeds: 0.004 + 0.5 * 0.016 = 0.012 at 30 Hz
        assert crack_signature(bl.severity, "sideband_index", 0.3, 30.0) == pytest.approx(0.012)
        assert crack_signature(bl.severity, "sideband_index", 0.3, 20.0) == pytest.approx(0.004)
        assert crack_signature(bl.severity, "sideband_index", 0.3, 50.0) is None
        # threshold 0.0064 (see test_sideband_crack_threshold); at 20 Hz the K 0.3 crack gives 0.004 < 0.0064
        slow = Features(crank_hz=20.0, components={"0.5x": 105.0, "1x": 1.0, "5fd": 1.9}, ripple_index=0.001,
                        indices={"sideband_index": 0.01})
        d = diagnose(slow, bl, rules=cfg)
        assert d.verdict == "normal" and d.crack_assessable is False
        assert d.conditions == ("crack-not-assessable",) and d.notes[0].startswith("crack: not assessable")
        crack_finding = next(f for f in d.findings if f.rule == "crack")
        assert crack_finding.exceeded  # the evidence is kept; only the verdict is withheld
        # at 30 Hz the K 0.3 crack gives 0.012 > 0.0064: assessable, and the rule's verdict stands
        fast = Features(crank_hz=30.0, components=slow.components, ripple_index=0.001,
                        indices={"sideband_index": 0.01})
        d30 = diagnose(fast, bl, rules=cfg)
        assert d30.verdict == "crack" and d30.crack_assessable is True and d30.conditions == ()
        # the paper preset does not gate
        assert diagnose(slow, bl, rules=rule_preset("paper")).crack_assessable is None

    def test_crack_signature_reads_the_raw_tables_when_present(self) -> None:
        from diagnostics.rules import crack_signature

        raw = [{"crank_hz": 20.0, "stiffness_ratios": [1.0, 0.5, 0.1], "values": [0.003, 0.002, 0.05]},
               {"crank_hz": 24.0, "stiffness_ratios": [1.0, 0.5, 0.1], "values": [0.003, 0.006, 0.07]}]
        model = SeverityModel(metadata={"crack_signatures": {"sideband_index": raw}})
        # not monotone at 20 Hz (no relation could hold it), still a signature: 0.5 -> 0.002 and 0.006
        assert crack_signature(model, "sideband_index", 0.5, 20.0) == pytest.approx(0.002)
        assert crack_signature(model, "sideband_index", 0.3, 24.0) == pytest.approx(0.006 + 0.5 * (0.07 - 0.006))
        assert crack_signature(model, "sideband_index", 0.5, 21.0) == pytest.approx(0.003)
        assert crack_signature(model, "5fd", 0.5, 21.0) is None
        assert crack_signature(model, "sideband_index", 0.05, 21.0) is None

    def test_crack_assess_ratio_is_validated(self) -> None:
        with pytest.raises(RuleConfigError, match="crack_assess_ratio"):
            RuleConfig(crack_assess_ratio=1.5)
        with pytest.raises(RuleConfigError, match="imbalance_features"):
            RuleConfig.from_dict({"imbalance_features": "1x"})

    def test_sideband_crack_threshold(self) -> None:
        from diagnostics.rules import rule_preset

        # threshold: 0.005 + max(0.35 * 0.004, 0.001) = 0.0064
        cfg = rule_preset("sideband")
        assert diagnose(self.features(side=0.0064 + EPS), self.baseline(), rules=cfg).verdict == "crack"
        assert diagnose(self.features(side=0.0064 - EPS), self.baseline(), rules=cfg).verdict == "normal"
        assert diagnose(self.features(one_x=5.0, side=0.01), self.baseline(), rules=cfg).verdict == "misfire+crack"

    def test_unknown_preset(self) -> None:
        from diagnostics.rules import rule_preset

        with pytest.raises(RuleConfigError, match="unknown rule set"):
            rule_preset("strict")

    def test_round_trip_with_rise_features(self) -> None:
        from diagnostics.rules import rule_preset

        cfg = rule_preset("sideband")
        assert RuleConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


class TestForeignBaselineCrack:
    """Against a baseline not of this machine (simulated, no calibration) a crack verdict needs its
    findings beyond twice the rule's threshold: another healthy machine of the type reads its
    driven-shaft lines a little beyond the thresholds of a baseline not of it."""

    # the sideband index's threshold, by hand: 0.005 + max(0.35 * 0.004, 0.001) = 0.0064
    THRESHOLD = 0.0064

    @staticmethod
    def simulated() -> Baseline:
        return dataclasses.replace(TestPresets.baseline(), provenance=Provenance(
            source="simulation", seed=1, created_at="2026-12-12T05:00:00Z"))

    def judge(self, side: float, *, one_x: float = 1.0, baseline: Baseline | None = None,
              preset: str = "sideband") -> Any:
        from diagnostics.rules import rule_preset

        return diagnose(TestPresets.features(one_x=one_x, side=side), baseline or self.simulated(),
                        rules=rule_preset(preset))

    def test_a_crack_just_past_the_threshold_is_no_judgement_with_the_evidence(self) -> None:
        d = self.judge(1.5 * self.THRESHOLD)
        assert d.verdict == "baseline-mismatch"
        assert d.fit is not None and not d.fit.fits
        assert "sideband_index 1.50 times their thresholds, not beyond 2" in str(d.fit.signature)
        assert "crack rule fired" in str(d.reason) and "commission" in d.notes[0].lower()
        index = next(f for f in d.findings if f.feature == "sideband_index")
        assert index.exceeded  # the evidence is kept beside the sentence
        assert "the verdict makes no fault judgement" in " ".join(d.explanation)

    def test_a_crack_beyond_twice_the_threshold_is_a_crack(self) -> None:
        assert self.judge(2.0 * self.THRESHOLD + EPS).verdict == "crack"
        assert self.judge(2.0 * self.THRESHOLD - EPS).verdict == "baseline-mismatch"

    def test_a_baseline_of_this_machine_asks_no_signature(self) -> None:
        assert self.judge(1.5 * self.THRESHOLD, baseline=TestPresets.baseline()).verdict == "crack"

    def test_beside_a_misfire_the_crack_is_not_assessable(self) -> None:
        # 1x at 5 is beyond the misfire rule's 3.0 (twice its band's edge); the fit check does not run
        # (one half order only), so the misfire stands and the crack alone lacks its signature
        d = self.judge(1.5 * self.THRESHOLD, one_x=5.0)
        assert d.verdict == "misfire" and d.crack_assessable is False
        assert d.conditions == ("crack-not-assessable",)
        assert d.notes[0].startswith("crack: not assessable: the baseline is not of this machine")
        assert self.judge(2.5 * self.THRESHOLD, one_x=5.0).verdict == "misfire+crack"

    def test_the_paper_rule_is_asked_no_signature(self) -> None:
        # 5fd at 2.1 against its threshold 2.0 + max(0.25 * 0.2, 0.02 * 2.0) = 2.05, ripple at 0.0056 against
        # 0.004 + 0.25 * 0.006 = 0.0055: 5fd was not measured between machines
        feats = Features(crank_hz=30.0, components={"0.5x": 105.0, "1x": 1.0, "5fd": 2.1}, ripple_index=0.0056,
                         indices={"sideband_index": 0.003})
        assert diagnose(feats, self.simulated(), rules=RuleConfig()).verdict == "crack"


class TestIndexNoise:
    """The sideband index's threshold for a record is at least sqrt(k) times its own noise floor
    (k = 10 standard deviations of the noise-only excess in the ``sideband`` preset), and the
    diagnosis says where that raised it."""

    THRESHOLD = TestForeignBaselineCrack.THRESHOLD  # the band's: 0.0064

    @staticmethod
    def features(side: float, floor: float) -> Features:
        return Features(crank_hz=30.0, components={"0.5x": 105.0, "1x": 1.0, "5fd": 1.9}, ripple_index=0.001,
                        indices={"sideband_index": side, "sideband_index_noise": floor})

    def judge(self, side: float, floor: float, *, baseline: Baseline | None = None,
              rules: RuleConfig | None = None) -> Any:
        from diagnostics.rules import rule_preset

        return diagnose(self.features(side, floor), baseline or TestPresets.baseline(),
                        rules=rules or rule_preset("sideband"))

    @staticmethod
    def index(d: Any) -> Finding:
        return next(f for f in d.findings if f.feature == "sideband_index")

    def test_a_quiet_record_keeps_the_bands_threshold(self) -> None:
        # sqrt(10) * 0.002 = 0.00632, below the band's 0.0064
        d = self.judge(self.THRESHOLD + EPS, 0.002)
        assert d.verdict == "crack" and self.index(d).threshold == pytest.approx(self.THRESHOLD)
        assert not any("raised" in n for n in d.notes)

    def test_a_noisy_record_needs_an_index_beyond_its_own_noise(self) -> None:
        floor = math.sqrt(10.0) * 0.004  # 0.01265
        below = self.judge(floor - EPS, 0.004)
        assert below.verdict == "normal"
        assert self.index(below).threshold == pytest.approx(floor) and not self.index(below).exceeded
        assert below.notes[0].startswith("crack: the sideband index's threshold is raised from 0.0064 to 0.0126 "
                                         "by this record's own noise (its noise floor 0.004)")
        assert below.to_dict()["notes"] == list(below.notes)  # the sentence travels with the JSON
        assert self.judge(floor + EPS, 0.004).verdict == "crack"

    def test_the_note_compares_the_floor_with_the_baselines_records(self) -> None:
        base = TestPresets.baseline()
        grid = tuple(dataclasses.replace(g, bands={**g.bands, "sideband_index_noise": band(0.0005, 0.0015)})
                     for g in base.grid)
        d = self.judge(0.005, 0.004, baseline=dataclasses.replace(base, grid=grid))
        assert "(its noise floor 0.004, 4 times the 0.001 typical of the baseline's records)" in d.notes[0]

    def test_without_the_floor_or_the_setting_the_band_decides(self) -> None:
        from diagnostics.rules import rule_preset

        plain = TestPresets.features(side=self.THRESHOLD + EPS)  # a record read before the floor existed
        assert diagnose(plain, TestPresets.baseline(), rules=rule_preset("sideband")).verdict == "crack"
        off = dataclasses.replace(rule_preset("sideband"), crack_index_noise=None)
        assert self.judge(self.THRESHOLD + EPS, 0.004, rules=off).verdict == "crack"

    def test_the_assessability_gate_reads_the_records_threshold(self) -> None:

        # a crack of K_open/Kd0 = 0.3 raises the index to 0.02 at every speed (simulated)
        crk = SeverityRelation("crack", "sideband_index", "stiffness_ratio", "value",
                               (SeverityCurve(20.0, (0.005, 0.02), (1.0, 0.3)),
                                SeverityCurve(40.0, (0.005, 0.02), (1.0, 0.3))))
        base = dataclasses.replace(TestPresets.baseline(), severity=SeverityModel(relations=(crk,)))
        assert self.judge(0.005, 0.002, baseline=base).crack_assessable is True
        loud = self.judge(0.005, 0.007, baseline=base)  # the record's threshold sqrt(10) * 0.007 = 0.0221
        assert loud.crack_assessable is False and "crack-not-assessable" in loud.conditions
        assert any("not above this record's threshold 0.0221, which its own noise sets" in n for n in loud.notes)

    def test_the_setting_is_validated(self) -> None:
        for bad in (0.0, -1.0, True, math.inf):
            with pytest.raises(RuleConfigError, match="crack_index_noise"):
                RuleConfig(crack_index_noise=bad)


def test_every_warning_has_its_own_code_apart_from_the_errors() -> None:
    import diagnostics.errors as e

    kinds = [c for c in vars(e).values() if isinstance(c, type) and issubclass(c, Exception)]
    warns = [c for c in kinds if issubclass(c, Warning)]
    assert warns and all(issubclass(c, e.DiagnosticsWarning) and issubclass(c, UserWarning) for c in warns)
    assert len({c.code for c in kinds}) == len(kinds)  # no warning shares a code with an error


class TestRecordLength:
    """A recording shorter than the baseline's records is flagged, the verdict left as the rules say."""

    def test_short_record_is_flagged_with_the_noise_factor(self) -> None:
        bl = Baseline(**{**make_baseline().__dict__, "record_s": 9.9})
        f = Features(**{**feats().__dict__, "duration_s": 3.96})
        with pytest.warns(ShortRecordWarning, match=r"1\.6 times the noise") as rec:  # sqrt(9.9 / 3.96) = 1.58
            d = diagnose(f, bl)
        assert d.verdict == "normal" and len(d.warnings) == 1
        assert "3.96 s" in d.warnings[0] and "9.9 s" in d.warnings[0]
        assert "1.6 times the noise" in d.warnings[0]
        assert d.to_dict()["warnings"] == list(d.warnings)
        assert len(rec) == 1 and str(rec[0].message) == d.warnings[0] and rec[0].filename == __file__
        assert d.warning_codes == ("short-record",) == (ShortRecordWarning.code,)
        assert d.to_dict()["warning_codes"] == ["short-record"]

    def test_long_record_issues_no_warning(self) -> None:
        bl = Baseline(**{**make_baseline().__dict__, "record_s": 10.0})
        with warnings.catch_warnings():
            warnings.simplefilter("error", ShortRecordWarning)
            d = diagnose(Features(**{**feats().__dict__, "duration_s": 10.0}), bl)
        assert d.warnings == () and d.warning_codes == () and d.to_dict()["warning_codes"] == []

    def test_just_inside_the_fraction_is_not_flagged(self) -> None:
        bl = Baseline(**{**make_baseline().__dict__, "record_s": 10.0})
        assert diagnose(Features(**{**feats().__dict__, "duration_s": 9.0 + EPS}), bl).warnings == ()
        with pytest.warns(ShortRecordWarning, match="spans 9 s"):
            assert len(diagnose(Features(**{**feats().__dict__, "duration_s": 9.0 - EPS}), bl).warnings) == 1

    def test_unknown_lengths_are_not_flagged(self) -> None:
        assert diagnose(feats(), Baseline(**{**make_baseline().__dict__, "record_s": 10.0})).warnings == ()
        assert diagnose(Features(**{**feats().__dict__, "duration_s": 1.0}), make_baseline()).warnings == ()

    def test_simulated_baseline_without_record_s_uses_its_duration(self) -> None:
        bl = make_baseline()
        legacy = Baseline(**{**bl.__dict__, "provenance": Provenance(
            source="simulation", seed=1, parameters={"duration_s": 10.0}, created_at="2026-12-12T05:00:00Z")})
        with pytest.warns(ShortRecordWarning, match="the records behind the baseline 10 s"):
            assert len(diagnose(Features(**{**feats().__dict__, "duration_s": 4.0}), legacy).warnings) == 1

    def test_record_s_round_trips_and_comes_from_the_shortest_record(self) -> None:
        from diagnostics.baseline import build_baseline

        group = [Features(**{**feats(crank_hz=20.0 + 0.01 * k).__dict__, "duration_s": 10.0 - 0.1 * k})
                 for k in range(4)]
        bl = build_baseline({20.0: group}, asset="a", sensor="driven-encoder",
                            provenance=Provenance(source="simulation", seed=0))
        assert bl.record_s == pytest.approx(9.7)
        assert Baseline.from_json(bl.to_json()).record_s == pytest.approx(9.7)
        with pytest.raises(BaselineError, match="record_s"):
            Baseline(**{**bl.__dict__, "record_s": -1.0})


def phasor_baseline(extra: dict[str, Band]) -> Baseline:
    """``make_baseline()`` with the phasor bands ``extra`` at every grid speed."""
    grid = tuple(GridPoint(g.crank_hz, {**g.bands, **extra}) for g in make_baseline().grid)
    return Baseline(asset="a", sensor="driven-encoder", grid=grid,
                    provenance=Provenance(source="simulation", seed=1, created_at="2026-12-12T05:00:00Z"))


def phasor_features(indices: dict[str, float], half: float = 105.0) -> Features:
    """A 20 Hz recording with 0.5x at ``half`` and the phasor parts ``indices``."""
    return Features(crank_hz=20.0, components={"0.5x": half, "5fd": 1.9, "6fd": 1.1}, ripple_index=0.001,
                    indices=indices)


class TestCyclePhasor:
    """The phasor rule and the naming of the misfiring cylinder (diagnostics.cylinders).

    Healthy 0.5x phasor H = 70 + 70j °/s (|H| = 99.0): one cylinder's phasor z1 = 70 (the
    healthy sum z1 (1 + i)); a misfire of fraction m removes m z1 (cylinder 1) or m i z1
    (cylinder 2). The band box of ±2 °/s per part has a radius 2.83 (2.9 % of |H|), so the
    threshold is the quarter misfire's ideal change, 0.25 / sqrt(2) of |H|.
    """

    H = 70.0 + 70.0j
    Z1 = 70.0

    def baseline(self) -> Baseline:
        return phasor_baseline({"0.5x_cycle_re": band(68.0, 72.0), "0.5x_cycle_im": band(68.0, 72.0)})

    def features(self, z: complex, half: float = 105.0) -> Features:
        return phasor_features({"0.5x_cycle_re": z.real, "0.5x_cycle_im": z.imag}, half)

    @pytest.mark.parametrize(("cyl", "m"), [(1, 0.5), (2, 0.5), (1, 1.0), (2, 1.0)])
    def test_a_misfire_moves_the_phasor_and_names_its_cylinder(self, cyl: int, m: float) -> None:
        z = self.H - m * self.Z1 * (1.0 if cyl == 1 else 1j)
        # the amplitude stays inside its band: only the phase tells (a cylinder-2 misfire turns 0.5x)
        d = diagnose(self.features(z, half=105.0), self.baseline(), rules=RuleConfig(misfire_phasor_change=0.1768))
        assert d.verdict == "misfire" and d.cylinder == cyl and d.cylinder_reason is None
        phasor = next(f for f in d.findings if f.feature == "0.5x_cycle_change")
        assert_allclose(phasor.value, m / math.sqrt(2.0), rtol=1e-9)
        assert phasor.exceeded and f"misfire: cylinder {cyl}" in d.notes
        # a once-per-revolution reference (the sign of the phasor open) gives the same diagnosis
        d2 = diagnose(self.features(-z), self.baseline(), rules=RuleConfig(misfire_phasor_change=0.1768))
        assert (d2.verdict, d2.cylinder) == ("misfire", cyl)
        assert d.to_dict()["cylinder"] == cyl

    def test_the_healthy_spread_does_not_fire(self) -> None:
        # 5 % more combustion (radial) and an 8 % imbalance (0.04 of one cylinder) stay below
        z = self.H * 1.05 - 0.04 * self.Z1
        d = diagnose(self.features(z), self.baseline(), rules=RuleConfig(misfire_phasor_change=0.1768))
        assert d.verdict == "normal" and d.cylinder is None and d.cylinder_reason is None
        # a rise of the 0.5x along H is not a misfire however large (combustion is not removed)
        d = diagnose(self.features(self.H * 1.5), self.baseline(), rules=RuleConfig(misfire_phasor_change=0.1768))
        assert d.verdict == "normal"

    def test_without_a_reference_the_cylinder_is_not_identifiable(self) -> None:
        d = diagnose(feats(half=90.0), self.baseline(), rules=RuleConfig(misfire_phasor_change=0.1768))
        assert d.verdict == "misfire" and d.cylinder is None
        assert "neither a cycle reference" in str(d.cylinder_reason)
        d = diagnose(self.features(self.H - 35.0, half=90.0), make_baseline(),
                     rules=RuleConfig(misfire_phasor_change=0.1768))
        assert d.verdict == "misfire" and d.cylinder is None
        assert "baseline holds no healthy 0.5x phasor" in str(d.cylinder_reason)

    def test_bad_phasor_change_is_refused(self) -> None:
        for bad in (0.0, 1.0, -0.1, True, "0.2"):
            with pytest.raises(RuleConfigError):
                RuleConfig(misfire_phasor_change=bad)  # type: ignore[arg-type]
        cfg = RuleConfig.from_dict({"misfire_phasor_change": 0.2})
        assert RuleConfig.from_dict(cfg.to_dict()) == cfg


class TestOrderPhasor:
    """The misfire rule and the naming without any reference: the 0.5x phasor referenced to 1.5x.

    One cylinder's phasors z1 = 70 °/s at 0.5x and y1 = 20 °/s at 1.5x; cylinder 2's are i z1
    and −i y1 (fired 540° later), so healthy z_0.5 = z1 (1 + i), z_1.5 = y1 (1 − i), and a misfire
    of fraction m leaves ``1 − m`` of one cylinder's share in both orders. The change of
    ``w`` is then the closed form :func:`~diagnostics.cylinders.ideal_order_change` (checked
    here by the recomputed ``w``, not by that function). Band box ±2 °/s per part.
    """

    @staticmethod
    def w(cyl: int | None, m: float) -> complex:
        a = (1.0 - m) if cyl == 1 else 1.0
        b = (1.0 - m) if cyl == 2 else 1.0
        return order_referenced(70.0 * (a + 1j * b), 20.0 * (a - 1j * b))

    def bands(self) -> dict[str, Band]:
        healthy = self.w(None, 0.0)
        return {"0.5x_1.5x_re": band(healthy.real - 2.0, healthy.real + 2.0),
                "0.5x_1.5x_im": band(healthy.imag - 2.0, healthy.imag + 2.0)}

    def baseline(self) -> Baseline:
        return phasor_baseline(self.bands())

    def features(self, w: complex, half: float = 105.0) -> Features:
        return phasor_features({"0.5x_1.5x_re": w.real, "0.5x_1.5x_im": w.imag}, half)

    @pytest.mark.parametrize(("cyl", "m"), [(1, 0.5), (2, 0.5), (1, 0.75), (2, 0.75)])
    def test_a_misfire_turns_the_phasor_and_names_its_cylinder(self, cyl: int, m: float) -> None:
        healthy = self.w(None, 0.0)
        z = self.w(cyl, m)
        rules = RuleConfig(misfire_order_phasor_change=0.539)
        d = diagnose(self.features(z), self.baseline(), rules=rules)  # 0.5x inside its band
        assert d.verdict == "misfire" and d.cylinder == cyl and d.cylinder_reason is None
        finding = next(f for f in d.findings if f.feature == "0.5x_1.5x_change")
        assert_allclose(finding.value, abs(z - healthy) / abs(healthy), rtol=1e-12)
        # the closed form: |z_0.5| falls to sqrt(1 + (1 - m)^2) / sqrt(2), w turns by four times the half order
        turn = 4.0 * (math.atan2(1.0 - m, 1.0) - math.pi / 4.0)
        rho = math.hypot(1.0, 1.0 - m) / math.sqrt(2.0)
        assert_allclose(finding.value, abs(rho * cmath.exp(1j * turn) - 1.0), rtol=1e-12)
        assert finding.exceeded and f"misfire: cylinder {cyl}" in d.notes

    def test_the_healthy_spread_and_a_rise_do_not_fire(self) -> None:
        healthy = self.w(None, 0.0)
        rules = RuleConfig(misfire_order_phasor_change=0.539)
        for w in (healthy * 1.05 * cmath.exp(0.1j), healthy * 0.95 * cmath.exp(-0.1j), healthy * 1.8):
            d = diagnose(self.features(w), self.baseline(), rules=rules)
            assert d.verdict == "normal", w

    @pytest.mark.parametrize(("cycle_deg", "order_deg", "named"), [(178.0, -120.0, 2), (-130.0, 176.0, 2),
                                                                   (125.0, -170.0, 1), (5.0, -100.0, 2)])
    def test_of_two_phasors_the_clearer_side_names(self, cycle_deg: float, order_deg: float, named: int) -> None:
        """Both phasors at hand: the change pointing further from the line between the cylinders names."""
        healthy_w = self.w(None, 0.0)
        healthy_z = 70.0 + 70.0j
        w = healthy_w * (1.0 + 0.8 * cmath.exp(1j * math.radians(order_deg)))
        z = healthy_z * (1.0 + 0.4 * cmath.exp(1j * math.radians(cycle_deg)))
        bl = phasor_baseline({"0.5x_cycle_re": band(68.0, 72.0), "0.5x_cycle_im": band(68.0, 72.0),
                              **self.bands()})
        feats = phasor_features({"0.5x_1.5x_re": w.real, "0.5x_1.5x_im": w.imag,
                                 "0.5x_cycle_re": z.real, "0.5x_cycle_im": z.imag}, half=90.0)
        d = diagnose(feats, bl, rules=RuleConfig())  # the 0.5x drop finds the misfire; only naming is tested
        assert d.verdict == "misfire" and d.cylinder == named and d.cylinder_reason is None

    def test_the_baseline_without_the_phasor_names_none_and_says_so(self) -> None:
        d = diagnose(self.features(self.w(2, 0.5), half=90.0), make_baseline(),
                     rules=RuleConfig(misfire_order_phasor_change=0.539))
        assert d.verdict == "misfire" and d.cylinder is None  # found by the 0.5x drop alone
        assert "referenced to 1.5x" in str(d.cylinder_reason) and "rebuild" in str(d.cylinder_reason)
        assert not any(f.feature == "0.5x_1.5x_change" for f in d.findings)

    def test_bad_order_phasor_change_is_refused(self) -> None:
        for bad in (0.0, 2.0, -0.1, True, "0.5"):
            with pytest.raises(RuleConfigError):
                RuleConfig(misfire_order_phasor_change=bad)  # type: ignore[arg-type]
        cfg = RuleConfig.from_dict({"misfire_order_phasor_change": 0.5})
        assert RuleConfig.from_dict(cfg.to_dict()) == cfg
