"""Instantaneous angular speed from pulse instants, on a uniform time grid.

Method
------
1. Elapsed time: ``w_k = dtheta_k / (t_{k+1} - t_k)`` with ``dtheta_k = 2 pi / N``
   (or the calibrated spacing of that hole). No averaging over whole
   revolutions: that would remove the integer orders and attenuate 0.5x.
2. Anti-aliasing in the pulse (angle) domain: a linear-phase FIR low-pass
   over the pulse index passes up to the harmonic limit N/4 per revolution
   (0.25 cycles per pulse) and stops above 0.36 cycles per pulse, so the
   blue timing noise of the edges (largest near 0.5 cycles per pulse) does
   not fold onto the low orders when resampled. Its pass band is shaped as
   ``1 / sinc(nu)``: the elapsed-time estimate is the mean speed over one
   pulse period, which attenuates a tone at ``nu = f T_pulse`` cycles per
   pulse by ``sinc(nu)`` (5 % at 5x on the driven shaft); the filter
   undoes that (pass-band error < 2e-4).
3. Resampling: sample ``k`` belongs to pulse coordinate ``k + 1/2``, which
   maps back to the midpoint time of its interval by linear interpolation of
   time against pulse number; each point of a uniform time grid (rate = the
   mean pulse rate) is mapped to its pulse coordinate the same way and the
   filtered series is evaluated there by a quintic B-spline
   (:mod:`diagnostics._bspline`; error < 3e-4 of a tone's amplitude at 0.18
   cycles per pulse).

The two FIR filters are designed with :func:`scipy.signal.firls`
(:func:`design_ias_filter`, :func:`design_noise_filter`); the default ones are
stored in :mod:`diagnostics._pulse_filters` (``scripts/design_pulse_filters.py``),
so extracting IAS imports no scipy.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from diagnostics._bspline import quintic_coefficients, quintic_evaluate, quintic_pieces
from diagnostics.errors import NoPulsesError

__all__ = [
    "IasInterpolant",
    "IasSeries",
    "design_ias_filter",
    "design_noise_filter",
    "elapsed_time_ias",
    "ias_filter",
    "ias_interpolant",
    "resample_ias",
    "timing_noise_gain",
    "timing_noise_s",
]

#: Taps of the anti-aliasing filter over the pulse index (odd: linear phase, integer delay).
FILTER_TAPS = 63
#: Pass-band edge, cycles per pulse (the harmonic limit N/4 per revolution).
PASS_EDGE = 0.25
#: Stop-band edge, cycles per pulse.
STOP_EDGE = 0.36
#: Taps of the timing-noise high-pass over the pulse index.
NOISE_TAPS = 31
#: Its stop-band edge (below) and pass-band edge (above), cycles per pulse.
NOISE_STOP_EDGE = 0.3
NOISE_PASS_EDGE = 0.4
_MARGIN = 3  # filtered samples kept free of spline end effects at each end
_GAIN_GRID = 4096  # frequencies of the noise-gain integral on [0, 1/2) (scipy.signal.freqz's default grid)


@dataclass(frozen=True)
class IasSeries:
    """IAS on a uniform time grid.

    Parameters
    ----------
    time_s : ndarray, shape (M,)
        Grid instants, s (same origin as the trace).
    deg_s : ndarray, shape (M,)
        Absolute IAS, deg/s.
    sample_rate_hz : float
        Grid rate, Hz.
    """

    time_s: np.ndarray
    deg_s: np.ndarray
    sample_rate_hz: float


def design_ias_filter(taps: int = FILTER_TAPS) -> np.ndarray:
    """Design the sinc-compensated anti-aliasing FIR with :func:`scipy.signal.firls` (imports scipy).

    Least squares over the pass band ``[0, PASS_EDGE]`` (25 pieces, the desired gain
    linear between ``1/sinc(nu)`` at the ends of each) and the stop band ``[STOP_EDGE, 0.5]`` cycles per
    pulse, equal weights; normalised to unit gain at DC. The default design is stored
    in :mod:`diagnostics._pulse_filters` by ``scripts/design_pulse_filters.py``.

    Parameters
    ----------
    taps : int
        Filter length (odd: linear phase, integer delay).

    Returns
    -------
    ndarray, shape (taps,)
        Coefficients (dimensionless), summing to 1.
    """
    from scipy import signal  # design time only: scipy costs ~0.7 s at process start

    edges = np.linspace(0.0, PASS_EDGE, 26)
    bands: list[float] = []
    desired: list[float] = []
    for a, b in itertools.pairwise(edges):
        bands += [a, b]
        desired += [1.0 / np.sinc(a), 1.0 / np.sinc(b)]
    bands += [STOP_EDGE, 0.5]
    desired += [0.0, 0.0]
    weight = [1.0] * (len(edges) - 1) + [1.0]
    h: np.ndarray = signal.firls(taps, bands, desired, weight=weight, fs=1.0)
    h /= h.sum()  # unit gain at DC exactly: the mean speed passes unchanged
    return h


def design_noise_filter() -> np.ndarray:
    """Design the timing-noise high-pass with :func:`scipy.signal.firls` (imports scipy).

    ``NOISE_TAPS`` taps, least squares with stop band ``[0, NOISE_STOP_EDGE]`` and pass band
    ``[NOISE_PASS_EDGE, 0.5]`` cycles per pulse, then made exactly blind to the mean (zero
    sum). Stored in :mod:`diagnostics._pulse_filters` by ``scripts/design_pulse_filters.py``.

    Returns
    -------
    ndarray, shape (NOISE_TAPS,)
        Coefficients (dimensionless), summing to 0.
    """
    from scipy import signal  # design time only

    h: np.ndarray = signal.firls(
        NOISE_TAPS, [0.0, NOISE_STOP_EDGE, NOISE_PASS_EDGE, 0.5], [0.0, 0.0, 1.0, 1.0], fs=1.0
    )
    h -= h.mean()  # exactly blind to the mean speed
    return h


def _read_only(values: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """A read-only float64 copy (the filters are cached and shared)."""
    h = np.array(values, dtype=np.float64)
    h.setflags(write=False)
    return h


@lru_cache(maxsize=4)
def ias_filter(taps: int = FILTER_TAPS) -> np.ndarray:
    """The sinc-compensated anti-aliasing FIR over the pulse index.

    The default length is read from :mod:`diagnostics._pulse_filters` (no scipy at run
    time); other lengths are designed on first use by :func:`design_ias_filter`.

    Parameters
    ----------
    taps : int
        Filter length (odd).

    Returns
    -------
    ndarray, shape (taps,)
        Symmetric coefficients (read-only); gain ``1/sinc(nu)`` for ``nu <= 0.25``
        cycles per pulse, ~0 above 0.36.
    """
    if taps == FILTER_TAPS:
        from diagnostics import _pulse_filters  # on use: the design script runs without it

        return _read_only(_pulse_filters.IAS_FILTER)
    return _read_only(design_ias_filter(taps))


def timing_noise_gain(h: np.ndarray) -> float:
    """Fraction of white edge-timing noise's elapsed-time variance a filter over the pulse index passes.

    White noise of RMS ``s`` on the edge instants gives the relative speed error
    ``(n_{k+1} - n_k) / T`` (``T`` the pulse period), whose one-sided density over
    ``nu`` in [0, 1/2] cycles per pulse is ``8 sin^2(pi nu) (s/T)^2``; the gain is its
    integral times ``|H(nu)|^2``, a rectangle sum on ``nu = k / (2 * 4096)``, k = 0..4095
    (the grid of ``scipy.signal.freqz(h, worN=4096)``, here by one zero-padded real FFT).

    Parameters
    ----------
    h : ndarray, shape (L,)
        Filter coefficients (dimensionless), ``L <= 8192``.

    Returns
    -------
    float
        Variance gain (dimensionless): ``high-passed relative speed variance / (s/T)^2``.
    """
    nu = np.arange(_GAIN_GRID) * (0.5 / _GAIN_GRID)
    resp = np.fft.rfft(h, n=2 * _GAIN_GRID)[:_GAIN_GRID]
    density = 8.0 * np.sin(np.pi * nu) ** 2 * np.abs(resp) ** 2
    return float(np.sum(density) * (nu[1] - nu[0]))


@lru_cache(maxsize=1)
def _noise_filter() -> tuple[np.ndarray, float]:
    """High-pass FIR over the pulse index (stop <= 0.3, pass >= 0.4 cycles/pulse, from
    :mod:`diagnostics._pulse_filters`) and the fraction of white timing noise's
    elapsed-time variance it passes."""
    from diagnostics import _pulse_filters

    h = _read_only(_pulse_filters.NOISE_FILTER)
    return h, timing_noise_gain(h)


def timing_noise_s(times_s: np.ndarray, speed_deg_s: np.ndarray) -> float:
    """RMS edge-timing noise estimated from the top of the elapsed-time spectrum.

    Speed content above 0.4 cycles per pulse (beyond the harmonic limit N/4 of any
    real fluctuation) is taken for white noise on the edge instants. Hole-spacing
    errors of an uncalibrated encoder land there too, so this is an upper bound.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    speed_deg_s : ndarray, shape (K,)
        Elapsed-time speed of each interval, deg/s.

    Returns
    -------
    float
        Estimated RMS timing noise, s (``nan`` for fewer than 64 intervals).
    """
    h, gain = _noise_filter()
    if speed_deg_s.size < 64:
        return float("nan")
    mean = float(np.mean(speed_deg_s))
    high = _fir_valid(speed_deg_s - mean, h)
    rel = float(np.sqrt(np.mean(high**2))) / mean
    period = (times_s[-1] - times_s[0]) / speed_deg_s.size
    return rel * float(period) / float(np.sqrt(gain))


def _fir_valid(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``np.convolve(x, h, mode="valid")`` of a series over the pulse index (float64), ``h`` no longer than ``x``.

    By one compiled loop (:func:`diagnostics._spline_kernel.fir_valid`) where there is a compiled
    copy: numpy forms each output by a BLAS dot product, 22 k calls on a 40 s record; the loop adds
    the products in a fixed order of its own, so the two agree to rounding (a few 1e-16 of the sum of
    the terms' magnitudes) and neither is nearer the exact sums (``tests/diagnostics/test_spline_kernel.py``).
    """
    from diagnostics import _aot  # loads a compiled module or declines: never numba

    xs = np.ascontiguousarray(x, dtype=np.float64)
    taps = np.ascontiguousarray(h, dtype=np.float64)
    if xs.ndim == 1 and taps.ndim == 1 and 1 <= taps.size <= xs.size and _aot.compiled("spline") is not None:
        out = np.empty(xs.size - taps.size + 1)
        # the kernel takes writeable arrays: the cached filters are read-only (a copy of 31-63 taps)
        if _aot.call("spline", "fir_valid", [xs if xs.flags.writeable else xs.copy(),
                                             taps if taps.flags.writeable else taps.copy(), out])[0]:
            return out
    filtered: np.ndarray = np.convolve(x, h, mode="valid")
    return filtered


def elapsed_time_ias(times_s: np.ndarray, spacing_rad: np.ndarray | float) -> np.ndarray:
    """Elapsed-time speed of each pulse interval.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    spacing_rad : float or ndarray, shape (K,)
        Angle between consecutive edges, rad.

    Returns
    -------
    ndarray, shape (K,)
        Mean speed over each interval, deg/s.
    """
    return np.rad2deg(spacing_rad / np.diff(times_s))


@dataclass(frozen=True)
class IasInterpolant:
    """The anti-aliased elapsed-time speed as a function of time (see the module docstring).

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    coeffs : ndarray
        Quintic B-spline coefficients of the filtered per-interval speeds, deg/s.
    delay : int
        Delay of the filter, intervals.
    first_s, last_s : float
        Span over which the filtered speed is free of end effects, s.
    """

    times_s: np.ndarray
    coeffs: np.ndarray
    delay: int
    first_s: float
    last_s: float

    def __call__(self, at_s: np.ndarray) -> np.ndarray:
        """IAS at the instants ``at_s`` (inside ``[first_s, last_s]``), deg/s.

        By one compiled loop (:func:`diagnostics._spline_kernel.evaluate`: the same numbers) where
        there is a compiled copy, else numpy's ``interp`` and :func:`quintic_evaluate`.
        """
        if self.coeffs.size >= 4:
            from diagnostics import _aot  # loads a compiled module or declines: never numba

            at = np.asarray(at_s, dtype=np.float64)
            out = np.empty(at.shape)
            if (at.ndim == 1 and _aot.compiled("spline") is not None
                    and _aot.call("spline", "evaluate", [at, self.times_s, float(self.delay), self._pieces, out])[0]):
                return out
        numbers = np.arange(self.times_s.size, dtype=np.float64)
        coord = np.interp(at_s, self.times_s, numbers) - 0.5 - self.delay
        values: np.ndarray = quintic_evaluate(self.coeffs, coord, self._pieces)
        return values

    @cached_property
    def _pieces(self) -> np.ndarray:
        """The spline's polynomial pieces, formed once for every evaluation (time grid, angle grid)."""
        return quintic_pieces(self.coeffs)


def ias_interpolant(times_s: np.ndarray, speed_deg_s: np.ndarray) -> IasInterpolant:
    """Anti-alias per-interval speeds and return them as a function of time.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    speed_deg_s : ndarray, shape (K,)
        Elapsed-time speed of each interval, deg/s.

    Returns
    -------
    IasInterpolant

    Raises
    ------
    NoPulsesError
        Fewer intervals than the filter needs (``FILTER_TAPS + 2 * 3 + 2``).
    """
    h = ias_filter()
    k = speed_deg_s.size
    need = h.size + 2 * _MARGIN + 2
    if k < need:
        raise NoPulsesError(f"{k} pulse intervals are too few for the IAS filter (need {need})")
    filtered = _fir_valid(speed_deg_s, h)  # filtered[i] <-> interval i + delay
    delay = h.size // 2
    numbers = np.arange(times_s.size, dtype=np.float64)
    first = delay + _MARGIN + 0.5
    last = delay + filtered.size - 1 - _MARGIN + 0.5
    t0 = float(np.interp(first, numbers, times_s))
    t1 = float(np.interp(last, numbers, times_s))
    return IasInterpolant(times_s, quintic_coefficients(filtered), delay, t0, t1)


def resample_ias(
    times_s: np.ndarray,
    speed_deg_s: np.ndarray,
    *,
    sample_rate_hz: float | None = None,
    interpolant: IasInterpolant | None = None,
) -> IasSeries:
    """Anti-alias and resample per-interval speeds to a uniform time grid.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s.
    speed_deg_s : ndarray, shape (K,)
        Elapsed-time speed of each interval, deg/s.
    sample_rate_hz : float, optional
        Grid rate, Hz; default the mean pulse rate ``K / (t_K - t_0)``.
    interpolant : IasInterpolant, optional
        :func:`ias_interpolant` of the same pulses, when already formed.

    Returns
    -------
    IasSeries

    Raises
    ------
    NoPulsesError
        Fewer intervals than the filter needs (``FILTER_TAPS + 2 * 3 + 2``).
    """
    spline = interpolant if interpolant is not None else ias_interpolant(times_s, speed_deg_s)
    k = speed_deg_s.size
    fs = float(sample_rate_hz) if sample_rate_hz else k / (times_s[-1] - times_s[0])
    m = int(np.floor((spline.last_s - spline.first_s) * fs)) + 1
    grid = spline.first_s + np.arange(m) / fs
    return IasSeries(time_s=grid, deg_s=spline(grid), sample_rate_hz=fs)
