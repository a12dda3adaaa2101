"""Tests of diagnostics.hints against closed-form pulse rates.

A trace measures pulses per second: ``P = f_crank * N / r`` for a sensor of ``N`` pulses per revolution on a
shaft turning at ``f_crank / r``. Read at a rate ``k`` times too low, every period is ``k`` times too long,
so the speed reads ``f / k``; read as another sensor (``N'``, ``r'``), it reads ``P r' / N'``.
"""

from __future__ import annotations

import re

import pytest

from diagnostics.hints import REFERENCE_RATE_HZ, SensorReading, input_hints

ENC = SensorReading("driven-encoder", 60, 47 / 22)
FLY = SensorReading("flywheel-pickup", 86, 1.0)
RANGE = (19.9, 40.2)


def _codes(hints: tuple[tuple[str, str], ...]) -> list[str]:
    return [c for c, _ in hints]


def _speed(sentence: str, pattern: str) -> float:
    m = re.search(pattern, sentence)
    assert m is not None, sentence
    return float(m.group(1))


class TestSampleRate:
    @pytest.mark.parametrize("true_rate,declared", [(102400.0, 51200.0), (204800.0, 102400.0), (102400.0, 204800.0)])
    def test_the_true_rate_is_named_with_the_true_speed(self, true_rate: float, declared: float) -> None:
        true_crank = 25.0
        read = true_crank * declared / true_rate  # the periods scale with the declared rate
        hints = input_hints(crank_hz=read, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=declared,
                            speed_range_hz=RANGE, rate_from_file=True)
        (sentence,) = [s for c, s in hints if c == "suspect-sample-rate"]
        assert f"read at {true_rate / 1000:.4g} kHz instead of {declared / 1000:.4g} kHz" in sentence
        assert _speed(sentence, r"it would be ([\d.]+) Hz") == pytest.approx(true_crank, rel=1e-3)
        assert "the file's header is likely wrong" in sentence
        assert "low-sample-rate" not in _codes(hints)  # a rate suspected wrong has no cost to state

    def test_inside_the_range_no_rate_or_sensor_hint(self) -> None:
        hints = input_hints(crank_hz=25.0, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=102400.0,
                            speed_range_hz=RANGE, others=(FLY,))
        assert hints == ()

    def test_no_baseline_no_range_hint(self) -> None:
        assert input_hints(crank_hz=5.0, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=102400.0,
                           speed_range_hz=None, others=(FLY,)) == ()


class TestSensorSwap:
    def test_driven_encoder_read_as_the_flywheel_pickup(self) -> None:
        true_crank = 24.0
        pulse_rate = true_crank / ENC.crank_ratio * ENC.pulses_per_rev
        read = pulse_rate * FLY.crank_ratio / FLY.pulses_per_rev  # 7.84 Hz
        assert read == pytest.approx(7.8377, abs=1e-3)
        hints = input_hints(crank_hz=read, pulses_per_rev=86, crank_ratio=1.0, sample_rate_hz=102400.0,
                            speed_range_hz=RANGE, others=(ENC, FLY))
        (sentence,) = [s for c, s in hints if c == "suspect-sensor"]
        assert _speed(sentence, r"give ([\d.]+) Hz, inside") == pytest.approx(true_crank, rel=1e-3)
        assert "upload it as 'driven-encoder'" in sentence
        assert f"{pulse_rate:.4g} pulses/s" in sentence

    def test_the_pulse_shape_is_quoted_where_it_fits(self) -> None:
        enc = SensorReading("enc", 60, 47 / 22, bipolar=False)
        read = 24.0 / enc.crank_ratio * enc.pulses_per_rev / 86
        unipolar = input_hints(crank_hz=read, pulses_per_rev=86, crank_ratio=1.0, sample_rate_hz=102400.0,
                               speed_range_hz=RANGE, others=(enc,), signal_min_v=0.03)
        assert "swings one way only, as a photoelectric sensor's does (lowest sample 0.03 V)" in unipolar[0][1]
        bipolar = input_hints(crank_hz=read, pulses_per_rev=86, crank_ratio=1.0, sample_rate_hz=102400.0,
                              speed_range_hz=RANGE, others=(enc,), signal_min_v=-1.5)
        assert "swings" not in bipolar[0][1]  # a bipolar trace is no evidence for the encoder

    def test_the_flywheel_pickup_read_as_the_encoder(self) -> None:
        true_crank = 30.0
        read = true_crank * FLY.pulses_per_rev / FLY.crank_ratio * ENC.crank_ratio / ENC.pulses_per_rev
        hints = input_hints(crank_hz=read, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=102400.0,
                            speed_range_hz=RANGE, others=(FLY,))
        assert read == pytest.approx(91.9, abs=0.05)  # 30 * 86 * (47/22) / 60: far above the range
        (sentence,) = [s for c, s in hints if c == "suspect-sensor"]
        assert _speed(sentence, r"give ([\d.]+) Hz, inside") == pytest.approx(true_crank, rel=1e-3)


class TestLowRate:
    def test_25_6_khz_costs_four_times_the_timing_resolution(self) -> None:
        crank = 28.0
        hints = input_hints(crank_hz=crank, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=25600.0,
                            speed_range_hz=RANGE)
        assert _codes(hints) == ["low-sample-rate"]
        sentence = hints[0][1]
        period_us = 1e6 / (crank / (47 / 22) * 60)  # 1271.7 us
        share = 100 * (1e6 / 25600) / period_us  # 3.07 %
        assert f"one sample is 39.1 µs, {share:.2g} % of the {period_us:.4g} µs pulse period" in sentence
        assert "(4 times the reference's 9.77 µs)" in sentence

    @pytest.mark.parametrize("rate", [REFERENCE_RATE_HZ, 204800.0])
    def test_the_reference_rate_and_above_are_fine(self, rate: float) -> None:
        assert input_hints(crank_hz=28.0, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=rate,
                           speed_range_hz=RANGE) == ()
