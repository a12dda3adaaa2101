"""Tests of diagnostics.features: the feature vector, its validation and JSON form."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import FeatureError
from diagnostics.features import (
    COMPONENT_LABELS,
    RIPPLE_FEATURE,
    Features,
    features_from_extraction,
    features_from_ias,
)
from diagnostics.ripple import ripple_index
from tests.diagnostics import _signals as S


def _features() -> Features:
    return Features(crank_hz=20.5, components={"0.5x": 110.7, "5fd": 1.85, "1x": 0.0},
                    ripple_index=-0.0012)


class TestLabels:
    def test_component_labels(self) -> None:
        assert COMPONENT_LABELS == (
            "0.5x", "1x", "1.5x", "2x", "2.5x", "3x", "3.5x", "4x", "4.5x", "5x",
            "1fd", "2fd", "3fd", "4fd", "5fd", "6fd", "7fd", "8fd", "9fd", "10fd")


class TestFeatures:
    def test_values_and_value(self) -> None:
        f = _features()
        assert f.values() == {"0.5x": 110.7, "5fd": 1.85, "1x": 0.0, RIPPLE_FEATURE: -0.0012}
        assert f.value("5fd") == 1.85
        assert f.value(RIPPLE_FEATURE) == -0.0012
        with pytest.raises(FeatureError, match="'3fd' is not in"):
            f.value("3fd")

    def test_numpy_scalars_become_floats(self) -> None:
        f = Features(crank_hz=np.float32(20.0), components={"0.5x": np.float64(3.0)},  # type: ignore[arg-type]
                     ripple_index=np.float32(0.5))  # type: ignore[arg-type]
        assert type(f.crank_hz) is float and type(f.components["0.5x"]) is float
        json.dumps(f.to_dict())

    def test_json_round_trip(self) -> None:
        f = _features()
        assert Features.from_json(f.to_json()) == f
        assert Features.from_dict(json.loads(json.dumps(f.to_dict()))) == f

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"crank_hz": 0.0}, "crank_hz must be positive"),
            ({"crank_hz": float("nan")}, "crank_hz must be finite"),
            ({"crank_hz": "fast"}, "crank_hz must be a number"),
            ({"components": {"half": 1.0}}, "label 'half'"),
            ({"components": {"5fd": -1.0}}, "must be ≥ 0"),
            ({"components": {"5fd": float("inf")}}, "must be finite"),
            ({"components": {"5fd": True}}, "must be a number"),
            ({"components": [1.0, 2.0]}, "must be a mapping"),
            ({"ripple_index": None}, "ripple_index must be a number"),
            ({"duration_s": 0.0}, "duration_s must be positive"),
            ({"duration_s": float("nan")}, "duration_s must be finite"),
        ],
    )
    def test_bad_values(self, kwargs: dict, message: str) -> None:
        base = {"crank_hz": 20.0, "components": {"0.5x": 1.0}, "ripple_index": 0.0}
        with pytest.raises(FeatureError, match=message):
            Features(**{**base, **kwargs})

    def test_from_dict_missing_key(self) -> None:
        with pytest.raises(FeatureError, match="lack ripple_index"):
            Features.from_dict({"crank_hz": 20.0, "components": {}})

    def test_from_dict_not_object(self) -> None:
        with pytest.raises(FeatureError, match="JSON object"):
            Features.from_dict([1, 2])

    def test_from_json_invalid(self) -> None:
        with pytest.raises(FeatureError, match="not valid JSON"):
            Features.from_json("{crank")


class TestFromIas:
    def test_ripple_is_the_ripple_index_of_the_ias(self) -> None:
        f, fs = 25.0, 5000.0
        x = S.ias(f, fs, 4.0, burst_deg_s=3.0)
        comps = {"0.5x": 110.0, "5fd": 1.85}
        feats = features_from_ias(f, comps, x, fs, ripple_max_hz=60 * f)
        assert feats.components == comps
        assert feats.crank_hz == f
        assert_allclose(feats.ripple_index, ripple_index(x, fs, f, max_hz=60 * f),
                        rtol=1e-12)
        assert feats.ripple_index > 0.005
        assert feats.duration_s == pytest.approx(x.size / fs) and 3.9 < feats.duration_s <= 4.0
        assert Features.from_dict(feats.to_dict()) == feats

    def test_from_extraction_like_object(self) -> None:
        f, fs = 25.0, 5000.0
        x = S.ias(f, fs, 4.0)
        ext = SimpleNamespace(crank_hz=f, components={"0.5x": 110.0}, ias_deg_s=x,
                              ias_sample_rate_hz=fs)
        feats = features_from_extraction(ext)
        assert feats == features_from_ias(f, {"0.5x": 110.0}, x, fs)

    def test_ripple_band_is_not_cut_at_the_harmonic_limit(self) -> None:
        # the extraction's N/4 limit (quality.harmonic_limit_hz) is for amplitudes; the
        # ripple band runs to 0.9 Nyquist unless asked otherwise
        f, fs = 25.0, 5000.0
        x = S.ias(f, fs, 4.0, burst_deg_s=3.0)
        ext = SimpleNamespace(crank_hz=f, components={}, ias_deg_s=x, ias_sample_rate_hz=fs,
                              quality=SimpleNamespace(harmonic_limit_hz=7.02 * f))
        assert features_from_extraction(ext) == features_from_ias(f, {}, x, fs)
        assert features_from_extraction(ext, ripple_max_hz=12 * f) == features_from_ias(
            f, {}, x, fs, ripple_max_hz=12 * f)


def test_steady_shaft_has_zero_ripple_and_no_sidebands():
    """A shaft turning at constant speed: no waveform to measure ripple at, no sidebands."""
    import numpy as np

    from diagnostics.features import features_from_ias

    ias = np.full(20_000, 1800.0)
    f = features_from_ias(20.0, {"0.5x": 0.0}, ias, 1000.0)
    assert f.ripple_index == 0.0
    assert f.indices["sideband_index"] == 0.0
