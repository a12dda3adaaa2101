"""Elapsed-time IAS, its anti-aliasing filter, resampling and the timing-noise estimate."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from diagnostics.errors import NoPulsesError
from diagnostics.ias import (
    PASS_EDGE,
    STOP_EDGE,
    elapsed_time_ias,
    ias_filter,
    resample_ias,
    timing_noise_s,
)


def test_filter_undoes_the_elapsed_time_average():
    nu, resp = signal.freqz(ias_filter(), worN=np.linspace(0, 0.5, 1001), fs=1.0)
    passband = nu <= PASS_EDGE
    assert_allclose(np.abs(resp[passband]) * np.sinc(nu[passband]), 1.0, atol=2e-4)
    assert_allclose(np.abs(resp[0]), 1.0, rtol=1e-12)  # the mean speed passes exactly
    assert np.all(np.abs(resp[nu >= STOP_EDGE]) < 1e-3)


def edges_of(shaft_hz, n, duration_s, tone_deg_s=0.0, tone_hz=1.0):
    """Exact edge instants of a shaft with a speed tone (solve theta(t) = 2 pi k / N)."""
    t = np.linspace(0.0, duration_s, int(duration_s * 20000) + 1)
    theta = 2 * np.pi * shaft_hz * t + np.deg2rad(tone_deg_s) / (2 * np.pi * tone_hz) * np.sin(
        2 * np.pi * tone_hz * t
    )
    k = np.arange(np.ceil(theta[0] * n / (2 * np.pi)), np.floor(theta[-1] * n / (2 * np.pi)))
    return np.interp(2 * np.pi * k / n, theta, t)


def test_resampled_ias_follows_a_fast_tone():
    """A tone at 0.178 cycles per pulse (5x on the driven shaft): 1 % in gain, no delay."""
    n, shaft = 60, 10.0
    tone_hz = 0.178 * n * shaft
    edges = edges_of(shaft, n, 4.0, tone_deg_s=20.0, tone_hz=tone_hz)
    series = resample_ias(edges, elapsed_time_ias(edges, 2 * np.pi / n))
    t = series.time_s
    ref_c, ref_s = np.cos(2 * np.pi * tone_hz * t), np.sin(2 * np.pi * tone_hz * t)
    x = series.deg_s - 360 * shaft
    a = 2 * np.mean(x * ref_c)
    b = 2 * np.mean(x * ref_s)
    assert_allclose(np.hypot(a, b), 20.0, rtol=2e-3)
    assert abs(b) < 0.05  # phase error below 2.5 mrad: no delay
    assert_allclose(series.sample_rate_hz, n * shaft, rtol=1e-3)


def test_timing_noise_estimate():
    rng = np.random.default_rng(4)
    n, shaft, sigma = 60, 10.0, 2e-6
    edges = edges_of(shaft, n, 20.0, tone_deg_s=50.0, tone_hz=7.0)
    noisy = edges + rng.normal(0.0, sigma, edges.size)
    est = timing_noise_s(noisy, elapsed_time_ias(noisy, 2 * np.pi / n))
    assert_allclose(est, sigma, rtol=0.05)
    clean = timing_noise_s(edges, elapsed_time_ias(edges, 2 * np.pi / n))
    assert clean < 0.01 * sigma  # a real fluctuation below N/4 is not taken for noise


def test_too_few_pulses_for_the_filter():
    edges = np.arange(50) * 1e-3
    with pytest.raises(NoPulsesError, match="too few"):
        resample_ias(edges, elapsed_time_ias(edges, 0.1))
