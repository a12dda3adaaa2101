"""Computed order tracking: the IAS read at uniform *mean* shaft angle, components as orders.

Why
---
The diagnostic components are locked to the machine's rotation: the crank
orders ``0.5x`` ... ``5x`` and the driven-shaft orders ``1fd`` ... ``10fd``. Read
at fixed frequencies from the mean speed, a tone at order ``q`` smears over
``q * (f_max - f_min)`` Hz as the speed wanders, and a ±1 % drift already
reads ``0.5x`` at 39 % of its value. Resampled at uniform shaft angle, a tone
locked to the angle is a pure tone in the angle domain whatever the speed does.

What "order-locked" and "amplitude" mean here
---------------------------------------------
The speed is split into a slow part and a fluctuation. The *mean angle*
``psi(t)`` is the shaft angle with every order-locked fluctuation removed (the
speed averaged over several engine cycles, ``psi'(t)`` the slow speed). A
component of order ``q`` (cycles per revolution of the sensor shaft) and
amplitude ``A`` in deg/s is the term ``A cos(q psi(t) + phi)`` of the IAS:

    IAS(t) = psi'(t) + sum_q A_q cos(q psi(t) + phi_q)     (deg/s),

so the amplitude stays in deg/s of IAS fluctuation, independent of the speed
(a tone whose amplitude changes with speed shows it row by row in the order
map). The true shaft angle is then ``theta = psi + sum_q A_q / (q psi') sin(q psi
+ phi_q)`` (A in rad/s). At a steady speed ``psi`` is ``2 pi f t`` and this is
exactly the steady-state definition the time-domain spectrum reads. (A tone
locked to the instantaneous angle ``theta`` instead differs from it only by
the intermodulation of the fluctuation with itself: a phase modulation of
order ``p`` by order ``q`` with index ``(p / q) A_q / psi'``, 3 % of a 5x tone
beside a 120 deg/s 0.5x at 20 Hz. That is why the pulse angles themselves are
not used as the resampling axis.)

Method (computed order tracking)
--------------------------------
1. The pulse instants ``t_k`` give the true angle ``2 pi k / N`` at each edge:
   the time-angle map, sampled once per pulse (Fyfe & Munck 1997 resample with
   a spline through once-per-revolution tachometer instants; here every pulse
   is a tachometer mark).
2. The mean-angle map ``t_hat(k)``: ``t_k`` minus the line through its end
   points, extended odd-symmetrically about both ends (value and slope
   continuous, so the extension adds no leakage of its own; stretched by
   linear interpolation to a fast FFT length), averaged over blocks of
   three edges (:data:`DECIMATION`, for speed) and low-passed in the
   pulse domain by an FFT with a raised-cosine edge passing everything below
   ``0.2 q_min`` and stopping everything above ``0.6 q_min`` cycles per
   revolution, ``q_min`` the lowest component (``1fd`` on the reference
   gearbox, 0.468 crank orders); the line is added back. The slow speed is
   ``(2 pi / N) / (d t_hat / dk)``.
3. The uniform mean-angle grid: one sample per pulse pitch of mean angle, at
   instants ``t_hat`` interpolated linearly (``t_hat`` is smooth to rounding on
   the scale of a pulse); there the anti-aliased IAS is evaluated by its
   quintic B-spline (:mod:`diagnostics.ias`), exactly as the uniform time grid
   is. A steady trace gives the uniform time grid itself.
4. Components: the slow speed is subtracted and the 20 tones are fitted jointly
   by :func:`diagnostics.spectrum.tone_amplitudes` with "frequencies" in
   cycles per revolution and "sample rate" ``N`` per revolution (exact on or
   off a bin, a linear trend fitted and ignored).

The order map (:func:`order_map`) is the same reading over short windows of
mean angle (like MATLAB's ``rpmordermap``): one row per window, at the
window's mean speed.

References
----------
K. R. Fyfe, E. D. S. Munck, "Analysis of computed order tracking", Mechanical
Systems and Signal Processing 11(2), 187-205, 1997.
K. M. Bossley, R. J. McKendrick, C. J. Harris, C. Mercer, "Hybrid computed
order tracking", Mechanical Systems and Signal Processing 13(4), 627-641, 1999.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from diagnostics._fftlen import next_fast_len
from diagnostics.components import COMPONENT_LABELS, DEG_PER_S, GEAR_RATIO, read_components
from diagnostics.errors import InvalidArgumentError, RecordTooShortError
from diagnostics.ias import IasInterpolant
from plaindata import PlainData

__all__ = [
    "RUN_FRACTION",
    "STEADY_RANGE",
    "AngleDomainIas",
    "OrderMap",
    "SpeedStatistics",
    "mean_angle_map",
    "order_components",
    "order_map",
    "order_track",
    "speed_statistics",
]

#: Edges averaged per sample of the mean-angle low-pass: its nulls at 1/3 cycle per pulse and
#: beyond lie above the harmonic limit (1/4), so no order-locked content folds onto the slow speed.
DECIMATION = 3
#: Pass edge of the mean-angle low-pass, as a fraction of the lowest component order.
PASS_FRACTION = 0.2
#: Stop edge of the mean-angle low-pass, as a fraction of the lowest component order.
STOP_FRACTION = 0.6
#: Peak-to-peak range of the slow speed, relative to the mean, above which a record is not steady.
STEADY_RANGE = 0.04
#: Share of the range a monotonic linear trend must explain to be called a run-up or run-down.
RUN_FRACTION = 0.7
#: Default order-map window, crankshaft revolutions (resolves 0.5x from 1fd: 1.02 cycles apart).
MAP_WINDOW_CRANK_REVS = 32.0


@dataclass(frozen=True)
class AngleDomainIas:
    """The IAS at uniform mean shaft angle.

    Parameters
    ----------
    samples_per_rev : int
        Samples per revolution of the sensor shaft (N, one per pulse pitch).
    angle_rev : ndarray, shape (M,)
        Mean angle of each sample, revolutions of the sensor shaft from the first edge.
    time_s : ndarray, shape (M,)
        Instant of each sample, s.
    ias_deg_s : ndarray, shape (M,)
        Absolute IAS of the sensor shaft at each sample, deg/s.
    slow_deg_s : ndarray, shape (M,)
        Slow speed (order-locked fluctuation removed) at each sample, deg/s.
    pulse_slow_deg_s : ndarray, shape (K + 1,)
        Slow speed at each edge, deg/s.
    pulse_time_s : ndarray, shape (K + 1,)
        Mean-angle instants of the edges (``t_hat``), s.
    lowest_order : float
        Lowest component order the mean-angle low-pass was set by, cycles per revolution.
    """

    samples_per_rev: int
    angle_rev: np.ndarray
    time_s: np.ndarray
    ias_deg_s: np.ndarray
    slow_deg_s: np.ndarray
    pulse_slow_deg_s: np.ndarray
    pulse_time_s: np.ndarray
    lowest_order: float

    @property
    def fluctuation_deg_s(self) -> np.ndarray:
        """IAS minus the slow speed, deg/s."""
        out: np.ndarray = self.ias_deg_s - self.slow_deg_s
        return out


@dataclass(frozen=True)
class SpeedStatistics(PlainData):
    """The speed's own statistics over a record (crankshaft, order-locked fluctuation removed).

    Parameters
    ----------
    mean_hz : float
        Mean crank speed over whole revolutions, Hz.
    min_hz, max_hz : float
        Extremes of the slow crank speed, Hz.
    drift : float
        Change of the slow speed over the record by its least-squares line,
        relative to the mean (``slope * duration / mean``; > 0 speeding up).
    wander_rms : float
        RMS of the slow speed about that line, relative to the mean.
    range : float
        ``(max_hz - min_hz) / mean_hz``.
    steady : bool
        ``range <= STEADY_RANGE``.
    trend : str
        ``"steady"``, ``"run-up"``, ``"run-down"`` or ``"varying"``.
    start_s, end_s : float
        Span the statistics (but not the mean) were taken over, s: the record
        less the end effects of the mean-angle low-pass.
    """

    PLAIN_WHAT = "speed statistics"

    mean_hz: float
    min_hz: float
    max_hz: float
    drift: float
    wander_rms: float
    range: float
    steady: bool
    trend: str
    start_s: float
    end_s: float

    @property
    def flags(self) -> tuple[str, ...]:
        """``speed-not-steady`` and, for a monotonic change, ``run-up`` or ``run-down``."""
        if self.steady:
            return ()
        if self.trend in ("run-up", "run-down"):
            return ("speed-not-steady", self.trend)
        return ("speed-not-steady",)

    @property
    def caveats(self) -> tuple[str, ...]:
        """Plain sentences on what an unsteady speed does to a verdict (empty when steady).

        The components are read in the angle domain (orders), so they are the record's
        order amplitudes averaged over its speed range; the baseline's bands are those of the
        mean speed. A verdict on such a record is an order-domain verdict, not a steady-state
        one: the caveat says so, with the range, and names the way to a steady-state verdict.

        >>> SpeedStatistics(mean_hz=28.0, min_hz=18.9, max_hz=37.6, drift=0.65, wander_rms=0.01,
        ...                 range=0.668, steady=False, trend="run-up", start_s=0.1, end_s=9.9).caveats[0][:60]
        'run-up: the crank speed rose from 18.9 to 37.6 Hz (67 % of i'
        """
        if self.steady:
            return ()
        what = {"run-up": f"run-up: the crank speed rose from {self.min_hz:.3g} to {self.max_hz:.3g} Hz",
                "run-down": f"run-down: the crank speed fell from {self.max_hz:.3g} to {self.min_hz:.3g} Hz"}.get(
            self.trend, f"speed not steady: the crank speed varied between {self.min_hz:.3g} and "
                        f"{self.max_hz:.3g} Hz")
        return (f"{what} ({100.0 * self.range:.0f} % of its mean {self.mean_hz:.3g} Hz; steady is within "
                f"{100.0 * STEADY_RANGE:.0f} %), so this is an order-domain verdict, not a steady-state one: "
                f"the components are order amplitudes averaged over that range, judged against the bands at "
                f"{self.mean_hz:.3g} Hz; record at a steady speed for a steady-state verdict",)


def _lowest_order(crank_ratio: float, gear_ratio: float) -> float:
    """Lowest component order, cycles per sensor-shaft revolution (0.5x or 1fd)."""
    return min(0.5, gear_ratio) * crank_ratio


def mean_angle_map(
    times_s: np.ndarray, pulses_per_rev: int, lowest_order: float
) -> tuple[np.ndarray, np.ndarray]:
    """Instants of the mean angle at each edge and the slow speed there.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Edge instants, s (edge ``k`` at true angle ``2 pi k / N``).
    pulses_per_rev : int
        N.
    lowest_order : float
        Lowest order-locked component, cycles per revolution of the sensor
        shaft: the low-pass passes below ``0.2`` and stops above ``0.6`` of it.

    Returns
    -------
    t_hat_s : ndarray, shape (K + 1,)
        Instant at which the mean angle reaches ``2 pi k / N``, s.
    slow_deg_s : ndarray, shape (K + 1,)
        Slow speed at those instants, deg/s.
    """
    t = np.asarray(times_s, dtype=np.float64)
    d = DECIMATION if t.size >= 64 * DECIMATION else 1
    nb = t.size // d
    centres = (d - 1) / 2.0 + d * np.arange(nb, dtype=np.float64)
    tb = t[0 : nb * d : d].copy()  # means of D edges: a boxcar, nulls at m / D
    for i in range(1, d):  # summed in order, as np.mean would
        tb += t[i : nb * d : d]
    tb /= d
    k = nb - 1
    line = tb[0] + (tb[-1] - tb[0]) * (np.arange(nb) / k)
    y = tb - line
    # odd about 0 and K (period ~2K), stretched to a fast FFT length: the reflection
    # -y(K - i s) with s = K / (B + 1) meets y with the same value (0) and slope at both joints
    size = next_fast_len(2 * k, real=True)
    bridge = size - (k + 1)
    pos = k - np.arange(1, bridge + 1) * (k / (bridge + 1))
    ext = np.concatenate((y, -np.interp(pos, np.arange(k + 1, dtype=np.float64), y)))
    nu = np.fft.rfftfreq(ext.size, d=d) * pulses_per_rev  # cycles per revolution
    lo, hi = PASS_FRACTION * lowest_order, STOP_FRACTION * lowest_order
    gain = np.clip((hi - nu) / (hi - lo), 0.0, 1.0)
    # the raised cosine only over the transition band: elsewhere the clipped ramp is 0 or 1 and
    # 0.5 - 0.5 cos(pi g) is exactly 0 or 1 (cos(0) = 1, cos(pi) = -1 in double), as computed
    edge = np.flatnonzero((gain > 0.0) & (gain < 1.0))
    gain[edge] = 0.5 - 0.5 * np.cos(np.pi * gain[edge])
    smooth = np.fft.irfft(np.fft.rfft(ext) * gain, n=ext.size)[: k + 1]
    slow_b = (360.0 / pulses_per_rev) * d / np.gradient(line + smooth)
    # back to every edge: the smooth part is 0 at both ends, the line extends linearly
    numbers = np.arange(t.size, dtype=np.float64)
    t_hat = tb[0] + (tb[-1] - tb[0]) * ((numbers - centres[0]) / (centres[-1] - centres[0]))
    t_hat += np.interp(numbers, centres, smooth)
    slow = np.interp(numbers, centres, slow_b)
    return t_hat, slow


def order_track(
    times_s: np.ndarray,
    ias: IasInterpolant,
    *,
    pulses_per_rev: int,
    crank_ratio: float,
    gear_ratio: float = GEAR_RATIO,
) -> AngleDomainIas:
    """Resample the IAS at uniform mean shaft angle.

    Parameters
    ----------
    times_s : ndarray, shape (K + 1,)
        Clean edge instants, s.
    ias : IasInterpolant
        The anti-aliased IAS of those edges (:func:`diagnostics.ias.ias_interpolant`).
    pulses_per_rev : int
        N: samples per revolution of the result.
    crank_ratio : float
        Crankshaft over sensor-shaft speed.
    gear_ratio : float
        f_driven / f.

    Returns
    -------
    AngleDomainIas
    """
    n = int(pulses_per_rev)
    lowest = _lowest_order(crank_ratio, gear_ratio)
    t_hat, slow = mean_angle_map(times_s, n, lowest)
    numbers = np.arange(t_hat.size, dtype=np.float64)
    c0 = math.ceil(float(np.interp(ias.first_s, t_hat, numbers)))
    c1 = math.floor(float(np.interp(ias.last_s, t_hat, numbers)))
    coord = np.arange(c0, c1 + 1, dtype=np.float64)
    at = t_hat[c0 : c1 + 1]
    return AngleDomainIas(
        samples_per_rev=n,
        angle_rev=coord / n,
        time_s=at,
        ias_deg_s=ias(at),
        slow_deg_s=slow[c0 : c1 + 1],
        pulse_slow_deg_s=slow,
        pulse_time_s=t_hat,
        lowest_order=lowest,
    )


def order_components(
    track: AngleDomainIas, crank_ratio: float, *, gear_ratio: float = GEAR_RATIO
) -> dict[str, float]:
    """Component amplitudes read as orders from the angle-domain IAS.

    Parameters
    ----------
    track : AngleDomainIas
    crank_ratio : float
        Crankshaft over sensor-shaft speed.
    gear_ratio : float
        f_driven / f.

    Returns
    -------
    dict of str to float
        Label -> amplitude, deg/s (``nan`` at or above N/2 per revolution).
    """
    return read_components(
        track.fluctuation_deg_s, float(track.samples_per_rev), crank_ratio, gear_ratio=gear_ratio
    )


def speed_statistics(
    track: AngleDomainIas, crank_ratio: float, mean_shaft_hz: float
) -> SpeedStatistics:
    """Min, max, drift and wander of the slow speed, and the steadiness verdict.

    Parameters
    ----------
    track : AngleDomainIas
    crank_ratio : float
        Crankshaft over sensor-shaft speed.
    mean_shaft_hz : float
        Mean sensor-shaft speed over whole revolutions, Hz.

    Returns
    -------
    SpeedStatistics
        The slow speed (averaged over several engine cycles: the mean-angle
        low-pass) at every edge, three transition lengths of the low-pass in
        from each end (where its end effects fall below 1e-5 of the speed; a
        quarter of the record at most), gives the extremes; its least-squares line
        against time the drift; the RMS about that line the wander. Not steady
        when the range exceeds :data:`STEADY_RANGE`; a run-up or run-down when,
        beyond that, the line's change is at least :data:`RUN_FRACTION` of
        the range.
    """
    # the low-pass's end effects reach ~3 lengths of its transition band into the record
    # (1e-5 of the speed beyond): the statistics are taken inside
    edge = min(math.ceil(3.0 * track.samples_per_rev / ((STOP_FRACTION - PASS_FRACTION) * track.lowest_order)),
               track.pulse_time_s.size // 4)
    inner = slice(edge, track.pulse_time_s.size - edge)
    hz = track.pulse_slow_deg_s[inner] * (crank_ratio / 360.0)
    t = track.pulse_time_s[inner]
    mean = float(mean_shaft_hz) * crank_ratio
    tc = t - float(np.mean(t))
    # plain sums, not np.dot: a threaded BLAS waking up on a loaded machine costs more than this
    slope = float(np.sum(tc * (hz - np.mean(hz))) / np.sum(tc * tc))
    resid = hz - np.mean(hz) - slope * tc
    duration = float(t[-1] - t[0])
    lo, hi = float(np.min(hz)), float(np.max(hz))
    drift = slope * duration / mean
    span = (hi - lo) / mean
    steady = span <= STEADY_RANGE
    if steady:
        trend = "steady"
    elif abs(drift) >= RUN_FRACTION * span:
        trend = "run-up" if drift > 0 else "run-down"
    else:
        trend = "varying"
    return SpeedStatistics(
        mean_hz=mean,
        min_hz=lo,
        max_hz=hi,
        drift=drift,
        wander_rms=float(np.sqrt(np.mean(resid**2))) / mean,
        range=span,
        steady=steady,
        trend=trend,
        start_s=float(t[0]),
        end_s=float(t[-1]),
    )


@dataclass(frozen=True)
class OrderMap(PlainData):
    """Order amplitudes against speed: one row per window of mean shaft angle.

    Parameters
    ----------
    time_s : ndarray, shape (R,)
        Centre instant of each window, s.
    crank_hz : ndarray, shape (R,)
        Mean crank speed over each window (revolutions / duration), Hz.
    orders : ndarray, shape (M,)
        Crank orders of the spectrum columns (bins of the window).
    amplitude_deg_s : ndarray, shape (R, M)
        Hann-windowed order spectrum of each window, deg/s (a pure order on a
        bin reads its amplitude; off a bin up to 15 % less).
    labels : tuple of str
        The diagnostic components (:data:`~diagnostics.components.COMPONENT_LABELS`).
    components_deg_s : ndarray, shape (R, len(labels))
        Their amplitudes in each window, deg/s, read exactly on or off a bin.
    window_crank_revs : float
        Window length, crankshaft revolutions (windows overlap by half).
    """

    PLAIN_WHAT = "order map"
    #: The JSON form: per window its time (s), crank speed (Hz) and the diagnostic components
    #: (deg/s, one list per label); the full order spectrum stays out (:meth:`save` writes it).
    #: Written, never read back.
    PLAIN_SKIP = ("orders", "amplitude_deg_s", "labels", "components_deg_s")
    PLAIN_DERIVED = ("components", "unit")
    PLAIN_ORDER = ("window_crank_revs", "time_s", "crank_hz", "components", "unit")

    time_s: np.ndarray
    crank_hz: np.ndarray
    orders: np.ndarray
    amplitude_deg_s: np.ndarray
    labels: tuple[str, ...]
    components_deg_s: np.ndarray
    window_crank_revs: float

    def component(self, label: str) -> np.ndarray:
        """Amplitude of one component in every row, deg/s."""
        try:
            return self.components_deg_s[:, self.labels.index(label)]
        except ValueError:
            raise InvalidArgumentError(f"unknown component {label!r}; known: {', '.join(self.labels)}") from None

    @property
    def components(self) -> dict[str, np.ndarray]:
        """Each diagnostic component's amplitude in every row, by label, deg/s."""
        return {label: self.components_deg_s[:, i] for i, label in enumerate(self.labels)}

    @property
    def unit(self) -> str:
        """Unit of the amplitudes."""
        return DEG_PER_S

    def save(self, path: str | Path) -> None:
        """Write ``.npz`` (every array) or ``.csv`` (one row per window: time, speed, components).

        Raises
        ------
        InvalidArgumentError
            Another file suffix.
        OSError
            The file cannot be written.
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix == ".npz":
            with p.open("wb") as fh:
                np.savez(
                    fh,
                    time_s=self.time_s,
                    crank_hz=self.crank_hz,
                    orders=self.orders,
                    amplitude_deg_s=self.amplitude_deg_s,
                    labels=np.array(self.labels),
                    components_deg_s=self.components_deg_s,
                    window_crank_revs=np.float64(self.window_crank_revs),
                )
        elif suffix == ".csv":
            import csv  # here, not at the top: a command that writes no order map does without it

            with p.open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(["time_s", "crank_hz", *self.labels])
                for t, f, row in zip(self.time_s, self.crank_hz, self.components_deg_s, strict=True):
                    w.writerow([f"{t:.9g}", f"{f:.9g}", *(f"{a:.9g}" for a in row)])
        else:
            raise InvalidArgumentError(f"an order map is written as .csv or .npz, not {p.name!r}")


def order_map(
    track: AngleDomainIas,
    crank_ratio: float,
    *,
    gear_ratio: float = GEAR_RATIO,
    window_crank_revs: float = MAP_WINDOW_CRANK_REVS,
) -> OrderMap:
    """Order map of an angle-domain IAS (order amplitude against speed, like ``rpmordermap``).

    Parameters
    ----------
    track : AngleDomainIas
        From :func:`order_track`.
    crank_ratio : float
        Crankshaft over sensor-shaft speed.
    gear_ratio : float
        f_driven / f.
    window_crank_revs : float
        Window length, crankshaft revolutions; the default 32 puts 0.5x and 1fd
        (0.0319 crank orders apart) one cycle apart per window, where their
        joint fit keeps its noise gain near 1. Windows overlap by half.

    Returns
    -------
    OrderMap

    Raises
    ------
    RecordTooShortError
        The record holds less than one window.
    InvalidArgumentError
        A non-positive window.
    """
    if not (math.isfinite(window_crank_revs) and window_crank_revs > 0):
        raise InvalidArgumentError(f"window_crank_revs must be > 0, got {window_crank_revs!r}")
    n = track.samples_per_rev
    x = track.fluctuation_deg_s
    length = round(window_crank_revs / crank_ratio * n)
    if length < 16 or length > x.size:
        raise RecordTooShortError(
            f"the record covers {x.size / n * crank_ratio:.1f} crankshaft revolutions, "
            f"less than one order-map window of {window_crank_revs:g}"
        )
    hop = max(1, length // 2)
    starts = np.arange(0, x.size - length + 1, hop)
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(length) / length)
    orders = np.fft.rfftfreq(length, 1.0 / n) / crank_ratio
    spectra = np.empty((starts.size, orders.size))
    comps = np.empty((starts.size, len(COMPONENT_LABELS)))
    times = np.empty(starts.size)
    speeds = np.empty(starts.size)
    for r, s in enumerate(starts):
        seg = x[s : s + length]
        amp = np.abs(np.fft.rfft((seg - seg.mean()) * w)) * (2.0 / float(w.sum()))
        amp[0] *= 0.5
        spectra[r] = amp
        read = read_components(seg, float(n), crank_ratio, gear_ratio=gear_ratio)
        comps[r] = [read[lab] for lab in COMPONENT_LABELS]
        t0, t1 = track.time_s[s], track.time_s[s + length - 1]
        times[r] = 0.5 * (t0 + t1)
        speeds[r] = (length - 1) / n * crank_ratio / (t1 - t0)
    return OrderMap(
        time_s=times,
        crank_hz=speeds,
        orders=orders,
        amplitude_deg_s=spectra,
        labels=COMPONENT_LABELS,
        components_deg_s=comps,
        window_crank_revs=float(window_crank_revs),
    )
