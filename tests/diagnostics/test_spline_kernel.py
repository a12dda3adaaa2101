"""The quintic spline's compiled loops (diagnostics._spline_kernel) and their ahead-of-time copy.

Oracle: the numpy version of :mod:`diagnostics._bspline` and of the IAS interpolant's evaluation
(what runs where no compiled copy is built), which ``test_bspline.py`` holds to scipy.ndimage and
to polynomials and tones, and ``test_ias.py`` to known speeds. The compiled loops must give its
coefficients, pieces and values bit for bit (short and long sequences, instants inside and outside
the range, at the knots, unsorted, ``nan``); the copy compiled ahead of time must give numba's JIT
numbers; an argument the compiled copy does not take (a read-only array) runs the numpy version.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from diagnostics import _aot, _bspline, _spline_kernel
from diagnostics.ias import IasInterpolant, elapsed_time_ias, ias_interpolant
from tests.aot_modules import compiled_or_skip


def _compiled() -> object:
    return compiled_or_skip(_aot, "spline", "spline kernel")


def _numpy(fn: Callable[[], Any]) -> Any:
    """``fn()`` with the compiled spline declined (the numpy version runs)."""
    real = _aot.compiled
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_aot, "compiled", lambda name: None if name == "spline" else real(name))
        return fn()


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
    for label, run in (("jit", _spline_kernel), ("aot", module)):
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
