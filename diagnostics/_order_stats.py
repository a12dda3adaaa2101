"""Medians by sorting: numpy's SIMD sort is 2-9x faster than the selection behind ``np.median``.

Both return exactly ``np.median``'s value (the middle element, or the mean of the two
middle ones, ``nan`` when any value is ``nan``); they exist because the pulse chain
takes tens of medians of 10^4-10^5 values per trace. :func:`all_distinct` is
``np.unique(values).size == values.size`` by the same sort. Neither ``np.median`` nor
a bare ``np.unique`` is used on the command line's paths: both import ``numpy.ma`` on
their first call (about 7 ms of a command's start-up) to ask whether the input is masked.
"""

from __future__ import annotations

import numpy as np

__all__ = ["all_distinct", "median", "row_medians"]


def median(values: np.ndarray) -> float:
    """Median of a 1-D array (``nan`` if it holds any; ``values`` non-empty).

    Examples
    --------
    >>> median(np.array([3.0, 1.0, 2.0, 10.0]))
    2.5
    """
    s = np.sort(values)
    m = s.size // 2
    if np.isnan(s[-1]):
        return float("nan")
    return float(s[m]) if s.size % 2 else float(0.5 * (s[m - 1] + s[m]))


def row_medians(rows: np.ndarray) -> np.ndarray:
    """Median of each row of a 2-D array (``nan`` for rows holding one).

    Examples
    --------
    >>> row_medians(np.array([[4.0, 1.0, 3.0, 2.0], [5.0, 9.0, 7.0, 8.0]])).tolist()
    [2.5, 7.5]
    """
    s = np.sort(rows, axis=1)
    m = s.shape[1] // 2
    out: np.ndarray = s[:, m] if s.shape[1] % 2 else 0.5 * (s[:, m - 1] + s[:, m])
    nan = np.isnan(s[:, -1])
    if nan.any():
        out = np.where(nan, np.nan, out)
    return out


def all_distinct(values: np.ndarray) -> bool:
    """True when no two entries of a 1-D array are equal: ``np.unique(values).size == values.size``.

    As ``np.unique`` (``equal_nan``), every ``nan`` counts as one value, and ``0.0`` equals ``-0.0``.

    Examples
    --------
    >>> all_distinct(np.array([2.0, 1.0, 3.0])), all_distinct(np.array([2.0, 1.0, 2.0]))
    (True, False)
    >>> all_distinct(np.array([1.0, np.nan, np.nan]))
    False
    """
    s = np.sort(values)
    if s.size > 1 and np.isnan(s[-2]):  # sort puts every nan last
        return False
    return not bool(np.any(s[1:] == s[:-1]))
