"""Tests of diagnostics.baseline: bands, interpolation, grouping, JSON form, bad input.

Truths are hand-computed statistics of constructed feature values and
straight-line interpolation between grid speeds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.baseline import (
    Band,
    Baseline,
    GridPoint,
    Provenance,
    baseline_from_features,
    build_baseline,
)
from diagnostics.errors import BaselineError, InsufficientDataError, NoBaselineError
from diagnostics.features import Features
from diagnostics.severity import SeverityCurve, SeverityModel, SeverityRelation

PROV = Provenance(source="simulation", seed=42, parameters={"set": "paper"},
                  created_at="2026-12-12T05:00:00Z")


def feat(crank_hz: float, half: float, fd5: float, ripple: float = 0.0) -> Features:
    return Features(crank_hz=crank_hz, components={"0.5x": half, "5fd": fd5},
                    ripple_index=ripple)


def two_speed_baseline() -> Baseline:
    return build_baseline(
        {20.0: [feat(19.9, 100.0, 1.8, -0.001), feat(20.0, 110.0, 2.0, 0.003),
                feat(20.1, 105.0, 1.9, 0.001)],
         40.0: [feat(39.8, 40.0, 3.0, 0.0), feat(40.0, 44.0, 3.4, 0.002),
                feat(40.2, 42.0, 3.2, 0.004)]},
        asset="beta14-tmc40p#1", sensor="driven-encoder", provenance=PROV)


class TestBand:
    def test_from_values(self) -> None:
        b = Band.from_values([1.0, 2.0, 3.0, 4.0])
        assert (b.min, b.max, b.count) == (1.0, 4.0, 4)
        assert_allclose([b.mean, b.std], [2.5, np.sqrt(5.0 / 3.0)], rtol=1e-12)
        assert b.width == 3.0

    def test_single_value(self) -> None:
        b = Band.from_values([7.0])
        assert (b.min, b.max, b.mean, b.std, b.count) == (7.0, 7.0, 7.0, 0.0, 1)

    def test_interpolate(self) -> None:
        a = Band(min=0.0, max=10.0, mean=5.0, std=1.0, count=20)
        b = Band(min=4.0, max=6.0, mean=5.0, std=3.0, count=10)
        c = Band.interpolate(a, b, 0.25)
        assert_allclose([c.min, c.max, c.mean, c.std], [1.0, 9.0, 5.0, 1.5], rtol=1e-12)
        assert c.count == 10

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"min": 2.0, "max": 1.0, "mean": 1.5}, "exceeds its max"),
            ({"mean": 9.0}, "outside"),
            ({"std": -1.0}, "std must be ≥ 0"),
            ({"count": 0}, "count must be ≥ 1"),
            ({"count": 2.5}, "must be an integer"),
            ({"min": float("nan")}, "finite"),
            ({"max": "high"}, "must be a number"),
        ],
    )
    def test_invalid(self, kwargs: dict[str, Any], message: str) -> None:
        base = {"min": 1.0, "max": 2.0, "mean": 1.5, "std": 0.1, "count": 3}
        with pytest.raises(BaselineError, match=message):
            Band(**{**base, **kwargs})

    def test_no_values(self) -> None:
        with pytest.raises(InsufficientDataError):
            Band.from_values([])


class TestProvenance:
    def test_default_created_at_is_utc_now(self) -> None:
        p = Provenance(source="recordings")
        assert p.created_at.endswith("Z")

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"source": "guess"}, "source must be one of"),
            ({"seed": 1.5}, "seed must be an integer"),
            ({"created_at": "yesterday"}, "not ISO-8601"),
            ({"created_at": "2026-12-12T05:00:00"}, "must be in UTC"),
            ({"created_at": "2026-12-12T05:00:00+01:00"}, "must be in UTC"),
        ],
    )
    def test_invalid(self, kwargs: dict[str, Any], message: str) -> None:
        with pytest.raises(BaselineError, match=message):
            Provenance(**{"source": "simulation", **kwargs})

    def test_offset_zero_accepted(self) -> None:
        assert Provenance(source="simulation", created_at="2026-12-12T05:00:00+00:00")


class TestBuildBaseline:
    def test_bands_at_grid_speeds(self) -> None:
        bl = two_speed_baseline()
        b = bl.bands_at(20.0)
        assert b is not None
        assert (b["0.5x"].min, b["0.5x"].max, b["0.5x"].count) == (100.0, 110.0, 3)
        assert_allclose(b["0.5x"].mean, 105.0, rtol=1e-12)
        assert_allclose(b["0.5x"].std, 5.0, rtol=1e-12)
        assert set(b) == {"0.5x", "5fd", "ripple_index"}
        assert bl.grid[0].speed_range_hz == (19.9, 20.1)

    def test_interpolated_between_speeds(self) -> None:
        b = two_speed_baseline().bands_at(25.0)
        assert b is not None
        # 25 Hz is a quarter of the way from 20 to 40 Hz
        assert_allclose([b["0.5x"].min, b["0.5x"].max, b["0.5x"].mean],
                        [0.75 * 100 + 0.25 * 40, 0.75 * 110 + 0.25 * 44,
                         0.75 * 105 + 0.25 * 42], rtol=1e-12)
        assert_allclose([b["5fd"].min, b["5fd"].max], [0.75 * 1.8 + 0.25 * 3.0,
                                                        0.75 * 2.0 + 0.25 * 3.4], rtol=1e-12)

    def test_outside_the_grid_is_none(self) -> None:
        bl = two_speed_baseline()
        assert bl.speed_range_hz == (19.9, 40.2)
        for f in (19.89, 40.21, 10.0, 80.0, float("nan")):
            assert bl.bands_at(f) is None
        with pytest.raises(NoBaselineError, match="outside the baseline's range"):
            bl.require_bands_at(45.0)

    def test_within_measured_speeds_beyond_the_grid_end(self) -> None:
        bl = two_speed_baseline()
        assert bl.bands_at(40.15) == bl.bands_at(40.0)
        assert bl.bands_at(19.95) == bl.bands_at(20.0)

    def test_single_grid_point_covers_its_measured_speeds(self) -> None:
        bl = build_baseline({20.0: [feat(19.9, 100.0, 1.8), feat(20.1, 110.0, 2.0)]},
                            asset="a", sensor="s", provenance=PROV)
        assert bl.bands_at(20.05) == bl.bands_at(20.0)
        assert bl.bands_at(19.9) is not None
        assert bl.bands_at(20.11) is None and bl.bands_at(19.89) is None

    def test_feature_missing_at_one_speed_is_not_interpolated(self) -> None:
        bl = build_baseline(
            {20.0: [Features(20.0, {"0.5x": 1.0, "6fd": 2.0}, 0.0)],
             30.0: [Features(30.0, {"0.5x": 2.0}, 0.0)]},
            asset="a", sensor="s", provenance=PROV)
        b = bl.bands_at(25.0)
        assert b is not None and "6fd" not in b and "0.5x" in b
        assert "6fd" in bl.bands_at(20.0)  # type: ignore[operator]
        assert bl.feature_names == ("0.5x", "ripple_index")

    def test_empty_group(self) -> None:
        with pytest.raises(InsufficientDataError, match="20 Hz"):
            build_baseline({20.0: []}, asset="a", sensor="s", provenance=PROV)

    def test_mislabelled_speed(self) -> None:
        with pytest.raises(BaselineError, match="listed under grid speed 20 Hz"):
            build_baseline({20.0: [feat(30.0, 1.0, 1.0)]}, asset="a", sensor="s",
                           provenance=PROV)

    def test_min_count(self) -> None:
        with pytest.raises(InsufficientDataError, match="fewer than 3"):
            build_baseline({20.0: [feat(20.0, 1.0, 1.0)]}, asset="a", sensor="s",
                           provenance=PROV, min_count=3)


class TestFromRecordings:
    def test_speed_correction_recovers_the_band_at_the_grid_speed(self) -> None:
        # v = 100 - 2 (f - 20) + e with e ⟂ (1, f - 20): the fit is exact
        df = [-0.5, 0.0, 0.5]
        e = [1.0, -2.0, 1.0]
        feats = [feat(20.0 + d, 100.0 - 2.0 * d + r, 2.0) for d, r in zip(df, e, strict=True)]
        bl = baseline_from_features(feats, asset="a", sensor="s", grid_hz=[20.0])
        b = bl.bands_at(20.0)["0.5x"]  # type: ignore[index]
        assert_allclose([b.mean, b.min, b.max, b.std], [100.0, 98.0, 101.0, np.sqrt(6.0)],
                        rtol=1e-9)
        plain = baseline_from_features(feats, asset="a", sensor="s", grid_hz=[20.0],
                                       speed_correction=False).bands_at(20.0)["0.5x"]  # type: ignore[index]
        assert_allclose([plain.mean, plain.min, plain.max, plain.std], [100.0, 98.0, 102.0, 2.0],
                        rtol=1e-12)
        assert bl.provenance.source == "recordings"

    def test_nearest_grid_with_tolerance(self) -> None:
        speeds = [19.6, 20.0, 20.4, 23.7, 24.1, 24.3, 31.0]
        feats = [feat(s, 50.0 + s, 2.0) for s in speeds]
        bl = baseline_from_features(feats, asset="a", sensor="s", grid_hz=[20.0, 24.0, 28.0],
                                    tolerance_hz=0.5, min_count=3)
        assert bl.grid_hz == (20.0, 24.0)
        assert [g.bands["0.5x"].count for g in bl.grid] == [3, 3]
        assert bl.grid[1].speed_range_hz == (23.7, 24.3)
        grouping = bl.metadata["grouping"]
        assert grouping["dropped_crank_hz"] == [31.0]
        assert grouping["skipped_grid_hz"] == [28.0]
        # the feature is exactly linear in speed: the corrected band is a point on the line
        b = bl.bands_at(24.0)["0.5x"]  # type: ignore[index]
        assert_allclose([b.min, b.mean, b.max], [74.0, 74.0, 74.0], rtol=1e-12)

    def test_auto_grid(self) -> None:
        speeds = [18.1, 18.3, 18.2, 22.3, 22.4, 22.5, 26.7, 26.8]
        feats = [feat(s, 100.0, 2.0) for s in speeds]
        bl = baseline_from_features(feats, asset="a", sensor="s", tolerance_hz=0.5, min_count=3)
        assert_allclose(bl.grid_hz, [18.2, 22.4], rtol=1e-12)
        assert bl.metadata["grouping"]["skipped_grid_hz"] == [pytest.approx(26.75)]

    def test_not_enough(self) -> None:
        with pytest.raises(InsufficientDataError, match="no grid speed has 3"):
            baseline_from_features([feat(20.0, 1.0, 1.0)], asset="a", sensor="s")
        with pytest.raises(InsufficientDataError):
            baseline_from_features([], asset="a", sensor="s")

    def test_bad_tolerance(self) -> None:
        with pytest.raises(BaselineError, match="tolerance_hz"):
            baseline_from_features([feat(20.0, 1.0, 1.0)], asset="a", sensor="s",
                                   tolerance_hz=0.0)


def _with_severity() -> Baseline:
    rel = SeverityRelation("misfire", "0.5x", "misfire_fraction", "ratio_to_normal",
                           (SeverityCurve(20.0, (0.72, 1.0), (1.0, 0.0)),))
    bl = two_speed_baseline()
    return Baseline(asset=bl.asset, sensor=bl.sensor, grid=bl.grid, provenance=bl.provenance,
                    metadata={"note": "test"}, severity=SeverityModel(relations=(rel,)))


class TestJson:
    def test_round_trip(self, tmp_path: Path) -> None:
        bl = _with_severity()
        path = tmp_path / "baseline.json"
        bl.save(path)
        back = Baseline.load(path)
        assert back == bl
        assert back.to_dict() == bl.to_dict()
        assert json.loads(path.read_text())["format"] == "iasmon-baseline"

    @pytest.mark.parametrize(
        ("mutate", "message"),
        [
            (lambda d: d.update(format="nope"), r"not a baseline \(format 'nope', expected 'iasmon-baseline'\)"),
            (lambda d: d.update(version=2), "unsupported baseline version 2"),
            (lambda d: d.pop("grid"), "lacks grid"),
            (lambda d: d.update(grid=[]), "no grid point"),
            (lambda d: d.update(grid={}), "must be a list"),
            (lambda d: d.update(asset=""), "asset must be"),
            (lambda d: d["grid"].reverse(), "strictly increasing"),
            (lambda d: d["grid"][0]["bands"]["0.5x"].update(min=200.0), "exceeds its max"),
            (lambda d: d["grid"][0]["bands"]["0.5x"].pop("std"), "band lacks std"),
            (lambda d: d["grid"][1]["bands"].update(x=[1, 2]), "band must be a JSON object"),
            (lambda d: d["grid"][0].update(speed_range_hz=[21.0]), r"\[lo, hi\]"),
            (lambda d: d["provenance"].update(source="oracle"), "source must be one of"),
            (lambda d: d["provenance"].update(created_at="12/12/2026"), "ISO-8601"),
            (lambda d: d["severity"]["relations"][0].update(fault="wear"),
             r"baseline: severity .*fault must be one of"),
        ],
    )
    def test_malformed(self, mutate: Any, message: str) -> None:
        d = _with_severity().to_dict()
        mutate(d)
        with pytest.raises(BaselineError, match=message):
            Baseline.from_dict(d)

    def test_malformed_file(self, tmp_path: Path) -> None:
        bad = tmp_path / "b.json"
        bad.write_text('{"format": "iasmon-baseline", ')
        with pytest.raises(BaselineError, match=r"b\.json.*not valid JSON"):
            Baseline.load(bad)
        bad.write_bytes(b"\xff\xfe\x00binary")
        with pytest.raises(BaselineError, match="not a text"):
            Baseline.load(bad)
        with pytest.raises(BaselineError, match="cannot read"):
            Baseline.load(tmp_path / "missing.json")
        bad.write_text("[1, 2]")
        with pytest.raises(BaselineError, match="must be a JSON object"):
            Baseline.load(bad)

    def test_grid_point_direct(self) -> None:
        with pytest.raises(BaselineError, match="has no bands"):
            GridPoint(crank_hz=20.0, bands={})
