"""The fixed-level Schmitt trigger as one compiled pass over the samples (numba).

What :func:`diagnostics.hysteresis.edges_fixed_with_range` does on the photoelectric
encoder, where a copy compiled ahead of time exists (:mod:`diagnostics._aot`, kernel
``fixed``; without one the module's numpy passes run, with the same numbers): in one read
of the trace a chunk at a time, the extremes, the side of each sample (``x >= level``),
the run starts, the state changes (a run on the other side of the state that reaches its
band edge, ``x >= hi`` or ``x <= lo``; the first run is the initial state), the two
samples around each change's run start and, for each change to high, the samples around
it that the edge-duration check of :mod:`diagnostics.step_instants` reads (taken while
they are in cache: gathered afterwards, 22 k windows spread over a 16 MB trace cost
1.2 ms, here ~0.2 ms).

Numbers: comparisons and copies only. The levels come in the trace's dtype (numpy
compares a float32 array with a Python float in float32); the extremes are given as
integer keys of the samples' bits (``i ^ ((i >> 31) & 0x7fffffff)`` for float32, 63 and
``0x7fff...`` for float64: the keys order as the values do, NaN beyond the infinities).
The pass takes three reductions of the bits themselves, which vectorise in the trace's own
width without fast-math where a float min/max would not: their smallest and largest and the
largest negative one (sign bit set). The key turns a negative sample's bits around (more
negative bits, the larger magnitude, the smaller value) and keeps the others, so the smallest
key is the largest negative's where there is a negative and the smallest bits' otherwise, the
largest key the largest bits' where there is a non-negative sample and the smallest bits'
otherwise. (The key of every sample in the loop, ``i >> 31`` and ``&``, is typed int64 by
numba: a quarter of the lanes, and the pass 2.8 instead of 2.2 ms over 4 M float32 samples.)

Over a chunk, the extremes and the sides are one loop indexed from 0 and the changes another
(both vectorised; the extremes in a loop of their own read the chunk twice: 10 % more time over
4 M float32 samples on an AMD EPYC of the first Zen generation); the changes are
then visited by the 64-bit words of change bytes, each nonzero word's set bytes lowest first
by their bit's index (a de Bruijn multiply, not a test of each byte: the branch that
mispredicted at every change), and the band is checked only on the samples of a run that
waits for it. The same structure as the adaptive
kernel (:mod:`diagnostics._trigger_kernel`).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["WINDOW", "fixed_changes"]

#: Samples kept around each rising change's run start ``s``: ``x[s - WINDOW // 2 .. s + WINDOW // 2]``.
WINDOW = 15
#: Samples per chunk.
_WIDTH = 512
#: 64-bit de Bruijn constant and its table: ``_CTZ[((b & -b) * _DE_BRUIJN) >> 58]`` is the index of
#: the lowest set bit of ``b`` (Leiserson, Prokop & Randall 1998).
_DE_BRUIJN = np.uint64(0x03F79D71B4CB0A89)
_CTZ = np.array([0, 1, 48, 2, 57, 49, 28, 3, 61, 58, 50, 42, 38, 29, 17, 4, 62, 55, 59, 36, 53, 51, 43, 22, 45, 39,
                 33, 30, 24, 18, 12, 5, 63, 47, 56, 27, 60, 41, 37, 16, 54, 35, 52, 21, 44, 32, 23, 11, 46, 26, 40,
                 15, 34, 20, 31, 10, 25, 14, 19, 9, 13, 8, 7, 6], dtype=np.int64)


@numba.njit(cache=True, nogil=True)
def fixed_changes(x, keyed, keys, levels, starts, before, after, windows, extremes):
    """State changes of the fixed-level trigger over ``x``; their count ``m``, or ``-1 - m`` when there are
    more than the buffers hold (the changes are still counted to the end, so that the caller's
    second call can have buffers of exactly their size; the extremes are then complete too).

    Parameters
    ----------
    x : float32 or float64 array, shape (n,), n >= 2
        Samples, V.
    keyed : int32 or int64 array, shape (n,)
        ``x`` viewed as integers of its width.
    keys : integer array of ``keyed``'s dtype, shape (3,)
        The magnitude mask, the largest and the smallest integer.
    levels : array of ``x``'s dtype, shape (3,)
        Level, upper band edge, lower band edge, V.
    starts : int64 array
        Out: the first sample of the run each change happens at (>= 1).
    before, after : float64 arrays, the size of ``starts``
        Out: ``x[s - 1]`` and ``x[s]`` at each change's run start ``s``.
    windows : float64 array, shape (R, WINDOW)
        Out: row ``r`` holds ``x[s - WINDOW // 2 + c]`` around the run start of the ``r``-th
        change to high (``nan`` outside the trace).
    extremes : integer array of ``keyed``'s dtype, shape (2,)
        Out: the keys of the smallest and the largest sample.
    """
    n = x.size
    cap = starts.size
    cap_rises = windows.shape[0]
    lev, hi, lo = levels[0], levels[1], levels[2]
    mask, smallest = keys[0], keys[2]
    lowest, highest, negative = keys[1], keys[2], keys[2]  # of the bits; the largest negative
    side = np.zeros(_WIDTH + 1, dtype=np.uint8)
    change = np.zeros(_WIDTH, dtype=np.uint8)
    words = change.view(np.uint64)
    half = WINDOW // 2
    state = x[0] >= lev  # the initial state: the side of the first sample
    high = state  # the side of the current run
    run_start = 0
    pending = False  # the run is on the other side of the state and has not reached its band edge
    m = 0
    r = 0
    full = False
    for i0 in range(0, n, _WIDTH):
        size = min(_WIDTH, n - i0)
        xs = x[i0 : i0 + size]  # indices from 0 by range: no negative-index wrap, so vectorised
        ks = keyed[i0 : i0 + size]
        # the changes in a loop of their own: one that read side[j] after writing side[j + 1]
        # would not vectorise (2.7x the time)
        side[0] = high
        for j in range(size):
            i = ks[j]
            lowest = i if i < lowest else lowest
            highest = i if i > highest else highest
            v = i if i < 0 else smallest
            negative = v if v > negative else negative
            side[j + 1] = xs[j] >= lev
        for j in range(size):
            change[j] = side[j + 1] != side[j]
        for j in range(size, _WIDTH):
            change[j] = 0
        # a waiting run that goes on into this chunk (its start is no change here); then the run
        # starts, in order: each nonzero word's change bytes lowest first (byte b of a word is its
        # bit 8 b, found by the de Bruijn multiply: no test of each of the eight bytes)
        w = -1
        word = np.uint64(0)
        waiting = pending and change[0] == 0
        while True:
            if waiting:
                waiting = False
                first = 0
            else:
                while word == 0 and w < _WIDTH // 8 - 1:
                    w += 1
                    word = words[w]
                if word == 0:
                    break
                low = word & (~word + np.uint64(1))  # the lowest set bit
                word ^= low
                first = 8 * w + (_CTZ[np.int64((low * _DE_BRUIJN) >> np.uint64(58))] >> 3)
                high = side[first + 1] == 1
                run_start = i0 + first
                pending = high != state
                if not pending:
                    continue
            # the band, over this run's samples until it is reached (or the run ends)
            for q in range(first, size):
                if q > first and change[q] != 0:
                    break
                v = xs[q]
                if v >= hi or v <= lo:
                    pending = False
                    state = high
                    # once a change finds no room, the rest are counted, not stored
                    full = full or m >= cap or (state and r >= cap_rises)
                    if not full:
                        starts[m] = run_start
                        before[m] = x[run_start - 1]
                        after[m] = x[run_start]
                        if state:
                            c0 = run_start - half
                            if 0 <= c0 and c0 + WINDOW <= n:
                                for c in range(WINDOW):
                                    windows[r, c] = x[c0 + c]
                            else:
                                for c in range(WINDOW):
                                    t = c0 + c
                                    windows[r, c] = x[t] if 0 <= t < n else np.nan
                    m += 1
                    if state:
                        r += 1
                    break
    extremes[0] = (negative ^ mask) if lowest < 0 else lowest
    extremes[1] = highest if highest >= 0 else (lowest ^ mask)
    return -1 - m if full else m
