"""The extraction chain: voltage trace -> pulses -> IAS -> components, with quality figures."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from diagnostics.calibration import HoleCalibration, align_calibration, place_repaired_edges
from diagnostics.components import GEAR_RATIO, component_frequencies
from diagnostics.errors import CalibrationError, InvalidArgumentError
from diagnostics.ias import elapsed_time_ias, ias_interpolant, resample_ias, timing_noise_s
from diagnostics.orders import (
    AngleDomainIas,
    OrderMap,
    SpeedStatistics,
    order_components,
    order_map,
    order_track,
    speed_statistics,
)
from diagnostics.pulses import PulseTrain, detect_pulses
from diagnostics.readers import Trace
from diagnostics.record_checks import hole_spacing_note, short_record_note
from diagnostics.sensors import SensorConfig
from plaindata import PlainData

__all__ = ["Extraction", "ExtractionQuality", "extract", "extract_from_pulses"]

#: Calibration matches below this correlation are flagged ``weak-calibration-match``.
WEAK_MATCH = 0.5


@dataclass(frozen=True)
class ExtractionQuality(PlainData):
    """Figures that say how far an extraction can be trusted.

    Parameters
    ----------
    sensor : str
        Sensor name.
    pulses_per_rev : int
        N.
    pulses_found : int
        Rising edges the trigger found.
    pulses_rejected : int
        Edges removed: glitches plus extra pulses.
    glitches_rejected : int
        Narrow pulses or gaps rejected as glitches.
    extra_pulses_removed : int
        Extra pulses removed from the period sequence.
    pulses_repaired : int
        Missing pulses re-inserted.
    max_gap_pulses : int
        Longest run of consecutive missing pulses.
    pulses_used : int
        Edges of the final sequence.
    revolutions : float
        Revolutions of the sensor shaft covered.
    period_jitter : float
        Relative RMS deviation of the periods from the local median (holds
        the IAS fluctuation, the geometric error and the timing noise).
    timing_noise_s : float
        RMS edge-timing noise, s, estimated from the elapsed-time speed above
        0.4 cycles per pulse (above any real fluctuation); an upper bound, as
        uncalibrated hole-spacing errors land there too.
    harmonic_limit : float
        N/4: highest usable harmonic of the sensor shaft.
    harmonic_limit_hz : float
        The same in Hz at the measured speed.
    components_above_limit : tuple of str
        Requested components above the harmonic limit.
    threshold_v : float or None
        Fixed trigger level used, V (``None`` = adaptive).
    adaptive_threshold : bool
    signal_min_v, signal_max_v : float
        Range of the trace.
    calibration_applied : bool
    calibration_offset : int or None
        Calibration hole of the first interval.
    calibration_match : float or None
        Correlation of the recording's hole pattern with the calibration.
    flags : tuple of str
        ``long-gap``, ``components-above-harmonic-limit``,
        ``weak-calibration-match``, ``many-repairs``, ``mains-interference``,
        ``full-scale-units``, ``short-record``, ``hole-spacing-errors``,
        ``speed-not-steady``, ``run-up``, ``run-down`` (see
        :class:`~diagnostics.orders.SpeedStatistics`; ``docs/extraction.md`` lists
        what each means and what to do).
    notes : tuple of str
        ``"flag: reason"`` for the flags that carry figures (``short-record``:
        the record length and what it limits; ``hole-spacing-errors``: the
        timing noise with and without the record's own hole pattern).
    """

    PLAIN_WHAT = "extraction quality"

    sensor: str
    pulses_per_rev: int
    pulses_found: int
    pulses_rejected: int
    glitches_rejected: int
    extra_pulses_removed: int
    pulses_repaired: int
    max_gap_pulses: int
    pulses_used: int
    revolutions: float
    period_jitter: float
    timing_noise_s: float
    harmonic_limit: float
    harmonic_limit_hz: float
    components_above_limit: tuple[str, ...]
    threshold_v: float | None
    adaptive_threshold: bool
    signal_min_v: float
    signal_max_v: float
    calibration_applied: bool
    calibration_offset: int | None
    calibration_match: float | None
    flags: tuple[str, ...]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Extraction(PlainData):
    """Result of :func:`extract`.

    Parameters
    ----------
    shaft_hz : float
        Mean speed of the sensor shaft over whole revolutions, Hz.
    crank_hz : float
        Crankshaft frequency f = ``shaft_hz * crank_ratio``, Hz.
    quality : ExtractionQuality
    components : dict of str to float
        Component label -> amplitude, deg/s (empty when not requested).
    ias_time_s : ndarray, shape (M,)
        Uniform grid, s.
    ias_deg_s : ndarray, shape (M,)
        Absolute IAS of the sensor shaft, deg/s.
    ias_sample_rate_hz : float
        Grid rate, Hz (the mean pulse rate).
    pulse_times_s : ndarray, shape (K + 1,)
        Clean edge instants, s.
    speed : SpeedStatistics or None
        Mean, min, max, drift and wander of the crank speed (``None`` only
        when built by hand).
    angle_domain : AngleDomainIas or None
        The IAS at uniform mean shaft angle the components were read from.
    crank_ratio : float
        Crankshaft over sensor-shaft speed of the sensor.
    gear_ratio : float
        f_driven / f used for the components.
    """

    PLAIN_WHAT = "extraction"
    #: The ``--json`` form: shaft and crank speed, quality, components, speed statistics (when
    #: known); the IAS arrays and the sensor's ratios stay out. Written, never read back.
    PLAIN_SKIP = ("ias_time_s", "ias_deg_s", "ias_sample_rate_hz", "pulse_times_s", "angle_domain", "crank_ratio",
                  "gear_ratio")
    PLAIN_OMIT_NONE = ("speed",)

    shaft_hz: float
    crank_hz: float
    quality: ExtractionQuality
    components: dict[str, float]
    ias_time_s: np.ndarray
    ias_deg_s: np.ndarray
    ias_sample_rate_hz: float
    pulse_times_s: np.ndarray
    speed: SpeedStatistics | None = None
    angle_domain: AngleDomainIas | None = None
    crank_ratio: float = 1.0
    gear_ratio: float = GEAR_RATIO

    def order_map(self, *, window_crank_revs: float | None = None) -> OrderMap:
        """Order amplitudes against speed (:func:`diagnostics.orders.order_map`).

        Raises
        ------
        RecordTooShortError
            Less than one window of record.
        InvalidArgumentError
            No angle-domain IAS (an extraction built by hand).
        """
        if self.angle_domain is None:
            raise InvalidArgumentError("this extraction holds no angle-domain IAS to map")
        kw = {} if window_crank_revs is None else {"window_crank_revs": window_crank_revs}
        return order_map(self.angle_domain, self.crank_ratio, gear_ratio=self.gear_ratio, **kw)

    @property
    def ias_fluctuation_deg_s(self) -> np.ndarray:
        """IAS minus its mean, deg/s."""
        fluctuation: np.ndarray = self.ias_deg_s - float(np.mean(self.ias_deg_s))
        return fluctuation

    def __repr__(self) -> str:
        return (
            f"Extraction(shaft_hz={self.shaft_hz:.6g}, crank_hz={self.crank_hz:.6g}, "
            f"{self.ias_deg_s.size} IAS samples at {self.ias_sample_rate_hz:.6g} Hz, "
            f"{len(self.components)} components)"
        )


def _mean_speed_hz(times_s: np.ndarray, n: int) -> tuple[float, float]:
    """Mean shaft speed over whole revolutions (geometry-free), and revolutions covered."""
    k = times_s.size - 1
    revs = k // n
    if revs >= 1:
        return revs / float(times_s[revs * n] - times_s[0]), k / n
    return (k / n) / float(times_s[-1] - times_s[0]), k / n


def extract(
    trace: Trace,
    sensor: SensorConfig,
    *,
    calibration: HoleCalibration | None = None,
    components: bool = True,
    gear_ratio: float = GEAR_RATIO,
) -> Extraction:
    """Instantaneous angular speed and its diagnostic components from a voltage trace.

    Parameters
    ----------
    trace : Trace
        Voltage trace.
    sensor : SensorConfig
        The sensor that recorded it (see :data:`diagnostics.sensors.SENSOR_PRESETS`).
    calibration : HoleCalibration, optional
        Per-hole spacing of this encoder; aligned to the recording
        automatically.
    components : bool
        Read the crankshaft orders and driven-shaft harmonics.
    gear_ratio : float
        f_driven / f (22/47).

    Returns
    -------
    Extraction

    Raises
    ------
    InvalidTraceError
        NaN/inf samples.
    NoPulsesError
        No or too few pulses.
    CalibrationError
        The calibration is for another number of holes.

    Examples
    --------
    >>> from diagnostics.sensors import sensor_config
    >>> fs, n, f_shaft = 102400.0, 60, 10.0
    >>> t = np.arange(int(2 * fs)) / fs
    >>> v = np.where((t * f_shaft * n) % 1.0 < 0.5, 5.0, 0.0).astype(np.float32)
    >>> r = extract(Trace(v, fs), sensor_config("driven-encoder"), components=False)
    >>> round(r.shaft_hz, 4)
    10.0
    """
    n = sensor.pulses_per_rev
    if calibration is not None and calibration.pulses_per_rev != n:
        raise CalibrationError(
            f"the calibration is for {calibration.pulses_per_rev} holes, the sensor has {n}"
        )
    return extract_from_pulses(detect_pulses(trace, sensor), sensor, calibration=calibration,
                               components=components, gear_ratio=gear_ratio)


def extract_from_pulses(
    pulses: PulseTrain,
    sensor: SensorConfig,
    *,
    calibration: HoleCalibration | None = None,
    components: bool = True,
    gear_ratio: float = GEAR_RATIO,
) -> Extraction:
    """As :func:`extract`, from the pulses :func:`diagnostics.pulses.detect_pulses` found in a trace.

    Lets a caller that needs the pulses first (a self-calibration over several records) detect
    them once.
    """
    n = sensor.pulses_per_rev
    flags = list(pulses.flags)
    times, spacing, offset, match = _edges_and_spacing(pulses, n, calibration, flags)
    speed = elapsed_time_ias(times, spacing)
    spline = ias_interpolant(times, speed)
    ias = resample_ias(times, speed, interpolant=spline)
    shaft_hz, revolutions = _mean_speed_hz(times, n)
    crank_hz = shaft_hz * sensor.crank_ratio
    limit_hz = shaft_hz * sensor.harmonic_limit
    # components are read as orders, at uniform mean shaft angle (diagnostics.orders)
    track = order_track(times, spline, pulses_per_rev=n, crank_ratio=sensor.crank_ratio,
                        gear_ratio=gear_ratio)
    stats = speed_statistics(track, sensor.crank_ratio, shaft_hz)
    flags.extend(stats.flags)
    comps: dict[str, float] = {}
    above: tuple[str, ...] = ()
    if components:
        freqs = component_frequencies(crank_hz, gear_ratio=gear_ratio)
        above = tuple(lab for lab, fr in freqs.items() if fr > limit_hz)
        comps = order_components(track, sensor.crank_ratio, gear_ratio=gear_ratio)
        if above:
            flags.append("components-above-harmonic-limit")
    if pulses.pulses_repaired > 0.01 * times.size:
        flags.append("many-repairs")
    noise = timing_noise_s(times, speed)
    notes = [short_record_note(float(times[-1] - times[0]), crank_hz, gear_ratio)
             if components else None,
             None if calibration is not None else hole_spacing_note(pulses, times, noise, n)]
    notes_kept = tuple(note for note in notes if note)
    flags.extend(note.split(":", 1)[0] for note in notes_kept)
    quality = _quality(pulses, sensor, times=times, revolutions=revolutions, noise=noise, limit_hz=limit_hz,
                       above=above, calibrated=calibration is not None, offset=offset, match=match,
                       flags=tuple(flags), notes=notes_kept)
    return Extraction(
        shaft_hz=shaft_hz,
        crank_hz=crank_hz,
        quality=quality,
        components=comps,
        ias_time_s=ias.time_s,
        ias_deg_s=ias.deg_s,
        ias_sample_rate_hz=ias.sample_rate_hz,
        pulse_times_s=times,
        speed=stats,
        angle_domain=track,
        crank_ratio=sensor.crank_ratio,
        gear_ratio=gear_ratio,
    )


def _edges_and_spacing(pulses: PulseTrain, n: int, calibration: HoleCalibration | None,
                       flags: list[str]) -> tuple[NDArray[np.float64], NDArray[np.float64], int | None, float | None]:
    """Edge instants (s) and the angle between them (rad), from the calibration when given.

    Returns the times, the spacing, and the calibration's hole offset and match (None
    without one); a weak match is added to ``flags``.
    """
    if calibration is not None and calibration.pulses_per_rev != n:
        raise CalibrationError(
            f"the calibration is for {calibration.pulses_per_rev} holes, the sensor has {n}"
        )
    times = pulses.times_s
    if calibration is None:
        return times, np.full(times.size - 1, 2.0 * math.pi / n), None, None
    spacing, offset, match = align_calibration(calibration, pulses)
    times = place_repaired_edges(times, pulses.repaired, spacing)
    if not (match >= WEAK_MATCH):
        flags.append("weak-calibration-match")
    return times, spacing, offset, match


def _quality(pulses: PulseTrain, sensor: SensorConfig, *, times: NDArray[np.float64], revolutions: float,
             noise: float, limit_hz: float, above: tuple[str, ...], calibrated: bool, offset: int | None,
             match: float | None, flags: tuple[str, ...], notes: tuple[str, ...]) -> ExtractionQuality:
    """The quality figures of one extraction (``noise``: timing noise, s; ``limit_hz``: harmonic limit, Hz)."""
    return ExtractionQuality(
        sensor=sensor.name,
        pulses_per_rev=sensor.pulses_per_rev,
        pulses_found=pulses.pulses_found,
        pulses_rejected=pulses.glitches_rejected + pulses.extra_removed,
        glitches_rejected=pulses.glitches_rejected,
        extra_pulses_removed=pulses.extra_removed,
        pulses_repaired=pulses.pulses_repaired,
        max_gap_pulses=pulses.max_gap_pulses,
        pulses_used=int(times.size),
        revolutions=float(revolutions),
        period_jitter=pulses.period_jitter,
        timing_noise_s=noise,
        harmonic_limit=sensor.harmonic_limit,
        harmonic_limit_hz=limit_hz,
        components_above_limit=above,
        threshold_v=pulses.threshold_v,
        adaptive_threshold=sensor.adaptive,
        signal_min_v=pulses.signal_range_v[0],
        signal_max_v=pulses.signal_range_v[1],
        calibration_applied=calibrated,
        calibration_offset=offset,
        calibration_match=match,
        flags=flags,
        notes=notes,
    )
