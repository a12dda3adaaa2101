"""Tests of diagnostics.severity on constructed feature–severity tables.

Truths are hand-computed linear interpolations of the tables.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import SeverityModelError
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation


def _misfire() -> SeverityRelation:
    # ratio of 0.5x to normal → misfire fraction (full misfire ≈ 0.72 of normal, paper Table 7)
    return SeverityRelation(
        fault="misfire", feature="0.5x", severity="misfire_fraction",
        measure="ratio_to_normal",
        curves=(SeverityCurve(20.0, (1.0, 0.86, 0.72), (0.0, 0.5, 1.0)),
                SeverityCurve(40.0, (0.70, 0.85, 1.0), (1.0, 0.5, 0.0))))


def _crack() -> SeverityRelation:
    # 5fd amplitude (°/s) → open-crack stiffness ratio
    return SeverityRelation(
        fault="crack", feature="5fd", severity="stiffness_ratio", measure="value",
        curves=(SeverityCurve(20.0, (2.0, 5.0, 13.0), (0.99, 0.7, 0.3)),))


def _model() -> SeverityModel:
    return SeverityModel(relations=(_misfire(), _crack()),
                         crack_depth=DepthMap((1.0, 0.9, 0.5), (0.0, 2.0, 6.0)),
                         metadata={"seed": 7})


class TestSeverityCurve:
    def test_sorted_and_interpolated(self) -> None:
        c = SeverityCurve(20.0, (1.0, 0.86, 0.72), (0.0, 0.5, 1.0))
        assert c.measures == (0.72, 0.86, 1.0)
        assert c.severities == (1.0, 0.5, 0.0)
        # 0.79 is halfway between 0.72 (1.0) and 0.86 (0.5)
        assert c.estimate(0.79) == (pytest.approx(0.75, rel=1e-12), None)

    def test_clamped_beyond_the_table(self) -> None:
        c = SeverityCurve(20.0, (0.72, 1.0), (1.0, 0.0))
        assert c.estimate(0.5) == (1.0, "below-table")
        assert c.estimate(1.2) == (0.0, "above-table")

    @pytest.mark.parametrize(
        ("xs", "ys", "message"),
        [
            ((1.0,), (0.0,), "≥ 2"),
            ((1.0, 2.0), (0.0,), "≥ 2"),
            ((1.0, 1.0), (0.0, 1.0), "repeats a measure"),
            ((1.0, 2.0, 3.0), (0.0, 1.0, 0.5), "not monotone"),
            ((1.0, float("nan")), (0.0, 1.0), "non-finite"),
            ((1.0, "a"), (0.0, 1.0), "non-number"),
        ],
    )
    def test_bad_tables(self, xs: tuple, ys: tuple, message: str) -> None:
        with pytest.raises(SeverityModelError, match=message):
            SeverityCurve(20.0, xs, ys)


class TestSeverityRelation:
    def test_ratio_to_normal_at_a_grid_speed(self) -> None:
        est = _misfire().estimate(79.0, 20.0, normal_mean=100.0)
        assert est is not None
        assert_allclose(est["misfire_fraction"], 0.75, rtol=1e-12)
        assert est["x"] == pytest.approx(0.79) and est["clamped"] is None

    def test_blended_between_speeds(self) -> None:
        # at 30 Hz, ratio 0.79: 0.75 from the 20 Hz table, 0.7 from the 40 Hz table
        est = _misfire().estimate(79.0, 30.0, normal_mean=100.0)
        assert est is not None
        assert_allclose(est["misfire_fraction"], 0.5 * 0.75 + 0.5 * (0.5 + 0.5 * 0.06 / 0.15),
                        rtol=1e-12)

    def test_monotone_in_the_measure(self) -> None:
        rel = _misfire()
        fr = [rel.estimate(v, 27.0, normal_mean=100.0)["misfire_fraction"]  # type: ignore[index]
              for v in (60.0, 70.0, 75.0, 80.0, 90.0, 100.0, 110.0)]
        assert all(a >= b for a, b in itertools.pairwise(fr))

    def test_outside_the_speed_range_or_without_normal(self) -> None:
        assert _misfire().estimate(79.0, 41.0, normal_mean=100.0) is None
        assert _misfire().estimate(79.0, 30.0) is None
        assert _misfire().estimate(79.0, 30.0, normal_mean=0.0) is None

    def test_curves_disagreeing_on_direction(self) -> None:
        with pytest.raises(SeverityModelError, match="direction"):
            SeverityRelation("misfire", "0.5x", "misfire_fraction", "ratio_to_normal",
                             (SeverityCurve(20.0, (0.7, 1.0), (1.0, 0.0)),
                              SeverityCurve(40.0, (0.7, 1.0), (0.0, 1.0))))

    @pytest.mark.parametrize(("field", "value", "message"),
                             [("fault", "wear", "fault must be"),
                              ("measure", "log", "measure must be"),
                              ("feature", "", "feature must be")])
    def test_bad_fields(self, field: str, value: str, message: str) -> None:
        args: dict[str, Any] = {"fault": "crack", "feature": "5fd", "severity": "stiffness_ratio",
                "measure": "value", "curves": (SeverityCurve(20.0, (1.0, 2.0), (1.0, 0.5)),)}
        with pytest.raises(SeverityModelError, match=message):
            SeverityRelation(**{**args, field: value})

    def test_repeated_speed(self) -> None:
        c = SeverityCurve(20.0, (1.0, 2.0), (1.0, 0.5))
        with pytest.raises(SeverityModelError, match="repeats a speed"):
            SeverityRelation("crack", "5fd", "stiffness_ratio", "value", (c, c))


class TestDepthMap:
    def test_interpolated_depth(self) -> None:
        d = DepthMap((1.0, 0.9, 0.5), (0.0, 2.0, 6.0))
        assert d.depth_mm(0.7) == (pytest.approx(4.0), None)

    def test_softer_than_the_model_reaches(self) -> None:
        depth, note = DepthMap((0.997, 1.0), (3.0, 0.0)).depth_mm(0.5)
        assert depth is None and note is not None and "deepest 3 mm" in note

    def test_deeper_must_be_softer(self) -> None:
        with pytest.raises(SeverityModelError, match="deeper crack"):
            DepthMap((0.5, 1.0), (0.0, 3.0))

    def test_ratio_range(self) -> None:
        with pytest.raises(SeverityModelError, match=r"\(0, 1\]"):
            DepthMap((0.5, 1.2), (3.0, 0.0))


class TestSeverityModel:
    def test_crack_estimate_with_depth(self) -> None:
        est = _model().estimate("crack", "5fd", 5.0, 20.0)
        assert est is not None
        assert est["stiffness_ratio"] == pytest.approx(0.7)
        assert est["depth_mm"] == pytest.approx(4.0)

    def test_no_relation(self) -> None:
        assert _model().estimate("crack", "6fd", 5.0, 20.0) is None

    def test_json_round_trip(self, tmp_path: Path) -> None:
        m = _model()
        path = tmp_path / "severity.json"
        m.save(path)
        assert SeverityModel.load(path) == m
        assert SeverityModel.from_dict(json.loads(json.dumps(m.to_dict()))) == m

    def test_duplicate_relation(self) -> None:
        with pytest.raises(SeverityModelError, match="repeats"):
            SeverityModel(relations=(_crack(), _crack()))

    @pytest.mark.parametrize(
        ("mutate", "message"),
        [
            (lambda d: d.update(format="other"), "not a severity model"),
            (lambda d: d.update(version=9), "version"),
            (lambda d: d["relations"][0].pop("curves"), "lacks curves"),
            (lambda d: d["relations"][0]["curves"][0].update(measures=[1, 1, 2]),
             "repeats a measure"),
            (lambda d: d.update(relations={}), "must be a list"),
        ],
    )
    def test_malformed(self, mutate: Any, message: str) -> None:
        d = _model().to_dict()
        mutate(d)
        with pytest.raises(SeverityModelError, match=message):
            SeverityModel.from_dict(d)

    def test_load_errors(self, tmp_path: Path) -> None:
        with pytest.raises(SeverityModelError, match="cannot read"):
            SeverityModel.load(tmp_path / "missing.json")
        bad = tmp_path / "bad.json"
        bad.write_text("{")
        with pytest.raises(SeverityModelError, match="not valid JSON"):
            SeverityModel.load(bad)
