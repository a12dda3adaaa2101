"""The per-hole spacing pattern's compiled loop (diagnostics._pattern_kernel) and its ahead-of-time copy.

Oracle: the numpy version of :func:`diagnostics.calibration.blocked_hole_pattern` (what runs where no
compiled copy is built, or a hole is blocked, an edge repaired), which ``test_calibration.py`` holds
to known hole errors. With every hole present and no edge repaired the compiled loop must give its
pattern, standard errors and revolutions bit for bit; the copy compiled ahead of time numba's JIT
numbers; records it cannot take (two revolutions exactly: a hole never measured) the numpy
version's answer.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from diagnostics import _aot, _pattern_kernel
from diagnostics.calibration import _pattern_compiled, blocked_hole_pattern
from diagnostics.errors import CalibrationError
from diagnostics.pulses import PulseTrain
from tests.aot_modules import compiled_or_skip, python_source, without_compiled


def _compiled() -> object:
    return compiled_or_skip(_aot, "pattern", "hole-pattern kernel")


def _numpy(fn: Callable[[], Any]) -> Any:
    """``fn()`` with the compiled pattern declined (the numpy version runs)."""
    return without_compiled(_aot, "pattern", fn)


def _train(revs: int, n: int, seed: int) -> PulseTrain:
    """Edges of an ``n``-hole shaft at ~9.4 Hz with 0.3 % RMS hole errors, a 0.5x speed ripple and jitter."""
    rng = np.random.default_rng(seed)
    holes = 1.0 + 0.003 * rng.standard_normal(n)
    holes /= holes.mean()
    k = revs * n
    angle = np.concatenate(([0.0], np.cumsum(np.resize(holes, k)))) / n  # revolutions
    times = angle / 9.36 + 2e-4 * np.sin(2 * np.pi * 0.47 * angle) + 2e-7 * rng.standard_normal(k + 1)
    return PulseTrain(times_s=times, repaired=np.zeros(k + 1, dtype=bool), pulses_found=k + 1,
                      glitches_rejected=0, extra_removed=0, pulses_repaired=0, max_gap_pulses=0,
                      threshold_v=None, signal_range_v=(0.0, 5.0))


@pytest.mark.parametrize(("revs", "n"), [(200, 60), (3, 60), (37, 86), (5, 7)])
def test_pattern_is_the_numpy_versions_bit_for_bit(revs, n):
    _compiled()
    pulses = _train(revs, n, seed=revs + n)
    assert _pattern_compiled(pulses.periods_s, n, pulses.periods_s.size) is not None  # the loop runs
    got = blocked_hole_pattern(pulses, n)
    want = _numpy(lambda: blocked_hole_pattern(pulses, n))
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[2:] == want[2:]


def test_two_revolutions_exactly_leave_the_numpy_versions_error():
    _compiled()
    pulses = _train(2, 60, seed=1)
    with pytest.raises(CalibrationError, match="never measured"):
        blocked_hole_pattern(pulses, 60)


def test_compiled_copy_gives_the_jit_numbers():
    module = _compiled()
    periods = np.diff(_train(50, 60, seed=2).times_s)
    k = periods.size
    idx = np.arange(31, k - 30)
    weight = np.sin(np.pi * (idx + 0.5) / k) ** 2
    outs = []
    for run in (_pattern_kernel, module, python_source(_pattern_kernel)):
        mean, err, count = np.empty(60), np.empty(60), np.zeros(60, dtype=np.int64)
        assert run.hole_sums(periods, 60, weight, mean, err, count) == 0
        outs.append((mean, err, count))
    for jit, *others in zip(*outs, strict=True):
        for other in others:
            np.testing.assert_array_equal(jit, other)
