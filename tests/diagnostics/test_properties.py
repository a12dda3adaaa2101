"""Property tests (hypothesis): mean speed for any N and speed; invariance to voltage scale."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from diagnostics import Trace, extract, sensor_config
from simulator.encoder import EncoderSpec, synthesize_trace

FS = 102400.0
SETTINGS = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def _trace(n: int, shaft_hz: float, duration_s: float, kind: str, seed: int) -> np.ndarray:
    t = np.arange(0.0, duration_s, 1e-4)
    # steady rotation plus a 0.5 % speed tone at 0.8 orders (not synchronous)
    f_tone = 0.8 * shaft_hz
    angle = 2 * np.pi * shaft_hz * t + 0.005 * shaft_hz / f_tone * np.sin(2 * np.pi * f_tone * t)
    spec = EncoderSpec(name="test", kind=kind, pulses_per_rev=n)
    return synthesize_trace(t, angle, spec, noise_v=0.01, seed=seed)


@SETTINGS
@given(
    n=st.integers(min_value=8, max_value=200),
    pulse_rate=st.floats(min_value=300.0, max_value=8000.0),
    kind=st.sampled_from(["photoelectric", "magnetic"]),
    seed=st.integers(0, 2**16),
)
def test_mean_speed_for_any_pulses_per_rev_and_speed(n, pulse_rate, kind, seed):
    shaft_hz = pulse_rate / n
    duration = max(1.0, 6.0 / shaft_hz, 150.0 / pulse_rate)  # >= 6 revolutions, >= 150 pulses
    v = _trace(n, shaft_hz, duration, kind, seed)
    threshold = 3.5 if kind == "photoelectric" else None
    sensor = sensor_config("driven-encoder", pulses_per_rev=n, threshold_v=threshold,
                           hysteresis_v=0.4 if threshold else None, crank_ratio=1.0)
    result = extract(Trace(v, FS), sensor, components=False)
    assert result.quality.pulses_rejected == 0 and result.quality.pulses_repaired == 0
    # whole revolutions: the 0.8-order tone averages to (almost) nothing
    assert_allclose(result.shaft_hz, shaft_hz, rtol=2e-4)


@SETTINGS
@given(
    scale=st.floats(min_value=1e-3, max_value=1e3),
    offset=st.floats(min_value=-5.0, max_value=5.0),
    sensor_name=st.sampled_from(["driven-encoder", "flywheel-pickup"]),
)
def test_scaling_the_voltage_does_not_change_the_result(scale, offset, sensor_name):
    n = 60 if sensor_name == "driven-encoder" else 86
    kind = "photoelectric" if sensor_name == "driven-encoder" else "magnetic"
    v = _trace(n, 15.0, 4.0, kind, seed=1)
    sensor = sensor_config(sensor_name, threshold_v=None, hysteresis_v=None)  # adaptive level
    base = extract(Trace(v, FS), sensor)
    scaled = extract(Trace((v * scale + offset).astype(np.float32), FS), sensor)
    assert scaled.quality.pulses_used == base.quality.pulses_used
    assert_allclose(scaled.shaft_hz, base.shaft_hz, rtol=1e-9)
    assert_allclose(scaled.ias_deg_s, base.ias_deg_s, rtol=1e-5)
    comps = np.array(list(base.components.values()))
    assert_allclose(list(scaled.components.values()), comps, atol=1e-3 * comps.max())


def test_fixed_threshold_scales_with_the_signal():
    """With a fixed level, scaling the trace and the threshold together changes nothing."""
    v = _trace(60, 15.0, 3.0, "photoelectric", seed=2)
    base = extract(Trace(v, FS), sensor_config("driven-encoder"))
    scaled = extract(
        Trace((v * 0.01).astype(np.float32), FS),
        sensor_config("driven-encoder", threshold_v=0.035, hysteresis_v=0.004),
    )
    assert_allclose(scaled.shaft_hz, base.shaft_hz, rtol=1e-9)
    assert_allclose(scaled.ias_deg_s, base.ias_deg_s, rtol=1e-5)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    data=st.one_of(
        st.binary(min_size=0, max_size=600),
        st.text(max_size=300).map(lambda s: s.encode("utf-8")),
        st.sampled_from([b"RIFF\x00\x00\x00\x00WAVEfmt ", b"\x93NUMPY\x01\x00", b"PK\x03\x04junk",
                         b"TDSm\x00\x00", b"\x89HDF\r\n\x1a\n\x00", b"MATLAB 5.0 MAT-file"]).flatmap(
            lambda head: st.binary(max_size=200).map(lambda tail: head + tail)),
    ),
    rate=st.one_of(st.none(), st.floats(min_value=1.0, max_value=1e6)),
)
def test_arbitrary_bytes_never_crash_the_reader(data, rate):
    """An upload is a Trace or a DiagnosticsError with a message - never anything else."""
    from diagnostics import read_trace
    from diagnostics.errors import DiagnosticsError

    try:
        trace = read_trace(data, sample_rate_hz=rate)
    except DiagnosticsError as exc:
        assert str(exc)
    else:
        assert trace.voltage.ndim == 1 and trace.sample_rate_hz > 0
