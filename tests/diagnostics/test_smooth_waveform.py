"""Tests of diagnostics.ripple.smooth_waveform on IAS of closed-form content.

Truths: a tone inside the smooth band (0.25 order to the cutoff) passes
unchanged and a tone above it is removed, so that in the analysed span the
waveform is the in-band tone plus the record's straight line; the extrema of a
cosine are where its phase is a whole turn (maxima) or a half turn (minima);
with the analysis grid equal to the input grid, :func:`ripple_measures` counts
the same extrema and the same fluctuation RMS (one smooth-waveform definition).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import FeatureError
from diagnostics.ripple import EDGE_REV, ripple_measures, smooth_waveform

FS, F = 4000.0, 20.0  # sample rate, crank speed, Hz (200 samples per revolution)


def _tones(seconds: float = 6.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IAS = ramp + 80 cos(order 1.5) + 15 sin(order 12); returns (t, ias, in-band part)."""
    t = np.arange(int(seconds * FS)) / FS
    ramp = 3000.0 + 25.0 * t
    low = 80.0 * np.cos(2 * np.pi * 1.5 * F * t)
    high = 15.0 * np.sin(2 * np.pi * 12.0 * F * t)
    return t, ramp + low + high, ramp + low


class TestSmoothWaveform:
    def test_in_band_tone_passes_and_high_tone_goes(self) -> None:
        t, ias, expected = _tones()
        w = smooth_waveform(ias, FS, F, cutoff_order=7.0)
        edge = round(EDGE_REV * FS / F)
        core = slice(edge, t.size - edge)
        # rtol 0: the line, the in-band tone's amplitude 80 °/s; 0.2 °/s allows the filter's ringing
        assert_allclose(w.smooth_deg_s[core], expected[core], rtol=0, atol=0.2)
        assert_allclose(w.rms_deg_s, 80.0 / np.sqrt(2.0), rtol=2e-3)
        assert w.cutoff_order == 7.0

    def test_extrema_are_the_cosines(self) -> None:
        t, ias, _ = _tones()
        w = smooth_waveform(ias, FS, F, cutoff_order=7.0)
        cycles = 1.5 * F * t
        # maxima at whole turns of the order-1.5 tone, minima at half turns (within one sample)
        step = 1.5 * F / FS
        assert np.all(np.abs(cycles[w.peaks] - np.round(cycles[w.peaks])) <= step)
        assert np.all(np.abs(cycles[w.troughs] - 0.5 - np.floor(cycles[w.troughs])) <= step)
        edge_s = EDGE_REV / F
        inner = (t.size / FS - 2 * edge_s) * 1.5 * F  # turns of the tone between the edges
        assert abs(w.peaks.size - inner) <= 1 and abs(w.troughs.size - inner) <= 1
        assert w.peaks.min() >= round(EDGE_REV * FS / F)

    def test_same_extrema_and_rms_as_the_ripple_index(self) -> None:
        """On the input grid (max_hz chosen so), ripple_measures sees the same waveform."""
        _, ias, _ = _tones()
        w = smooth_waveform(ias, FS, F, cutoff_order=7.0)
        m = ripple_measures(ias, FS, F, cutoff_order=7.0, max_hz=0.42 * FS)
        assert m.analysis_rate_hz == FS
        assert m.extrema_count == w.peaks.size + w.troughs.size
        assert_allclose(m.fluctuation_rms_deg_s, w.rms_deg_s, rtol=1e-12)

    def test_short_record_has_no_extrema(self) -> None:
        t = np.arange(int(0.5 * FS)) / FS  # 10 revolutions: nothing between the 8-revolution edges
        w = smooth_waveform(3000.0 + 50.0 * np.cos(2 * np.pi * F * t), FS, F, cutoff_order=7.0)
        assert w.peaks.size == w.troughs.size == 0 and w.smooth_deg_s.shape == t.shape

    def test_constant_speed_has_no_extrema(self) -> None:
        w = smooth_waveform(np.full(24000, 3000.0), FS, F, cutoff_order=7.0)
        assert w.peaks.size == 0 and w.rms_deg_s == 0.0
        assert_allclose(w.smooth_deg_s, 3000.0, rtol=1e-12)

    @pytest.mark.parametrize(("ias", "kwargs", "match"), [
        (np.array([1.0, np.nan, 2.0]), {}, "NaN"),
        (np.ones((3, 3)), {}, "1-D"),
        (np.ones(100), {"cutoff_order": 0.0}, "cutoff_order"),
        (np.ones(100), {"crank_hz": -1.0}, "crank_hz"),
    ])
    def test_bad_input_is_a_feature_error(self, ias: np.ndarray, kwargs: dict[str, float], match: str) -> None:
        args = {"sample_rate_hz": FS, "crank_hz": F, "cutoff_order": 7.0, **kwargs}
        with pytest.raises(FeatureError, match=match):
            smooth_waveform(ias, **args)
