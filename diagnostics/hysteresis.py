"""Crossings of a trigger level with hysteresis (a Schmitt trigger): numpy passes at a fixed
level, one compiled pass at an adaptive one.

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
between samples ``s - 1`` and ``s``: the result of stepping a state machine
sample by sample.

At a fixed level (:func:`edges_fixed`) numpy does it in a few passes: every sample is
compared with the level a chunk (65536 samples) at a time while the chunk is in cache,
and the run starts and the two samples around each are taken there; the band is checked
first at one sample of each run, its middle one (a pulse's plateau, beyond the band in
all but noise runs), then at every sample of the runs it does not settle (noise chatter),
or at every sample in one more pass when those hold more than a sixteenth of the trace;
:func:`edges_fixed_with_range` also takes the trace's extremes in the chunks' pass.

Adaptive levels (:func:`edges_adaptive`) are given per block of samples and
interpolated linearly between block centres (float32, each term rounded in a fixed
order); samples governed by a silent block (``nan`` band) belong to no run: the state is
frozen over them, and an edge taken on the first run after them is timed at that run's
first sample. Their per-sample level and band made the numpy passes dear (21 ms of CPU
on the 40 s, 4.1 M-sample pickup trace, half of its extraction): the state machine is
instead one compiled loop over the samples (:mod:`diagnostics._trigger_kernel`, compiled
ahead of time by :mod:`diagnostics._aot`, so that no command imports numba; the same
edges bit for bit), which returns each change's run start and the samples around it;
the crossings, and the sums of the trace between rising starts that the comb's pitch
integrals take (:class:`RiseSamples`, :mod:`diagnostics.prefilter`), are formed from
those here.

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

__all__ = ["RiseSamples", "RiseWindows", "edges_adaptive", "edges_fixed", "edges_fixed_with_range"]

#: Samples per chunk of the fixed-level pass.
_CHUNK = 1 << 16
#: Above this share of the samples in runs left to check one by one, they are checked in one pass.
_CHECK_ALL_FRACTION = 1.0 / 16.0
#: Bits of the adaptive kernel's flags (:mod:`diagnostics._trigger_kernel`, not imported here:
#: it imports numba): a change to high; a change on the first run after a silent one.
_RISE, _AFTER_SILENT = 1, 2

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


@dataclass(frozen=True)
class RiseWindows:
    """Samples around each rising edge, kept by the fixed-level trigger's compiled pass.

    Row ``r`` holds ``x[first[r] + c]`` for ``c = 0 .. 14`` (float64; ``nan`` outside the
    trace), ``first[r] = s_r - 7`` for the run start ``s_r`` of rise ``r`` (its crossing
    lies between samples ``s_r - 1`` and ``s_r``): what the edge-duration check and the
    area under the step (:mod:`diagnostics.step_instants`) read, without a second gather
    over the trace.

    Parameters
    ----------
    first : ndarray of int64, shape (R,)
        Sample of column 0 of each row.
    samples : ndarray of float64, shape (R, 15)
        V.
    """

    first: np.ndarray
    samples: np.ndarray


class _Sides:
    """The run starts (changes of side of the level), gathered chunk by chunk in sample order.

    With each start ``s`` the samples ``x[s - 1]`` and ``x[s]`` around it are kept, taken
    while the chunk is in cache (the crossing of the level lies between them).
    """

    def __init__(self, x: np.ndarray) -> None:
        self.x = x
        self.pieces: list[np.ndarray] = [np.zeros(1, dtype=np.int64)]
        self.before: list[np.ndarray] = [x[:1]]
        self.after: list[np.ndarray] = [x[:1]]
        self.first: bool | None = None
        self._last: bool | None = None

    def add(self, i0: int, side: np.ndarray) -> None:
        """Sides of samples ``i0 .. i0 + side.size - 1`` (``x >= level``), the next in order."""
        xc = self.x[i0 : i0 + side.size]
        if self._last is None:
            self.first = bool(side[0])
        elif bool(side[0]) != self._last:
            self.pieces.append(np.array([i0], dtype=np.int64))
            self.before.append(self.x[i0 - 1 : i0])
            self.after.append(xc[:1])
        change = np.flatnonzero(side[1:] != side[:-1])
        if change.size:
            self.pieces.append(change + (i0 + 1))
            self.before.append(xc.take(change))
            self.after.append(xc.take(change + 1))
        self._last = bool(side[-1])

    def runs(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Start of each run, its side (int8: 0 below, 1 at or above the level), the samples
        before and at each start."""
        starts = np.concatenate(self.pieces)
        code = np.empty(starts.size, dtype=np.int8)  # runs alternate sides
        code[0::2] = int(bool(self.first))
        code[1::2] = 1 - int(bool(self.first))
        return starts, code, (np.concatenate(self.before), np.concatenate(self.after))


def _crossings(
    x0: np.ndarray, x1: np.ndarray, j: np.ndarray, level: np.ndarray | float
) -> np.ndarray:
    """Interpolated crossing of ``level`` between samples ``j`` and ``j + 1`` (values ``x0``,
    ``x1``; clipped to them), samples."""
    x0 = x0.astype(np.float64, copy=False)
    step = np.subtract(x1, x0, dtype=np.float64)
    # (level - x0) / step in place, 0.5 where the two samples are equal, clipped: the values of
    # ``j + clip(where(step != 0, (level - x0) / step, 0.5), 0, 1)`` with two arrays instead of seven
    frac: np.ndarray = np.subtract(level, x0, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(frac, step, out=frac)
    flat = step == 0.0
    if flat.any():
        frac[flat] = 0.5
    np.clip(frac, 0.0, 1.0, out=frac)
    frac += j
    return frac


def _decisive(starts: np.ndarray, n: int, reach_at: _ReachAt) -> np.ndarray | None:
    """Runs that reach their band edge (``None``: too many to check one by one, check all samples).

    Each run is first checked at one sample, its middle one (a pulse's plateau, beyond the
    band in all but noise runs); the runs it does not settle are checked at each of their
    samples (``reach_at``).
    """
    ends = np.append(starts[1:], n)
    decisive = reach_at((starts + ends) // 2)
    check = np.flatnonzero(~decisive)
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
    starts: np.ndarray, run_code: np.ndarray, around: tuple[np.ndarray, np.ndarray], first_high: bool,
    level: float, reach_at: _ReachAt, reach_all: Callable[[], np.ndarray], n: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Rises and the falls ending them (``nan`` if none), from the runs.

    ``starts`` and ``run_code`` are the first sample and the side of each run (0 below
    the level, 1 at or above it), ``around`` the samples before and at each start;
    ``first_high`` is the initial state (the side of the first sample). The band:
    ``reach_at(idx)`` marks the samples ``idx`` beyond their band edge, ``reach_all()``
    every sample.
    """
    decisive = _decisive(starts, n, reach_at)
    if decisive is None:  # mostly noise inside the band: every sample at once
        decisive = np.logical_or.reduceat(reach_all(), starts)
    if starts.size > 1 and bool(decisive.all()):
        return _edges_every_run(starts, run_code, around, level)
    at = np.flatnonzero(decisive)
    high = run_code[at] == 1
    # repeats collapse; the initial state is the side of the first sample
    at = at[high != np.concatenate(([first_high], high[:-1]))]
    s, high = starts[at], run_code[at] == 1
    j = np.maximum(s - 1, 0)
    instants = _crossings(around[0].take(at), around[1].take(at), j, level)
    rise_at = np.flatnonzero(high)
    falls = np.full(rise_at.size, np.nan)
    follows = rise_at + 1 < instants.size
    falls[follows] = instants[rise_at[follows] + 1]
    return instants[rise_at], falls


def _edges_every_run(
    starts: np.ndarray, run_code: np.ndarray, around: tuple[np.ndarray, np.ndarray], level: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_edges_from_runs` when every run is decisive (a clean trace).

    The runs then alternate sides and the first one is the initial state: every later
    run start is a change, rises and falls alternate, and what the general path finds
    with masks and gathers is a set of slices (the same values).
    """
    s = starts[1:]
    j = s - 1  # s >= 1
    instants = _crossings(around[0][1:], around[1][1:], j, level)
    r0 = 0 if run_code[1] == 1 else 1  # the first change that is a rise
    rises = instants[r0::2].copy()  # contiguous, as a gather would give: the whole chain reads it
    falls = np.full(rises.size, np.nan)
    fell = instants[r0 + 1 :: 2]
    falls[: fell.size] = fell
    return rises, falls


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
    rises, falls, _, _, _ = _fixed(x, level, half_band, settle=False)
    return rises, falls


@overload
def edges_fixed_with_range(
    x: np.ndarray, level: float, half_band: float, *, windows: Literal[False] = ...
) -> tuple[np.ndarray, np.ndarray, float, float]: ...


@overload
def edges_fixed_with_range(
    x: np.ndarray, level: float, half_band: float, *, windows: Literal[True]
) -> tuple[np.ndarray, np.ndarray, float, float, RiseWindows | None]: ...


def edges_fixed_with_range(
    x: np.ndarray, level: float, half_band: float, *, windows: bool = False
) -> tuple[np.ndarray, np.ndarray, float, float] | tuple[np.ndarray, np.ndarray, float, float, RiseWindows | None]:
    """As :func:`edges_fixed`, and the smallest and largest sample, V, from the same pass.

    The extremes are taken chunk by chunk while the trigger has the chunk in cache (two
    fewer passes over the trace than ``x.min()`` and ``x.max()``; the same values). When
    they are not finite, or the trace never leaves the band on both sides
    (``min >= level - half_band`` or ``max < level + half_band``), no edges are sought:
    the rises and falls are empty and the caller tells why from the range.

    With ``windows`` also the :class:`RiseWindows` of the rises (``None`` when the numpy
    passes ran, or there are no rises).
    """
    rises, falls, vmin, vmax, kept = _fixed(x, level, half_band, settle=True)
    return (rises, falls, vmin, vmax, kept) if windows else (rises, falls, vmin, vmax)


def _fixed(
    x: np.ndarray, level: float, half_band: float, *, settle: bool
) -> tuple[np.ndarray, np.ndarray, float, float, RiseWindows | None]:
    """:func:`edges_fixed`; with ``settle`` also the range, and no edges outside it.

    The compiled pass (:mod:`diagnostics._fixed_kernel`) where there is a copy compiled
    ahead of time, else the numpy passes (the same numbers; no numba is imported).
    """
    n = x.size
    if n < 2:
        lo_v, hi_v = (float(x.min()), float(x.max())) if settle else (math.nan, math.nan)
        return np.empty(0), np.empty(0), lo_v, hi_v, None
    done = _fixed_compiled(x, level, half_band, settle=settle)
    if done is not None:
        return done
    hi, lo = level + half_band, level - half_band
    sides = _Sides(x)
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
        return np.empty(0), np.empty(0), vmin, vmax, None

    def reach_at(idx: np.ndarray) -> np.ndarray:
        v = x[idx]
        out: np.ndarray = (v >= hi) | (v <= lo)
        return out

    def reach_all() -> np.ndarray:
        out: np.ndarray = (x >= hi) | (x <= lo)
        return out

    starts, run_code, around = sides.runs()
    rises, falls = _edges_from_runs(starts, run_code, around, bool(sides.first), float(level),
                                    reach_at, reach_all, n)
    return rises, falls, vmin, vmax, None


#: Samples kept around each rise by the compiled pass (``_fixed_kernel.WINDOW``, not imported
#: here: it imports numba) and the column of its run start.
_WINDOW, _WINDOW_START = 15, 7
#: Integer view, sign shift and magnitude mask of the compiled pass's extremes, by sample dtype.
_KEYS: dict[type, tuple[type[np.signedinteger], int, int]] = {
    np.float32: (np.int32, 31, 0x7FFFFFFF), np.float64: (np.int64, 63, 0x7FFFFFFFFFFFFFFF)}


def _fixed_compiled(
    x: np.ndarray, level: float, half_band: float, *, settle: bool
) -> tuple[np.ndarray, np.ndarray, float, float, RiseWindows | None] | None:
    """:func:`_fixed` by the compiled pass; None when there is no compiled copy or it does not take ``x``."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    if x.dtype.type not in _KEYS or not (x.flags.c_contiguous and x.flags.writeable):
        return None
    if _aot.compiled("fixed") is None:
        return None
    n = x.size
    int_type, shift, mask = _KEYS[x.dtype.type]
    info = np.iinfo(int_type)
    keys = np.array([mask, info.max, info.min], dtype=int_type)
    # in the trace's dtype: numpy compares an array with a Python float in the array's dtype
    levels = np.array([level, level + half_band, level - half_band], dtype=np.float64).astype(x.dtype)
    function = "fixed_changes_f4" if x.dtype == np.float32 else "fixed_changes_f8"
    cap = max(64, n // 16)
    while True:
        # the changes alternate, so the rises are at most half of them, rounded up
        out = [np.empty(cap, dtype=np.int64), np.empty(cap), np.empty(cap), np.empty((cap // 2 + 1, _WINDOW)),
               np.empty(2, dtype=int_type)]
        done, count = _aot.call("fixed", function, [x, x.view(int_type), keys, levels, *out])
        if not done:
            return None
        if count >= 0:
            break
        # more changes than the buffers held (an edge every few samples: noise): the pass counted them
        # all, and the second has buffers of their size, the first's freed before (memory: the
        # analysis's budget per sample holds for such traces too)
        cap = -1 - count
        del out
    s, x0, x1, rows, extremes = out[0][:count], out[1][:count], out[2][:count], out[3], out[4]
    key = extremes ^ ((extremes >> shift) & np.array(mask, dtype=int_type))  # the inverse map
    vmin, vmax = (float(v) for v in key.view(x.dtype))
    if math.isnan(vmin) or math.isnan(vmax):  # a NaN sample: what numpy's min and max give
        vmin = vmax = math.nan
    if not settle:
        vmin = vmax = math.nan
    elif not (math.isfinite(vmin) and math.isfinite(vmax) and vmin < level - half_band
              and vmax >= level + half_band):
        return np.empty(0), np.empty(0), vmin, vmax, None
    if count == 0:
        return np.empty(0), np.empty(0), vmin, vmax, None
    # the changes alternate (the first run is the initial state): the slices of _edges_every_run
    instants = _crossings(x0, x1, s - 1, float(level))
    r0 = 1 if bool(x[0] >= levels[0]) else 0  # the first change is a rise when the trace starts low
    rises = instants[r0::2].copy()
    falls = np.full(rises.size, np.nan)
    fell = instants[r0 + 1 :: 2]
    falls[: fell.size] = fell
    kept = (RiseWindows(first=s[r0::2] - _WINDOW_START, samples=rows[: rises.size])
            if rises.size else None)
    return rises, falls, vmin, vmax, kept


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
    lev = level.astype(np.float32)
    band = np.where(silent_knot, 0.0, half_band).astype(np.float32)
    # span s covers [c_{s-1}, c_s) between the block centres c_k: silent if either block is
    span = np.empty(silent_knot.size + 1, dtype=np.int8)
    span[0], span[-1] = silent_knot[0], silent_knot[-1]
    span[1:-1] = silent_knot[:-1] | silent_knot[1:]
    c0, c_last = min(n, int(centres[0])), min(n, int(centres[-1]))
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    x = np.ascontiguousarray(x)
    args = [x, lev, band, np.diff(lev), np.diff(band), (np.arange(block) / block).astype(np.float32), span,
            c0, c_last, int(block)]
    cap = max(64, n // 16)
    while True:
        out: list[np.ndarray] = [np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int8), np.empty(cap),
                                 np.empty(cap)]
        count = _run_kernel("adaptive_changes_f4" if x.dtype == np.float32 else "adaptive_changes_f8",
                            [*args, *out])
        if count >= 0:
            break
        cap = n + 1  # a change needs a run of its own: never more than the samples
    s, flags, x0, x1 = (a[:count] for a in out)
    j = s - 1  # s >= 1: the first run is the initial state
    instants = _crossings(x0, x1, j, np.interp(j.astype(np.float64), centres, level))
    cut = (flags & _AFTER_SILENT) != 0
    if cut.any():  # after a silent stretch: at the run's first sample
        instants = np.where(cut, s.astype(np.float64), instants)
    rise_at = np.flatnonzero(flags & _RISE)
    falls = np.full(rise_at.size, np.nan)
    follows = rise_at + 1 < instants.size
    falls[follows] = instants[rise_at[follows] + 1]
    rises = instants[rise_at]
    if not samples:
        return rises, falls
    if bool(span.any()):
        return rises, falls, None
    # sum(x[:s]) at each rising start: the stretches between them summed in the trace's
    # precision (numpy's pairwise sum), accumulated in float64
    rise_s = s[rise_at]  # increasing, in 1 .. n - 1: no stretch is empty
    seg = np.add.reduceat(x, np.concatenate(([0], rise_s)))[:-1]
    at_start = np.cumsum(seg, dtype=np.float64)
    return rises, falls, _rise_samples(x, rises, rise_s, at_start, x0[rise_at], x1[rise_at])


def _rise_samples(x: np.ndarray, rises: np.ndarray, s: np.ndarray, at_start: np.ndarray,
                  x0: np.ndarray, x1: np.ndarray) -> RiseSamples:
    """:class:`RiseSamples` of the rises at instants ``rises``, of runs starting at samples ``s``
    (``s >= 1``) with ``at_start = sum(x[:s])``, ``x0 = x[s - 1]`` and ``x1 = x[s]`` (float64)."""
    n = x.size
    i = np.minimum(np.clip(rises, 0.0, n - 1.0).astype(np.int64), n - 2)
    prefix = np.where(i == s - 1, at_start - x0, np.where(i == s, at_start, np.nan))
    below = np.where(i == s - 1, x0, x1)
    above = x1.copy()
    at = np.flatnonzero(i == s)  # the crossing fell on sample s itself
    above[at] = x.take(i[at] + 1)
    return RiseSamples(prefix=prefix, below=below, above=above)


def _run_kernel(function: str, args: list[object]) -> int:
    """Run ``function`` of the trigger's kernel: the copy compiled ahead of time when there is
    one (:mod:`diagnostics._aot`), else numba's JIT of the same source (the same numbers)."""
    from diagnostics import _aot

    done, result = _aot.call("trigger", function, args)
    if not done:
        from diagnostics import _trigger_kernel

        result = _trigger_kernel.adaptive_changes(*args)
    return int(result)
