"""Interference on the pickup: mains hum and ignition spikes leave the components within target.

Truth: :mod:`tests.diagnostics.real_signals` builds the pickup voltage in closed
form (Faraday: ``Phi0 N theta' sin(N theta)``) with exact component amplitudes,
and adds hum and spikes in closed form. Targets (issue 10): components >= 10
deg/s within 1 %, 2-10 deg/s within 5 %, absent ones < 0.2 deg/s, mean speed
within 1e-4.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics import Trace, extract, prefilter, pulses, sensor_config
from diagnostics.prefilter import Interference, mains_interference, pitch_means
from diagnostics.pulses import detect_pulses
from tests.diagnostics.real_signals import MIX, pickup_trace
from tests.diagnostics.signals import FS, check_targets, component_trace

PICKUP = sensor_config("flywheel-pickup")


def _assert_targets(trace, truth, crank_hz):
    r = extract(trace, PICKUP)
    worst = check_targets(r.components, truth)
    assert worst["strong"] < 0.01, r.components
    assert worst["weak"] < 0.05, r.components
    assert worst["absent"] < 0.2, r.components
    assert abs(r.crank_hz / crank_hz - 1) < 1e-4
    return r


class TestMainsHum:
    @pytest.mark.parametrize(
        ("rpm", "hum_v", "mains_hz"),
        [(1500.0, 0.3, 50.0), (1200.0, 0.3, 50.0), (750.0, 0.02, 50.0), (1200.0, 0.3, 60.0),
         (750.0, 0.3, 50.0)],  # the last: hum a quarter of the idle pickup's 1.25 V
    )
    def test_components_within_target(self, rpm, hum_v, mains_hz):
        """Issue 10: today a fake 2x of 50.6 deg/s at 1500 rpm, 2.5x 65 for 10.5 at 1200."""
        trace, truth = pickup_trace(rpm / 60, MIX, duration_s=10.0, hum_v=hum_v,
                                    hum_hz=mains_hz, noise_v=0.002)
        r = _assert_targets(trace, truth, rpm / 60)
        assert "mains-interference" not in r.quality.flags  # nothing left to flag

    def test_hum_with_harmonics(self):
        trace, truth = pickup_trace(25.0, MIX, duration_s=10.0, hum_v=0.3,
                                    hum_harmonics=((2, 0.05), (3, 0.08), (5, 0.03)),
                                    noise_v=0.002)
        _assert_targets(trace, truth, 25.0)

    def test_hum_amplitude_is_measured(self):
        trace, _ = pickup_trace(25.0, MIX, duration_s=10.0, hum_v=0.3, noise_v=0.002)
        hum = detect_pulses(trace, PICKUP).interference
        assert isinstance(hum, Interference)
        assert hum.mains_hz == 50.0
        assert_allclose(hum.hum_v, 0.3 * np.sinc(50.0 / (86 * 25.0)), rtol=0.01)


class TestIgnitionSpikes:
    @pytest.mark.parametrize("offset_rad", [0.0, 0.01, 0.03])
    @pytest.mark.parametrize("rpm", [1500.0, 1200.0])
    def test_no_fake_orders(self, rpm, offset_rad):
        """2 V ringing spikes at the two firing angles (issue 10: fake 2x 0.42 deg/s)."""
        trace, truth = pickup_trace(rpm / 60, MIX, duration_s=10.0, spike_v=2.0,
                                    spike_offset_rad=offset_rad, noise_v=0.002)
        r = _assert_targets(trace, truth, rpm / 60)
        assert r.components["2x"] < 0.05


class TestMainsFlag:
    """Mains-locked content that the chain cannot remove is flagged ``mains-interference``."""

    def test_encoder_with_hum_is_flagged(self):
        """The photoelectric encoder is not filtered: 0.3 V of hum moves its edges."""
        trace, _ = component_trace("driven-encoder", 25.0, (("0.5x", 100.0, 0.3),),
                                   duration_s=6.0, noise_v=0.01)
        t = np.arange(trace.voltage.size) / FS
        v = trace.voltage + (0.3 * np.sin(2 * np.pi * 50.0 * t)).astype(np.float32)
        r = extract(Trace(v, FS), sensor_config("driven-encoder"))
        assert "mains-interference" in r.quality.flags
        # the flag is right: 50 Hz is 2x at 25 Hz crank, and 2x is absent in the truth
        assert r.components["2x"] > 0.2

    def test_clean_encoder_is_not_flagged(self):
        trace, _ = component_trace("driven-encoder", 25.0, (("0.5x", 100.0, 0.3),),
                                   duration_s=6.0, noise_v=0.01)
        r = extract(trace, sensor_config("driven-encoder"))
        assert "mains-interference" not in r.quality.flags

    def test_predicted_error_matches_a_closed_form(self):
        """A 1 mV line at 50 Hz, slope 1 V/sample, 1000 pulses/s: 2 pi f a / slope of a pulse."""
        fs, rate, n = 102400.0, 1000.0, 60
        edges = np.arange(20001) * (fs / rate)
        mid = 0.5 * (edges[:-1] + edges[1:]) / fs
        means = 1e-3 * np.cos(2 * np.pi * 50.0 * mid)
        hum = mains_interference(means, edges, fs, 1.0, n, filtered=False)
        assert hum is not None and hum.mains_hz == 50.0
        assert_allclose(hum.hum_v, 1e-3, rtol=1e-3)
        expected = (360.0 / n) * rate * 2 * np.pi * 50.0 * 1e-3 / (1.0 * fs)
        assert_allclose(hum.error_deg_s, expected, rtol=1e-3)


class TestPitchMeans:
    def test_trigger_sums_give_the_integrals_of_a_full_pass(self):
        """Edges re-inserted where teeth are missing are summed from the edge before."""
        trace, _ = pickup_trace(20.0, MIX, duration_s=4.0, noise_v=0.01)
        v = trace.voltage.copy()
        per = FS / (86 * 20.0)
        for k in range(5, int(v.size / per) - 5, 40):  # every 40th tooth too weak to trigger
            v[int((k + 0.1) * per): int((k + 0.9) * per)] *= 0.1
        seen_at: dict[str, object] = {}
        clean = prefilter.clean_edges

        def spy(x, edges, repaired, *args, **kwargs):
            seen_at.update(edges=edges, seen=kwargs["seen"])
            return clean(x, edges, repaired, *args, **kwargs)

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(pulses.prefilter, "clean_edges", spy)
            pt = detect_pulses(Trace(v, FS), PICKUP)
        edges, seen = seen_at["edges"], seen_at["seen"]
        assert pt.pulses_repaired > 50 and np.isnan(seen.prefix).sum() == pt.pulses_repaired
        with_seen = prefilter._integral_at(v, edges, seen)[0]
        full = prefilter._integral_at(v, edges)[0]
        assert_allclose(np.diff(with_seen), np.diff(full), rtol=0, atol=3e-5)  # V*samples

    def test_linear_signal_exact(self):
        """The mean of a ramp over [a, b] is its value at (a + b) / 2, for fractional a, b."""
        x = (0.25 + 0.01 * np.arange(1000)).astype(np.float64)
        edges = np.array([3.3, 40.7, 41.2, 99.9, 500.05])
        assert_allclose(pitch_means(x, edges), 0.25 + 0.01 * 0.5 * (edges[:-1] + edges[1:]),
                        rtol=1e-12)

    def test_full_periods_of_a_sine_average_to_zero(self):
        p = 47.6
        s = np.arange(5000)
        x = np.sin(2 * np.pi * s / p)
        edges = 3.1 + p * np.arange(100)
        assert np.max(np.abs(pitch_means(x, edges))) < 2e-3  # linear interpolation of 48 samples
