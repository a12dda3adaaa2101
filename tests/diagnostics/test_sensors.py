"""Sensor presets and overrides."""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import SensorConfigError
from diagnostics.sensors import SENSOR_PRESETS, sensor_config


def test_presets_match_the_rig():
    enc = SENSOR_PRESETS["driven-encoder"]
    assert enc.pulses_per_rev == 60 and enc.threshold_v == 3.5 and not enc.adaptive
    assert_allclose(enc.crank_ratio, 47 / 22)
    assert enc.harmonic_limit == 15.0
    pick = SENSOR_PRESETS["flywheel-pickup"]
    assert pick.pulses_per_rev == 86 and pick.threshold_v is None and pick.adaptive
    assert pick.crank_ratio == 1.0


def test_overrides_including_none():
    cfg = sensor_config("driven-encoder", pulses_per_rev=30, threshold_v=None, crank_ratio=2.0)
    assert cfg.pulses_per_rev == 30 and cfg.adaptive and cfg.crank_ratio == 2.0
    assert SENSOR_PRESETS["driven-encoder"].pulses_per_rev == 60  # presets untouched


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"pulses_per_rev": 1}, "pulses_per_rev"),
        ({"pulses_per_rev": 2.5}, "pulses_per_rev"),
        ({"threshold_v": float("nan")}, "threshold_v"),
        ({"hysteresis_v": -0.1}, "hysteresis_v"),
        ({"crank_ratio": 0.0}, "crank_ratio"),
        ({"glitch_fraction": 1.5}, "glitch_fraction"),
        ({"bogus": 1}, "unknown sensor parameter"),
    ],
)
def test_bad_overrides(overrides, match):
    with pytest.raises(SensorConfigError, match=match):
        sensor_config("driven-encoder", **overrides)


def test_unknown_preset():
    with pytest.raises(SensorConfigError, match="known sensors: driven-encoder, flywheel-pickup"):
        sensor_config("tacho")
