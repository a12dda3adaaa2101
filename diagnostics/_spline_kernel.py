"""The quintic B-spline of :mod:`diagnostics._bspline` as compiled loops (numba).

What the extraction's IAS interpolant does with the spline (:class:`diagnostics.ias.IasInterpolant`),
in loops that keep each value in registers where the numpy version makes a pass over arrays the
length of the pulses per operation (some forty for the prefilter's doubling scans, thirty for the
polynomial pieces, a dozen per evaluation, on 22 k - 69 k pulses of a 40 s record):

- :func:`pole_pass`: one pole of the prefilter, the causal doubling scan, the anti-causal start
  and the anti-causal doubling scan (:func:`diagnostics._bspline.quintic_coefficients`; the causal
  start, a dot product, stays numpy's);
- :func:`pieces`: the polynomial coefficients of every unit interval
  (:func:`diagnostics._bspline.quintic_pieces`);
- :func:`evaluate`: the pulse coordinate of each instant (``np.interp`` of the pulse number
  against the edge instants, less the half pulse and the filter's delay), folded into the
  mirror-extended range, and the spline there by Horner's rule
  (:meth:`diagnostics.ias.IasInterpolant.__call__`);
- :func:`fir_valid`: the FIR filters over the pulse index (the anti-aliasing filter before the
  spline, the timing-noise high-pass), ``np.convolve(..., mode="valid")``, which numpy forms by a
  BLAS dot product per output (22 k calls of 31 or 63 taps).

Numbers: the same operations in the same order as the numpy version (each doubling step reads the
values before it, as numpy's separate product and sum do; ``np.interp``'s search and formula,
``slope * (x - x_j) + y_j`` with its fallback where that is not a number; Horner's product, then
sum), no fast-math (LLVM neither reorders nor fuses floating-point operations): the same
coefficients, pieces and values bit for bit (``tests/diagnostics/test_spline_kernel.py``). The FIR
filter's sums are added in a fixed order of its own where numpy's BLAS dot product adds them in the
order of the BLAS build (and CPU): they agree to rounding and are no further from the exact sums.
Compiled ahead of time by :mod:`diagnostics._aot` (kernel ``spline``); where there is no compiled
copy the numpy version runs (no numba import).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["evaluate", "fir_valid", "pieces", "pole_pass"]

#: Outputs of :func:`fir_valid` formed together (their four partial sums: 8 KB).
_TILE = 256


@numba.njit(cache=True, nogil=True)
def pole_pass(c, z, buf):
    """One pole ``z`` of the prefilter, in place on ``c`` (float64, ``n >= 2``; ``c[0]`` already the causal start).

    The causal scan ``c_k <- c_k + z c_{k-1}`` as doubling steps ``c[s:] += z^s c[:-s]`` (``s = 1, 2,
    4, ...`` while ``z^s`` is not zero), the anti-causal start ``z / (z^2 - 1) (c_{n-1} + z c_{n-2})``,
    ``c <- -z c`` with that start at ``n - 1``, and the anti-causal scan ``c[:-s] += z^s c[s:]``.
    ``buf`` (float64, size ``n``) is work space.
    """
    n = c.size
    s, zs = 1, z
    while s < n and zs != 0.0:
        m = n - s
        head = c[:m]
        tmp = buf[:m]
        for k in range(m):
            tmp[k] = head[k] * zs
        tail = c[s:]
        for k in range(m):
            tail[k] += tmp[k]
        s, zs = 2 * s, zs * zs
    last = z / (z * z - 1.0) * (c[n - 1] + z * c[n - 2])
    minus = -z
    for k in range(n):
        c[k] *= minus
    c[n - 1] = last
    s, zs = 1, z
    while s < n and zs != 0.0:
        m = n - s
        tail = c[s:]
        tmp = buf[:m]
        for k in range(m):
            tmp[k] = tail[k] * zs
        head = c[:m]
        for k in range(m):
            head[k] += tmp[k]
        s, zs = 2 * s, zs * zs


@numba.njit(cache=True, nogil=True)
def pieces(padded, weights, out):
    """The spline's polynomial pieces: ``out[r, i] = sum_m weights[m, 5 - r] padded[i + m]``.

    Parameters
    ----------
    padded : float64 array, shape (n + 6,)
        The coefficients, mirror-padded by three either side.
    weights : float64 array, shape (6, 6)
        ``120 beta5`` as polynomials (:data:`diagnostics._bspline._WEIGHTS`).
    out : float64 array, shape (6, n + 1)
        Out: row ``r`` the coefficient of ``t^(5 - r)`` on each interval; each sum from its
        ``m = 0`` product, the others added in order where the weight is not zero.
    """
    width = out.shape[1]
    for r in range(6):
        p = 5 - r
        row = out[r]
        w0 = weights[0, p]
        for i in range(width):
            row[i] = padded[i] * w0
        for m in range(1, 6):
            w = weights[m, p]
            if w != 0.0:
                shifted = padded[m : m + width]
                for i in range(width):
                    row[i] += w * shifted[i]


@numba.njit(cache=True, nogil=True)
def evaluate(at, knots, delay, rows, out):
    """The spline of pulse coordinates at instants: ``out[i] = s(interp(at[i], knots, 0..K) - 1/2 - delay)``.

    Parameters
    ----------
    at : float64 array, shape (M,)
        Instants, s.
    knots : float64 array, shape (K + 1,), K >= 1
        Edge instants, s, increasing (edge ``k`` at pulse number ``k``).
    delay : float
        The filter's delay, pulses.
    rows : float64 array, shape (6, n + 1)
        :func:`pieces` of the spline's ``n`` coefficients.
    out : float64 array, shape (M,)
        Out: the spline's values (``nan`` at a ``nan`` instant).
    """
    size = knots.size
    n = rows.shape[1] - 1
    top = n - 1.0
    period = 2.0 * (n - 1)
    j = 0
    for i in range(at.size):
        x = at[i]
        if x != x:
            out[i] = x
            continue
        # np.interp: the last knot at or below x (-1 below the first, size above the last)
        if x < knots[0]:
            coord = 0.0
        elif x > knots[size - 1]:
            coord = size - 1.0
        elif x == knots[size - 1]:
            coord = size - 1.0
        else:
            # knots[0] <= x < knots[-1]: the j with knots[j] <= x < knots[j + 1], from the last one
            # (the instants usually increase), else by bisection
            if not (knots[j] <= x):
                j = 0
            if not (x < knots[j + 1]):
                if x < knots[j + 2]:
                    j += 1
                else:
                    lo, hi = j + 2, size - 1  # knots[lo] <= x < knots[hi]
                    while hi - lo > 1:
                        mid = (lo + hi) >> 1
                        if knots[mid] <= x:
                            lo = mid
                        else:
                            hi = mid
                    j = lo
            if knots[j] == x:
                coord = float(j)
            else:
                slope = (float(j + 1) - float(j)) / (knots[j + 1] - knots[j])
                coord = slope * (x - knots[j]) + float(j)
                if coord != coord:
                    coord = slope * (x - knots[j + 1]) + float(j + 1)
        coord = coord - 0.5
        coord = coord - delay
        if coord < 0.0 or coord > top:  # the mirror extension (identity inside the range)
            coord = np.fmod(abs(coord), period)
            if coord > top:
                coord = period - coord
        if coord != coord:
            out[i] = coord
            continue
        start = math.floor(coord)
        t = coord - start
        k = int(start) + 1
        k = min(max(k, 0), n)
        value = rows[0, k]
        for r in range(1, 6):
            value = value * t
            value = value + rows[r, k]
        out[i] = value


@numba.njit(cache=True, nogil=True)
def fir_valid(x, h, out):
    """``np.convolve(x, h, mode="valid")`` by four partial sums per output (float64).

    ``out[i] = sum_k x[i + k] h[L - 1 - k]`` for ``i = 0 .. n - L``: the taps ``k`` taken four at a
    time into four partial sums (``k mod 4``), vectorised over the outputs, then added
    ``(p0 + p1) + (p2 + p3)``; numpy sums each output by a BLAS dot product in its own order, so the
    two agree to rounding (a few 1e-16 of the sum of the terms' magnitudes).

    Parameters
    ----------
    x : float64 array, shape (n,)
    h : float64 array, shape (L,), L <= n
    out : float64 array, shape (n - L + 1,)
        Out.
    """
    taps = h.size
    m = out.size
    acc = np.zeros((4, _TILE))
    for i0 in range(0, m, _TILE):  # a tile of outputs at a time: its partial sums stay in cache
        size = min(_TILE, m - i0)
        for p in range(4):
            part = acc[p]
            for i in range(size):
                part[i] = 0.0
        for k in range(taps):
            w = h[taps - 1 - k]
            part = acc[k % 4]
            src = x[i0 + k : i0 + k + size]
            for i in range(size):
                part[i] += src[i] * w
        p0, p1, p2, p3 = acc[0], acc[1], acc[2], acc[3]
        dst = out[i0 : i0 + size]
        for i in range(size):
            dst[i] = (p0[i] + p1[i]) + (p2[i] + p3[i])
