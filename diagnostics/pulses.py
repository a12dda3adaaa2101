"""From a voltage trace to a clean sequence of pulse (rising-edge) instants.

Steps
-----
1. Trigger level: fixed (photoelectric sensor, 3.5 V) or adaptive (magnetic
   pickup: mid-level of the min/max envelope over blocks of
   ``adaptive_window_s``, hysteresis a fraction of the local peak-to-peak),
   linearly interpolated between block centres so a drifting DC offset or a
   growing amplitude does not step the edge times.
2. Crossings with hysteresis, rising edges, instants interpolated below one
   sample (:mod:`diagnostics.hysteresis`).
3. Glitches: a pulse narrower, or a gap between two pulses shorter, than
   ``glitch_fraction`` of the local median width (gap) is rejected - a spike
   in the low state, or a dropout splitting one pulse into two.
4. Period sequence: against the local median period, a period near ``m``
   times it means ``m - 1`` missing pulses (dirt on a hole, a weak tooth),
   which are re-inserted by cubic interpolation of edge time against pulse
   number; a period below ``extra_ratio`` of it means an extra pulse, merged
   with the neighbour that restores one nominal period.

The result keeps the pulse number of every edge, so a per-hole calibration
can be applied to the repaired sequence.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from diagnostics import hysteresis, prefilter
from diagnostics._local_fits import lagrange_cubic, running_mean
from diagnostics._order_stats import median, row_medians
from diagnostics.errors import InvalidTraceError, NoPulsesError
from diagnostics.plausibility import check_turning
from diagnostics.readers import Trace
from diagnostics.sensors import SensorConfig
from diagnostics.step_instants import refine_rises

__all__ = ["PulseTrain", "detect_pulses"]

#: Values per chunk of the piecewise local medians (pulse widths, gaps, periods).
_LOCAL = 64
#: Blocks over which the adaptive mid-level is averaged.
_LEVEL_SMOOTH = 7


@dataclass(frozen=True)
class PulseTrain:
    """Clean rising-edge instants of one sensor.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s from the first sample, increasing; repaired edges
        included. Edge ``k`` is pulse number ``k`` (consecutive holes).
    repaired : ndarray of bool, shape (K + 1,)
        True for edges re-inserted where pulses were missing.
    pulses_found : int
        Rising edges the trigger found (before cleaning).
    glitches_rejected : int
        Pulses and gaps rejected as glitches.
    extra_removed : int
        Extra pulses removed from the period sequence.
    pulses_repaired : int
        Missing pulses re-inserted.
    max_gap_pulses : int
        Longest run of consecutive missing pulses.
    threshold_v : float or None
        The fixed trigger level used (``None`` when adaptive).
    signal_range_v : tuple of float
        Minimum and maximum sample of the trace, V.
    period_jitter : float
        RMS relative deviation of the periods from the local median period.
    flags : tuple of str
        The trace's own flags (:attr:`Trace.flags`, e.g. ``full-scale-units``);
        ``long-gap`` when more than ``max_repair_pulses`` pulses were missing in a
        row; ``mains-interference`` when the mains-locked content of the trace
        leaves an IAS error of at least 0.1 deg/s (:mod:`diagnostics.prefilter`).
    interference : Interference or None
        The mains line with the largest predicted IAS error.
    """

    times_s: np.ndarray
    repaired: np.ndarray
    pulses_found: int
    glitches_rejected: int
    extra_removed: int
    pulses_repaired: int
    max_gap_pulses: int
    threshold_v: float | None
    signal_range_v: tuple[float, float]
    period_jitter: float = float("nan")
    flags: tuple[str, ...] = field(default=())
    interference: prefilter.Interference | None = None

    @property
    def periods_s(self) -> np.ndarray:
        """Edge-to-edge periods, s."""
        return np.diff(self.times_s)


def _block_extrema(x: np.ndarray, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Minimum and maximum of each block of ``block`` samples (the last one may be short)."""
    starts = np.arange(0, x.size, block)  # reduceat: a third faster than reducing rows of a 2-D view
    return (
        np.minimum.reduceat(x, starts).astype(np.float64),
        np.maximum.reduceat(x, starts).astype(np.float64),
    )


def _check_finite(vmin: float, vmax: float, x: np.ndarray) -> None:
    if not (np.isfinite(vmin) and np.isfinite(vmax)):
        bad = int(np.count_nonzero(~np.isfinite(x)))
        raise InvalidTraceError(f"the trace holds {bad} NaN or infinite sample(s)")


def _edges(
    x: np.ndarray, fs: float, sensor: SensorConfig
) -> tuple[np.ndarray, np.ndarray, float, float, hysteresis.RiseSamples | None]:
    """Rising edges, the fall ending each pulse (``nan`` if none), in samples; the range;
    for the adaptive level what the trigger saw at each rise (for the comb's integrals).

    The trigger level is fixed, or adaptive: the mid-level of the min/max envelope over
    three neighbouring blocks (so one weak block does not sag it), averaged over seven
    blocks (the extremes carry the noise's peaks, and a level stepping from block to
    block would step the edge instants with it); blocks with almost no swing are silent.
    """
    if sensor.threshold_v is not None:
        thr = float(sensor.threshold_v)
        if sensor.hysteresis_v is not None:
            # the band does not depend on the range: the trigger's pass finds it too (no
            # edges are sought when it is not finite or does not cross the band)
            half = 0.5 * float(sensor.hysteresis_v)
            rises, falls, vmin, vmax, windows = hysteresis.edges_fixed_with_range(x, thr, half, windows=True)
            _check_finite(vmin, vmax, x)
        else:
            vmin, vmax = float(x.min()), float(x.max())
            _check_finite(vmin, vmax, x)
            half = 0.5 * sensor.hysteresis_fraction * (vmax - vmin)
            rises, falls, windows = np.empty(0), np.empty(0), None
        if not (vmin < thr - half and vmax >= thr + half):
            raise NoPulsesError(
                f"no pulses: the trace ({vmin:.4g} to {vmax:.4g} V) never crosses the "
                f"{sensor.name} trigger "
                f"band {thr - half:.4g} to {thr + half:.4g} V; set the threshold inside the "
                f"signal's range or use an adaptive level"
            )
        if sensor.hysteresis_v is None:
            rises, falls = hysteresis.edges_fixed(x, thr, half)
        # two-level pulses: the edge instant from the area under the step (diagnostics.step_instants)
        return refine_rises(x, rises, falls, windows=windows), falls, vmin, vmax, None
    block = max(8, round(sensor.adaptive_window_s * fs))
    lo, hi = _block_extrema(x, block)
    vmin, vmax = float(lo.min()), float(hi.max())
    _check_finite(vmin, vmax, x)
    if not vmax > vmin:
        raise NoPulsesError(f"no pulses: the trace is constant ({vmin:.4g} V)")
    lo3, hi3 = lo.copy(), hi.copy()
    if lo.size > 1:
        lo3[1:] = np.minimum(lo3[1:], lo[:-1])
        lo3[:-1] = np.minimum(lo3[:-1], lo[1:])
        hi3[1:] = np.maximum(hi3[1:], hi[:-1])
        hi3[:-1] = np.maximum(hi3[:-1], hi[1:])
    p2p = hi3 - lo3
    level = running_mean(0.5 * (hi3 + lo3), _LEVEL_SMOOTH)
    if sensor.hysteresis_v is not None:
        half_band = np.full(level.size, 0.5 * float(sensor.hysteresis_v))
    else:
        half_band = 0.5 * sensor.hysteresis_fraction * p2p
    ref = median(p2p)
    silent = (p2p <= sensor.min_amplitude_fraction * ref) | (p2p <= 0)
    half_band = np.where(silent, np.nan, half_band)
    rises, falls, seen = hysteresis.edges_adaptive(x, level, half_band, block, samples=True)
    return rises, falls, vmin, vmax, seen


def _local_median(values: np.ndarray, chunk: int = _LOCAL) -> np.ndarray:
    """Piecewise-constant running median: the median of each chunk of ``chunk`` values."""
    n = values.size
    if n <= 2 * chunk:
        return np.full(n, median(values)) if n else values.copy()
    nfull = n // chunk
    med = row_medians(values[: nfull * chunk].reshape(nfull, chunk))
    out = np.repeat(med, chunk)
    if out.size < n:
        tail = median(values[nfull * chunk - chunk :])
        out = np.concatenate([out, np.full(n - out.size, tail)])
    return out


def _reject_glitches(
    rises: np.ndarray, falls: np.ndarray, fraction: float
) -> tuple[np.ndarray, int, np.ndarray | None]:
    """Remove glitches - high or low runs much shorter than the local median of their kind.

    ``falls[k]`` ends the pulse begun at ``rises[k]`` (``nan`` when unknown). The edges
    form alternating high and low runs; the shortest run (relative to the local median
    pulse width or gap) below ``fraction`` is removed with both its edges, merging it
    with its neighbours, and so on. The tinier run is the glitch: a spike just before an
    edge leaves a short gap, but the spike itself is shorter; a dropout early in a pulse
    leaves a narrow first part, but the dropout is shorter.

    Returns the surviving rises, the number of glitches removed and which rises survive
    (``None``: all).
    """
    if fraction <= 0 or rises.size < 8:
        return rises, 0, None
    n_pairs = rises.size if np.isfinite(falls[-1]) else rises.size - 1
    edges = np.empty(rises.size + n_pairs)
    edges[0::2] = rises
    edges[1::2] = falls[:n_pairs]
    runs = np.diff(edges)  # run i is high for even i, low for odd i
    if runs.size < 16 or np.any(runs <= 0):
        return rises, 0, None
    ref = np.empty(runs.size)
    ref[0::2] = _local_median(runs[0::2])
    ref[1::2] = _local_median(runs[1::2])
    ratio = runs / ref
    candidates = np.flatnonzero(ratio < fraction)
    if candidates.size == 0:
        return rises, 0, None
    alive = np.ones(edges.size, dtype=bool)
    nxt = np.arange(1, edges.size + 1)
    prv = np.arange(-1, edges.size - 1)
    heap = [(float(ratio[i]), int(i), int(i + 1)) for i in candidates]
    heapq.heapify(heap)
    removed = 0
    while heap:
        _r, i, j = heapq.heappop(heap)
        if not (alive[i] and alive[j]) or nxt[i] != j:
            continue
        removed += 1
        alive[i] = alive[j] = False
        left, right = int(prv[i]), int(nxt[j])
        if left >= 0:
            nxt[left] = right
        if right < edges.size:
            prv[right] = left
        if 0 <= left and right < edges.size:
            merged = (edges[right] - edges[left]) / ref[min(left, ref.size - 1)]
            if merged < fraction:
                heapq.heappush(heap, (float(merged), left, right))
    keep = alive[0::2]
    return rises[keep], removed, keep


def _remove_extra(
    rises: np.ndarray, extra_ratio: float
) -> tuple[np.ndarray, int, np.ndarray | None, np.ndarray | None]:
    """Merge periods much shorter than the local median with a neighbour.

    Returns the rises, the number removed, (when none was) the local median period and
    which rises survive (``None``: all).
    """
    if rises.size < 8:
        return rises, 0, None, None
    periods = np.diff(rises)
    ref = _local_median(periods)
    short = np.flatnonzero(periods < extra_ratio * ref)
    if short.size == 0:
        return rises, 0, ref, None
    drop = np.zeros(rises.size, dtype=bool)
    last_dropped = -2
    for k in short:
        if k <= last_dropped:
            continue
        r = ref[k]
        # candidate edges to drop: edge k (merge with previous period) or k+1 (with next)
        left = abs((periods[k - 1] + periods[k]) / r - 1.0) if k >= 1 and not drop[k] else np.inf
        right = abs((periods[k] + periods[k + 1]) / r - 1.0) if k + 1 < periods.size else np.inf
        if min(left, right) > 0.5:
            continue
        edge = k if left < right else k + 1
        drop[edge] = True
        last_dropped = int(edge)
    n = int(np.count_nonzero(drop))
    return rises[~drop], n, None, ~drop


def _repair_missing(
    rises: np.ndarray, missing_ratio: float, ref: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, int, int, float]:
    """Insert missing edges; return times, repaired mask, count inserted, longest gap, jitter.

    The jitter is the RMS relative deviation of the (unbroken) periods from the local
    median period.
    """
    periods = np.diff(rises)
    if ref is None:
        ref = _local_median(periods)
    ratio = periods / ref
    gaps = np.flatnonzero(ratio > missing_ratio)
    dev = ratio - 1.0
    if gaps.size == 0:
        jitter = float(np.sqrt(np.mean(dev**2)))
        return rises, np.zeros(rises.size, dtype=bool), 0, 0, jitter
    dev[gaps] = 0.0
    jitter = float(np.sqrt(np.sum(dev**2) / max(1, dev.size - gaps.size)))
    missing = np.zeros(periods.size, dtype=np.int64)
    missing[gaps] = np.maximum(np.rint(ratio[gaps]).astype(np.int64) - 1, 1)
    number = np.concatenate([[0], np.cumsum(1 + missing)])  # pulse number of each found edge
    total = int(number[-1]) + 1
    times = np.empty(total)
    repaired = np.ones(total, dtype=bool)
    times[number] = rises
    repaired[number] = False
    new = np.flatnonzero(repaired)
    # cubic (Lagrange) interpolation of edge time against pulse number, 2 found edges each side
    seg = np.searchsorted(number, new) - 1  # found edge just before each new one
    start = np.clip(seg - 1, 0, number.size - 4)
    idx = start[:, None] + np.arange(4)[None, :]
    xs = number[idx].astype(np.float64)
    ys = rises[idx]
    q = new.astype(np.float64)
    est = lagrange_cubic(xs, ys, q)
    # never outside the bracketing found edges, and strictly increasing: where the cubic
    # is not (a long gap in an irregular train), the gap is filled linearly - a clipped
    # cubic gave equal instants, i.e. infinite speeds
    hi_seg = np.minimum(seg + 1, rises.size - 1)
    lo_t, hi_t = rises[seg], rises[hi_seg]
    times[new] = est
    bad = (est <= lo_t) | (est >= hi_t)
    step = np.diff(times) <= 0
    bad |= step[new - 1] | step[np.minimum(new, step.size - 1)]
    if bad.any():
        gaps_bad = np.isin(seg, np.unique(seg[bad]))
        n_lo, n_hi = number[seg[gaps_bad]], number[hi_seg[gaps_bad]]
        frac = (q[gaps_bad] - n_lo) / np.maximum(n_hi - n_lo, 1)
        times[new[gaps_bad]] = lo_t[gaps_bad] + frac * (hi_t[gaps_bad] - lo_t[gaps_bad])
    return times, repaired, int(missing.sum()), int(missing.max()), jitter


def _seen_at_edges(
    seen: hysteresis.RiseSamples | None, number: np.ndarray, repaired: np.ndarray
) -> hysteresis.RiseSamples | None:
    """The trigger's samples at the clean edges (rises ``number``), ``nan`` at re-inserted ones."""
    if seen is None:
        return None
    found = ~repaired
    out = []
    for values in (seen.prefix, seen.below, seen.above):
        v = np.full(repaired.size, np.nan)
        v[found] = values[number]
        out.append(v)
    return hysteresis.RiseSamples(*out)


def detect_pulses(trace: Trace, sensor: SensorConfig) -> PulseTrain:
    """Find, clean and repair the pulse edges of a trace.

    Parameters
    ----------
    trace : Trace
        The voltage trace.
    sensor : SensorConfig
        Trigger and cleaning parameters.

    Returns
    -------
    PulseTrain

    Raises
    ------
    InvalidTraceError
        NaN or infinite samples.
    NoPulsesError
        The trigger level is never crossed, or fewer pulses than one
        revolution plus a few remain.
    """
    x = trace.voltage
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    fs = trace.sample_rate_hz
    try:
        rises, falls, vmin, vmax, seen = _edges(x, fs, sensor)
    except NoPulsesError as exc:
        if "full-scale-units" not in trace.flags:
            raise
        raise NoPulsesError(f"{exc}; the file holds integer samples, read as fractions of full scale: "
                            "give the volts at full scale (scale_v, --scale-v)") from None
    found = int(rises.size)
    minimum = sensor.pulses_per_rev + 2
    if found < minimum:
        raise NoPulsesError(
            f"found {found} pulse(s) in {trace.duration_s:.4g} s; need at least {minimum} "
            f"(one revolution of {sensor.pulses_per_rev} plus two)"
        )
    number = np.arange(rises.size)  # of each surviving rise among the trigger's
    rises, glitches, kept = _reject_glitches(rises, falls, sensor.glitch_fraction)
    number = number if kept is None else number[kept]
    rises, extra, ref, kept = _remove_extra(rises, sensor.extra_ratio)
    number = number if kept is None else number[kept]
    if rises.size < minimum:
        raise NoPulsesError(
            f"only {rises.size} of {found} pulses survive glitch rejection; need at least {minimum}"
        )
    times, repaired, n_rep, max_gap, jitter = _repair_missing(rises, sensor.missing_ratio, ref)
    check_turning(times / fs, repaired, pulses_found=found, pulses_rejected=glitches + extra,
                  pulses_per_rev=sensor.pulses_per_rev)
    times, hum = prefilter.clean_edges(x, times, repaired, fs, sensor.pulses_per_rev,
                                       retime=sensor.adaptive,
                                       seen=_seen_at_edges(seen, number, repaired))
    flags: list[str] = list(trace.flags)
    if max_gap > sensor.max_repair_pulses:
        flags.append("long-gap")
    if hum is not None and hum.error_deg_s >= prefilter.MAINS_FLAG_DEG_S:
        flags.append("mains-interference")
    return PulseTrain(
        times_s=times / fs,
        repaired=repaired,
        pulses_found=found,
        glitches_rejected=glitches,
        extra_removed=extra,
        pulses_repaired=n_rep,
        max_gap_pulses=max_gap,
        threshold_v=None if sensor.threshold_v is None else float(sensor.threshold_v),
        signal_range_v=(vmin, vmax),
        period_jitter=jitter,
        flags=tuple(flags),
        interference=hum,
    )
