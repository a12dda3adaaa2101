"""numpy stand-in for ``scipy.signal.find_peaks(x, prominence=p)``: importing scipy.signal costs ~0.7 s of start-up.

Peaks of a 1-D signal with a minimum topographic prominence, in numpy.

:func:`prominent_peaks` returns what ``scipy.signal.find_peaks(x,
prominence=p)`` returns (the same indices and, bit for bit, the same
prominences) without importing scipy, whose ``signal`` package costs most of
a second at process start.

Definitions (scipy's)
---------------------
Peak
    A local maximum: a sample larger than both neighbours, or a flat top of
    several equal samples whose neighbours on both sides are smaller; a flat
    top gives one peak at its middle sample, rounded down. The first and last
    samples are never peaks.
Prominence (``scipy.signal.peak_prominences`` with ``wlen=None``)
    From the peak, extend left until a sample strictly higher than the peak,
    or the start of the signal, and take the minimum of that side; the same
    to the right. The prominence is the peak's height less the higher of the
    two minima. Samples equal to the peak do not stop the extension, so of
    two equally high peaks neither bounds the other.

Method
------
1. The signal is reduced to its runs of equal samples, then to the runs that
   are local extrema plus the two end runs: an alternating sequence ``z``
   of maxima and minima, O(n) in numpy. Neither reduction changes a peak's
   prominence: the sample that stops the extension is always an extremum or
   an end, the minimum of a side is always an extremum or an end, and
   equal samples are neither higher nor lower than each other.
2. For all peaks at once, the nearest strictly higher element of ``z`` on
   each side is found by binary lifting over a sparse table of range maxima
   (``log2(len(z))`` vectorised steps), and each side's minimum is a range
   minimum query on a sparse table of minima. Cost: O(n) for the reduction,
   O(m log m) for the ``m`` extrema, with no Python loop over samples or
   extrema.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["local_maxima", "prominent_extrema", "prominent_peaks"]

_Float = NDArray[np.float64]
_Index = NDArray[np.intp]


def _as_signal(x: ArrayLike) -> _Float:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("x holds NaN or infinite samples")
    return a


def _runs(x: _Float) -> tuple[_Index, _Index]:
    """First and last index of each run of equal consecutive samples of a non-empty ``x``."""
    first = np.flatnonzero(np.concatenate(([True], x[1:] != x[:-1])))
    last = np.concatenate((first[1:] - 1, [x.size - 1]))
    return first, last


def _reduced(x: _Float) -> tuple[_Float, NDArray[np.bool_], _Index]:
    """The extrema-and-ends sequence of ``x`` (non-empty).

    Returns
    -------
    z : ndarray
        Values of the end runs and of the runs that are local extrema, in order.
    is_peak : ndarray of bool
        Which elements of ``z`` are peaks (interior maxima).
    peak_index : ndarray of int
        Index in ``x`` of each peak (middle of its run, rounded down).
    """
    first, last = _runs(x)
    v = x[first]
    up = v[1:] > v[:-1]  # no ties between runs: otherwise a fall
    inner_max = np.zeros(v.size, dtype=np.bool_)
    inner_min = np.zeros(v.size, dtype=np.bool_)
    inner_max[1:-1] = up[:-1] & ~up[1:]
    inner_min[1:-1] = ~up[:-1] & up[1:]
    keep = inner_max | inner_min
    keep[0] = keep[-1] = True
    peak_index = (first[inner_max] + last[inner_max]) // 2
    return v[keep], inner_max[keep], peak_index


def _prominent(z: _Float, pos: _Index, maxima: list[_Float], minima: list[_Float],
               threshold: float) -> tuple[NDArray[np.bool_], _Float]:
    """Which peaks ``z[pos]`` of the reduced sequence reach ``threshold``, and their prominences."""
    height = z[pos]
    left_min = _range_min(minima, _reach(maxima, pos, height, left=True), pos)
    right_min = _range_min(minima, pos, _reach(maxima, pos, height, left=False))
    prominence = height - np.maximum(left_min, right_min)
    return threshold <= prominence, prominence


def prominent_extrema(x: ArrayLike, min_prominence: float) -> tuple[_Index, _Index]:
    """Peaks and troughs of ``x`` of at least ``min_prominence``, from one reduction.

    Parameters
    ----------
    x : array_like, shape (n,)
        Finite signal, any unit.
    min_prominence : float
        Least prominence, unit of ``x``.

    Returns
    -------
    peaks, troughs : ndarray of int
        ``prominent_peaks(x, p)[0]`` and ``prominent_peaks(-x, p)[0]``, identical
        to them; the runs and the extrema sequence are formed once for both.
    """
    a = _as_signal(x)
    threshold = float(min_prominence)
    empty = np.zeros(0, dtype=np.intp)
    if a.size < 3:
        return empty, empty
    up = a[1:] > a[:-1]
    if np.count_nonzero(up) + np.count_nonzero(a[1:] < a[:-1]) == a.size - 1:
        # no two equal neighbours (the usual case for real-valued data): every sample is a
        # run of its own, and the extrema are where the direction turns - found without
        # forming run arrays as long as the signal
        turn = np.flatnonzero(up[:-1] != up[1:]) + 1
        keep_at = np.concatenate(([0], turn, [a.size - 1]))
        turn_max = up[turn - 1]
        ext_max = np.concatenate(([False], turn_max, [False]))
        ext_min = np.concatenate(([False], ~turn_max, [False]))
        z = a[keep_at]
        found = ((turn[turn_max], ext_max), (turn[~turn_max], ext_min))
    else:
        first, last = _runs(a)
        v = a[first]
        up = v[1:] > v[:-1]
        inner_max = np.zeros(v.size, dtype=np.bool_)
        inner_min = np.zeros(v.size, dtype=np.bool_)
        inner_max[1:-1] = up[:-1] & ~up[1:]
        inner_min[1:-1] = ~up[:-1] & up[1:]
        keep = inner_max | inner_min
        keep[0] = keep[-1] = True
        z = v[keep]
        found = (((first[inner_max] + last[inner_max]) // 2, inner_max[keep]),
                 ((first[inner_min] + last[inner_min]) // 2, inner_min[keep]))
    maxima = _sparse_table(z, np.maximum)
    minima = _sparse_table(z, np.minimum)
    out = []
    for (index, is_ext), zz, mx, mn in ((found[0], z, maxima, minima),
                                        (found[1], -z, [-m for m in minima], [-m for m in maxima])):
        if index.size == 0:
            out.append(index)
            continue
        ok, _ = _prominent(zz, np.flatnonzero(is_ext), mx, mn, threshold)
        out.append(index[ok])
    return out[0], out[1]


def local_maxima(x: ArrayLike) -> _Index:
    """Indices of the peaks of ``x`` (scipy's rule: flat tops at their middle, no end points).

    Parameters
    ----------
    x : array_like, shape (n,)
        Finite signal, any unit.

    Returns
    -------
    ndarray of int
        Ascending sample indices, as ``scipy.signal.find_peaks(x)[0]``.

    Raises
    ------
    ValueError
        ``x`` is not 1-D or not finite.
    """
    a = _as_signal(x)
    if a.size < 3:
        return np.zeros(0, dtype=np.intp)
    return _reduced(a)[2]


def _sparse_table(z: _Float, op: Callable[[_Float, _Float], _Float]) -> list[_Float]:
    """``table[k][i] = op(z[i : i + 2**k])``, for every ``2**k <= z.size``."""
    table = [z]
    span = 1
    while 2 * span <= z.size:
        prev = table[-1]
        table.append(op(prev[:-span], prev[span:]))
        span *= 2
    return table


def _reach(maxima: list[_Float], pos: _Index, height: _Float, *, left: bool) -> _Index:
    """Farthest index from ``pos`` (inclusive) over which ``z`` stays <= ``height``.

    Binary lifting: from the largest power of two down, extend the reach by a
    block whenever the block's maximum is not above the height.
    """
    size = maxima[0].size
    reach = pos.copy()
    for k in range(len(maxima) - 1, -1, -1):
        span = 1 << k
        start = reach - span if left else reach + 1  # first index of the candidate block
        ok = (start >= 0) if left else (start <= size - span)
        ok &= maxima[k][np.where(ok, start, 0)] <= height
        reach = np.where(ok, reach - span if left else reach + span, reach)
    return reach


def _range_min(minima: list[_Float], lo: _Index, hi: _Index) -> _Float:
    """``min(z[lo : hi + 1])`` for each pair (``lo <= hi``), from the sparse table of minima."""
    level = np.frexp((hi - lo + 1).astype(np.float64))[1] - 1  # floor(log2(length))
    out = np.empty(lo.size)
    # the levels present, ascending: np.unique's values without its first-call import of numpy.ma
    for k in np.flatnonzero(np.bincount(level)).tolist():
        sel = level == k
        row = minima[k]
        out[sel] = np.minimum(row[lo[sel]], row[hi[sel] - (1 << k) + 1])
    return out


def prominent_peaks(x: ArrayLike, min_prominence: float) -> tuple[_Index, _Float]:
    """Peaks of ``x`` whose topographic prominence is at least ``min_prominence``.

    Parameters
    ----------
    x : array_like, shape (n,)
        Finite signal, any unit.
    min_prominence : float
        Least prominence of a returned peak, in the unit of ``x``.

    Returns
    -------
    indices : ndarray of int
        Ascending sample indices of the peaks, as
        ``scipy.signal.find_peaks(x, prominence=min_prominence)[0]``.
    prominences : ndarray of float
        Their prominences, unit of ``x`` (scipy's ``"prominences"`` property).

    Raises
    ------
    ValueError
        ``x`` is not 1-D or not finite.

    Notes
    -----
    See the module docstring for the definitions and the method.

    Examples
    --------
    >>> idx, prom = prominent_peaks([0.0, 3.0, 1.0, 2.0, 2.0, 2.0, 0.5, 4.0, 0.0], 1.0)
    >>> idx.tolist(), prom.tolist()
    ([1, 4, 7], [2.5, 1.0, 4.0])
    """
    a = _as_signal(x)
    threshold = float(min_prominence)
    if a.size < 3:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    z, is_peak, peak_index = _reduced(a)
    if peak_index.size == 0:
        return peak_index, np.zeros(0)
    pos = np.flatnonzero(is_peak)
    height = z[pos]
    maxima = _sparse_table(z, np.maximum)
    minima = _sparse_table(z, np.minimum)
    left_min = _range_min(minima, _reach(maxima, pos, height, left=True), pos)
    right_min = _range_min(minima, pos, _reach(maxima, pos, height, left=False))
    prominence = height - np.maximum(left_min, right_min)
    keep = threshold <= prominence
    return peak_index[keep], prominence[keep]
