"""Sub-sample instants of the edges of a two-level pulse train: equalised phases or the step's area.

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

Equalised phases, both edges (the default on long records)
------------------------------------------------------------
The area sums a window of samples and with them their noise: at 0.1-0.2 V of
noise it read the 51.2 kHz encoder's absent components 1.2-2.4 x higher than bare
linear crossings with a least-squares fit (``tests/diagnostics/floor_signals.py``).
With at least :data:`EQUALISE_MIN_EDGES` edges whose sub-sample phases spread over
the sample period, short edges are instead timed by linear interpolation with its
bias undone by :func:`equalise_phases` (the crossings' phases mapped through their
own distribution function: a turning shaft's edges fall at uniformly distributed
phases), for the rising and the falling edge of each pulse alike, and each pulse's
instant is the mean of the two less a constant (the instant of the middle of the
hole, with half the noise power; a bent-path term ``d^2 t'' / 8`` removed). RMS
error in samples, 1.024-sample linear edges at random phases, noise in units of
the swing (one edge; the pair halves the power):

=========================  ======  ======  ======
noise / swing              0.004   0.02    0.04
=========================  ======  ======  ======
linear interpolation       0.058   0.062   0.074
area under the step        0.012   0.049   0.098
equalised linear           0.006   0.023   0.046
=========================  ======  ======  ======

Fitted centres first, where the edges are linear ramps
------------------------------------------------------
A linear crossing of a 1-sample edge carries the noise of the plateau sample beside
the ramp sample, and equalisation stretches it where it stretches the phases: at 0.2 V
of noise it left the pulse instants 0.044 samples RMS (0.058 per edge), white (the
only correlation between neighbours is the bent-path term's, -0.06 at lag 1), and the
absent components at 1.1 x the floor. Each edge's centre is therefore first fitted by
a linear ramp of the measured duration to its own samples (:func:`ramp_centres`: least
squares, the maximum-likelihood centre in white noise, which times a 1-sample edge
from its one ramp sample, ``tau sigma / swing``: 0.043 per edge, 0.032 the pair), and
the fitted centres' phases are equalised. Only where the record's edges are linear
ramps to within their noise (:func:`_misfit`, at most :data:`MISFIT_MAX` of the swing):
fitted to another shape (an RC or error-function edge) the centre's error is not a
monotone function of the phase and equalisation cannot undo it, so such records keep
the equalised crossings.

Either refinement is used only when the edges are shorter than 1.4 samples (mean
duration estimated from the samples between 20 and 80 % of the step): on
longer linear edges the trigger's two-sample interpolation is already exact
and sums less noise (at 102.4 kHz, 0.2 V noise: 0.75 against 0.98 us RMS).
An edge is refined only when its window and plateaus lie inside its own low
gap and pulse (no other edge among them) and the result stays within one
half sample of that convention; others keep the trigger's instant. (The
equalised instants mark the middle of each hole: they differ from the rise by
half the hole's time, which a speed fluctuation changes, so no per-edge bound
applies to them.)
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from diagnostics._local_fits import running_mean
from diagnostics._order_stats import median
from diagnostics.hysteresis import RiseWindows

__all__ = ["edge_duration", "equalise_phases", "ramp_centres", "refine_rises"]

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
#: Fewest edges whose sub-sample phases are equalised (the map's own error is about
#: ``0.4 / sqrt(K)`` samples RMS: 0.009 at this count); fewer are timed by their area.
EQUALISE_MIN_EDGES = 2048
#: Bins of the phase histogram that must each hold between 1/4 and 4 times their share
#: for the phases to count as spread over the sample period (not locked to the clock).
_SPREAD_BINS = 16
#: Samples around a crossing between samples ``j`` and ``j + 1`` over which a ramp's position is
#: fitted (:func:`ramp_centres`), as offsets from ``j``: every sample an edge shorter than
#: :data:`AREA_BELOW_SAMPLES` can cover with its centre in :data:`_FIT_RANGE`.
_FIT_OFFSETS = (-1, 0, 1, 2)
#: Range of the fitted centre, samples after ``j`` (wherever the trigger's level lies on the edge).
_FIT_RANGE = (-1.0, 2.0)
#: Largest departure of the edges from a linear ramp (:func:`_misfit`, a fraction of the swing)
#: for their fitted centres to be used: the generator's linear edges read at most 0.006 (0.2 V of
#: noise), an error-function edge 0.035, an RC (exponential) one 0.028.
MISFIT_MAX = 0.015
#: Bins per sample of the fitted centres' phase over which the fit's residuals are averaged
#: (:func:`_misfit`), and fewest edges in a bin for its mean to count.
_MISFIT_BINS = 8
_MISFIT_MIN_EDGES = 16
#: Differences of the normalised sum of squares below this are ties (rounding).
_TIE = 1e-12
#: Largest departure of a pulse's duty (high time over period) from the median duty for
#: its fall to be averaged with its rise.
_DUTY_TOLERANCE = 0.1


def _steps(
    x: np.ndarray, rises: np.ndarray, falls: np.ndarray, half: int, plateau: int,
    windows: RiseWindows | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Edges with room for the window, their normalised window samples and first window sample.

    ``windows``: the samples around each rise the trigger's pass kept (the same values as
    a gather from ``x``, which is then skipped when they cover every window).
    """
    j = np.floor(rises).astype(np.int64)
    reach = half + plateau
    first = j - reach + 1
    idx = _with_room(first, j + reach, np.concatenate(([-np.inf], falls[:-1])), falls, x.size)
    if idx.size == 0:
        return None
    cols = _kept_columns(windows, first, idx, 2 * reach)
    if cols is None:
        # the windows gathered whole, in trace order (one fancy index of a sliding view: each
        # window's samples contiguous, the trace read once, front to back - a gather of sample c
        # of every window at once went over it 2 reach times), then widened column by column
        # (sample c of every window): numpy's reductions over a short last axis cost ~10x more;
        # each mean below sums its columns in order and divides, as ``mean(axis=1)`` does over a row
        win = np.lib.stride_tricks.sliding_window_view(x, 2 * reach)[first[idx]]
        cols = [win[:, c].astype(np.float64) for c in range(2 * reach)]
    idx, lo, swing, cols = _plateau_levels(idx, cols, plateau, rising=True)
    frac = np.empty((2 * half, idx.size))  # row c: sample c of each window, normalised
    for c, col in enumerate(cols[plateau:-plateau]):
        np.subtract(col, lo, out=frac[c])
        frac[c] /= swing
    return idx, frac.T, first[idx] + plateau


def _with_room(first: np.ndarray, last: np.ndarray, before: np.ndarray, after: np.ndarray, n: int) -> np.ndarray:
    """Indices of the edges whose samples ``first .. last`` lie inside the trace of ``n`` samples and
    between the opposite edges ``before`` and ``after`` either side, one sample clear (``nan``: unknown,
    no room)."""
    with np.errstate(invalid="ignore"):
        ok = (first > before + 1) & (last < after - 1) & (first >= 0) & (last < n)
    return np.flatnonzero(ok)


def _plateau_levels(idx: np.ndarray, cols: list[np.ndarray], plateau: int, *, rising: bool
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    """The level before each window and the swing to the level after it, from the means of the
    window's first and last ``plateau`` samples (``cols``: sample c of every window), each averaged
    over :data:`EDGES_SMOOTHED` neighbouring edges; only the edges whose swing has the edge's sign
    are kept. Returns their ``idx``, levels, swings and columns."""
    lo, swing, good = _levels(_column_sum(cols[:plateau]), _column_sum(cols[-plateau:]), plateau, rising=rising)
    if not good.all():
        idx, lo, swing = idx[good], lo[good], swing[good]
        cols = [c[good] for c in cols]
    return idx, lo, swing, cols


def _levels(low_sum: np.ndarray, high_sum: np.ndarray, plateau: int, *, rising: bool
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The level before each window and the swing to the level after it, from the sums of the window's
    first and last ``plateau`` samples, and which edges' swings have the edge's sign (V)."""
    # averaged over neighbouring edges too: the plateaus' noise would otherwise dominate what is
    # read against them (a drifting offset is still followed, over ~EDGES_SMOOTHED edges)
    lo = running_mean(low_sum / plateau, EDGES_SMOOTHED)
    swing = running_mean(high_sum / plateau, EDGES_SMOOTHED) - lo
    return lo, swing, swing > 0 if rising else swing < 0


def _kept_column(windows: RiseWindows | None, first: np.ndarray, idx: np.ndarray, width: int) -> int | None:
    """The column of the trigger's kept windows at which every window ``first[idx] ..
    first[idx] + width - 1`` starts; None when they do not hold them all at one column offset."""
    if windows is None or windows.first.size != first.size or idx.size == 0:
        return None
    offset = first[idx] - windows.first[idx]
    col0 = int(offset[0])
    if col0 < 0 or col0 + width > windows.samples.shape[1] or bool(np.any(offset != col0)):
        return None
    return col0


def _kept_columns(windows: RiseWindows | None, first: np.ndarray, idx: np.ndarray, width: int
                  ) -> list[np.ndarray] | None:
    """Sample ``c`` of every window ``first[idx] .. first[idx] + width - 1``, float64, from the
    trigger's kept windows; None when they do not hold them all at one column offset (then the
    caller gathers from the trace)."""
    col0 = _kept_column(windows, first, idx, width)
    if windows is None or col0 is None:
        return None
    lo, hi = int(idx[0]), int(idx[-1]) + 1
    # idx increases: a slice when it holds every edge from its first to its last (all but
    # an end or two, typically), else the rows gathered
    rows = windows.samples[lo:hi] if hi - lo == idx.size else windows.samples[idx]
    return [rows[:, col0 + c] for c in range(width)]


def _column_sum(cols: list[np.ndarray]) -> np.ndarray:
    """``cols[0] + cols[1] + ...`` in that order (a row sum over the columns, as numpy's)."""
    total = cols[0].copy()
    for col in cols[1:]:
        total += col
    return total


def edge_duration(x: np.ndarray, rises: np.ndarray, falls: np.ndarray, *,
                  windows: RiseWindows | None = None) -> float:
    """Mean duration of the rising edges, samples (``nan`` when none has room).

    Estimated from the samples between 20 % and 80 % of the step (60 % of a
    linear edge), in a window of :data:`HALF_WINDOW` samples either side;
    ``windows``: the samples around the rises the trigger kept
    (:func:`diagnostics.hysteresis.edges_fixed_with_range`), read instead of the trace.
    """
    counted = _duration_compiled(x, rises, falls, windows)
    if counted is not None:
        return counted
    steps = _steps(x, rises, falls, HALF_WINDOW, PLATEAU, windows)
    if steps is None:
        return float("nan")
    frac = steps[1]
    # the mean, not the median: the count is 0.6 tau on average but an integer per edge
    # (the mean count: the total over the edges, exact, over their number)
    inside = int(np.count_nonzero((frac > 0.2) & (frac < 0.8)))
    return inside / int(frac.shape[0]) / 0.6


def _duration_compiled(x: np.ndarray, rises: np.ndarray, falls: np.ndarray, windows: RiseWindows | None
                       ) -> float | None:
    """:func:`edge_duration` by one compiled loop over the trigger's kept windows
    (:func:`diagnostics._ramp_kernel.window_count`: the plateau levels, their running means and the
    count between 20 % and 80 %). The duration is a count over a count, the same number unless a
    normalised sample lies within the levels' last bits of 20 % or 80 % (the running means are
    summed in another order than numpy's). None when there is no compiled copy, no kept windows, or
    they do not hold every window at one column."""
    if windows is None:
        return None
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    if _aot.compiled("ramp") is None:
        return None
    half, plateau = HALF_WINDOW, PLATEAU
    reach = half + plateau
    width = 2 * reach
    if rises.size == 0 or windows.first.size != rises.size or rises.dtype != np.float64:
        return None
    rows, found = np.empty(rises.size, dtype=np.int64), np.zeros(2, dtype=np.int64)
    done, status = _aot.call("ramp", "window_rows", [rises, falls, windows.first, reach, x.size, rows, found])
    if not done or status != 0:
        return None
    idx, col0 = rows[: int(found[0])], int(found[1])
    if idx.size == 0:
        return float("nan")
    if col0 < 0 or col0 + width > windows.samples.shape[1]:
        return None
    low, high, counts = np.empty(idx.size), np.empty(idx.size), np.zeros(2, dtype=np.int64)
    done, _ = _aot.call("ramp", "window_count", [windows.samples, idx, col0, plateau, width, EDGES_SMOOTHED,
                                                 0.2, 0.8, low, high, counts])
    if not done:
        return None
    return int(counts[0]) / int(counts[1]) / 0.6


def _fit_segments(tau: float) -> list[tuple[float, float, list[int], list[int], list[int]]]:
    """The pieces of :data:`_FIT_RANGE` over which the same window samples lie on a ramp of
    ``tau`` samples centred there: each piece's ends and the columns of the window (indices
    into :data:`_FIT_OFFSETS`) on the ramp, before it (low) and after it (high)."""
    lo, hi = _FIT_RANGE
    offsets = np.array(_FIT_OFFSETS, dtype=np.float64)
    cuts = np.concatenate(([lo, hi], offsets - 0.5 * tau, offsets + 0.5 * tau))
    cuts = np.unique(cuts[(cuts >= lo) & (cuts <= hi)])
    out: list[tuple[float, float, list[int], list[int], list[int]]] = []
    for a, b in itertools.pairwise(cuts):
        mid = 0.5 * (a + b)
        cols = range(len(_FIT_OFFSETS))
        out.append((float(a), float(b), [c for c in cols if abs(_FIT_OFFSETS[c] - mid) < 0.5 * tau],
                    [c for c in cols if _FIT_OFFSETS[c] <= mid - 0.5 * tau],
                    [c for c in cols if _FIT_OFFSETS[c] >= mid + 0.5 * tau]))
    return out


def ramp_centres(x: np.ndarray, edges: np.ndarray, before: np.ndarray, after: np.ndarray, tau: float, *,
                 rising: bool, plateau: int = PLATEAU) -> np.ndarray:
    """Centres of linear ramps of ``tau`` samples fitted by least squares to the samples of each edge.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Voltage samples, V.
    edges : ndarray, shape (E,)
        The trigger's crossings of one kind of edge (all rising or all falling), samples
        (``nan`` where unknown).
    before, after : ndarray, shape (E,)
        The opposite edges either side of each (``-inf`` or ``nan`` where none or unknown), samples.
    tau : float
        Edge duration, samples (:func:`edge_duration`), below :data:`AREA_BELOW_SAMPLES`.
    rising : bool
        Rising edges (the level after the edge is the higher one) or falling ones.
    plateau : int
        Plateau samples either side of the fitted window.

    Returns
    -------
    ndarray, shape (E,)
        Fitted centre of each edge, samples; ``nan`` where its window and plateaus do not
        lie between its neighbours and inside the trace.

    Notes
    -----
    The samples ``j - 1 .. j + 2`` around a crossing between ``j`` and ``j + 1``, normalised
    between the plateau levels either side (the means of ``plateau`` samples beyond the
    window, averaged over :data:`EDGES_SMOOTHED` neighbouring edges, as for the area), are
    fitted by ``clip(1/2 + (k - c) / tau, 0, 1)`` in the centre ``c`` alone, exactly: the sum
    of squares is one quadratic in ``c`` on each piece of ``j - 1 .. j + 2`` over which the
    same samples lie on the ramp (:func:`_fit_segments`), so the minimum is the best of the
    pieces' clipped vertices. In white noise this is the maximum-likelihood centre: a sample on
    the ramp weighs ``(swing / tau)^2``, one on a plateau nothing, so a 1-sample edge is timed
    from its one ramp sample (``tau sigma / swing`` RMS), where the linear crossing also carries
    the noise of the plateau sample beside it and the area that of its whole window.
    """
    return _fit_ramps(x, edges, before, after, tau, rising=rising, plateau=plateau)[0]


def _fit_ramps(x: np.ndarray, edges: np.ndarray, before: np.ndarray, after: np.ndarray, tau: float, *,
               rising: bool, plateau: int) -> tuple[np.ndarray, float]:
    """:func:`ramp_centres`, and how far the edges depart from a linear ramp (:func:`_misfit`;
    ``inf`` when too few were fitted to tell).

    By the compiled loops over the edges where there is a copy compiled ahead of time
    (:func:`_fit_ramps_compiled`), else by the numpy passes below; the same numbers.
    """
    out = np.full(edges.size, np.nan)
    fin = np.isfinite(edges)
    j = np.floor(np.where(fin, edges, -1.0)).astype(np.int64)
    first = j + _FIT_OFFSETS[0] - plateau
    # an unknown edge's j of -1 puts its window before the trace: no room
    idx = _with_room(first, j + _FIT_OFFSETS[-1] + plateau, before, after, x.size)
    if idx.size == 0:
        return out, math.inf
    width = len(_FIT_OFFSETS) + 2 * plateau
    start = first[idx]
    done = _fit_ramps_compiled(x, start, idx, tau, rising=rising, plateau=plateau)
    if done is not None:
        kept, best, misfit = done
        out[kept] = j[kept] + best
        return out, misfit
    # sample c of every window, one gather each (sorted indices: the trace read front to back)
    cols = [x[start + c].astype(np.float64) for c in range(width)]
    idx, lo, swing, cols = _plateau_levels(idx, cols, plateau, rising=rising)
    s = [(col - lo) / swing for col in cols[plateau:-plateau]]  # 0 before the edge, 1 after
    low_cost = [v * v for v in s]
    high_cost = [(v - 1.0) * (v - 1.0) for v in s]
    # the centre each sample gives if it lies on the ramp, k - tau (s_k - 1/2); its residual
    # there is (c - that) / tau
    implied = [_FIT_OFFSETS[c] - tau * (v - 0.5) for c, v in enumerate(s)]
    best_cost = np.full(idx.size, np.inf)
    best = np.zeros(idx.size)
    for a, b, on, below, above in _fit_segments(tau):
        cost = _column_sum([low_cost[c] for c in below] + [high_cost[c] for c in above]) \
            if below or above else np.zeros(idx.size)
        if on:
            centre = implied[on[0]].copy() if len(on) == 1 else _column_sum([implied[c] for c in on]) / len(on)
            np.clip(centre, a, b, out=centre)
            for c in on:
                r = centre - implied[c]
                r *= r
                r /= tau * tau
                cost += r
            better = cost < best_cost - _TIE
        else:  # no sample on the ramp: the same cost anywhere on the piece, whose middle is taken
            # (it wins a tie with the pieces either side, whose best is at its ends)
            centre = np.full(idx.size, 0.5 * (a + b))
            better = cost <= best_cost + _TIE
        np.copyto(best_cost, cost, where=better)
        np.copyto(best, centre, where=better)
    out[idx] = j[idx] + best
    return out, _misfit(s, best, tau, cols, lo, swing, plateau)


def _fit_ramps_compiled(x: np.ndarray, start: np.ndarray, idx: np.ndarray, tau: float, *, rising: bool,
                        plateau: int) -> tuple[np.ndarray, np.ndarray, float] | None:
    """:func:`_fit_ramps` for the edges ``idx`` whose windows start at samples ``start``, by the compiled
    loops (:mod:`diagnostics._ramp_kernel`, the same numbers): the edges kept (their swing has the
    edge's sign), their fitted centres (samples after their ``j``) and the misfit; None when there is
    no compiled copy or it does not take ``x``."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    # tau = 0 (edges within one sample: a square wave) divides by zero, which the numpy version
    # carries through as inf and nan and the compiled copy would raise on
    if x.dtype not in (np.float32, np.float64) or not tau > 0 or _aot.compiled("ramp") is None:
        return None
    suffix = "f4" if x.dtype == np.float32 else "f8"
    width = len(_FIT_OFFSETS) + 2 * plateau
    low, high = np.empty(idx.size), np.empty(idx.size)
    done, _ = _aot.call("ramp", f"plateau_sums_{suffix}", [x, start, plateau, width, low, high])
    if not done:
        return None
    lo, swing, good = _levels(low, high, plateau, rising=rising)
    if not good.all():
        idx, start, lo, swing = idx[good], start[good], lo[good], swing[good]
    if idx.size == 0:
        return idx, np.empty(0), math.inf
    pieces = _fit_segments(tau)
    n_cols = len(_FIT_OFFSETS)
    terms = np.zeros((len(pieces), n_cols), dtype=np.int64)
    on = np.zeros((len(pieces), n_cols), dtype=np.int64)
    n_terms = np.zeros(len(pieces), dtype=np.int64)
    n_on = np.zeros(len(pieces), dtype=np.int64)
    for p, (_a, _b, on_p, below, above) in enumerate(pieces):
        row = below + [n_cols + c for c in above]  # summed in this order, as _fit_ramps sums them
        terms[p, : len(row)] = row
        n_terms[p] = len(row)
        on[p, : len(on_p)] = on_p
        n_on[p] = len(on_p)
    lo_range, hi_range = _FIT_RANGE
    bins = round(_MISFIT_BINS * (hi_range - lo_range))
    best, squares = np.zeros(idx.size), np.empty(idx.size)
    count, resid = np.zeros(bins), np.zeros((n_cols, bins))
    done, _ = _aot.call("ramp", f"fit_edges_{suffix}", [
        x, start, lo, swing, plateau, np.array(_FIT_OFFSETS, dtype=np.float64), float(tau),
        np.array([piece[0] for piece in pieces]), np.array([piece[1] for piece in pieces]),
        terms.ravel(), n_terms, on.ravel(), n_on, _TIE, float(lo_range), float(_MISFIT_BINS),
        best, squares, count, resid])
    if not done:
        return None
    return idx, best, _misfit_of(float(np.mean(squares)) / (2 * plateau), count, resid)


def _misfit_of(var: float, count: np.ndarray, resid: np.ndarray) -> float:
    """:func:`_misfit` from the noise variance of one sample ``var`` (units of the swing squared), the
    edges per bin of the fitted centre and the sum per bin of each window sample's residual."""
    used = count >= _MISFIT_MIN_EDGES
    if not used.any():
        return math.inf
    worst = -math.inf
    for sums in resid:
        mean = sums[used] / count[used]
        worst = max(worst, float(np.max(np.abs(mean) - 4.0 * np.sqrt(var / count[used]))))
    return worst


def _misfit(s: list[np.ndarray], centre: np.ndarray, tau: float, cols: list[np.ndarray], lo: np.ndarray,
            swing: np.ndarray, plateau: int) -> float:
    """How far the edges depart from a linear ramp, beyond their noise (units of the swing).

    The residuals of each window sample after the fit, averaged over the edges whose fitted
    centre falls in the same eighth of a sample (a shape that is not a linear ramp leaves the
    same residual at the same phase, whatever the noise; a linear ramp leaves noise): the
    largest such mean less four of its standard errors (the noise of one sample from the
    plateau samples about their levels).
    """
    var = float(np.mean(_column_sum([((col - lo) / swing) ** 2 for col in cols[:plateau]]
                                     + [((col - lo) / swing - 1.0) ** 2 for col in cols[-plateau:]]))) / (2 * plateau)
    lo_range, hi_range = _FIT_RANGE
    bins = round(_MISFIT_BINS * (hi_range - lo_range))
    b = np.clip(((centre - lo_range) * _MISFIT_BINS).astype(np.int64), 0, bins - 1)
    count = np.bincount(b, minlength=bins).astype(np.float64)
    # tau = 0 (a square wave's edges within one sample) is a step: (k - c) / 0 is +-inf, clipped to 0 or 1
    # (no centre lies on a sample: with tau = 0 each is the middle of the piece between two)
    with np.errstate(divide="ignore"):
        resid = [np.bincount(b, weights=v - np.clip(0.5 + (_FIT_OFFSETS[c] - centre) / tau, 0.0, 1.0),
                             minlength=bins) for c, v in enumerate(s)]
    return _misfit_of(var, count, np.array(resid))


def equalise_phases(instants: np.ndarray) -> np.ndarray | None:
    """Instants whose sub-sample phases are mapped through their own distribution function.

    Parameters
    ----------
    instants : ndarray, shape (K,)
        Linearly interpolated crossings of one kind of edge (all rising or all
        falling), samples.

    Returns
    -------
    ndarray, shape (K,) or None
        ``floor(e) + F(e - floor(e))`` with ``F`` the empirical distribution
        function of the phases ``e - floor(e)`` (tied phases share their mean
        rank); ``None`` when fewer than :data:`EQUALISE_MIN_EDGES` edges, or the
        phases are not spread over the sample period (a pulse rate locked to the
        sampling clock), where the map would spread one phase over many.

    Notes
    -----
    The linear interpolant of a short edge reads its crossing at a phase
    ``g(u)`` of the true one ``u``, ``g`` monotone and set by the edge's shape
    (the bias of linear interpolation). The edges of a turning shaft fall at
    phases uniformly distributed over the sample period, so ``u = F(g(u))``:
    equalising the histogram of the phases undoes ``g`` whatever the edge's
    shape, from the two samples around each crossing - the noise of linear
    interpolation without its bias (the area under the step sums a window and
    so more noise). ``F(0) = 0`` and ``F(1) = 1``: the instants stay
    continuous across sample boundaries. This is the histogram (code-density)
    correction of sub-sample interpolation, e.g. of peak locking in particle
    image velocimetry (Roth & Katz, Exp. Fluids 31, 2001).
    """
    k = instants.size
    if k < EQUALISE_MIN_EDGES:
        return None
    base = np.floor(instants)
    phase = instants - base
    counts = np.bincount(np.minimum((phase * _SPREAD_BINS).astype(np.int64), _SPREAD_BINS - 1),
                         minlength=_SPREAD_BINS)
    share = k / _SPREAD_BINS
    if counts.min() < 0.25 * share or counts.max() > 4.0 * share:
        return None
    _values, inverse, ties = np.unique(phase, return_inverse=True, return_counts=True)
    first_rank = np.cumsum(ties) - ties
    mapped = (first_rank + 0.5 * ties) / k  # mean rank of each tie group, + 1/2, over K
    out: np.ndarray = base + mapped[inverse]
    return out


def _rise_and_fall(rises: np.ndarray, falls: np.ndarray, trigger: np.ndarray) -> np.ndarray | None:
    """Each pulse's instant from its equalised rise and fall (:func:`equalise_phases`),
    in the trigger's convention; ``None`` when the rises' phases cannot be equalised.

    A hole's two edges are two marks of one angle, its middle: the mean of the rise and
    the fall, less a constant, is the instant of a fixed angle with half the timing noise
    power of the rise alone. A pulse whose duty (high time over period) departs from the
    median by more than :data:`_DUTY_TOLERANCE` (a glitch, a dropout, the last pulse)
    takes the median duty times its own period as its high time instead, so that every
    instant marks the same angle. The constant: the median difference from the trigger's
    instants, so the instants keep the trigger's convention on average.
    """
    rise_eq = equalise_phases(rises)
    if rise_eq is None or rises.size < 3:
        return None
    has_fall = np.isfinite(falls)
    fall_eq = equalise_phases(falls[has_fall])
    out = rise_eq
    if fall_eq is not None:
        high = np.full(rises.size, np.nan)
        high[has_fall] = fall_eq - rise_eq[has_fall]
        period = np.empty(rises.size)
        period[:-1] = np.diff(rise_eq)
        period[-1] = period[-2]
        duty = high / period
        ok = np.isfinite(duty)
        if ok.any():
            typical = median(duty[ok])
            good = ok & (np.abs(duty - typical) < _DUTY_TOLERANCE)
            out = rise_eq + 0.5 * np.where(good, high, typical * period)
            # the mean of two instants is the instant of the mean angle to first order; the
            # second: t(k + d/2) = (t(k) + t(k + d)) / 2 - d^2 t''(k) / 8 (d the duty, in
            # pulses; t'' the second difference of the instants, which a speed fluctuation bends)
            bend = np.zeros(out.size)
            bend[1:-1] = out[2:] - 2.0 * out[1:-1] + out[:-2]
            out = out - (typical * typical / 8.0) * bend
    result: np.ndarray = out - median(out - trigger)
    return result


def _fitted_or_shifted(fitted: np.ndarray, trigger: np.ndarray) -> np.ndarray | None:
    """The fitted centres; where an edge had no room, its trigger instant shifted by the median
    difference of the others (``nan`` stays ``nan``); ``None`` when none was fitted."""
    ok = np.isfinite(fitted)
    if not ok.any():
        return None
    shift = median(fitted[ok] - trigger[ok])
    out: np.ndarray = np.where(ok, fitted, trigger + shift)
    return out


def refine_rises(
    x: np.ndarray, rises: np.ndarray, falls: np.ndarray, *, half: int | None = None, plateau: int = PLATEAU,
    windows: RiseWindows | None = None,
) -> np.ndarray:
    """Rising-edge instants refined from the samples of each step (equalised phases, fitted centres, area).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Voltage samples, V.
    rises : ndarray, shape (P,)
        Rising-edge instants from the trigger, samples (fractional).
    falls : ndarray, shape (P,)
        ``falls[k]`` ends the pulse begun at ``rises[k]`` (``nan`` when unknown), samples.
    half : int, optional
        Window half-length, samples (the area under the step, always). Default:
        the trigger's instants are kept unless the mean edge is shorter than
        :data:`AREA_BELOW_SAMPLES`; then the edges' phases are equalised and
        rise and fall averaged (:func:`equalise_phases`) where they can be (each
        edge's centre first fitted by a linear ramp, :func:`ramp_centres`, where the
        record's edges are linear ramps to within their noise),
        else the area is used with a window as short as the edges allow,
        ``ceil(tau / 2 + 1.5)`` for the mean edge duration ``tau``
        (:func:`edge_duration`), between 2 and :data:`HALF_WINDOW` (fewer
        samples, less noise summed).
    plateau : int
        Plateau samples either side of the window.
    windows : RiseWindows, optional
        The samples around each rise that the trigger's pass kept
        (:func:`diagnostics.hysteresis.edges_fixed_with_range`): read instead of
        gathering them from ``x`` again (the same values).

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
        tau = edge_duration(x, rises, falls, windows=windows)
        if not tau < AREA_BELOW_SAMPLES:  # nan too: no edge with room
            return out
        # each edge's centre fitted from its own samples first (the noise of its ramp sample
        # alone) where the record's edges are linear ramps to within their noise, then the
        # phases equalised (whatever bias the fit leaves); else the trigger's crossings equalised
        fit_r, misfit = _fit_ramps(x, rises, np.concatenate(([-np.inf], falls[:-1])), falls, tau,
                                   rising=True, plateau=plateau)
        phased = None
        if misfit <= MISFIT_MAX:  # the falls are fitted only when the rises are linear ramps
            fit_f, misfit = _fit_ramps(x, falls, rises, np.concatenate((rises[1:], [np.nan])), tau,
                                       rising=False, plateau=plateau)
            fitted_r, fitted_f = _fitted_or_shifted(fit_r, rises), _fitted_or_shifted(fit_f, falls)
            if misfit <= MISFIT_MAX and fitted_r is not None and fitted_f is not None:
                phased = _rise_and_fall(fitted_r, fitted_f, rises)
        if phased is None:
            phased = _rise_and_fall(rises, falls, rises)
        if phased is not None:
            return phased
        half = int(min(HALF_WINDOW, max(2, math.ceil(tau / 2.0 + 1.5))))
    steps = _steps(x, rises, falls, half, plateau, windows)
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
