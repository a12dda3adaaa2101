"""The sort-based stand-ins of ``diagnostics._order_stats`` against numpy's own functions, bit for bit.

They replace ``np.median`` and a bare ``np.unique`` on the command line's paths (both import ``numpy.ma``
on their first call); the truth is numpy's result on the same arrays: values drawn with repeats,
signed zeros, infinities and nans.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from diagnostics._order_stats import all_distinct, median, row_medians

#: Few distinct values, so that repeats are common, with the IEEE specials.
VALUES = st.sampled_from([0.0, -0.0, 1.0, -2.5, 3.0, 1e-300, 1e300, np.inf, -np.inf, np.nan]) | st.floats(-1e3, 1e3)


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.integers(1, 40), elements=VALUES))
def test_median_is_np_median(x: np.ndarray) -> None:
    assert np.array_equal(np.float64(median(x)), np.median(x), equal_nan=True)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 12)), elements=VALUES))
def test_row_medians_are_np_median_along_rows(x: np.ndarray) -> None:
    assert np.array_equal(row_medians(x), np.median(x, axis=1), equal_nan=True)


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.integers(0, 12), elements=VALUES))
def test_all_distinct_is_np_unique_size(x: np.ndarray) -> None:
    assert all_distinct(x) == (np.unique(x).size == x.size)
