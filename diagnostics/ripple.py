"""Ripple index: the small fluctuations near the peaks and troughs of the IAS.

A breathing crack on the driven shaft opens and closes when the twist across
the shaft changes sign. The twist is, to first order, proportional to the
driven node's angular acceleration, so the switching happens where the IAS
waveform has its extrema; the stiffness change leaves small, fast
fluctuations on the waveform (Wu et al. 2022, Sections 3.3.2 and 3.4). The
index below measures the fast content of the IAS — above 7 crank orders
(5.3 for a sensor whose band ends below 9), above the broadband noise
floor — in windows around the extrema, relative to the IAS fluctuation.

See ``docs/diagnosis.md`` for the definition and its justification.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from diagnostics._fftlen import next_fast_len
from diagnostics._order_stats import median
from diagnostics._peaks import prominent_extrema
from diagnostics.components import GEAR_RATIO
from diagnostics.errors import FeatureError

__all__ = ["RippleMeasures", "SmoothWaveform", "default_cutoff_order", "ripple_index", "ripple_measures",
           "smooth_waveform"]

#: Pinion/gear tooth ratio Np/Ng of the reference gearbox: f_driven = f * 22/47.

#: Width of the raised-cosine transitions of the order-domain filters, in crank orders.
TRANSITION_ORDERS = 0.2
#: Lowest order kept in the "smooth" waveform (below it: slow speed wander), crank orders.
LOW_ORDER = 0.25
#: Default lower edge of the residual band, crank orders: above the tracked components
#: (5x, 10 fd) and above the strong low combustion harmonics (5.5x-6.5x) that the
#: crack leaves unchanged (docs/diagnosis.md, "Evidence on the simulated drivetrain").
DEFAULT_CUTOFF_ORDER = 7.0
#: Margin of the cutoff above the highest tracked component (5x or 10 fd), orders.
CUTOFF_MARGIN_ORDERS = 0.3
#: Narrowest residual band above DEFAULT_CUTOFF_ORDER, orders; with less room the
#: default cutoff falls back to just above the tracked components (5.3 orders).
MIN_BAND_ORDERS = 2.0
#: Usable record needed after the edges are dropped, in crankshaft revolutions.
MIN_USABLE_REV = 10.0
#: Default minimum prominence of an extremum, × the RMS of the smooth waveform.
PROMINENCE = 0.1
#: Default length dropped from each end of the analysis, crankshaft revolutions.
EDGE_REV = 8.0
#: Fewest samples per crank revolution of the grid the windows are evaluated on.
MIN_SAMPLES_PER_REV = 200.0


@dataclass(frozen=True)
class RippleMeasures:
    """The ripple index and the quantities it is made of.

    Attributes
    ----------
    index : float
        The ripple index (dimensionless), see :func:`ripple_index`:
        ``sign(d) sqrt(|d|) / rms(s)`` with ``d = peak_power - floor_power``.
    peak_power : float
        Mean power of the residual in the windows around the extrema, (°/s)².
    away_power : float
        Mean power of the residual outside those windows, (°/s)².
    floor_power : float
        Broadband (noise) part of the residual's mean power, (°/s)², from the
        median of its periodogram.
    fluctuation_rms_deg_s : float
        RMS of the smooth (order-locked, low-frequency) IAS fluctuation, °/s.
    extrema_count : int
        Number of peaks plus troughs the windows are centred on.
    window_fraction : float
        Fraction of the analysed samples that lie in a window.
    band_hz : tuple of float
        Nominal residual band (lower cutoff, upper cutoff), Hz.
    analysis_rate_hz : float
        Rate of the grid the windows were evaluated on (the input rate, or
        a lower one when the residual band allows), Hz.
    """

    index: float
    peak_power: float
    away_power: float
    floor_power: float
    fluctuation_rms_deg_s: float
    extrema_count: int
    window_fraction: float
    band_hz: tuple[float, float]
    analysis_rate_hz: float

    def _signed(self, d: float) -> float:
        return math.copysign(math.sqrt(abs(d)), d) / self.fluctuation_rms_deg_s

    @property
    def excess_index(self) -> float:
        """As :attr:`index` but against the residual *away* from the extrema.

        It reads only how much more fast content sits at the extrema than
        elsewhere: zero for any stationary content, negative when the fast
        content sits between the extrema.
        """
        return self._signed(self.peak_power - self.away_power)

    @property
    def near_index(self) -> float:
        """RMS of the residual in the windows over rms(s), noise floor included."""
        return math.sqrt(self.peak_power) / self.fluctuation_rms_deg_s

    @property
    def contrast(self) -> float:
        """Ratio of the residual power in the windows to that away from them."""
        return self.peak_power / self.away_power if self.away_power > 0.0 else math.inf


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FeatureError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise FeatureError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _trend(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The least-squares straight line through ``x`` (a new array)."""
    n = x.size
    t = np.arange(n, dtype=np.float64) - (n - 1) / 2.0
    slope = float(np.dot(t, x) / np.dot(t, t)) if n > 1 else 0.0
    line: NDArray[np.float64] = float(np.mean(x)) + slope * t
    return line


def _rise(freqs: NDArray[np.float64], edge_hz: float, width_hz: float) -> NDArray[np.float64]:
    """Raised-cosine step from 0 (below ``edge - width/2``) to 1 (above ``edge + width/2``).

    ``freqs`` must be ascending.
    """
    lo, hi = np.searchsorted(freqs, [edge_hz - width_hz / 2.0, edge_hz + width_hz / 2.0])
    out = np.zeros(freqs.size)
    out[hi:] = 1.0
    u = (freqs[lo:hi] - (edge_hz - width_hz / 2.0)) / width_hz
    out[lo:hi] = 0.5 * (1.0 - np.cos(np.pi * u))
    return out


def _taper_ends(y: NDArray[np.float64], length: int) -> float:
    """Cosine taper over ``length`` samples at each end of ``y``, in place.

    Returns the mean of the squared taper over the whole record.
    """
    n = y.size
    length = max(0, min(length, n // 2))
    if length == 0:
        return 1.0
    w = 0.5 * (1.0 - np.cos(np.pi * (np.arange(length) + 0.5) / length))
    y[:length] *= w
    y[n - length:] *= w[::-1]
    return float((n - 2 * length + 2.0 * np.sum(w * w)) / n)


def _noise_floor(spectrum: NDArray[np.complex128], mask: NDArray[np.float64], n: int,
                 nfft: int, taper_power: float) -> float:
    """Mean power of the broadband (non-line) part of the residual, (°/s)².

    The periodogram of stationary Gaussian noise is exponentially distributed
    bin by bin, so its median is ln 2 times its mean; order-locked lines
    occupy few bins and leave the median alone. The band is cut into chunks
    of at least 64 bins so that a sloping (blue) floor is followed.
    """
    idx = np.flatnonzero(mask > 0.0)
    if idx.size == 0:
        return 0.0
    per_bin = np.abs(spectrum[idx]) ** 2
    weight = mask[idx] ** 2
    chunks = max(1, min(16, idx.size // 64))
    total = 0.0
    # np.median's value by sorting (diagnostics._order_stats), which also keeps the command line
    # from importing numpy.ma, which np.median loads on its first call (about 7 ms)
    for part_p, part_w in zip(np.array_split(per_bin, chunks), np.array_split(weight, chunks),
                              strict=True):
        total += median(part_p) / math.log(2.0) * float(np.sum(part_w))
    return 2.0 * total / (nfft * n) / taper_power


def _analytic_power(spec: NDArray[np.complex128], m: int) -> NDArray[np.float64]:
    """``|ifft(A, m)|^2`` for a spectrum ``A`` that is ``spec`` on bins ``0 .. k-1`` and 0 above.

    When ``A`` stops at the Nyquist bin (``k <= m // 2 + 1``, always the case for the
    residual band), the real and imaginary parts of the inverse transform are two real
    inverse transforms (:func:`numpy.fft.irfft` of ``A`` and of ``-1j A``, the bins
    between DC and Nyquist halved), which numpy computes in about two thirds of the
    time of one complex transform of length ``m``; equal to rounding.
    """
    k = spec.size
    half = m // 2 + 1
    if k > half:
        full = np.zeros(m, dtype=np.complex128)
        full[:k] = spec
        power: NDArray[np.float64] = np.abs(np.fft.ifft(full)) ** 2
        return power
    c = np.zeros(half, dtype=np.complex128)
    c[:k] = spec
    top = half - 1 if m % 2 == 0 else half  # the Nyquist bin of an even length is not halved
    c[1:top] *= 0.5
    re = np.fft.irfft(c, m)  # irfft takes the real parts of the DC and Nyquist bins, as Re(ifft)
    c *= -1j
    im = np.fft.irfft(c, m)
    re *= re
    im *= im
    re += im
    return re


def _windows(n: int, centres: NDArray[np.intp], half: int) -> NDArray[np.bool_]:
    """Boolean mask of the samples within ``half`` samples of any centre."""
    marks = np.zeros(n + 1, dtype=np.int64)
    np.add.at(marks, np.clip(centres - half, 0, n), 1)
    np.add.at(marks, np.clip(centres + half + 1, 0, n), -1)
    return np.cumsum(marks[:n]) > 0


def default_cutoff_order(band_top_orders: float, *, gear_ratio: float = GEAR_RATIO) -> float:
    """Default cutoff between the smooth waveform and the residual, crank orders.

    ``max(7, c)`` with ``c = max(5, 10 * gear_ratio) + 0.3`` — above the tracked
    components (5x, 10 fd) and the strong low combustion harmonics; ``c`` itself
    when the residual band above 7 orders would be narrower than 2 orders.

    Parameters
    ----------
    band_top_orders : float
        Upper edge of the residual band (the IAS's highest real frequency), crank orders.
    gear_ratio : float, optional
        f_driven / f (Np/Ng).

    Examples
    --------
    >>> default_cutoff_order(40.0), round(default_cutoff_order(7.0), 4)
    (7.0, 5.3)
    """
    tracked = max(5.0, 10.0 * gear_ratio) + CUTOFF_MARGIN_ORDERS
    order_lo = max(DEFAULT_CUTOFF_ORDER, tracked)
    if band_top_orders - order_lo < MIN_BAND_ORDERS:
        return tracked  # a narrow sensor band (60-hole driven encoder): start lower
    return order_lo


# Over 80 lines by its numpydoc docstring (the method's Notes); the body is about 55 lines of named steps.
def ripple_measures(
    ias_deg_s: ArrayLike,
    sample_rate_hz: float,
    crank_hz: float,
    *,
    gear_ratio: float = GEAR_RATIO,
    cutoff_order: float | None = None,
    max_hz: float | None = None,
    window_rev: float = 0.05,
    prominence: float = PROMINENCE,
    taper_rev: float = 2.0,
    edge_rev: float = EDGE_REV,
) -> RippleMeasures:
    """Compute the ripple index of a uniformly sampled IAS and its parts.

    Parameters
    ----------
    ias_deg_s : array_like, shape (n,)
        Instantaneous angular speed (absolute or fluctuation), °/s, uniformly sampled.
    sample_rate_hz : float
        Sample rate of ``ias_deg_s``, Hz.
    crank_hz : float
        Mean crankshaft rotating frequency f, Hz.
    gear_ratio : float, optional
        f_driven / f (Np/Ng); sets the default smooth cutoff above 10 f_driven.
    cutoff_order : float, optional
        Cutoff between the smooth waveform and the residual, in crank orders.
        Default: ``max(7, c)`` with ``c = max(5, 10 * gear_ratio) + 0.3`` —
        above the tracked components (5x, 10 fd) and the strong low
        combustion harmonics; ``c`` (5.3) itself when the band above 7
        orders would be narrower than 2 orders (the 60-hole driven encoder,
        whose IAS ends at N/4 = 7.0 crank orders).
    max_hz : float, optional
        Upper edge of the residual band, Hz: the highest frequency the IAS
        really carries (for the extraction's IAS the sensor's harmonic limit
        N/4, where its anti-aliasing filter starts). Default and cap: 0.9 of
        the Nyquist frequency, less half a transition.
    window_rev : float, optional
        Half-width of the window around each extremum, crankshaft revolutions.
    prominence : float, optional
        Minimum prominence of an extremum, as a multiple of the RMS of the
        smooth waveform; smaller wiggles get no window.
    taper_rev : float, optional
        Length of the cosine taper at each end before filtering, revolutions.
    edge_rev : float, optional
        Length dropped from each end of the analysis (taper and filter edge
        effects), revolutions. Must be at least ``taper_rev``.

    Returns
    -------
    RippleMeasures
        The index with the powers, RMS, extremum count and window coverage.

    Raises
    ------
    FeatureError
        Non-finite or too short input, a residual band that is empty at this
        sample rate or harmonic limit, an IAS without fluctuation, or windows
        that leave no room to measure the residual away from the extrema.

    Notes
    -----
    With ``x`` the linearly detrended IAS, tapered at both ends, both signals
    are formed in one FFT with raised-cosine order-domain masks (transitions
    0.2 orders wide):

    - smooth waveform ``s``: orders 0.25 … ``cutoff_order`` (the content
      that carries the tracked components and the waveform's shape);
    - residual ``r``: ``cutoff_order`` … ``max_hz``, taken as its analytic
      signal so that its power ``p = |r_a|²/2`` is an envelope that does not
      depend on the phase of a tone inside a short window.

    Peaks and troughs of ``s`` with a prominence of at least ``prominence``
    times ``rms(s)`` get a window of ± ``window_rev`` revolutions;
    ``P_near`` is the mean of ``p`` inside the windows. ``P_floor`` is the
    broadband part of the residual's power: the periodogram of the residual
    band, cut into up to 16 chunks, each chunk's median divided by ln 2 (the
    median of an exponentially distributed periodogram bin is ln 2 times its
    mean), so that stationary noise — white or sloping — is counted and
    order-locked lines, which occupy few bins, are not. With
    ``d = P_near - P_floor``::

        index = sign(d) * sqrt(|d|) / rms(s)

    i.e. the RMS of the fast deterministic content at the extrema, as a
    fraction of the fluctuation's RMS. Sensor noise cancels in expectation;
    multiplying the IAS by a constant or adding a constant speed leaves the
    index unchanged; cutoffs and windows are in crank orders and revolutions,
    so a waveform that is the same function of crank angle gives the same
    index at any speed. The first and last ``edge_rev`` revolutions are not
    analysed.
    """
    x = _checked_ias(ias_deg_s)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    f = _positive("crank_hz", crank_hz)
    ratio = _positive("gear_ratio", gear_ratio)
    for name, value in (("window_rev", window_rev), ("prominence", prominence),
                        ("taper_rev", taper_rev), ("edge_rev", edge_rev)):
        _positive(name, value)
    if edge_rev < taper_rev:
        raise FeatureError(f"edge_rev ({edge_rev}) must be at least taper_rev ({taper_rev})")
    width = TRANSITION_ORDERS * f
    f_lo, f_hi, order_lo = _residual_band(fs, f, width, ratio, cutoff_order, max_hz)
    n = x.size
    if n - 2 * round(edge_rev * fs / f) < MIN_USABLE_REV * fs / f:
        raise FeatureError(
            f"IAS too short for the ripple index: {n / fs:.3g} s holds {n * f / fs:.1f} "
            f"revolutions; need {MIN_USABLE_REV + 2 * edge_rev:g} at {f:g} Hz")

    scale = float(np.max(np.abs(x)))
    spec = _order_spectrum(x, fs, f, taper_rev, f_hi + width)
    rise_lo = _rise(spec.freqs, f_lo, width)
    resid_mask = rise_lo * (1.0 - _rise(spec.freqs, f_hi, width))
    floor = _noise_floor(spec.band, resid_mask, n, spec.nfft, spec.taper_power)

    # Analysis grid: the residual's analytic signal needs a rate above its upper
    # edge, the windows MIN_SAMPLES_PER_REV. A coarser grid when the band allows;
    # a finer one (band-limited interpolation) for a low-rate IAS such as one
    # sample per encoder pulse.
    rate = max(2.2 * (f_hi + width), MIN_SAMPLES_PER_REV * f)
    nfft, k_max = spec.nfft, spec.band.size
    m = next_fast_len(math.ceil(nfft * rate / fs)) if rate < 0.9 * fs or rate > fs else nfft
    fs_a = fs * m / nfft
    smooth = _smooth_signal(spec, f, width, rise_lo, m)
    k_r = min(k_max, m)
    power = 0.5 * (m / nfft) ** 2 * _analytic_power(2.0 * spec.band[:k_r] * resid_mask[:k_r], m)

    n = int(n * m // nfft)
    per_rev = fs_a / f
    guard = round(edge_rev * per_rev)
    s = smooth[guard : n - guard]
    p = power[guard : n - guard]
    rms = float(np.sqrt(np.mean(s * s)))
    if not rms > 1e-9 * scale:
        raise FeatureError("the IAS has no fluctuation between 0.25 and "
                           f"{order_lo:g} crank orders; the ripple index is undefined")
    peaks, troughs = prominent_extrema(s, prominence * rms)
    return _windowed_index(p, floor, peaks, troughs, round(window_rev * per_rev), rms,
                           (f_lo, f_hi), fs_a)


def _checked_ias(ias_deg_s: ArrayLike) -> NDArray[np.float64]:
    """The IAS as a finite 1-D float64 array, or a :class:`FeatureError`."""
    try:
        x = np.asarray(ias_deg_s, dtype=np.float64)
    except (TypeError, ValueError):
        raise FeatureError("ias_deg_s must be a numeric 1-D array") from None
    if x.ndim != 1:
        raise FeatureError(f"ias_deg_s must be 1-D, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise FeatureError("ias_deg_s contains NaN or infinite values")
    return x


def _residual_band(fs: float, f: float, width: float, ratio: float, cutoff_order: float | None,
                   max_hz: float | None) -> tuple[float, float, float]:
    """Lower and upper edge of the residual band, Hz, and the cutoff, crank orders."""
    nyquist = fs / 2.0
    f_cap = 0.9 * nyquist - width / 2.0
    f_hi = f_cap if max_hz is None else min(_positive("max_hz", max_hz), f_cap)
    if cutoff_order is None:
        order_lo = default_cutoff_order(f_hi / f, gear_ratio=ratio)
    else:
        order_lo = _positive("cutoff_order", cutoff_order)
    f_lo = order_lo * f
    if f_hi - f_lo < 2.0 * width:
        raise FeatureError(
            f"no residual band: its upper edge {f_hi:.1f} Hz (max_hz or 0.9 Nyquist) "
            f"is not above the smooth cutoff {f_lo:.1f} Hz (order {order_lo:g} at "
            f"{f:g} Hz) by {2.0 * width:.1f} Hz")
    return f_lo, f_hi, order_lo


@dataclass(frozen=True)
class _OrderSpectrum:
    """The spectrum of the detrended, end-tapered IAS, up to the highest frequency needed."""

    band: NDArray[np.complex128]  # rfft bins 0 .. k_max - 1 of the padded record
    freqs: NDArray[np.float64]  # their frequencies, Hz
    nfft: int  # the padded length
    taper_power: float  # mean squared taper over the record
    trend: NDArray[np.float64]  # the least-squares line removed, °/s, on the input grid


def _order_spectrum(x: NDArray[np.float64], fs: float, f: float, taper_rev: float,
                    top_hz: float) -> _OrderSpectrum:
    """Detrend, taper ``taper_rev`` revolutions at each end, and transform (bins up to ``top_hz``)."""
    n = x.size
    trend = _trend(x)
    y = x - trend
    taper_power = _taper_ends(y, round(taper_rev * fs / f))
    # Only the bins up to the residual band's upper edge carry anything.
    nfft = next_fast_len(n, real=True)
    spectrum = np.fft.rfft(y, nfft)
    k_max = min(spectrum.size, int(top_hz * nfft / fs) + 2)
    freqs = np.arange(k_max, dtype=np.float64) * (fs / nfft)
    return _OrderSpectrum(spectrum[:k_max], freqs, nfft, taper_power, trend)


def _smooth_signal(spec: _OrderSpectrum, f: float, width: float, rise_lo: NDArray[np.float64],
                   m: int) -> NDArray[np.float64]:
    """The smooth waveform (orders 0.25 to the cutoff whose rise is ``rise_lo``) on ``m`` samples.

    ``m`` samples span the padded record: ``m == nfft`` is the input grid, another
    ``m`` a band-limited resampling of it.
    """
    smooth_mask = _rise(spec.freqs, LOW_ORDER * f, width) * (1.0 - rise_lo)
    k_s = min(spec.band.size, m // 2 + 1)
    smooth_spec = np.zeros(m // 2 + 1, dtype=np.complex128)
    smooth_spec[:k_s] = spec.band[:k_s] * smooth_mask[:k_s]
    out: NDArray[np.float64] = np.fft.irfft(smooth_spec, m) * (m / spec.nfft)
    return out


def _windowed_index(p: NDArray[np.float64], floor: float, peaks: NDArray[np.intp],
                    troughs: NDArray[np.intp], half: int, rms: float, band_hz: tuple[float, float],
                    fs_a: float) -> RippleMeasures:
    """The residual power in windows of ``half`` samples around the extrema, and the index."""
    extrema = np.concatenate([peaks, troughs])
    if extrema.size == 0:
        raise FeatureError("the IAS waveform has no peak or trough to measure the ripple at")
    near = _windows(p.size, extrema, half)
    fraction = float(np.mean(near))
    if fraction > 0.9:
        raise FeatureError(
            f"windows around {extrema.size} extrema cover {100 * fraction:.0f} % of the IAS; "
            "lower window_rev or raise prominence")
    p_near = float(np.mean(p[near]))
    p_away = float(np.mean(p[~near]))
    d = p_near - floor
    index = math.copysign(math.sqrt(abs(d)), d) / rms
    return RippleMeasures(
        index=index,
        peak_power=p_near,
        away_power=p_away,
        floor_power=floor,
        fluctuation_rms_deg_s=rms,
        extrema_count=int(extrema.size),
        window_fraction=fraction,
        band_hz=band_hz,
        analysis_rate_hz=fs_a,
    )


@dataclass(frozen=True)
class SmoothWaveform:
    """The smooth IAS waveform the ripple index is measured around, and its prominent extrema.

    Attributes
    ----------
    smooth_deg_s : ndarray, shape (n,)
        The waveform at orders 0.25 to :attr:`cutoff_order` (raised-cosine edges
        0.2 orders wide) with the record's least-squares line added back (its
        mean on a steady record, the ramp of a run-up), °/s, on the input grid.
        Within ``taper_rev`` revolutions of either end it falls to that line
        (the end taper).
    peaks, troughs : ndarray of int
        Input-sample indices of its maxima and minima with a prominence of at
        least ``prominence`` times :attr:`rms_deg_s`, the first and last
        ``edge_rev`` revolutions left out.
    rms_deg_s : float
        RMS of the waveform less its line over the analysed span, °/s.
    cutoff_order : float
        Upper edge of the smooth band, crank orders.
    edge_samples : int
        Samples left out of the extremum search at each end (``edge_rev`` revolutions).
    """

    smooth_deg_s: NDArray[np.float64]
    peaks: NDArray[np.intp]
    troughs: NDArray[np.intp]
    rms_deg_s: float
    cutoff_order: float
    edge_samples: int


def smooth_waveform(
    ias_deg_s: ArrayLike,
    sample_rate_hz: float,
    crank_hz: float,
    *,
    cutoff_order: float,
    prominence: float = PROMINENCE,
    taper_rev: float = 2.0,
    edge_rev: float = EDGE_REV,
) -> SmoothWaveform:
    """The smooth waveform of a uniformly sampled IAS and its prominent peaks and troughs.

    The same filter, taper and extremum search as :func:`ripple_measures`
    (which evaluates them on its analysis grid), here on the input grid: the
    waveform a report draws under the IAS, with the extrema the ripple windows
    are centred on.

    Parameters
    ----------
    ias_deg_s : array_like, shape (n,)
        Instantaneous angular speed, °/s, uniformly sampled.
    sample_rate_hz : float
        Its sample rate, Hz.
    crank_hz : float
        Mean crankshaft rotating frequency f, Hz.
    cutoff_order : float
        Upper edge of the smooth band, crank orders (see :func:`default_cutoff_order`).
    prominence : float, optional
        Minimum prominence of an extremum, × the RMS of the smooth waveform.
    taper_rev, edge_rev : float, optional
        End taper and the length left out of the extremum search at each end,
        crankshaft revolutions.

    Returns
    -------
    SmoothWaveform
        A record too short to leave anything between its edges, or without
        fluctuation, has no extrema.

    Raises
    ------
    FeatureError
        Non-finite or non-1-D input, a non-positive rate, speed or option.

    Examples
    --------
    >>> import numpy as np
    >>> fs, f = 2000.0, 20.0
    >>> t = np.arange(int(3 * fs)) / fs
    >>> w = smooth_waveform(3000.0 + 50.0 * np.cos(2 * np.pi * f * t), fs, f, cutoff_order=7.0)
    >>> len(w.peaks), round(float(w.smooth_deg_s[1500]), 1)  # one peak per revolution, 2.2 s analysed
    (43, 3050.0)
    """
    x = _checked_ias(ias_deg_s)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    f = _positive("crank_hz", crank_hz)
    order = _positive("cutoff_order", cutoff_order)
    for name, value in (("prominence", prominence), ("taper_rev", taper_rev), ("edge_rev", edge_rev)):
        _positive(name, value)
    n = x.size
    width = TRANSITION_ORDERS * f
    spec = _order_spectrum(x, fs, f, taper_rev, order * f + width)
    s = _smooth_signal(spec, f, width, _rise(spec.freqs, order * f, width), spec.nfft)[:n]
    edge = round(edge_rev * fs / f)
    core = s[edge : n - edge]
    rms = float(np.sqrt(np.mean(core * core))) if core.size else 0.0
    none = np.zeros(0, dtype=np.intp)
    if core.size < 3 or rms == 0.0:
        return SmoothWaveform(s + spec.trend, none, none, rms, order, edge)
    peaks, troughs = prominent_extrema(core, prominence * rms)
    return SmoothWaveform(s + spec.trend, peaks + edge, troughs + edge, rms, order, edge)


def ripple_index(
    ias_deg_s: ArrayLike,
    sample_rate_hz: float,
    crank_hz: float,
    *,
    gear_ratio: float = GEAR_RATIO,
    max_hz: float | None = None,
) -> float:
    """Ripple index of the IAS: fast content at its peaks and troughs, above noise.

    Parameters
    ----------
    ias_deg_s : array_like, shape (n,)
        Instantaneous angular speed, °/s, uniformly sampled.
    sample_rate_hz : float
        Sample rate of ``ias_deg_s``, Hz.
    crank_hz : float
        Mean crankshaft rotating frequency f, Hz.
    gear_ratio : float, optional
        f_driven / f (Np/Ng), default 22/47.
    max_hz : float, optional
        Upper edge of the residual band, Hz (default 0.9 Nyquist).

    Returns
    -------
    float
        ``sign(d) sqrt(|d|) / rms(s)``, ``d = P_near - P_floor``: the RMS of
        the residual above the cutoff (7 crank orders, or 5.3 for a narrow
        band) in windows
        of ±0.05 revolution around the extrema of the smooth IAS ``s``, less
        the broadband noise floor, relative to the RMS of ``s``.
        Dimensionless; about 0 for a smooth waveform with stationary noise.

    Raises
    ------
    FeatureError
        See :func:`ripple_measures`.

    Examples
    --------
    >>> import numpy as np
    >>> fs, f = 4000.0, 20.0
    >>> t = np.arange(int(10 * fs)) / fs
    >>> smooth = 3000.0 + 100.0 * np.cos(np.pi * f * t)
    >>> abs(ripple_index(smooth, fs, f)) < 1e-3
    True
    """
    return ripple_measures(ias_deg_s, sample_rate_hz, crank_hz, gear_ratio=gear_ratio,
                           max_hz=max_hz).index
