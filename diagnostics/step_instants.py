"""Sub-sample instants of the edges of a two-level pulse train, from the area under the step.

Why
---
The trigger (:mod:`diagnostics.hysteresis`) times an edge where the straight
line between the two samples around the level crosses it. That is exact when
both samples lie on a linear edge, which needs an edge at least two samples
long; at 51.2 kHz the photoelectric sensor's 20 us edge covers about one
sample, and the line then runs from a plateau sample to a ramp sample: the
instant is off by up to 5 % of a sample period, in a pattern that repeats
with the edge's phase against the sampling clock, so it beats into spurious
tones (1.06 deg/s at an absent component, 56 % on a 2 deg/s tone at 40 Hz).

Method
------
Between a low plateau ``lo`` and a high plateau ``hi``, the step's samples
``s_k = (x_k - lo) / (hi - lo)`` over a window ``k = m .. M`` that holds the
whole transition sum to ``M + 1/2 - e`` for a step centred at ``e`` (samples):
the sampled sum of a step is its integral when the edge is band-limited below
the sampling rate (Poisson's summation formula), whatever its shape. A linear
edge of duration ``tau`` is not band-limited; its error terms are
``sinc(m tau / T) / (pi m)``, small when ``tau`` is near a whole number of
samples. Measured on linear edges at random sub-sample positions (RMS error
of the instant, in samples; ``tests/diagnostics/test_step_instants.py``):

======================  ======  =======  ======  ======  ======
edge duration, samples  0.5     1.024    1.5     2.048   3.0
======================  ======  =======  ======  ======  ======
linear interpolation    0.179   0.082    0.042   0.016   0.0005
area under the step     0.139   0.0068   0.048   0.0066  0.0000
used by default         area    area     linear  linear  linear
======================  ======  =======  ======  ======  ======

(1.024 and 2.048 samples: the 20 us photoelectric edge at 51.2 and 102.4 kHz.) ``lo`` and ``hi`` are the
means of the ``plateau`` samples either side of the window, averaged over 33
neighbouring edges (their noise would otherwise dominate; a drifting offset
is still followed). The area gives the step's centre, not its crossing of the trigger
level; the difference is a constant for a given edge shape, so the median
difference over the record is subtracted: the instants keep the trigger's
convention, and edges left as the trigger timed them stay consistent.

The area is used only when the edges are shorter than 1.4 samples (mean
duration estimated from the samples between 20 and 80 % of the step): on
longer linear edges the trigger's two-sample interpolation is already exact
and sums less noise (at 102.4 kHz, 0.2 V noise: 0.75 against 0.98 us RMS).
An edge is refined only when its window and plateaus lie inside its own low
gap and pulse (no other edge among them) and the result stays within one
half sample of that convention; others keep the trigger's instant.
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics._local_fits import running_mean
from diagnostics._order_stats import median

__all__ = ["edge_duration", "refine_rises"]

#: Largest window half-length, samples (the transition must lie inside: edges up to ~5 samples).
HALF_WINDOW = 4
#: Plateau samples averaged beyond each end of the window.
PLATEAU = 3
#: Edges shorter than this (samples) are timed by their area; longer ones keep the
#: trigger's linear interpolation, exact on a linear edge over two samples or more and
#: less noisy there (it weighs two samples, the area a window of them).
AREA_BELOW_SAMPLES = 1.4
#: Edges over which the plateau levels are averaged.
EDGES_SMOOTHED = 33


def _steps(
    x: np.ndarray, rises: np.ndarray, falls: np.ndarray, half: int, plateau: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Edges with room for the window, their normalised window samples and first window sample."""
    j = np.floor(rises).astype(np.int64)
    reach = half + plateau
    first = j - reach + 1
    last = j + reach
    prev_fall = np.concatenate(([-np.inf], falls[:-1]))
    ok = (first > prev_fall + 1) & (last < falls - 1) & (first >= 0) & (last < x.size)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return None
    # the windows gathered column by column (sample c of every window at once): numpy's
    # per-row gathers and reductions over a short last axis cost ~10x more; each mean below
    # sums its columns in order and divides, as ``mean(axis=1)`` does over a row
    win = x.take(first[idx][None, :] + np.arange(2 * reach)[:, None])  # row c: sample c of each
    cols = [row.astype(np.float64) for row in win]
    # plateau levels averaged over neighbouring edges too: their noise would otherwise
    # dominate the area's (a drifting offset is still followed, over ~EDGES_SMOOTHED edges)
    lo = running_mean(_column_sum(cols[:plateau]) / plateau, EDGES_SMOOTHED)
    hi = running_mean(_column_sum(cols[-plateau:]) / plateau, EDGES_SMOOTHED)
    swing = hi - lo
    good = swing > 0
    if not good.all():
        idx, lo, swing = idx[good], lo[good], swing[good]
        cols = [c[good] for c in cols]
    frac = np.empty((2 * half, idx.size))  # row c: sample c of each window, normalised
    for c, col in enumerate(cols[plateau:-plateau]):
        np.subtract(col, lo, out=frac[c])
        frac[c] /= swing
    return idx, frac.T, first[idx] + plateau


def _column_sum(cols: list[np.ndarray]) -> np.ndarray:
    """``cols[0] + cols[1] + ...`` in that order (a row sum over the columns, as numpy's)."""
    total = cols[0].copy()
    for col in cols[1:]:
        total += col
    return total


def edge_duration(x: np.ndarray, rises: np.ndarray, falls: np.ndarray) -> float:
    """Mean duration of the rising edges, samples (``nan`` when none has room).

    Estimated from the samples between 20 % and 80 % of the step (60 % of a
    linear edge), in a window of :data:`HALF_WINDOW` samples either side.
    """
    steps = _steps(x, rises, falls, HALF_WINDOW, PLATEAU)
    if steps is None:
        return float("nan")
    frac = steps[1]
    inside = _column_sum([((c > 0.2) & (c < 0.8)).astype(np.int64) for c in frac.T])
    # the mean, not the median: the count is 0.6 tau on average but an integer per edge
    return float(np.mean(inside)) / 0.6


def refine_rises(
    x: np.ndarray, rises: np.ndarray, falls: np.ndarray, *, half: int | None = None, plateau: int = PLATEAU
) -> np.ndarray:
    """Rising-edge instants from the area under each step.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Voltage samples, V.
    rises : ndarray, shape (P,)
        Rising-edge instants from the trigger, samples (fractional).
    falls : ndarray, shape (P,)
        ``falls[k]`` ends the pulse begun at ``rises[k]`` (``nan`` when unknown), samples.
    half : int, optional
        Window half-length, samples. Default: the trigger's instants are kept
        unless the mean edge is shorter than :data:`AREA_BELOW_SAMPLES`;
        then the window is as short as the edges allow,
        ``ceil(tau / 2 + 1.5)`` for the mean edge duration ``tau``
        (:func:`edge_duration`), between 2 and :data:`HALF_WINDOW` (fewer
        samples, less noise summed).
    plateau : int
        Plateau samples either side of the window.

    Returns
    -------
    ndarray, shape (P,)
        Edge instants, samples, in the trigger's convention (the crossing of
        its level): the refined step centres less their median difference
        from the trigger's instants; the trigger's instants where not refined.
    """
    out = rises.astype(np.float64, copy=True)
    if rises.size == 0:
        return out
    if half is None:
        tau = edge_duration(x, rises, falls)
        if not tau < AREA_BELOW_SAMPLES:  # nan too: no edge with room
            return out
        half = int(min(HALF_WINDOW, max(2, math.ceil(tau / 2.0 + 1.5))))
    steps = _steps(x, rises, falls, half, plateau)
    if steps is None:
        return out
    idx, frac, start = steps
    area = _column_sum(list(frac.T))  # the row sums, in numpy's order
    centre = start + 2 * half - 0.5 - area  # window = start .. start + 2 half - 1
    diff = centre - rises[idx]
    ok = np.isfinite(diff)
    if not ok.any():
        return out
    shift = median(diff[ok])
    keep = ok & (np.abs(diff - shift) < 0.5)
    out[idx[keep]] = centre[keep] - shift
    return out
