"""Band-limiting a magnetic pickup's signal around its tooth frequency: a pitch-tracking comb.

Mains hum (50/60 Hz and harmonics) and ignition spikes add to the pickup's
voltage and shift its level crossings: 0.3 V of 50 Hz hum on a 2.5 V pickup at
1500 rpm moves the edges by up to 9 us, a fake 2x of 50 °/s. The adaptive
trigger level (mid-level of a 70 ms envelope) cannot follow 50 Hz.

Filter
------
A variable-reluctance pickup's voltage is ``-dPhi/dt`` of a flux that is
periodic per tooth, so its mean over one tooth pitch is exactly zero at any
speed and for any tooth shape (Faraday). The mean of the recorded voltage over
each pitch (between two consecutive edges, exact for the linear interpolant
of the samples) is therefore the interference plus the DC offset, sampled at
the tooth rate: a moving average whose length tracks the pitch, i.e. a comb
with zeros on the tooth frequency and all its harmonics whatever the speed
(the continuous counterpart of a high-pass ``x - MA_pitch(x)``). Its low-pass
gain ``sinc(f / f_tooth)`` passes the hum (99.9 % at 50 Hz and 2150 teeth/s).
Pitch means that jump against their neighbours (an ignition spike inside the
pitch) are replaced by the cubic prediction from the neighbours, which a
smooth hum satisfies to ``(pi f / f_tooth)^4``.

The cleaned means, interpolated to each edge by the 4-point cubic
(Lagrange) rule halfway between pitch midpoints and continued linearly in
time, are the zero line of the high-passed signal; each found edge is
re-timed at the crossing of ``x - level`` next to it (a root of the linear
interpolant found by bracketing and interpolating from the trigger's instant,
at most :data:`SEARCH_SAMPLES` samples and a quarter pitch away). The
means are sharpened by ``L - (L_{k-1} - 2 L_k + L_{k+1}) / 24`` (the pitch
average of a smooth ``s`` is ``s + P^2 s'' / 24``), so the hum left is of
order ``a (pi f / f_tooth)^4 / 40`` instead of ``a (1 - sinc(f / f_tooth))``.
Two passes: the first pass's windows start at the trigger's edges, which the
hum itself has moved, and that shift (proportional to hum times its
derivative) would leave a tone at twice the mains frequency.

Cost: a few operations per edge and no pass over the samples of its own: the
trigger sums the trace between its rising edges while each chunk is in cache
(:class:`~diagnostics.hysteresis.RiseSamples`) and the pitch integrals are
differences of those sums (edges re-inserted by the repair are summed from the
edge before; without the trigger's sums, one chunked ``reduceat`` over the
samples). The sums over each pitch are formed in the trace's precision (float32:
numpy's pairwise sum) and accumulated in float64: on the 40 s benchmark traces
and the hum, spike and noise cases of the tests the edge instants move by 2-7 ps
(at most 0.1 ns on a pickup with 0.2 V of noise) and the components by < 1e-6
deg/s against float64 sums. No second trigger pass, no scipy.

The same pitch means (for a photoelectric square wave: the samples in the
middle of its flat high and low parts) measure the mains-locked content
(:func:`mains_interference`): its amplitude at 50/60 Hz and harmonics (a
Hann-weighted DFT of the means at their instants) and the IAS error it
leaves, ``error = (360 / N) f_pulse 2 pi f_mains a_residual / slope`` with
the edge slope measured at the crossings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diagnostics._order_stats import median
from diagnostics.hysteresis import RiseSamples

__all__ = [
    "MAINS_FLAG_DEG_S",
    "SEARCH_SAMPLES",
    "Interference",
    "clean_edges",
    "mains_interference",
    "pitch_means",
    "retime_edges",
]

#: Largest move of an edge by the re-timing, samples (and at most a quarter pitch).
SEARCH_SAMPLES = 16
#: Bracket-and-interpolate steps of the re-timing (one suffices on a straight flank).
_SECANT_STEPS = 4
#: Predicted mains-locked IAS error above which ``mains-interference`` is flagged, deg/s.
MAINS_FLAG_DEG_S = 0.1
#: Outlier limit for the pitch means, in robust standard deviations of their prediction error.
_OUTLIER_SIGMA = 6.0
_MAINS_HZ = (50.0, 60.0)
_MAINS_HARMONICS = 5
_MAINS_MAX_HZ = 300.0


@dataclass(frozen=True)
class Interference:
    """Mains-locked content of a trace, as seen by its pulse edges.

    Parameters
    ----------
    mains_hz : float
        Line (50/60 Hz or a harmonic) with the largest predicted IAS error, Hz;
        ``nan`` when the interference is so small that only its bound was formed.
    hum_v : float
        Amplitude of that line in the trace, V (or the bound on any line).
    error_deg_s : float
        Amplitude of the IAS tone it leaves after the filter, deg/s (or the bound).
    """

    mains_hz: float
    hum_v: float
    error_deg_s: float


#: Samples per chunk of the prefix sums (the chunk stays in cache; no copy of the trace).
_CHUNK = 1 << 18


def _prefix_at(x: np.ndarray, i: np.ndarray) -> np.ndarray:
    """``sum(x[:i_k])`` for sorted sample indices ``i``, chunk by chunk, accumulated in float64.

    The sum over each stretch between two indices (a pitch) is formed in the trace's
    own precision - numpy's pairwise sum, for float32 a relative error of a few
    ``2^-24`` times ``log2`` of the length, of the stretch's absolute sum - and the
    stretches are accumulated in float64, so the error of a pitch mean does not grow
    along the record: 7.5e-8 V at most on the 60-sample pitches of the benchmark's
    pickup (3e-7 V with 1 V of noise), i.e. 3e-7 samples of edge time at a slope of
    0.25 V per sample,
    against 1e-2 samples of timing noise from 2 mV of noise. Summing float32 without
    widening each sample to float64 is 1.6x faster.
    """
    out = np.empty(i.size)
    base = 0.0
    n = x.size
    bounds = np.searchsorted(i, np.arange(0, n + _CHUNK, _CHUNK))
    for c, a in enumerate(range(0, n, _CHUNK)):
        lo, hi = int(bounds[c]), int(bounds[c + 1])
        blk = x[a : a + _CHUNK]
        if hi > lo:
            pts = np.concatenate(([0], i[lo:hi] - a))
            sums = np.add.reduceat(blk, pts)
            sums[:-1][pts[1:] <= pts[:-1]] = 0.0  # reduceat gives blk[p] for an empty slice
            cs = np.cumsum(sums, dtype=np.float64)
            out[lo:hi] = base + cs[:-1]
            base += float(cs[-1])
        else:
            base += float(np.sum(blk, dtype=np.float64))
    return out


#: Edges whose pitch sums the trigger did not see (re-inserted ones) summed one by one, at most.
_LOCAL_SUMS = 512


def _integral_at(
    x: np.ndarray, edges: np.ndarray, seen: RiseSamples | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``int_0^e x_lin(s) ds`` at fractional sample positions ``e`` (linear interpolant), V*samples.

    Also returns the sample ``i`` below each position and ``x[i]``, ``x[i + 1]``
    (float64), which the re-timing's first step uses again. ``seen`` gives the sums and
    samples the trigger took at these edges in its own pass over the trace
    (:class:`~diagnostics.hysteresis.RiseSamples`, ``nan`` where it did not: those are
    summed from the edge before); without it, or with many edges unseen, one chunked
    pass of prefix sums over the trace.
    """
    n = x.size
    e = np.clip(edges, 0.0, n - 1.0)
    i = np.minimum(e.astype(np.int64), n - 2)  # e >= 0: truncation is the floor
    f = e - i
    missing = np.flatnonzero(np.isnan(seen.prefix)) if seen is not None else None
    if seen is None or missing is None or seen.prefix.size != e.size or missing.size > _LOCAL_SUMS:
        prefix = _prefix_at(x, i)
        x0 = x.take(i).astype(np.float64)
        x1 = x.take(i + 1).astype(np.float64)
    else:
        prefix, x0, x1 = seen.prefix, seen.below, seen.above
        if missing.size:
            prefix, x0, x1 = prefix.copy(), x0.copy(), x1.copy()
            for k in missing.tolist():  # in order: the edge before is known by then
                start, before = (0, 0.0) if k == 0 else (int(i[k - 1]), float(prefix[k - 1]))
                prefix[k] = before + float(np.add.reduce(x[start : i[k]]))
            x0[missing] = x.take(i[missing])
            x1[missing] = x.take(i[missing] + 1)
    trap = prefix - 0.5 * float(x[0]) + 0.5 * x0  # trapezoid integral up to sample i
    out: np.ndarray = trap + f * x0 + 0.5 * f * f * (x1 - x0)
    return out, i, x0, x1


def pitch_means(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of the trace over each pitch between consecutive edges, V.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Samples, V.
    edges : ndarray, shape (K + 1,)
        Edge instants, samples (fractional), increasing.

    Returns
    -------
    ndarray, shape (K,)
        Mean of the linear interpolant of ``x`` over ``[edges[k], edges[k + 1]]``.
    """
    integ = _integral_at(x, edges)[0]
    width = np.diff(edges)
    with np.errstate(divide="ignore", invalid="ignore"):
        means = np.diff(integ) / width
    bad = ~(width > 0)
    if bad.any():
        means[bad] = 0.5 * (x[np.clip(edges[:-1][bad].astype(np.int64), 0, x.size - 1)])
    return means


def _prediction(means: np.ndarray) -> np.ndarray:
    """Cubic prediction of each pitch mean from its neighbours k -+ 1, k -+ 2."""
    pred = means.copy()
    pred[2:-2] = (-means[:-4] + 4 * means[1:-3] + 4 * means[3:-1] - means[4:]) / 6.0
    return pred


def _spikes(means: np.ndarray) -> np.ndarray:
    """Pitch means that jump against the cubic prediction from their neighbours (indices)."""
    if means.size < 9:
        return np.empty(0, dtype=np.int64)
    resid = means - _prediction(means)
    inner = resid[2:-2:4] if resid.size > 400 else resid[2:-2]  # a robust scale: a subsample does
    sigma = 1.4826 * median(np.abs(inner - median(inner)))
    limit = _OUTLIER_SIGMA * sigma + 1e-9 * (float(np.max(np.abs(means))) + 1e-30)
    # a jump also spoils the predictions of its neighbours (weight 4/6, 1/6): keep only
    # the local maxima of |resid| over +-2 pitches, whose neighbours are clean
    mag = np.abs(resid)
    peak = mag.copy()
    for sh in (1, 2):
        peak[sh:] = np.maximum(peak[sh:], mag[:-sh])
        peak[:-sh] = np.maximum(peak[:-sh], mag[sh:])
    bad = np.flatnonzero((mag > limit) & (mag >= peak))
    return bad[(bad >= 2) & (bad < means.size - 2)]


def _despike(means: np.ndarray, bad: np.ndarray | None = None) -> np.ndarray:
    """Replace the spiked pitch means (found, or the given ``bad``) by their prediction."""
    if bad is None:
        bad = _spikes(means)
    if bad.size == 0:
        return means
    out = means.copy()
    out[bad] = _prediction(means)[bad]
    return out


def _level_at_edges(means: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zero line at each edge (V) and its slope (V per sample) from the pitch means."""
    k = means.size
    level = np.empty(k + 1)
    level[0], level[-1] = means[0], means[-1]
    if k >= 2:
        level[1:-1] = 0.5 * (means[:-1] + means[1:])
    if k >= 4:
        level[2:-2] = (-means[:-3] + 9 * means[1:-2] + 9 * means[2:-1] - means[3:]) / 16.0
    slope = np.zeros(k + 1)
    if k >= 2:
        span = 0.5 * (edges[2:] - edges[:-2])
        with np.errstate(divide="ignore", invalid="ignore"):
            slope[1:-1] = np.where(span > 0, (means[1:] - means[:-1]) / span, 0.0)
    return level, slope


def retime_edges(
    x: np.ndarray, edges: np.ndarray, repaired: np.ndarray, *, seen: RiseSamples | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """Re-time rising edges at the crossings of the signal high-passed by the pitch comb.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Samples of a magnetic pickup, V.
    edges : ndarray, shape (K + 1,)
        Clean rising-edge instants from the trigger, samples (fractional).
    repaired : ndarray of bool, shape (K + 1,)
        Re-inserted edges; they are left as they are.
    seen : RiseSamples, optional
        The trigger's sums and samples at these edges (saves a pass over the trace).

    Returns
    -------
    edges : ndarray, shape (K + 1,)
        Re-timed instants, samples.
    means : ndarray, shape (K,)
        Pitch means after spike removal, V (the interference estimate).
    slope : float
        Median slope of the high-passed signal at the crossings, V per sample.
    """
    integ, i, x0, x1 = _integral_at(x, edges, seen)
    bad = _spikes(np.diff(integ) / np.maximum(np.diff(edges), 1e-12))
    out, means, slope = _retime_once(x, edges, integ, bad, repaired, (i, x0, x1))
    # second pass: the windows of the first started at the trigger's edges, which the hum
    # itself had moved; that shift (hum times its derivative) would leave a tone at twice
    # the mains frequency. The integrals move by the short stretches between old and new
    # edges, computed locally (no second pass over the samples).
    # Its error is about shift x (change of the level per pitch / slope) / pitch, in
    # samples; below 1e-4 samples (1 ns at 102.4 kHz) the second pass is skipped.
    shift = float(np.max(np.abs(out - edges)))
    pitch = median(np.diff(edges)[::8])
    dlevel = float(np.sqrt(np.mean(np.diff(means) ** 2))) if means.size > 1 else 0.0
    if not (slope > 0) or shift * dlevel / slope < 1e-4 * pitch:
        return out, means, slope
    integ2 = integ + _integral_between(x, edges, out)
    out2, means, slope = _retime_once(x, out, integ2, bad, repaired)
    return out2, means, slope


def _integral_between(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``int_a^b x_lin(s) ds`` for positions within a few samples of each other, V*samples."""
    n = x.size

    def local(e: np.ndarray, i: np.ndarray) -> np.ndarray:
        f = e - i
        x0 = x[i].astype(np.float64)
        x1 = x[i + 1].astype(np.float64)
        area: np.ndarray = f * x0 + 0.5 * f * f * (x1 - x0)
        return area

    ea, eb = np.clip(a, 0.0, n - 1.0), np.clip(b, 0.0, n - 1.0)
    ia = np.minimum(np.floor(ea).astype(np.int64), n - 2)
    ib = np.minimum(np.floor(eb).astype(np.int64), n - 2)
    out: np.ndarray = local(eb, ib) - local(ea, ia)
    d = ib - ia
    for m in range(1, int(np.max(np.abs(d), initial=0)) + 1):
        up = d >= m
        j = ia[up] + m - 1
        out[up] += 0.5 * (x[j].astype(np.float64) + x[j + 1])
        down = d <= -m
        j = ia[down] - m
        out[down] -= 0.5 * (x[j].astype(np.float64) + x[j + 1])
    return out


def _retime_once(
    x: np.ndarray, edges: np.ndarray, integ: np.ndarray, bad: np.ndarray, repaired: np.ndarray,
    bracket: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One re-timing pass; ``bracket`` is the sample below each edge and the two samples
    around it (from :func:`_integral_at`), when the edges are those the integrals were taken at."""
    width = np.diff(edges)
    means = _despike(np.diff(integ) / np.maximum(width, 1e-12), bad)
    sharp = means.copy()
    if means.size >= 3:  # undo the pitch average's curvature term: s = L - P^2 s'' / 24
        sharp[1:-1] -= (means[:-2] - 2 * means[1:-1] + means[2:]) / 24.0
    level, dlevel = _level_at_edges(sharp, edges)
    use: np.ndarray | slice = np.flatnonzero(~repaired) if repaired.any() else slice(None)
    e = edges[use]
    lev0, dlev = level[use], dlevel[use]
    pos = e.copy()
    inside = np.zeros(e.size, dtype=bool)
    step = np.ones(e.size)
    top = x.size - 2
    reach = min(float(SEARCH_SAMPLES), 0.25 * median(width[::8]))
    todo: np.ndarray | slice = slice(None)  # the first step takes every edge: no gathers
    for _ in range(_SECANT_STEPS):
        # the sample bracket of the current estimate; linear root of x - level in it
        p = pos[todo]
        if bracket is not None:  # the first step: the brackets of the edges themselves
            j, xj, xj1 = (b[use] for b in bracket)
            bracket = None
        else:
            j = np.clip(np.floor(p).astype(np.int64), 0, top)
            xj, xj1 = x.take(j), x.take(j + 1)
        lj = lev0[todo] + dlev[todo] * (j - e[todo])
        y0 = xj - lj
        st = xj1 - (lj + dlev[todo]) - y0
        rise = st > 0
        frac = np.where(rise, -y0 / np.where(rise, st, 1.0), 0.5)
        hit = rise & (frac >= 0.0) & (frac <= 1.0)
        pos[todo] = np.where(rise, j + np.clip(frac, -reach, reach + 1.0), p)
        step[todo] = st
        inside[todo] = hit
        todo = np.flatnonzero(~hit) if isinstance(todo, slice) else todo[~hit]
        if todo.size == 0:
            break
    if not isinstance(todo, slice) and todo.size:
        # noise can make the secant steps hop between brackets on either side of the root
        found, where = _scan_brackets(x, e[todo], pos[todo], lev0[todo], dlev[todo], reach)
        pos[todo] = np.where(found, where, pos[todo])
        inside[todo] = found
    ok = inside & (np.abs(pos - e) <= reach)
    out = edges.copy()
    if isinstance(use, slice):
        out[ok] = pos[ok]
    else:
        out[use[ok]] = pos[ok]
    slope = median(step[ok][::8]) if ok.any() else math.nan
    # keep the order (a re-timed edge never passes a neighbour)
    if out.size > 1 and np.any(np.diff(out) <= 0):
        return edges, means, slope
    return out, means, slope


def _scan_brackets(
    x: np.ndarray, e: np.ndarray, guess: np.ndarray, lev0: np.ndarray, dlev: np.ndarray, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """The rising root of ``x - level`` within ``reach`` of each edge ``e``, bracket by bracket.

    Where the secant steps of :func:`_retime_once` did not settle (noise on the flank can
    send them back and forth across the root), every sample bracket within ``reach`` of
    the trigger's instant is checked; of the brackets where ``x - level`` rises through
    zero, the one nearest the last estimate ``guess`` gives the root (linear in it).

    Returns whether a root was found and where, samples.
    """
    span = math.ceil(reach) + 1
    offsets = np.arange(-span, span + 1)
    j = np.clip(np.floor(e).astype(np.int64)[:, None] + offsets[None, :], 0, x.size - 2)
    lev = lev0[:, None] + dlev[:, None] * (j - e[:, None])
    y0 = x[j] - lev
    y1 = x[j + 1] - (lev + dlev[:, None])
    up = (y0 < 0.0) & (y1 >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = j + np.where(up, -y0 / (y1 - y0), 0.0)
    near = np.abs(root - e[:, None]) <= reach
    cand = up & near
    dist = np.where(cand, np.abs(root - guess[:, None]), np.inf)
    best = np.argmin(dist, axis=1)
    rows = np.arange(e.size)
    return cand[rows, best], root[rows, best]


def mains_interference(
    means: np.ndarray,
    edges: np.ndarray,
    sample_rate_hz: float,
    slope_v_per_sample: float,
    pulses_per_rev: int,
    *,
    filtered: bool,
) -> Interference | None:
    """Mains-locked content seen in the pitch means and the IAS error it leaves.

    Parameters
    ----------
    means : ndarray, shape (K,)
        Pitch means, V (:func:`pitch_means` or :func:`retime_edges`).
    edges : ndarray, shape (K + 1,)
        Edge instants, samples.
    sample_rate_hz : float
        Sample rate, Hz.
    slope_v_per_sample : float
        Slope of the signal at its crossings, V per sample.
    pulses_per_rev : int
        N.
    filtered : bool
        True when the edges were re-timed by :func:`retime_edges` (the hum left
        is ``a (1 - sinc(f / f_tooth))``), False when the trigger saw it whole.

    Returns
    -------
    Interference or None
        The line with the largest predicted IAS error (``None`` when fewer
        than 64 pitches or no slope).
    """
    k = means.size
    if k < 64 or not (slope_v_per_sample > 0):
        return None
    fs = float(sample_rate_hz)
    mid_s = 0.5 * (edges[:-1] + edges[1:]) / fs
    span_s = float(edges[-1] - edges[0]) / fs
    pulse_rate = k / span_s
    deg_s = 360.0 / pulses_per_rev * pulse_rate
    slope = slope_v_per_sample * fs
    # no line can exceed sqrt(2) x the RMS of the means (Parseval): when even that bound,
    # at the highest line and its gain, stays under the flag level, the DFT cannot
    # change the verdict and the bound is reported
    rms = float(np.sqrt(np.mean((means - np.mean(means)) ** 2)))
    top = min(_MAINS_MAX_HZ, 0.5 * pulse_rate)
    bound = deg_s * 2 * math.pi * top * math.sqrt(2) * rms * _gain(top / pulse_rate, filtered) / slope
    if bound < MAINS_FLAG_DEG_S:
        return Interference(mains_hz=math.nan, hum_v=math.sqrt(2) * rms, error_deg_s=bound)
    u = (mid_s - mid_s[0]) / (mid_s[-1] - mid_s[0])
    weight = _hann_weight(u)
    dev = (means - np.average(means, weights=weight)) * weight
    norm = 2.0 / float(weight.sum())
    best: Interference | None = None
    for base in _MAINS_HZ:
        lines = [h * base for h in range(1, _MAINS_HARMONICS + 1)
                 if h * base <= _MAINS_MAX_HZ and h * base < 0.5 * pulse_rate]
        if not lines:
            continue
        # cos and sin of the base line's phase; its harmonics by the angle-addition recurrence
        c1, s1 = _cos_sin_turns(base * mid_s)
        re, im = _line_sums(dev, c1, s1, len(lines))
        for h, f in enumerate(lines):
            amp = norm * math.hypot(float(re[h]), float(im[h]))
            error = deg_s * 2 * math.pi * f * amp * _gain(f / pulse_rate, filtered) / slope
            if best is None or error > best.error_deg_s:
                best = Interference(mains_hz=f, hum_v=amp, error_deg_s=error)
    return best


def _line_sums(dev: np.ndarray, c1: np.ndarray, s1: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``sum(dev cos(h phi))`` and ``sum(dev sin(h phi))`` for harmonics ``h = 1 .. count`` of a line
    of cosines ``c1`` and sines ``s1``, each harmonic from the one below by the angle-addition
    recurrence: by one compiled loop (:func:`diagnostics._prefilter_kernel.line_sums`: the same
    harmonics, the sums to rounding) where there is a compiled copy, else numpy's ``einsum``."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    re, im = np.empty(count), np.empty(count)
    if _aot.compiled("prefilter") is not None and _aot.call("prefilter", "line_sums", [dev, c1, s1, re, im])[0]:
        return re, im
    c, sn = c1, s1
    for h in range(count):
        if h > 0:
            c, sn = c * c1 - sn * s1, sn * c1 + c * s1
        # einsum, not np.dot: BLAS threads cost milliseconds on vectors this short
        re[h], im[h] = np.einsum("i,i->", dev, c), np.einsum("i,i->", dev, sn)
    return re, im


def _square_samples(x: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples (float64, V) a quarter and three quarters of each period after each edge, nearest
    sample: by one compiled loop (:func:`diagnostics._prefilter_kernel.square_samples`) where there is
    a compiled copy that takes ``x``, else two numpy gathers (the same values)."""
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    hi64, lo64 = np.empty(edges.size - 1), np.empty(edges.size - 1)
    if x.dtype in (np.float32, np.float64) and _aot.compiled("prefilter") is not None:
        function = "square_samples_f4" if x.dtype == np.float32 else "square_samples_f8"
        if _aot.call("prefilter", function, [x, edges, hi64, lo64])[0]:
            return hi64, lo64
    period = np.diff(edges)
    top = x.size - 1
    hi = x[np.clip(np.rint(edges[:-1] + 0.25 * period).astype(np.int64), 0, top)]
    lo = x[np.clip(np.rint(edges[:-1] + 0.75 * period).astype(np.int64), 0, top)]
    return hi.astype(np.float64), lo.astype(np.float64)


def _cos_sin_turns(turns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``cos`` and ``sin`` of ``2 pi turns`` (float64 out), to a few 1e-8 absolute.

    The whole turns are taken off in float64 (exact: what is left lies in [-1/2, 1/2] and
    keeps the product's own error, 1e-16 of it, 1e-12 turns at 12 000 turns); the rest is
    evaluated in float32, whose vectorised ``cos`` and ``sin`` are ~15x faster than libm's
    float64 ones here (0.015 against 0.21 ms for 22 k values). The mains check compares a
    line's predicted error with :data:`MAINS_FLAG_DEG_S`: amplitudes read to 1e-6 are ample.
    """
    rest = turns - np.rint(turns)
    rest *= 2.0 * np.pi
    angle = rest.astype(np.float32)
    return np.cos(angle).astype(np.float64), np.sin(angle).astype(np.float64)


def _hann_weight(u: np.ndarray) -> np.ndarray:
    """``sin(pi u)^2`` for ``u`` in [0, 1] (float64 out; float32 ``sin``, as :func:`_cos_sin_turns`)."""
    s: np.ndarray = np.sin((np.pi * u).astype(np.float32)).astype(np.float64)
    s *= s
    return s


def _gain(x: float, filtered: bool) -> float:
    """Hum left at ``x`` cycles per pitch: 1 unfiltered; the sharpened pitch mean's residual."""
    if not filtered:
        return 1.0
    # 1 - sinc(x) (1 + (2 - 2 cos 2 pi x) / 24), never above 1 for the lines checked
    sinc = math.sin(math.pi * x) / (math.pi * x)
    sharp = 1.0 + (2.0 - 2.0 * math.cos(2 * math.pi * x)) / 24.0
    return min(1.0, abs(1.0 - sinc * sharp))


def clean_edges(
    x: np.ndarray,
    edges: np.ndarray,
    repaired: np.ndarray,
    sample_rate_hz: float,
    pulses_per_rev: int,
    *,
    retime: bool,
    seen: RiseSamples | None = None,
) -> tuple[np.ndarray, Interference | None]:
    """Re-time a pickup's edges (``retime``) and measure the mains content left.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Samples, V.
    edges : ndarray, shape (K + 1,)
        Clean edge instants, samples.
    repaired : ndarray of bool, shape (K + 1,)
        Re-inserted edges.
    sample_rate_hz : float
        Hz.
    pulses_per_rev : int
        N.
    retime : bool
        Apply the pitch comb (:func:`retime_edges`; magnetic pickups). A square
        wave's pitch mean is its duty cycle, not zero, so photoelectric edges
        are only measured: the hum is read from the middle of the high and the
        low part of each pulse (a quarter and three quarters of a period after
        its rise), where a square wave is flat.
    seen : RiseSamples, optional
        The trigger's sums and samples at ``edges`` (:func:`retime_edges`).

    Returns
    -------
    edges : ndarray, shape (K + 1,)
        Samples.
    interference : Interference or None
    """
    if edges.size < 16:
        return edges, None
    filtered = False
    if retime:
        found = ~repaired
        new_edges, means, slope = retime_edges(x, edges, repaired, seen=seen)
        # the estimate may count on the comb only where it re-timed (nearly) every edge
        filtered = bool(np.mean(new_edges[found] != edges[found]) >= 0.99)
        edges = new_edges
    else:
        # a square wave's flat parts carry the hum alone: sample the middle of the high
        # (a quarter period after each rise) and of the low part (three quarters)
        hi64, lo64 = _square_samples(x, edges)
        means = _despike(0.5 * ((hi64 - median(hi64[::4])) + (lo64 - median(lo64[::4]))))
        i = np.clip(np.floor(edges[~repaired]).astype(np.int64), 0, x.size - 2)
        slope = median(x[i[::8] + 1].astype(np.float64) - x[i[::8]])
    return edges, mains_interference(
        means, edges, sample_rate_hz, slope, pulses_per_rev, filtered=filtered
    )
