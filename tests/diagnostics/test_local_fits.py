"""The pulse chain's small local fits (diagnostics._local_fits) against direct definitions."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics._local_fits import lagrange_cubic, running_mean


class TestRunningMean:
    @pytest.mark.parametrize(("size", "width"), [(3, 3), (10, 3), (50, 7), (101, 33), (40, 33), (64, 8), (9, 20)])
    def test_is_the_mean_of_each_centred_window_clipped_at_the_ends(self, size, width):
        values = np.random.default_rng(size * 100 + width).normal(size=size)
        w = min(width, size if size % 2 else size - 1)
        direct = np.array([values[max(0, i - w // 2): i + (w - 1) // 2 + 1].mean() for i in range(size)])
        assert_allclose(running_mean(values, width), direct, rtol=1e-12, atol=1e-15)

    def test_short_input_and_unit_width_are_returned_as_given(self):
        v = np.array([1.0, 4.0])
        assert running_mean(v, 5) is v
        assert running_mean(np.arange(5.0), 1).tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_lagrange_cubic_is_exact_on_cubics():
    rng = np.random.default_rng(3)
    xs = np.sort(rng.uniform(0, 10, (20, 4)), axis=1)
    c = rng.normal(size=4)
    q = rng.uniform(0, 10, 20)
    assert_allclose(lagrange_cubic(xs, np.polyval(c, xs), q), np.polyval(c, q), rtol=1e-9)
