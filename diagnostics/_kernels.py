"""Compiled single-pass kernels over the raw samples (numba, cached on disk).

The only loop of the extraction chain that must visit every sample of the
trace (4.1 M for 40 s at 102.4 kHz) in order - the hysteresis state machine -
lives here; everything downstream works on the pulse sequence (~10^4-10^5
values) with numpy.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _rise(x: np.ndarray, j: int, i: int, thr: float) -> float:  # pragma: no cover
    """Interpolated upward crossing of ``thr`` after sample ``j`` (clipped to ``[j, j + 1]``)."""
    if j > i - 1:
        j = i - 1
    x0 = x[j]
    x1 = x[j + 1]
    frac = (thr - x0) / (x1 - x0) if x1 != x0 else 0.5
    return j + min(max(frac, 0.0), 1.0)


@njit(cache=True, nogil=True)
def _fall(x: np.ndarray, j: int, i: int, thr: float) -> float:  # pragma: no cover
    """Interpolated downward crossing of ``thr`` after sample ``j``."""
    if j > i - 1:
        j = i - 1
    x0 = x[j]
    x1 = x[j + 1]
    frac = (x0 - thr) / (x0 - x1) if x1 != x0 else 0.5
    return j + min(max(frac, 0.0), 1.0)


@njit(cache=True, nogil=True)
def edges_fixed(
    x: np.ndarray, thr: float, half: float, rises: np.ndarray, falls: np.ndarray
) -> int:  # pragma: no cover
    """Rising/falling crossings of a fixed level with hysteresis.

    The state goes high when a sample reaches ``thr + half`` after having been
    at or below ``thr - half``, and low symmetrically. The instant recorded is
    where the signal crosses ``thr`` itself, linearly interpolated between the
    last sample on the old side of ``thr`` and the next one. ``falls[k]`` ends
    the pulse begun at ``rises[k]`` (``nan`` if the trace ends high).

    Returns the number of rises, or -1 when the buffers are too small.
    The trace must be finite (checked by the caller).
    """
    n = x.size
    cap = rises.size
    hi = thr + half
    lo = thr - half
    nr = 0
    state = x[0] >= thr
    last = 0  # last sample on the old side of thr
    i = 0
    while i < n:
        if not state:
            # low: run until a sample reaches hi, tracking the last one below thr
            while i < n:
                v = x[i]
                if v >= hi:
                    break
                if v < thr:
                    last = i
                i += 1
            if i >= n:
                break
            if nr >= cap:
                return -1
            rises[nr] = _rise(x, last, i, thr)
            falls[nr] = np.nan
            nr += 1
            state = True
            last = i
        else:
            while i < n:
                v = x[i]
                if v <= lo:
                    break
                if v >= thr:
                    last = i
                i += 1
            if i >= n:
                break
            if nr > 0:
                falls[nr - 1] = _fall(x, last, i, thr)
            state = False
            last = i
        i += 1
    return nr


@njit(cache=True, nogil=True)
def edges_adaptive(
    x: np.ndarray,
    level: np.ndarray,
    half_band: np.ndarray,
    block: int,
    rises: np.ndarray,
    falls: np.ndarray,
) -> int:  # pragma: no cover
    """As :func:`edges_fixed` with a level and band given per block of ``block`` samples.

    Both are linearly interpolated between block centres (constant before the
    first and after the last centre). A ``nan`` band marks a silent block: no
    edges are taken from the samples it governs.
    """
    n = x.size
    cap = rises.size
    nk = level.size
    nr = 0
    thr = level[0]
    state = x[0] >= thr
    last = 0
    half0 = block // 2
    # segment s covers samples [start_s, stop_s) between knot s-1 and knot s
    for s in range(nk + 1):
        if s == 0:
            start = 0
            stop = min(n, half0)
        elif s == nk:
            start = min(n, half0 + (nk - 1) * block)
            stop = n
        else:
            start = min(n, half0 + (s - 1) * block)
            stop = min(n, half0 + s * block)
        if start >= stop:
            continue
        if s == 0 or s == nk:
            k0 = 0 if s == 0 else nk - 1
            thr = level[k0]
            h = half_band[k0]
            dthr = 0.0
            dh = 0.0
        else:
            thr = level[s - 1]
            h = half_band[s - 1]
            dthr = (level[s] - level[s - 1]) / block
            dh = (half_band[s] - half_band[s - 1]) / block
        if h != h or (s > 0 and s < nk and half_band[s] != half_band[s]):
            last = stop  # silent: the state is frozen, crossings restart after it
            continue
        i = start
        while i < stop:
            if not state:
                # low: run until a sample reaches the upper level
                while i < stop:
                    v = x[i]
                    if v >= thr + h:
                        break
                    if v < thr:
                        last = i
                    thr += dthr
                    h += dh
                    i += 1
                if i >= stop:
                    break
                if nr >= cap:
                    return -1
                rises[nr] = _rise(x, last, i, thr)
                falls[nr] = np.nan
                nr += 1
                state = True
                last = i
            else:
                while i < stop:
                    v = x[i]
                    if v <= thr - h:
                        break
                    if v >= thr:
                        last = i
                    thr += dthr
                    h += dh
                    i += 1
                if i >= stop:
                    break
                if nr > 0:
                    falls[nr - 1] = _fall(x, last, i, thr)
                state = False
                last = i
            thr += dthr
            h += dh
            i += 1
    return nr
