"""The per-hole spacing pattern of :func:`diagnostics.calibration.blocked_hole_pattern` as one compiled loop (numba).

What the pattern's estimate does once the holes are known to be all present and no edge was
repaired (the hole-spacing check of every uncalibrated extraction, on its first 200
revolutions): the revolution times by the running sum of the periods, each period's ratio to
its revolution's mean, and the Hann-weighted per-hole means, variances and effective counts,
where the numpy version makes some twenty passes over arrays the length of the periods (five
``np.bincount`` among them). The Hann weights themselves come from numpy (its ``sin``).

Numbers: the same operations in the same order as the numpy version (``np.cumsum``'s running
sum, each product and quotient as numpy forms it, each bin's sums accumulated period by period
as ``np.bincount`` does), no fast-math (LLVM neither reorders nor fuses floating-point
operations): the same pattern bit for bit (``tests/diagnostics/test_pattern_kernel.py``).
Compiled ahead of time by :mod:`diagnostics._aot` (kernel ``pattern``); where there is no
compiled copy the numpy version runs (no numba import).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["hole_sums"]


@numba.njit(cache=True, nogil=True)
def hole_sums(periods, n, weight, mean, std_err, count):
    """Per-hole Hann-weighted mean period ratio, its standard error and the periods per hole.

    Parameters
    ----------
    periods : float64 array, shape (K,)
        Edge-to-edge periods, s (edge 0 is hole 0; none repaired).
    n : int
        Holes per revolution (``K >= 2 n``).
    weight : float64 array, shape (M,)
        The Hann weight of each period used, ``i = n // 2 + 1 .. K - (n - n // 2) - 1``.
    mean, std_err : float64 arrays, shape (n,)
        Out: each hole's weighted mean of ``periods[i] * n / (revolution's time)`` and its standard
        error (before the overall scale).
    count : int64 array, shape (n,)
        Out: the periods of each hole.

    Returns
    -------
    int
        0; -1 (the outputs unfinished) where a revolution's time is not positive or a hole got no
        period: the numpy version then says why or carries its infinities.
    """
    k = periods.size
    half = n // 2
    csum = np.empty(k + 1)
    csum[0] = 0.0
    total = periods[0]
    csum[1] = total
    for i in range(1, k):
        total += periods[i]
        csum[i + 1] = total
    first = half + 1
    used = weight.size
    ratio = np.empty(used)
    wsum = np.zeros(n)
    wmean = np.zeros(n)
    wsq = np.zeros(n)
    for h in range(n):
        count[h] = 0
    for j in range(used):
        i = first + j
        lo = i - half
        rev = csum[lo + n] - csum[lo]
        if not rev > 0.0:
            return -1
        r = periods[i] * np.float64(n) / rev
        ratio[j] = r
        h = i % n
        w = weight[j]
        count[h] += 1
        wsum[h] += w
        wmean[h] += w * r
        wsq[h] += w * w
    for h in range(n):
        if count[h] == 0 or not wsum[h] > 0.0:
            return -1
        mean[h] = wmean[h] / wsum[h]
    var = np.zeros(n)
    for j in range(used):
        i = first + j
        h = i % n
        resid = ratio[j] - mean[h]
        var[h] += weight[j] * (resid * resid)
    for h in range(n):
        v = var[h] / wsum[h]
        n_eff = wsum[h] * wsum[h] / wsq[h]
        d = n_eff - 1.0
        if not d != d and d < 1.0:  # np.maximum(n_eff - 1, 1): nan stays nan
            d = 1.0
        std_err[h] = math.sqrt(v / d)
    return 0
