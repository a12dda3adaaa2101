"""The mains check's compiled loops (diagnostics._prefilter_kernel) and their ahead-of-time copy.

Oracles: the numpy version of :func:`diagnostics.prefilter.clean_edges` (what runs where no compiled
copy is built) for the samples mid-high and mid-low of each pulse, bit for bit; for the sums over a
line's harmonics, which the compiled loop adds in another order than numpy's ``einsum``, the exact
sums (``math.fsum`` of the same products) and a closed-form hum: the compiled sums are no further
from the exact ones than ``einsum``'s (within rounding of the terms' magnitudes), and the hum and the
IAS error they give are those of the closed form as closely as numpy's. The copy compiled ahead of
time must give numba's JIT numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics import _aot, _prefilter_kernel, prefilter
from tests.aot_modules import compiled_or_skip, python_source, without_compiled


def _compiled() -> object:
    return compiled_or_skip(_aot, "prefilter", "mains-check kernel")


def _numpy(fn: Callable[[], Any]) -> Any:
    """``fn()`` with the compiled mains check declined (the numpy version runs)."""
    return without_compiled(_aot, "prefilter", fn)


def _square_wave(dtype: type, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A 0 / 5 V square wave of ~182-sample pulses with 0.3 V of 50 Hz hum and noise, and its edges."""
    fs = 102400.0
    rng = np.random.default_rng(seed)
    n = 400_000
    t = np.arange(n) / fs
    phase = 561.0 * t + 0.002 * np.sin(2 * np.pi * 0.7 * t)
    v = np.where(phase % 1.0 < 0.5, 5.0, 0.0) + 0.3 * np.sin(2 * np.pi * 50.0 * t) + 0.02 * rng.standard_normal(n)
    edges = (np.arange(1, math.floor(phase[-1])) - phase[0]) * (fs / 561.0) + rng.uniform(-0.5, 0.5)
    return v.astype(dtype), edges


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_square_samples_are_the_numpy_gathers_bit_for_bit(dtype):
    _compiled()
    x, edges = _square_wave(dtype, seed=1)
    edges = np.concatenate(([-3.0], edges, [x.size + 40.0]))  # clipped at both ends
    hi, lo = prefilter._square_samples(x, edges)
    hi_np, lo_np = _numpy(lambda: prefilter._square_samples(x, edges))
    np.testing.assert_array_equal(hi, hi_np)
    np.testing.assert_array_equal(lo, lo_np)


def test_line_sums_are_the_exact_sums_as_closely_as_einsum():
    module: Any = _compiled()
    rng = np.random.default_rng(2)
    k = 22_467
    dev = rng.standard_normal(k) * np.sin(np.linspace(0.0, np.pi, k)) ** 2
    turns = 50.0 * np.cumsum(rng.uniform(1.7e-3, 1.9e-3, k))
    c1, s1 = prefilter._cos_sin_turns(turns)
    sums = np.empty(5), np.empty(5)
    module.line_sums(dev, c1, s1, *sums)
    # the mains check's sums are the compiled copy's where there is one
    for got, want in zip(prefilter._line_sums(dev, c1, s1, 5), sums, strict=True):
        np.testing.assert_array_equal(got, want)
    c, sn = c1, s1
    for h in range(5):
        if h:
            c, sn = c * c1 - sn * s1, sn * c1 + c * s1
        for got, column in ((sums[0][h], c), (sums[1][h], sn)):
            exact = math.fsum((dev * column).tolist())
            scale = float(np.sum(np.abs(dev * column)))
            einsum = float(np.einsum("i,i->", dev, column))
            assert abs(got - exact) <= max(abs(einsum - exact), 0.0) + 1e-14 * scale


def test_hum_reads_the_closed_form_as_numpy_does():
    """A 1 mV line at 50 Hz and 0.5 mV at 150 Hz, slope 1 V/sample, 1000 pulses/s: the error is f a."""
    _compiled()
    fs, rate, n = 102400.0, 1000.0, 60
    edges = np.arange(20001) * (fs / rate)
    mid = 0.5 * (edges[:-1] + edges[1:]) / fs
    means = 1e-3 * np.cos(2 * np.pi * 50.0 * mid) + 5e-4 * np.sin(2 * np.pi * 150.0 * mid + 0.4)
    hum = prefilter.mains_interference(means, edges, fs, 1.0, n, filtered=False)
    plain = _numpy(lambda: prefilter.mains_interference(means, edges, fs, 1.0, n, filtered=False))
    assert hum is not None and plain is not None
    assert hum.mains_hz == plain.mains_hz == 150.0  # 150 Hz x 0.5 mV beats 50 Hz x 1 mV
    expected = (360.0 / n) * rate * 2 * np.pi * 150.0 * 5e-4 / fs
    assert abs(hum.hum_v - 5e-4) <= abs(plain.hum_v - 5e-4) + 1e-15
    assert abs(hum.error_deg_s - expected) <= abs(plain.error_deg_s - expected) + 1e-12 * expected
    assert_allclose(hum.hum_v, plain.hum_v, rtol=1e-12)


def test_the_encoder_mains_check_is_the_numpy_one():
    """On a hummed square wave the flagged line, its hum and error: the numpy version's to rounding."""
    _compiled()
    x, edges = _square_wave(np.float32, seed=3)
    repaired = np.zeros(edges.size, dtype=bool)
    got = prefilter.clean_edges(x, edges, repaired, 102400.0, 60, retime=False)
    want = _numpy(lambda: prefilter.clean_edges(x, edges, repaired, 102400.0, 60, retime=False))
    np.testing.assert_array_equal(got[0], want[0])
    assert got[1] is not None and want[1] is not None
    assert got[1].mains_hz == want[1].mains_hz == 50.0
    assert_allclose([got[1].hum_v, got[1].error_deg_s], [want[1].hum_v, want[1].error_deg_s], rtol=1e-12)
    assert_allclose(got[1].hum_v, 0.3, rtol=0.02)  # the hum put in


def test_compiled_copy_gives_the_jit_numbers():
    module = _compiled()
    x, edges = _square_wave(np.float32, seed=4)
    rng = np.random.default_rng(5)
    dev = rng.standard_normal(edges.size - 1)
    c1, s1 = prefilter._cos_sin_turns(np.cumsum(rng.uniform(0.08, 0.1, dev.size)))
    outs = []
    source = python_source(_prefilter_kernel)
    for run, square in ((_prefilter_kernel, _prefilter_kernel.square_samples), (module, module.square_samples_f4),
                        (source, source.square_samples)):
        hi, lo, re, im = (np.empty(edges.size - 1), np.empty(edges.size - 1), np.empty(5), np.empty(5))
        square(x, edges, hi, lo)
        run.line_sums(dev, c1, s1, re, im)
        outs.append((hi, lo, re, im))
    for jit, *others in zip(*outs, strict=True):
        for other in others:
            np.testing.assert_array_equal(jit, other)
