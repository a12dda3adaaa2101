"""Stored default pulse-domain filters of diagnostics.ias against a fresh scipy design.

That the diagnose path then imports no scipy is tested on the command itself
(tests/service/cli/test_cli_diagnose.py).
"""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose
from scipy import signal

from diagnostics import _pulse_filters, ias


def test_stored_lowpass_is_the_firls_design():
    """The stored taps against scipy's design on this machine.

    The 63-tap least-squares design is ill-conditioned: the same scipy 1.17.1 ``firls`` on another
    machine (its BLAS/LAPACK kernels) gave taps up to 5.6e-7 of their size (6.9e-10 absolute) from
    the stored ones. Taps to 1e-8 absolute, and the frequency response, what the filter is for, to
    1e-7 of the unit pass band (8.4e-9 seen there).
    """
    stored = ias.ias_filter()
    assert stored.size == ias.FILTER_TAPS
    design = ias.design_ias_filter()
    assert_allclose(stored, design, rtol=0, atol=1e-8)
    _, h_stored = signal.freqz(stored, worN=8192, fs=1.0)
    _, h_design = signal.freqz(design, worN=8192, fs=1.0)
    assert np.max(np.abs(h_stored - h_design)) < 1e-7
    assert not stored.flags.writeable


def test_stored_highpass_is_the_firls_design():
    h, _ = ias._noise_filter()
    assert h.size == ias.NOISE_TAPS == len(_pulse_filters.NOISE_FILTER)
    assert_allclose(h, ias.design_noise_filter(), rtol=1e-12, atol=1e-15)


def test_noise_gain_equals_the_freqz_integral():
    h, gain = ias._noise_filter()
    nu, resp = signal.freqz(h, worN=4096, fs=1.0)
    density = 8.0 * np.sin(np.pi * nu) ** 2 * np.abs(resp) ** 2
    assert_allclose(gain, np.sum(density) * (nu[1] - nu[0]), rtol=1e-12)


def test_other_lengths_are_designed_on_demand():
    h = ias.ias_filter(41)
    assert h.size == 41
    assert_allclose(h, ias.design_ias_filter(41), rtol=0, atol=0)
    assert_allclose(h.sum(), 1.0, rtol=1e-14)
