"""Crossings of a trigger level with hysteresis (a Schmitt trigger), vectorised over the samples.

The trigger goes high when a sample reaches ``level + band`` after the
signal was at or below ``level - band``, and low symmetrically. The instant
recorded for each change is where the signal crosses ``level`` itself,
linearly interpolated between the last sample on the old side of the level
and the next one, so a slow edge through a wide band is still timed at the
level.

Method
------
The samples are cut into *runs*: maximal stretches on one side of the level
(``x >= level`` or below). The trigger can only change state inside a run
that reaches its own band edge (an above-run with a sample ``>= level +
band``, a below-run with a sample ``<= level - band``); such runs are
*decisive*. The state sequence is the sequence of decisive runs with
repeats collapsed, starting from the side of the first sample; each change
happens at the start ``s`` of a decisive run, and its level crossing lies
between samples ``s - 1`` and ``s``. This is the same result as stepping a
state machine sample by sample, with numpy doing the work in a few passes
and no compiled kernel to load at start-up: the diagnosis command runs in a
new process each time.

Every sample is compared with the level, but the band only at every
:data:`_STRIDE`-th sample at first: a pulse's run crosses its band edge over
many samples, so one of them settles it. The runs left undecided (noise
chatter near the level, runs shorter than the stride) are checked at each of
their samples, with the level and band formed exactly as in the block-wide
pass (float32, same order of operations), so the result is that of checking
every sample; when such runs hold more than a sixteenth of the samples
(mostly noise) every sample is checked in one more pass. (The adaptive band
is checked so only when the stride divides the block and its half, so that
the checked samples sit at the same places in every block; otherwise at every
sample.) At a fixed level the band is not checked in the samples' pass at all:
each run is first checked at one sample, its middle one (a pulse's plateau,
beyond the band in all but noise runs), then as above; :func:`edges_fixed_with_range`
also takes the trace's extremes in that pass. (At the fixed level this removed a
third of the trigger's time, 14.5 to 9.4 ms of CPU on the 40 s encoder trace at load
~19; at the adaptive level the per-sample level and band make one check per run
dearer than the strided band, so it keeps the stride.) The sides are found a
chunk at a time (64 blocks, or 65536 samples at a fixed level) while the chunk is in cache, and what later steps need is
taken from it there: the run starts, the two samples around each (the
crossing lies between them) and, for the adaptive level, the sums of the
trace between rising starts (:class:`RiseSamples`, the pitch integrals of the
comb in :mod:`diagnostics.prefilter`); no per-sample array outlives its
chunk. On the 40 s, 4.1 M-sample benchmark traces this cut the fixed-level
trigger from 10 to 6 ms and the adaptive one (which now also forms the
sums) from 24 to 21 ms of CPU, on a loaded machine.

Adaptive levels (:func:`edges_adaptive`) are given per block of samples and
interpolated linearly between block centres; samples governed by a silent
block (``nan`` band) belong to no run: the state is frozen over them, and an
edge taken on the first run after them is timed at that run's first sample.

References
----------
O. H. Schmitt, "A thermionic trigger", Journal of Scientific Instruments
15(1), 24-26, 1938 (the trigger with two thresholds that bears his name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, overload

import numpy as np

__all__ = ["RiseSamples", "edges_adaptive", "edges_fixed", "edges_fixed_with_range"]

#: Blocks whose interpolated level is formed at once (bounds the temporary memory).
_BLOCKS_PER_CHUNK = 64
#: Samples per chunk of the fixed-level pass (a multiple of the stride).
_CHUNK = 1 << 16
#: Samples between the band checks of the first pass (every sample is checked against the level).
_STRIDE = 4
#: Above this share of the samples in runs left to check one by one, they are checked in one pass.
_CHECK_ALL_FRACTION = 1.0 / 16.0

#: Reach test at given sample indices (True where the sample lies beyond its band edge).
_ReachAt = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class RiseSamples:
    """What the trigger's pass saw around each rising edge, for the comb's pitch integrals.

    For rise ``r`` at instant ``e_r`` (samples) let ``i_r = min(floor(e_r), n - 2)``
    (``e_r`` clipped to ``[0, n - 1]``): ``prefix[r] = sum(x[:i_r])`` (``nan`` where not
    known), ``below[r] = x[i_r]``, ``above[r] = x[i_r + 1]``.

    Parameters
    ----------
    prefix : ndarray of float64, shape (R,)
        V*samples; the sum over each stretch between two rising run starts is formed
        in the trace's precision, the stretches accumulated in float64.
    below, above : ndarray of float64, shape (R,)
        V.
    """

    prefix: np.ndarray
    below: np.ndarray
    above: np.ndarray


class _Sides:
    """The run starts (changes of side of the level), gathered chunk by chunk in sample order.

    With each start ``s`` the samples ``x[s - 1]`` and ``x[s]`` around it are kept, taken
    while the chunk is in cache (the crossing of the level lies between them); with
    ``sums`` also ``sum(x[:s])`` at each start of a run at or above the level. With
    ``keep`` the side of every sample is kept instead (``above``), for the silent samples
    to be marked on it afterwards.
    """

    def __init__(self, x: np.ndarray, *, keep: bool, sums: bool = False) -> None:
        self.x = x
        self.pieces: list[np.ndarray] = [np.zeros(1, dtype=np.int64)]
        self.before: list[np.ndarray] = [x[:1]]
        self.after: list[np.ndarray] = [x[:1]]
        self.above = np.empty(x.size, dtype=bool) if keep else None
        self.prefix: list[np.ndarray] | None = [] if sums and not keep else None
        self._base = 0.0
        self.first: bool | None = None
        self._last: bool | None = None

    def add(self, i0: int, side: np.ndarray) -> None:
        """Sides of samples ``i0 .. i0 + side.size - 1`` (``x >= level``), the next in order."""
        if self.above is not None:
            self.above[i0 : i0 + side.size] = side
            if self.first is None:
                self.first = bool(side[0])
            return
        xc = self.x[i0 : i0 + side.size]
        turned = self._last is not None and bool(side[0]) != self._last
        if self._last is None:
            self.first = bool(side[0])
        elif turned:
            self.pieces.append(np.array([i0], dtype=np.int64))
            self.before.append(self.x[i0 - 1 : i0])
            self.after.append(xc[:1])
        change = np.flatnonzero(side[1:] != side[:-1])
        if change.size:
            self.pieces.append(change + (i0 + 1))
            self.before.append(xc.take(change))
            self.after.append(xc.take(change + 1))
        if self.prefix is not None:
            # sums between the rising starts of this chunk (the first stretch continues
            # the previous chunk's last one); numpy's pairwise sum in the trace's precision
            # the changes alternate (below to above, above to below): the rising starts
            # are every other one, from the first if it leaves the below side
            up = change[0 if change.size == 0 or not side[change[0]] else 1 :: 2] + 1
            cuts = np.concatenate(([0], up)) if not (turned and side[0]) else np.concatenate(([0], [0], up))
            seg = np.add.reduceat(xc, cuts)
            seg[:-1][cuts[1:] <= cuts[:-1]] = 0.0  # reduceat gives xc[p] for an empty stretch
            total = np.cumsum(seg, dtype=np.float64)
            self.prefix.append(self._base + total[:-1])
            self._base += float(total[-1])
        self._last = bool(side[-1])

    def runs(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """Start of each run, its side (int8: 0 below, 1 at or above the level), the samples
        before and at each start (``None`` with ``keep``: runs from the codes then)."""
        starts = np.concatenate(self.pieces)
        code = np.empty(starts.size, dtype=np.int8)  # runs alternate sides
        code[0::2] = int(bool(self.first))
        code[1::2] = 1 - int(bool(self.first))
        return starts, code, (np.concatenate(self.before), np.concatenate(self.after))

    def rise_samples(
        self, rises: np.ndarray, rise_runs: np.ndarray, starts: np.ndarray,
        around: tuple[np.ndarray, np.ndarray],
    ) -> RiseSamples | None:
        """:class:`RiseSamples` of the rises (instants ``rises``, runs ``rise_runs``)."""
        if self.prefix is None:
            return None
        n = self.x.size
        # rising starts are every other run start from the first true change on
        ordinal = (rise_runs - (2 if self.first else 1)) // 2
        at_start = np.concatenate(self.prefix)[ordinal]  # sum(x[:s])
        s = starts[rise_runs]
        i = np.minimum(np.clip(rises, 0.0, n - 1.0).astype(np.int64), n - 2)
        x0 = around[0].take(rise_runs).astype(np.float64)  # x[s - 1]
        x1 = around[1].take(rise_runs).astype(np.float64)  # x[s]
        prefix = np.where(i == s - 1, at_start - x0, np.where(i == s, at_start, np.nan))
        below = np.where(i == s - 1, x0, x1)
        above = x1.copy()
        at = np.flatnonzero(i == s)  # the crossing fell on sample s itself
        above[at] = self.x.take(i[at] + 1)
        return RiseSamples(prefix=prefix, below=below, above=above)


def _crossings(
    x0: np.ndarray, x1: np.ndarray, j: np.ndarray, level: np.ndarray | float
) -> np.ndarray:
    """Interpolated crossing of ``level`` between samples ``j`` and ``j + 1`` (values ``x0``,
    ``x1``; clipped to them), samples."""
    x0 = x0.astype(np.float64)
    step = x1 - x0
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(step != 0.0, (level - x0) / step, 0.5)
    out: np.ndarray = j + np.clip(frac, 0.0, 1.0)
    return out


def _decisive(
    starts: np.ndarray, run_code: np.ndarray, sure: np.ndarray | None, stride: int, n: int,
    reach_at: _ReachAt,
) -> np.ndarray | None:
    """Runs that reach their band edge (``None``: too many to check one by one, check all samples).

    ``sure[m]`` is the reach of sample ``m * stride``; a run holding a reaching checked
    sample is decisive, a run without one is checked at each of its samples (``reach_at``).
    With ``sure`` ``None`` the first check is of one sample per run, its middle one
    (``reach_at``): a pulse's plateau or crest, beyond the band in all but noise runs.
    """
    ends = np.append(starts[1:], n)
    if sure is None:
        decisive = reach_at((starts + ends) // 2)
    else:
        # first checked sample of each run, in strides (a power of two: a shift)
        first = (starts + (stride - 1)) >> (stride.bit_length() - 1) if stride & (stride - 1) == 0 \
            else -(-starts // stride)
        holds = np.empty(starts.size, dtype=bool)
        holds[:-1] = first[1:] > first[:-1]
        holds[-1] = first[-1] < sure.size
        decisive = np.zeros(starts.size, dtype=bool)
        if holds.any():
            # the runs without a checked sample add nothing: each segment ends at the next holder
            decisive[holds] = np.logical_or.reduceat(sure, first[holds])
        if stride == 1:
            return decisive
    check = np.flatnonzero(~decisive & (run_code != 2))
    if check.size == 0:
        return decisive
    lengths = ends[check] - starts[check]
    total = int(lengths.sum())
    if total > _CHECK_ALL_FRACTION * n:
        return None
    offsets = np.cumsum(lengths) - lengths
    idx = np.arange(total) - np.repeat(offsets - starts[check], lengths)
    decisive[check] = np.logical_or.reduceat(reach_at(idx), offsets)
    return decisive


def _edges_from_runs(
    x: np.ndarray, starts: np.ndarray, run_code: np.ndarray,
    around: tuple[np.ndarray, np.ndarray] | None, first_high: bool,
    level_at: Callable[[np.ndarray], np.ndarray | float],
    sure: np.ndarray | None, stride: int, reach_at: _ReachAt, reach_all: Callable[[], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rises, the falls ending them (``nan`` if none) and the run of each rise, from the runs.

    ``starts`` and ``run_code`` are the first sample and the side of each run (0 below
    the level, 1 at or above it, 2 silent), ``around`` the samples before and at each
    start (``None``: taken from ``x``); ``first_high`` is the initial state (the
    side of the first sample, silent or not); ``level_at(j)`` gives the level at samples
    ``j``. The band: ``sure[m]`` marks whether sample ``m * stride`` lies beyond its band
    edge (``None``: not formed, each run's middle sample is checked first), ``reach_at(idx)``
    the same at any samples, ``reach_all()`` at every sample.
    """
    decisive = _decisive(starts, run_code, sure, stride, x.size, reach_at)
    if decisive is None:  # mostly noise inside the band: every sample at once
        decisive = np.logical_or.reduceat(reach_all(), starts)
    if starts.size > 1 and bool(decisive.all()) and not bool(np.any(run_code == 2)):
        return _edges_every_run(x, starts, run_code, around, level_at)
    after_silent = np.zeros(starts.size, dtype=bool)
    after_silent[1:] = run_code[:-1] == 2
    keep = decisive & (run_code != 2)
    at = np.flatnonzero(keep)
    high = run_code[at] == 1
    # repeats collapse; the initial state is the side of the first sample
    at = at[high != np.concatenate(([first_high], high[:-1]))]
    s, high, cut = starts[at], run_code[at] == 1, after_silent[at]
    j = np.maximum(s - 1, 0)
    if around is None:
        x0, x1 = x.take(j), x.take(j + 1)
    else:
        x0, x1 = around[0].take(at), around[1].take(at)
    instants = _crossings(x0, x1, j, level_at(j))
    if cut.any():  # after a silent stretch: at the run's first sample
        instants = np.where(cut, s.astype(np.float64), instants)
    rise_at = np.flatnonzero(high)
    falls = np.full(rise_at.size, np.nan)
    follows = rise_at + 1 < instants.size
    falls[follows] = instants[rise_at[follows] + 1]
    return instants[rise_at], falls, at[rise_at]


def _edges_every_run(
    x: np.ndarray, starts: np.ndarray, run_code: np.ndarray,
    around: tuple[np.ndarray, np.ndarray] | None,
    level_at: Callable[[np.ndarray], np.ndarray | float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_edges_from_runs` when every run is decisive and none silent (a clean trace).

    The runs then alternate sides and the first one is the initial state: every later
    run start is a change, rises and falls alternate, and what the general path finds
    with masks and gathers is a set of slices (the same values).
    """
    s = starts[1:]
    j = s - 1  # s >= 1
    if around is None:
        x0, x1 = x.take(j), x.take(s)
    else:
        x0, x1 = around[0][1:], around[1][1:]
    instants = _crossings(x0, x1, j, level_at(j))
    r0 = 0 if run_code[1] == 1 else 1  # the first change that is a rise
    rises = instants[r0::2].copy()  # contiguous, as a gather would give: the whole chain reads it
    falls = np.full(rises.size, np.nan)
    fell = instants[r0 + 1 :: 2]
    falls[: fell.size] = fell
    return rises, falls, np.arange(1 + r0, starts.size, 2)


def edges_fixed(x: np.ndarray, level: float, half_band: float) -> tuple[np.ndarray, np.ndarray]:
    """Rising and falling crossings of a fixed ``level`` with hysteresis ``± half_band``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Voltage samples, V (finite; float32 or float64).
    level : float
        Trigger level, V.
    half_band : float
        Half width of the hysteresis band, V (> 0).

    Returns
    -------
    rises : ndarray of float
        Rising-edge instants, samples (fractional), increasing.
    falls : ndarray of float
        ``falls[k]`` is the falling edge ending the pulse begun at ``rises[k]``,
        samples; ``nan`` when the trace ends high.
    """
    rises, falls, _, _ = _fixed(x, level, half_band, settle=False)
    return rises, falls


def edges_fixed_with_range(
    x: np.ndarray, level: float, half_band: float
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """As :func:`edges_fixed`, and the smallest and largest sample, V, from the same pass.

    The extremes are taken chunk by chunk while the trigger has the chunk in cache (two
    fewer passes over the trace than ``x.min()`` and ``x.max()``; the same values). When
    they are not finite, or the trace never leaves the band on both sides
    (``min >= level - half_band`` or ``max < level + half_band``), no edges are sought:
    the rises and falls are empty and the caller tells why from the range.
    """
    return _fixed(x, level, half_band, settle=True)


def _fixed(
    x: np.ndarray, level: float, half_band: float, *, settle: bool
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """:func:`edges_fixed`; with ``settle`` also the range, and no edges outside it."""
    n = x.size
    if n < 2:
        lo_v, hi_v = (float(x.min()), float(x.max())) if settle else (math.nan, math.nan)
        return np.empty(0), np.empty(0), lo_v, hi_v
    hi, lo = level + half_band, level - half_band
    sides = _Sides(x, keep=False)
    side = np.empty(min(n, _CHUNK), dtype=bool)
    n_chunks = -(-n // _CHUNK)
    low = np.empty(n_chunks if settle else 0, dtype=x.dtype)
    high = np.empty(n_chunks if settle else 0, dtype=x.dtype)
    for c, i0 in enumerate(range(0, n, _CHUNK)):  # a chunk at a time: its samples stay in cache
        xc = x[i0 : i0 + _CHUNK]
        if settle:
            low[c], high[c] = xc.min(), xc.max()
        a = side[: xc.size]
        np.greater_equal(xc, level, out=a)
        sides.add(i0, a)
    vmin, vmax = (float(low.min()), float(high.max())) if settle else (math.nan, math.nan)
    if settle and not (math.isfinite(vmin) and math.isfinite(vmax) and vmin < lo and vmax >= hi):
        return np.empty(0), np.empty(0), vmin, vmax

    def reach_at(idx: np.ndarray) -> np.ndarray:
        v = x[idx]
        out: np.ndarray = (v >= hi) | (v <= lo)
        return out

    def reach_all() -> np.ndarray:
        out: np.ndarray = (x >= hi) | (x <= lo)
        return out

    starts, run_code, around = sides.runs()
    rises, falls, _ = _edges_from_runs(x, starts, run_code, around, bool(sides.first),
                                       lambda j: float(level), None, _STRIDE, reach_at, reach_all)
    return rises, falls, vmin, vmax


def _silent_samples(n: int, silent_knot: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Samples governed by a silent block: between two centres, silent if either block is."""
    # span s covers [c_{s-1}, c_s) between the block centres c_k
    span = np.empty(silent_knot.size + 1, dtype=bool)
    span[0], span[-1] = silent_knot[0], silent_knot[-1]
    span[1:-1] = silent_knot[:-1] | silent_knot[1:]
    bounds = np.concatenate(([0], np.clip(centres, 0, n), [n]))
    return np.repeat(span, np.diff(bounds))


class _Ramps:
    """The adaptive level and band at any sample, in float32 like the trace.

    Linear between block centres (``level[k] + (level[k+1] - level[k]) * j / block`` at
    ``j`` samples past centre ``k``, each term rounded to float32 in that order, so that a
    sample checked on its own and the same sample in a block-wide pass agree exactly),
    constant before the first centre and after the last.
    """

    def __init__(self, n: int, level: np.ndarray, band: np.ndarray, block: int, centres: np.ndarray):
        self.n, self.block = n, block
        self.c0, self.c_last = min(n, int(centres[0])), min(n, int(centres[-1]))
        self.lev, self.band = level.astype(np.float32), band.astype(np.float32)
        self.d_lev, self.d_band = np.diff(self.lev), np.diff(self.band)
        self.ramp = (np.arange(block) / block).astype(np.float32)

    def reach_at(self, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``|x - level| >= band`` at the samples ``idx``."""
        lev = np.where(idx < self.c0, self.lev[0], self.lev[-1])
        band = np.where(idx < self.c0, self.band[0], self.band[-1])
        inner = np.flatnonzero((idx >= self.c0) & (idx < self.c_last))
        if inner.size:
            off = idx[inner] - self.c0
            k, j = np.divmod(off, self.block)
            r = self.ramp[j]
            lev[inner] = self.d_lev[k] * r + self.lev[k]
            band[inner] = self.d_band[k] * r + self.band[k]
        d = (x[idx] - lev).astype(np.float32, copy=False)  # as the block-wide pass rounds it
        out: np.ndarray = np.abs(d) >= band
        return out

    def mark(self, x: np.ndarray, sides: _Sides | None, sure: np.ndarray, stride: int) -> None:
        """Give ``sides`` the side of every sample (``x >= level``; skipped if ``None``) and
        fill ``sure`` (``|x - level| >= band`` at samples ``0, stride, 2 stride, ...``).

        ``stride`` divides ``block`` and the first centre, so the checked samples sit at the
        same places in every block and the band is formed only there.
        """
        n, block, c0, c_last = self.n, self.block, self.c0, self.c_last
        rows, per_row = _BLOCKS_PER_CHUNK, block // stride
        ramp_s = np.ascontiguousarray(self.ramp[::stride])
        buf = np.empty((rows, block), dtype=np.float32)
        lim = np.empty((rows, per_row), dtype=np.float32)
        mag = np.empty((rows, per_row), dtype=np.float32)
        side = np.empty(rows * block, dtype=bool)

        def constant(i0: int, i1: int, k: int) -> None:  # i0 is 0 or c_last, a multiple of stride
            if i1 > i0:
                d = (x[i0:i1] - self.lev[k]).astype(np.float32, copy=False)
                if sides is not None:
                    sides.add(i0, d >= 0.0)
                sure[i0 // stride : -(-i1 // stride)] = np.abs(d[::stride]) >= self.band[k]

        constant(0, c0, 0)
        for k0 in range(0, self.lev.size - 1, rows):
            k1 = min(self.lev.size - 1, k0 + rows)
            i0 = c0 + k0 * block
            m = min(n, c0 + k1 * block) - i0
            if m <= 0:
                break
            r, ms = k1 - k0, -(-m // stride)
            d, b, a = buf[:r], lim[:r], mag[:r]
            np.einsum("i,j->ij", self.d_lev[k0:k1], self.ramp, out=d)  # as np.multiply, faster
            d += self.lev[k0:k1, None]
            flat = d.reshape(-1)[:m]
            np.subtract(x[i0 : i0 + m], flat, out=flat)
            if sides is not None:
                sides.add(i0, np.greater_equal(flat, 0.0, out=side[:m]))
            np.einsum("i,j->ij", self.d_band[k0:k1], ramp_s, out=b)
            b += self.band[k0:k1, None]
            np.abs(d[:, ::stride], out=a)
            s0 = i0 // stride
            np.greater_equal(a.reshape(-1)[:ms], b.reshape(-1)[:ms], out=sure[s0 : s0 + ms])
        constant(c_last, n, self.lev.size - 1)


@overload
def edges_adaptive(
    x: np.ndarray, level: np.ndarray, half_band: np.ndarray, block: int,
    *, samples: Literal[False] = ...,
) -> tuple[np.ndarray, np.ndarray]: ...


@overload
def edges_adaptive(
    x: np.ndarray, level: np.ndarray, half_band: np.ndarray, block: int, *, samples: Literal[True]
) -> tuple[np.ndarray, np.ndarray, RiseSamples | None]: ...


def edges_adaptive(
    x: np.ndarray, level: np.ndarray, half_band: np.ndarray, block: int, *, samples: bool = False
) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, RiseSamples | None]:
    """As :func:`edges_fixed` with a level and band given per block of ``block`` samples.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Voltage samples, V (finite).
    level : ndarray, shape (nk,)
        Trigger level of each block, V; interpolated linearly between block
        centres ``block // 2 + k * block``, constant before the first and
        after the last.
    half_band : ndarray, shape (nk,)
        Half width of the hysteresis band of each block, V, interpolated the
        same way; ``nan`` marks a silent block: no edges are taken from the
        samples it governs (those between its centre and its neighbours').
    block : int
        Block length, samples.
    samples : bool
        Also return the :class:`RiseSamples` of the rises, taken in the same pass
        (``None`` when the trace has silent blocks).

    Returns
    -------
    rises, falls : ndarray of float
        As for :func:`edges_fixed`, samples.
    rise_samples : RiseSamples or None
        With ``samples`` only.
    """
    n = x.size
    if n < 2:
        return (np.empty(0), np.empty(0), None) if samples else (np.empty(0), np.empty(0))
    centres = block // 2 + block * np.arange(level.size)
    silent_knot = np.isnan(half_band)
    ramps = _Ramps(n, level, np.where(silent_knot, 0.0, half_band), block, centres)
    stride = math.gcd(_STRIDE, block, block // 2)
    silent = bool(silent_knot.any())
    sides = _Sides(x, keep=silent, sums=samples)
    sure = np.empty(-(-n // stride), dtype=bool)
    ramps.mark(x, sides, sure, stride)
    around: tuple[np.ndarray, np.ndarray] | None = None
    if sides.above is not None:  # silent samples: a third code, runs from the codes
        code = sides.above.view(np.int8).copy()
        np.putmask(code, _silent_samples(n, silent_knot, centres), 2)
        starts = np.concatenate(([0], np.flatnonzero(code[1:] != code[:-1]) + 1))
        run_code = code[starts]
    else:
        starts, run_code, around = sides.runs()

    def reach_all() -> np.ndarray:
        every = np.empty(n, dtype=bool)
        ramps.mark(x, None, every, 1)
        return every

    rises, falls, rise_runs = _edges_from_runs(
        x, starts, run_code, around, bool(sides.first),
        lambda j: np.interp(j.astype(np.float64), centres, level),
        sure, stride, lambda idx: ramps.reach_at(x, idx), reach_all,
    )
    if not samples:
        return rises, falls
    seen = None if around is None else sides.rise_samples(rises, rise_runs, starts, around)
    return rises, falls, seen
