"""The published plain forms stay byte-identical, and read back to the same object.

Truth: the texts under ``tests/plain_golden/``, written from each example of
:mod:`tests.plain_examples` by the hand-written ``to_dict`` / ``to_json`` methods as they were
before the classes moved onto the shared codec (stored baselines, parameter files, job
parameters and ``--json`` outputs are read by other programs and by older copies of this one);
for the reading side, the example object itself.
"""

from __future__ import annotations

import json
import math

import pytest

from tests.plain_examples import EXAMPLES, GOLDEN, text

#: Examples whose class reads its plain form back (the rest are one-way reports).
READ_BACK = ("grid_point.json", "grid_point_unset_range.json", "baseline.json", "baseline_plain.json",
             "features.json", "imperfections.json", "parameters.json", "hole_calibration.json",
             "severity_model.json", "rule_config.json", "margin.json", "diagnosis.json")


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_same_text_as_before(name: str) -> None:
    assert text(name) == (GOLDEN / name).read_text(encoding="utf-8")


@pytest.mark.parametrize("name", READ_BACK)
def test_stored_text_reads_back_to_the_example(name: str) -> None:
    build, _ = EXAMPLES[name]
    obj = build()
    stored = (GOLDEN / name).read_text(encoding="utf-8")
    back = type(obj).from_dict(json.loads(stored))
    assert back == obj


def test_every_stored_text_is_an_example() -> None:
    assert sorted(p.name for p in GOLDEN.glob("*.json")) == sorted(EXAMPLES)


class TestOlderForms:
    """Forms written by older versions, which the readers still accept."""

    def test_hole_calibration_without_std_error_or_revolutions(self) -> None:
        from diagnostics.calibration import HoleCalibration
        spacing = [math.pi / 2] * 4
        got = HoleCalibration.from_dict({"format": "iasmon-hole-calibration/1", "pulses_per_rev": 4,
                                         "spacing_rad": spacing})
        assert got == HoleCalibration(4, tuple(spacing), (0.0,) * 4, 0)

    def test_hole_calibration_needs_its_format(self) -> None:
        from diagnostics.calibration import HoleCalibration
        from diagnostics.errors import CalibrationError
        with pytest.raises(CalibrationError, match="not a hole calibration"):
            HoleCalibration.from_dict({"pulses_per_rev": 4, "spacing_rad": [math.pi / 2] * 4})

    def test_severity_model_nested_without_format_version_or_relations(self) -> None:
        from diagnostics import SeverityModel
        assert SeverityModel.from_dict({"metadata": {"seed": 1}}) == SeverityModel(metadata={"seed": 1})

    def test_no_imperfections_are_the_defaults(self) -> None:
        from simulator import Imperfections
        assert Imperfections.from_dict(None) == Imperfections()

    def test_grid_point_without_speed_range(self) -> None:
        from diagnostics.baseline import GridPoint
        plain = json.loads((GOLDEN / "grid_point.json").read_text())
        del plain["speed_range_hz"]
        got = GridPoint.from_dict(plain)
        assert got.speed_range_hz == (20.0, 20.0) and list(got.bands) == ["0.5x", "5fd"]

    def test_baseline_without_optional_parts(self) -> None:
        from diagnostics import Baseline
        plain = json.loads((GOLDEN / "baseline_plain.json").read_text())
        for key in ("metadata", "severity", "record_s", "encoder_calibration"):
            del plain[key]
        got = Baseline.from_dict(plain)
        assert got.severity is None and got.metadata == {} and got.record_s == 10.0  # the legacy duration_s
