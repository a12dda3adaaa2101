"""The quintic spline's compiled loops (diagnostics._spline_kernel) and their ahead-of-time copy.

Oracle: the numpy version of :mod:`diagnostics._bspline` and of the IAS interpolant's evaluation
(what runs where no compiled copy is built), which ``test_bspline.py`` holds to scipy.ndimage and
to polynomials and tones, and ``test_ias.py`` to known speeds. The compiled loops must give its
coefficients, pieces and values bit for bit (short and long sequences, instants inside and outside
the range, at the knots, unsorted, ``nan``); the copy compiled ahead of time must give numba's JIT
numbers; an argument the compiled copy does not take (a read-only array) runs the numpy version.
The FIR filters over the pulse index add their products in another order than numpy's BLAS dot
product: against the exact sums and a closed-form speed they must be as close as numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics import _aot, _bspline, _spline_kernel
from diagnostics.ias import (
    IasInterpolant,
    _fir_valid,
    _noise_filter,
    elapsed_time_ias,
    ias_filter,
    ias_interpolant,
    resample_ias,
)
from tests.aot_modules import compiled_or_skip, python_source, without_compiled


def _compiled() -> object:
    return compiled_or_skip(_aot, "spline", "spline kernel")


def _numpy(fn: Callable[[], Any]) -> Any:
    """``fn()`` with the compiled spline declined (the numpy version runs)."""
    return without_compiled(_aot, "spline", fn)


def _sequence(n: int, seed: int) -> np.ndarray:
    """A tone at 0.18 cycles per sample on a slope, with noise (any unit)."""
    k = np.arange(n, dtype=np.float64)
    rng = np.random.default_rng(seed)
    return 3600.0 + 0.01 * k + 40.0 * np.sin(2 * np.pi * 0.18 * k + 0.3) + rng.standard_normal(n)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 17, 100, 22_467])
def test_coefficients_and_pieces_are_the_numpy_versions_bit_for_bit(n):
    _compiled()
    f = _sequence(n, seed=n)
    coeffs = _bspline.quintic_coefficients(f)
    np.testing.assert_array_equal(coeffs, _numpy(lambda: _bspline.quintic_coefficients(f)))
    if n >= 4:
        np.testing.assert_array_equal(_bspline.quintic_pieces(coeffs), _numpy(lambda: _bspline.quintic_pieces(coeffs)))


def _interpolant(k: int, seed: int) -> IasInterpolant:
    """The IAS interpolant of ``k`` pulses of a 60-hole shaft at ~9.4 Hz with a 0.5x and jitter."""
    rng = np.random.default_rng(seed)
    numbers = np.arange(k + 1, dtype=np.float64)
    theta = numbers / 60.0
    times = theta / 9.36 + 2e-4 * np.sin(2 * np.pi * 0.23 * theta) + 3e-7 * rng.standard_normal(k + 1)
    return ias_interpolant(times, elapsed_time_ias(times, 2 * np.pi / 60))


@pytest.mark.filterwarnings("ignore:invalid value encountered in cast:RuntimeWarning")  # numpy's, at the nan
def test_values_at_instants_are_the_numpy_versions_bit_for_bit():
    _compiled()
    ias = _interpolant(22_000, seed=1)
    t = ias.times_s
    rng = np.random.default_rng(2)
    grid = ias.first_s + np.arange(20_000) * ((ias.last_s - ias.first_s) / 19_999)
    cases = {
        "grid": grid,
        "knots": t[40:-40].copy(),  # exactly at the edge instants
        "ends": np.array([t[0], t[-1], ias.first_s, ias.last_s]),
        "outside": np.array([t[0] - 1.0, t[0] - 1e-9, t[-1] + 1e-9, t[-1] + 5.0]),  # folded, and beyond
        "unsorted": rng.permutation(grid[::7]),
        "nan": np.array([grid[5], np.nan, grid[3]]),
        "mirror": t[:60].copy(),  # coordinates below 0: the mirror extension
    }
    for name, at in cases.items():
        got = ias(at)
        want = _numpy(lambda at=at: ias(at))
        np.testing.assert_array_equal(got, want, err_msg=name)
    assert np.isnan(ias(cases["nan"])[1])


def test_values_stay_the_numpy_versions_on_a_short_record():
    _compiled()
    ias = _interpolant(80, seed=3)
    at = np.linspace(ias.times_s[0] - 0.01, ias.times_s[-1] + 0.01, 777)
    np.testing.assert_array_equal(ias(at), _numpy(lambda: ias(at)))


def test_a_read_only_instant_array_runs_the_numpy_version():
    _compiled()
    ias = _interpolant(5000, seed=4)
    at = np.linspace(ias.first_s, ias.last_s, 3000)
    frozen = at.copy()
    frozen.setflags(write=False)
    assert not _aot.call("spline", "evaluate", [frozen, ias.times_s, float(ias.delay), ias._pieces,
                                                np.empty(at.size)])[0]
    np.testing.assert_array_equal(ias(frozen), ias(at))


def test_compiled_copy_gives_the_jit_numbers():
    module = _compiled()
    ias = _interpolant(3000, seed=5)
    f = _sequence(3000, seed=6)
    at = np.concatenate((np.linspace(ias.times_s[0] - 0.01, ias.times_s[-1] + 0.01, 2000), [np.nan]))
    for label, run in (("jit", _spline_kernel), ("aot", module), ("python", python_source(_spline_kernel))):
        c = f * _bspline._GAIN
        c[0] = _bspline._mirror_start(c, _bspline.POLES[0])
        run.pole_pass(c, _bspline.POLES[0], np.empty(c.size))
        padded = np.concatenate((c[3:0:-1], c, c[-2:-5:-1]))
        rows = np.empty((6, c.size + 1))
        run.pieces(padded, _bspline._WEIGHTS, rows)
        out = np.empty(at.size)
        run.evaluate(at, ias.times_s, float(ias.delay), ias._pieces, out)
        if label == "jit":
            want = (c, rows, out)
        else:
            for a, b in zip((c, rows, out), want, strict=True):
                np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("taps", ["ias", "noise"])
def test_fir_filter_is_as_close_to_the_exact_sums_as_numpy(taps):
    """The compiled FIR adds each output's products in its own order (numpy: a BLAS dot product in the
    BLAS build's): against the exact sums of the products (``math.fsum``) its error stays within two
    units of rounding of the terms' magnitudes and its RMS error is numpy's, to rounding."""
    _compiled()
    h = ias_filter() if taps == "ias" else _noise_filter()[0]
    speed = _sequence(3000, seed=7)
    got = _fir_valid(speed, h)
    plain = _numpy(lambda: _fir_valid(speed, h))
    np.testing.assert_array_equal(plain, np.convolve(speed, h, mode="valid"))  # the numpy version is numpy's
    window = np.lib.stride_tricks.sliding_window_view(speed, h.size) * h[::-1]
    exact = np.array([math.fsum(row) for row in window.tolist()])
    scale = np.sum(np.abs(window), axis=1)
    err, err_np = (got - exact) / scale, (plain - exact) / scale
    assert np.max(np.abs(err)) <= 2.0**-51
    assert np.sqrt(np.mean(err**2)) <= 1.25 * np.sqrt(np.mean(err_np**2)) + 1e-17


def test_ias_is_as_close_to_a_closed_form_speed_as_numpy():
    """A 60-hole shaft at 9.4 Hz with a 40 deg/s tone at 0.17 cycles per pulse: the IAS on the time grid,
    from the compiled FIR and spline and from numpy, is the
    closed form's to the same error (the method's: 0.5 % of the tone here, most of it the linear map of
    time to pulse number at this 1.2 % modulation; the two differ by rounding)."""
    _compiled()
    n, f0, amp = 60, 9.36, 40.0
    omega = 360.0 * f0
    nu = 0.17 * f0 * n  # Hz
    k = np.arange(8001, dtype=np.float64)
    target = 360.0 * k / n
    t = target / omega
    for _ in range(30):  # Newton on theta(t) = omega t + amp (1 - cos(2 pi nu t)) / (2 pi nu), deg
        theta = omega * t + amp * (1.0 - np.cos(2 * np.pi * nu * t)) / (2 * np.pi * nu)
        t -= (theta - target) / (omega + amp * np.sin(2 * np.pi * nu * t))
    speed = elapsed_time_ias(t, 2 * np.pi / n)

    def run() -> np.ndarray:
        return resample_ias(t, speed).deg_s

    series = resample_ias(t, speed)
    truth = omega + amp * np.sin(2 * np.pi * nu * series.time_s)
    err, err_np = np.abs(run() - truth), np.abs(_numpy(run) - truth)
    assert np.max(err) <= 0.01 * amp
    assert np.max(err) <= np.max(err_np) + 1e-9
    assert_allclose(run(), _numpy(run), rtol=0, atol=1e-9)
