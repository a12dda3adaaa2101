"""Stored default pulse-domain filters of diagnostics.ias against a fresh scipy design; the IAS path without scipy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from diagnostics import _pulse_filters, ias


def test_stored_lowpass_is_the_firls_design():
    stored = ias.ias_filter()
    assert stored.size == ias.FILTER_TAPS
    assert_allclose(stored, ias.design_ias_filter(), rtol=1e-12, atol=1e-15)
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


_CALLS = """
import numpy as np
from diagnostics import ias
before = {m for m in sys.modules if m.split(".")[0] == "scipy"}
t = np.cumsum(np.full(2001, 1 / 600.0) * (1 + 0.01 * np.sin(np.arange(2001) * 0.2)))
speed = ias.elapsed_time_ias(t, 2 * np.pi / 60)
ias.ias_filter()
ias.resample_ias(t, speed)
ias.timing_noise_s(t, speed)
after = {m for m in sys.modules if m.split(".")[0] == "scipy"}
print(len(before), sorted(after - before))
"""


@pytest.mark.parametrize("bare", [True, False], ids=["ias-alone", "whole-package"])
def test_the_ias_path_imports_no_scipy(bare):
    """In a fresh process: importing diagnostics.ias alone (diagnostics/__init__ bypassed) loads no scipy, and
    with the whole package (whose other modules may still use scipy) the calls add no scipy module."""
    root = Path(__file__).resolve().parents[2]
    stub = (
        f"import types; pkg = types.ModuleType('diagnostics'); pkg.__path__ = [{str(root / 'diagnostics')!r}]; "
        "sys.modules['diagnostics'] = pkg\n"
    )
    code = "import sys\n" + (stub if bare else "") + _CALLS
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    loaded, added = out.stdout.split(maxsplit=1)
    assert added.strip() == "[]"
    if bare:
        assert loaded == "0"
