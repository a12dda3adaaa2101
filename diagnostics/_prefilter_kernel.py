"""The mains check of :mod:`diagnostics.prefilter` on a photoelectric encoder as compiled loops (numba).

What :func:`diagnostics.prefilter.clean_edges` and :func:`diagnostics.prefilter.mains_interference`
do per edge, in loops where the numpy version makes a pass over arrays the length of the edges
per operation:

- :func:`square_samples`: the samples in the middle of each pulse's high and low part (a quarter
  and three quarters of its period after its rise, rounded to the nearest sample and clipped to
  the trace), read in one loop (two gathers from a 16 MB trace, each with its index arithmetic,
  in numpy);
- :func:`line_sums`: the cosines and sines of a mains line's harmonics from the line's own by
  the angle-addition recurrence and their sums weighted by the pitch means' deviations (ten
  operations per edge and harmonic and two ``einsum`` calls in numpy, each a pass).

Numbers: the same operations in the same order as the numpy version (``rint`` of
``e + 0.25 p``; each recurrence product rounded, then the sum or difference), no fast-math (LLVM
neither reorders nor fuses floating-point operations): the same samples and harmonics bit for bit;
the sums over the harmonics are added in blocks where ``einsum`` adds them in its own order, so they
agree with it to rounding (``tests/diagnostics/test_prefilter_kernel.py``: and the hum read as
closely to a known one). Compiled ahead of time by :mod:`diagnostics._aot`
(kernel ``prefilter``); where there is no compiled copy the numpy version runs (no numba import).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["line_sums", "square_samples"]


@numba.njit(cache=True, nogil=True)
def square_samples(x, edges, high, low):
    """The samples a quarter and three quarters of each period after each edge.

    Parameters
    ----------
    x : float32 or float64 array, shape (n,)
        Samples, V.
    edges : float64 array, shape (K + 1,)
        Edge instants, samples (finite).
    high, low : float64 arrays, shape (K,)
        Out: ``x[clip(rint(e_k + 0.25 p_k), 0, n - 1)]`` and the same at ``0.75 p_k``, with
        ``p_k = e_{k+1} - e_k``, V.
    """
    top = x.size - 1
    for k in range(high.size):
        e = edges[k]
        period = edges[k + 1] - e
        i = np.int64(np.rint(e + 0.25 * period))
        i = min(max(i, 0), top)
        high[k] = np.float64(x[i])
        i = np.int64(np.rint(e + 0.75 * period))
        i = min(max(i, 0), top)
        low[k] = np.float64(x[i])


#: Terms summed into one partial sum before it is added to the total (:func:`line_sums`).
_BLOCK = 256


@numba.njit(cache=True, nogil=True)
def line_sums(dev, c1, s1, re, im):
    """The weighted sums of a mains line's harmonics ``1 .. H``: ``re[h - 1] = sum_i dev_i cos(h phi_i)``
    and ``im[h - 1]`` the same with the sines.

    ``dev``, ``c1``, ``s1`` (float64, shape (K,)): the weighted deviations of the pitch means and
    the cosines and sines of the line's phase at each; ``re``, ``im`` (float64, shape (H,)): out.
    Each harmonic's cosine and sine from the one below by the angle-addition recurrence
    (``c_h = c_{h-1} c_1 - s_{h-1} s_1``, ``s_h = s_{h-1} c_1 + c_{h-1} s_1``, the numpy version's
    values); the products summed in blocks of :data:`_BLOCK` terms, four partial sums per block
    added pairwise, each block's sum then added to the total (numpy's ``einsum`` sums in another
    order: the sums agree to rounding, a few 1e-16 of the sum of the terms' magnitudes).
    """
    count = re.size
    n = dev.size
    c = np.empty(_BLOCK)
    sn = np.empty(_BLOCK)
    for h in range(count):
        re[h] = 0.0
        im[h] = 0.0
    for b0 in range(0, n, _BLOCK):
        size = min(_BLOCK, n - b0)
        d = dev[b0 : b0 + size]
        base_c = c1[b0 : b0 + size]
        base_s = s1[b0 : b0 + size]
        for i in range(size):
            c[i] = base_c[i]
            sn[i] = base_s[i]
        for h in range(count):
            if h > 0:
                for i in range(size):  # vectorised: the recurrence of every term of the block
                    prev = c[i]
                    c[i] = prev * base_c[i] - sn[i] * base_s[i]
                    sn[i] = sn[i] * base_c[i] + prev * base_s[i]
            # four partial sums each (independent additions), added pairwise, then to the total
            r0 = r1 = r2 = r3 = 0.0
            q0 = q1 = q2 = q3 = 0.0
            i = 0
            while i + 4 <= size:
                r0 += d[i] * c[i]
                r1 += d[i + 1] * c[i + 1]
                r2 += d[i + 2] * c[i + 2]
                r3 += d[i + 3] * c[i + 3]
                q0 += d[i] * sn[i]
                q1 += d[i + 1] * sn[i + 1]
                q2 += d[i + 2] * sn[i + 2]
                q3 += d[i + 3] * sn[i + 3]
                i += 4
            while i < size:
                r0 += d[i] * c[i]
                q0 += d[i] * sn[i]
                i += 1
            re[h] += (r0 + r1) + (r2 + r3)
            im[h] += (q0 + q1) + (q2 + q3)
