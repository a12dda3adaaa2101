"""Spectrum and tone amplitudes on synthetic tones (closed-form truth)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import InvalidArgumentError, InvalidTraceError, RecordTooShortError
from diagnostics.spectrum import _condition, amplitude_spectrum, tone_amplitudes


def tone(t, amp, f, phase=0.0):
    return amp * np.cos(2 * np.pi * f * t + phase)


class TestAmplitudeSpectrum:
    def test_on_bin_tone_reads_its_amplitude(self):
        fs, n = 1000.0, 4000
        t = np.arange(n) / fs
        f, a = amplitude_spectrum(3.0 + tone(t, 7.5, 50.0, 0.4), fs)
        assert_allclose(f[200], 50.0)
        assert_allclose(a[200], 7.5, rtol=1e-12)
        assert_allclose(a[0], 3.0, rtol=1e-12)

    def test_flattop_half_bin_within_0p12_percent(self):
        fs, n = 1000.0, 4000
        t = np.arange(n) / fs
        _, a = amplitude_spectrum(tone(t, 2.0, 50.125), fs, window="flattop")
        assert_allclose(a.max(), 2.0, rtol=1.2e-3)

    def test_bad_window(self):
        with pytest.raises(InvalidArgumentError, match="window"):
            amplitude_spectrum(np.ones(16), 10.0, window="no-such-window")


class TestToneAmplitudes:
    @pytest.mark.parametrize("offset_bins", [0.0, 0.5, 0.25, 0.37])
    def test_single_tone_on_and_off_bin(self, offset_bins):
        fs, n = 10000.0, 30000  # 3 s, bins of 1/3 Hz
        t = np.arange(n) / fs
        f0 = (30 + offset_bins) / 3.0
        x = 3000.0 + tone(t, 12.0, f0, 1.0)
        assert_allclose(tone_amplitudes(x, fs, [f0]), [12.0], rtol=1e-9)

    def test_many_tones_jointly_with_drift(self):
        fs = 2000.0
        t = np.arange(int(20 * fs)) / fs
        rng = np.random.default_rng(0)
        freqs = rng.uniform(1.0, 300.0, 25)
        amps = rng.uniform(0.5, 100.0, 25)
        phases = rng.uniform(0, 6.3, 25)
        x = 7200.0 + 3.0 * t + sum(
            tone(t, a, f, p) for a, f, p in zip(amps, freqs, phases, strict=True)
        )
        assert_allclose(tone_amplitudes(x, fs, freqs), amps, rtol=1e-7)

    def test_close_tones_in_a_short_record(self):
        """0.5x and 1fd at 20 Hz are 0.64 Hz apart: resolved in 3 s (about 2 cycles apart)."""
        fs = 10000.0
        t = np.arange(int(3.0 * fs)) / fs
        f_crank = 20.0
        freqs = [0.5 * f_crank, f_crank * 22 / 47]
        x = tone(t, 100.0, freqs[0], 0.2) + tone(t, 2.0, freqs[1], 1.0)
        assert_allclose(tone_amplitudes(x, fs, freqs), [100.0, 2.0], rtol=1e-6)

    def test_unmodelled_tone_leaks_little(self):
        """A tone 6 cycles per record away that is not requested: Hann side lobes < 0.5 %."""
        fs = 1000.0
        t = np.arange(10000) / fs  # 10 s
        x = tone(t, 10.0, 20.0) + tone(t, 10.0, 20.6)
        assert_allclose(tone_amplitudes(x, fs, [20.0]), [10.0], rtol=5e-3)

    def test_absent_tone_reads_noise_level(self):
        fs = 1000.0
        t = np.arange(40000) / fs
        rng = np.random.default_rng(1)
        x = tone(t, 50.0, 10.0) + rng.normal(0, 1.0, t.size)
        a = tone_amplitudes(x, fs, [10.0, 37.3])
        assert_allclose(a[0], 50.0, rtol=2e-3)
        assert a[1] < 0.05  # ~ sqrt(2 * 1.5 / N) = 0.009 expected

    def test_repeated_frequencies(self):
        fs = 100.0
        t = np.arange(1000) / fs
        a = tone_amplitudes(tone(t, 1.0, 5.0), fs, [5.0, 5.0])
        assert_allclose(a, [1.0, 1.0], rtol=1e-9)

    def test_empty_frequency_list(self):
        assert tone_amplitudes(np.ones(10), 10.0, []).shape == (0,)

    @pytest.mark.parametrize("bad", [0.0, -1.0, 50.0, 70.0, np.nan])
    def test_frequency_out_of_range(self, bad):
        with pytest.raises(InvalidArgumentError, match="Nyquist"):
            tone_amplitudes(np.ones(100), 100.0, [bad])

    def test_unresolvable_tones(self):
        fs = 100.0
        t = np.arange(50) / fs
        with pytest.raises(RecordTooShortError):
            tone_amplitudes(tone(t, 1.0, 5.0), fs, [5.0, 5.0 + 1e-9])

    @pytest.mark.parametrize(
        "signal", [np.ones(3), np.ones((4, 4)), np.array([1.0, np.nan, 2.0, 3.0, 4.0]), ["a"] * 8]
    )
    def test_bad_signal(self, signal):
        with pytest.raises(InvalidTraceError):
            tone_amplitudes(signal, 10.0, [1.0])

    def test_bad_rate(self):
        with pytest.raises(InvalidArgumentError, match="sample_rate_hz"):
            tone_amplitudes(np.ones(10), 0.0, [1.0])


def test_condition_bound_holds_and_hands_ill_conditioned_matrices_to_the_svd():
    """Gershgorin's bound is never below the true condition number; past 3 the SVD's number is used
    (so the singularity check reads it exactly where it matters)."""
    rng = np.random.default_rng(3)
    for coupling in (0.0, 1e-4, 0.01, 0.1, 0.3, 0.6, 0.99, 1.0 - 1e-12):
        a = np.eye(12)
        off = coupling * rng.uniform(-1.0, 1.0, (12, 12)) / 11.0
        a += np.triu(off, 1) + np.triu(off, 1).T
        exact = float(np.linalg.cond(a))
        got = _condition(a)
        assert got >= exact * (1.0 - 1e-12)
        if got > 3.0:
            assert got == exact
    near = np.array([[1.0, 1.0 - 1e-13], [1.0 - 1e-13, 1.0]])
    assert _condition(near) == float(np.linalg.cond(near)) > 1e10
