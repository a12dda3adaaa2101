"""The least-squares ramp fit of :mod:`diagnostics.step_instants` as compiled loops over the edges (numba).

What :func:`diagnostics.step_instants.ramp_centres` does once it knows where each edge's
window starts, in two loops that read each window's samples from the trace: the sums of
the plateau samples either side of each window (:func:`plateau_sums`; the levels are then
averaged over neighbouring edges by numpy's running mean), and per edge the window samples
normalised between the levels, the best of the pieces' clipped vertices (the fitted
centre) and what :func:`diagnostics.step_instants._misfit` averages: the plateau samples'
squared deviations and, per eighth of a sample of the centre, the residual of each window
sample (:func:`fit_edges`). The numpy version forms some sixty arrays the length of the
edges per kind of edge (~5-9 ms of CPU each for the rises and the falls of a 40 s, 51.2 kHz
encoder trace, 22 k edges, half of it memory traffic); here each edge's numbers stay in
registers.

Numbers: the same operations in the same order as the numpy version (each sum from its
first term in the order the numpy version adds its columns, each piece's cost from zero
over its plateau terms and then its ramp terms, the bins' residuals accumulated edge by
edge as ``np.bincount`` does), no fast-math (LLVM neither reorders nor fuses floating-point
operations): the same centres and misfit bit for bit (``tests/diagnostics/test_ramp_kernel.py``).
Compiled ahead of time by :mod:`diagnostics._aot` (kernel ``ramp``); where there is no
compiled copy the numpy version runs (no numba import).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["fit_edges", "plateau_sums", "window_count", "window_rows"]


@numba.njit(cache=True, nogil=True)
def plateau_sums(x, start, plateau, width, low, high):
    """Sums of the first and the last ``plateau`` samples of each window (float64, in order).

    Parameters
    ----------
    x : float32 or float64 array, shape (n,)
        Samples, V.
    start : int64 array, shape (E,)
        First sample of each window of ``width`` samples (inside the trace).
    plateau, width : int
        Plateau samples at each end; window length.
    low, high : float64 arrays, shape (E,)
        Out: ``x[s] + x[s + 1] + ...`` over the first and over the last ``plateau`` samples, V.
    """
    for e in range(start.size):
        s = start[e]
        total = np.float64(x[s])
        for c in range(1, plateau):
            total += np.float64(x[s + c])
        low[e] = total
        s += width - plateau
        total = np.float64(x[s])
        for c in range(1, plateau):
            total += np.float64(x[s + c])
        high[e] = total


@numba.njit(cache=True, nogil=True)
def fit_edges(x, start, lo, swing, plateau, offsets, tau, piece_a, piece_b, terms, n_terms, on, n_on, tie,
              first_bin, bins_per_sample, best, squares, count, resid):
    """Fitted centre of each edge and the sums of :func:`diagnostics.step_instants._misfit`.

    Parameters
    ----------
    x : float32 or float64 array, shape (n,)
        Samples, V.
    start : int64 array, shape (E,)
        First sample of each edge's window: ``plateau`` low samples, the ``C`` fitted ones,
        ``plateau`` high samples.
    lo, swing : float64 arrays, shape (E,)
        The level before each window and the swing to the level after it, V.
    plateau : int
        Plateau samples at each end of a window.
    offsets : float64 array, shape (C,)
        Position of fitted sample ``c`` after the edge's sample ``j``, samples.
    tau : float
        Ramp duration, samples.
    piece_a, piece_b : float64 arrays, shape (P,)
        Ends of each piece of the fit range, samples after ``j``.
    terms : int64 array, shape (P * C,)
        Row ``p`` (``C`` entries from ``p * C``): piece ``p``'s plateau terms in the order they are
        summed, ``c`` for sample ``c`` on the low plateau, ``C + c`` on the high one.
    n_terms : int64 array, shape (P,)
        Entries used of each row of ``terms``.
    on : int64 array, shape (P * C,)
        Row ``p``: the samples on the ramp over piece ``p``, in order.
    n_on : int64 array, shape (P,)
        Entries used of each row of ``on``.
    tie : float
        Differences of the sum of squares below this are ties.
    first_bin, bins_per_sample : float
        The misfit's bins of the centre: ``(centre - first_bin) * bins_per_sample``, truncated and
        clipped to the bins of ``resid``.
    best : float64 array, shape (E,)
        Out: the fitted centre of each edge, samples after ``j``.
    squares : float64 array, shape (E,)
        Out: the sum of the squared deviations of each window's plateau samples from their levels,
        units of the swing squared.
    count : float64 array, shape (B,)
        Out (zeroed by the caller): edges per bin.
    resid : float64 array, shape (C, B)
        Out (zeroed by the caller): sum per bin of each fitted sample's residual after the fit.
    """
    n_cols = offsets.size
    n_edges = start.size
    bins = count.size
    tau2 = tau * tau
    # the window samples normalised (0 before the edge, 1 after) and the centre each gives if it
    # lies on the ramp, k - tau (s_k - 1/2): sample c of every edge in row c
    v = np.empty((n_cols, n_edges))
    implied = np.empty((n_cols, n_edges))
    for e in range(n_edges):
        s0 = start[e] + plateau
        level, span = lo[e], swing[e]
        for c in range(n_cols):
            u = (np.float64(x[s0 + c]) - level) / span
            v[c, e] = u
            implied[c, e] = offsets[c] - tau * (u - 0.5)
    # piece by piece, each step a loop over the edges (vectorised; the same operations per edge
    # as the numpy version's arrays)
    best_cost = np.full(n_edges, np.inf)
    best[:] = 0.0
    cost = np.empty(n_edges)
    centre = np.empty(n_edges)
    for p in range(piece_a.size):
        row = p * n_cols
        a, b = piece_a[p], piece_b[p]
        cost[:] = 0.0
        for q in range(n_terms[p]):
            t = terms[row + q]
            if t < n_cols:
                vt = v[t]
                for e in range(n_edges):
                    cost[e] += vt[e] * vt[e]
            else:
                vt = v[t - n_cols]
                for e in range(n_edges):
                    w = vt[e] - 1.0
                    cost[e] += w * w
        m = n_on[p]
        if m > 0:
            ic = implied[on[row]]
            for e in range(n_edges):
                centre[e] = ic[e]
            if m > 1:
                for q in range(1, m):
                    ic = implied[on[row + q]]
                    for e in range(n_edges):
                        centre[e] += ic[e]
                for e in range(n_edges):
                    centre[e] /= m
            for e in range(n_edges):  # np.clip of a finite centre
                centre[e] = min(max(centre[e], a), b)
            for q in range(m):
                ic = implied[on[row + q]]
                for e in range(n_edges):
                    r = centre[e] - ic[e]
                    r *= r
                    r /= tau2
                    cost[e] += r
            for e in range(n_edges):
                if cost[e] < best_cost[e] - tie:
                    best_cost[e] = cost[e]
                    best[e] = centre[e]
        else:  # no sample on the ramp: the piece's middle
            middle = 0.5 * (a + b)
            for e in range(n_edges):
                if cost[e] <= best_cost[e] + tie:
                    best_cost[e] = cost[e]
                    best[e] = middle
    # the misfit's sums: the plateau samples about their levels (the low ones, then the high
    # ones), and per bin of the centre each window sample's residual, edge by edge
    for e in range(n_edges):
        s0 = start[e]
        level, span = lo[e], swing[e]
        total = 0.0
        for c in range(plateau):
            d = (np.float64(x[s0 + c]) - level) / span
            d *= d
            total = d if c == 0 else total + d
        for c in range(plateau):
            d = (np.float64(x[s0 + plateau + n_cols + c]) - level) / span - 1.0
            d *= d
            total += d
        squares[e] = total
        k = np.int64((best[e] - first_bin) * bins_per_sample)
        k = min(max(k, 0), bins - 1)
        count[k] += 1.0
        for c in range(n_cols):
            model = min(max(0.5 + (offsets[c] - best[e]) / tau, 0.0), 1.0)
            resid[c, k] += v[c, e] - model


@numba.njit(cache=True, nogil=True)
def window_rows(rises, falls, kept_first, reach, size, rows, found):
    """The rises whose windows have room, as :func:`diagnostics.step_instants._with_room` finds them.

    Rise ``e``'s window runs from ``j - reach + 1`` to ``j + reach``, ``j = floor(rises[e])``; it has
    room when it lies inside the trace of ``size`` samples and more than one sample clear of the fall
    before it (``falls[e - 1]``, none for the first) and of its own fall (``falls[e]``; ``nan``: no
    room). ``kept_first`` (int64, shape (E,)): the first sample of each rise's kept window.

    ``rows`` (int64, shape (E,)): out, the rises with room, in order; ``found`` (int64, shape (2,)):
    out, their count and the column of the kept windows at which every one of their windows starts.
    Returns 0, or -1 where the windows start at different columns (the numpy version then gathers).
    """
    m = 0
    col0 = 0
    for e in range(rises.size):
        j = np.int64(math.floor(rises[e]))
        first = j - reach + 1
        last = j + reach
        before = falls[e - 1] if e > 0 else -math.inf
        after = falls[e]
        if first > before + 1.0 and last < after - 1.0 and first >= 0 and last < size:
            offset = first - kept_first[e]
            if m == 0:
                col0 = offset
            elif offset != col0:
                return -1
            rows[m] = e
            m += 1
    found[0] = m
    found[1] = col0
    return 0


@numba.njit(cache=True, nogil=True)
def _window_sums(values, span, lead):
    """``out[e] = sum(values[max(e - lead, 0) : e - lead + span])`` (float64, ``1 <= span <= n``).

    Whole windows as sums of power-of-two blocks (``b_{2m}[a] = b_m[a] + b_m[a + m]``, the blocks of
    ``span``'s binary digits added from the lowest), a few passes instead of ``span``; the windows
    cut by the ends summed term by term.
    """
    n = values.size
    out = np.zeros(n)
    whole = n - span + 1  # windows starting at a = 0 .. whole - 1 lie inside
    block = values.copy()  # block[a] = sum(values[a : a + size]), for a < n - size + 1
    size = 1
    offset = 0
    rest = span
    while rest > 0:
        if rest & 1:
            head = out[lead : lead + whole]
            part = block[offset : offset + whole]
            for a in range(whole):
                head[a] += part[a]
            offset += size
        rest >>= 1
        if rest > 0:
            valid = n - 2 * size + 1
            later = block[size : size + valid]
            for a in range(valid):  # in place, front to back: block[a + size] is read before it is written
                block[a] += later[a]
            size *= 2
    for e in range(n):  # the windows the ends cut
        a = e - lead
        if 0 <= a < whole:
            continue
        total = 0.0
        for q in range(max(a, 0), min(a + span, n)):
            total += values[q]
        out[e] = total
    return out


@numba.njit(cache=True, nogil=True)
def window_count(samples, rows, col0, plateau, width, smooth, below, above, low, high, counts):
    """The count of :func:`diagnostics.step_instants.edge_duration`, from the windows the trigger kept.

    Per window (row ``rows[e]`` of ``samples``, its first sample at column ``col0``, ``width``
    samples): the means of its first and of its last ``plateau`` samples (summed in order), each
    averaged over ``smooth`` neighbouring windows (a centred running mean, shorter at the ends, as
    :func:`diagnostics._local_fits.running_mean`: the sum of the values over the count); then, over
    the windows whose swing (the later level less the earlier) is positive, the inner samples
    normalised between the levels, ``(v - lo) / swing``, strictly between ``below`` and ``above``.

    Parameters
    ----------
    samples : float64 array, shape (R, W)
        The samples around each rise (:class:`diagnostics.hysteresis.RiseWindows`), V.
    rows : int64 array, shape (E,), E >= 1
        The row of each window.
    col0, plateau, width, smooth : int
    below, above : float
        The band of normalised values counted.
    low, high : float64 arrays, shape (E,)
        Work space: the plateau means, then the levels before and after each window, V.
    counts : int64 array, shape (2,)
        Out: the samples counted, and the windows with a positive swing.

    Notes
    -----
    The running sums are formed as sums of power-of-two blocks (:func:`_window_sums`), where
    numpy's ``np.convolve`` sums each window by a BLAS dot product: the levels can differ from
    numpy's in their last bits, and a normalised sample moves across ``below`` or
    ``above`` only when it lies within that of them (the count is an integer: the duration is
    otherwise the same number).
    """
    n = rows.size
    for e in range(n):
        r = rows[e]
        total = samples[r, col0]
        for c in range(1, plateau):
            total += samples[r, col0 + c]
        low[e] = total / plateau
        c1 = col0 + width - plateau
        total = samples[r, c1]
        for c in range(1, plateau):
            total += samples[r, c1 + c]
        high[e] = total / plateau
    if n > 2 and smooth > 1:
        span = min(smooth, n if n % 2 == 1 else n - 1)
        lead = (span - 1) // 2
        lo_sum = _window_sums(low, span, lead)
        hi_sum = _window_sums(high, span, lead)
        for e in range(n):
            count = min(e + span - 1 - lead, n - 1) - max(e - lead, 0) + 1
            low[e] = lo_sum[e] / count
            high[e] = hi_sum[e] / count
    inner = width - 2 * plateau
    counted = np.int64(0)
    good = 0
    for e in range(n):
        level = low[e]
        swing = high[e] - level
        if not swing > 0.0:
            continue
        good += 1
        row = samples[rows[e], col0 + plateau : col0 + plateau + inner]
        here = np.int64(0)
        for c in range(inner):  # without branches: vectorised
            v = (row[c] - level) / swing
            here += np.int64(v > below) * np.int64(v < above)
        counted += here
    counts[0] = counted
    counts[1] = good
