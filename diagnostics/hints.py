"""Plausibility hints: which input is likely wrong when a record does not fit its sensor or asset.

A crank speed outside the baseline's range is usually not the engine's doing but the input's: a
wrong sample rate (a WAV header or an NPY's ``sample_rate_hz``) scales every period, so the speed
reads off by the rates' ratio; a trace of another sensor of the asset (the driven-shaft encoder's
60 holes read as the flywheel's 86 teeth) reads the pulse rate against the wrong pulses per
revolution and gear ratio. Both keep the pulse rate itself (pulses per second), which is what the
trace measures; this module asks which other reading of it would put the crank speed inside the
baseline's range, and says so. A rate below the reference rig's 102.4 kHz is accepted but costs
edge-timing resolution, and the hint says how much.

Each hint is a ``(code, sentence)`` pair, the codes being

``suspect-sample-rate``
    The crank speed is outside the baseline's range, and the trace read at another common rate
    would put it inside: the sentence names the rate and the speed it would give.
``suspect-sensor``
    The crank speed is outside the range, and the pulse rate read as another sensor of the asset
    (its pulses per revolution and the shaft it sits on) would put it inside. The pulse shape is
    quoted as evidence where it tells: a magnetic pickup's voltage swings both ways about zero
    (its amplitude grows with speed), a photoelectric encoder's is a unipolar 0–5 V square wave;
    a trace whose lowest sample is below :data:`BIPOLAR_BELOW_V` is bipolar.
``low-sample-rate``
    The trace was sampled below :data:`REFERENCE_RATE_HZ` (and the rate is not suspected
    wrong): one sample is a larger share of a pulse period, so the edge-timing error, and with
    it the IAS noise, is larger by up to the ratio of the rates (sub-sample interpolation
    narrows the error within a sample, but not the sample's own length).

>>> hints = input_hints(crank_hz=10.0, pulses_per_rev=60, crank_ratio=47 / 22, sample_rate_hz=51200.0,
...                     speed_range_hz=(15.0, 40.0))
>>> [code for code, _ in hints]  # no low-rate cost for a rate that is likely wrong
['suspect-sample-rate']
>>> hints[0][1].split(", but")[1][:41]
' read at 102.4 kHz instead of 51.2 kHz it'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["BIPOLAR_BELOW_V", "COMMON_RATES_HZ", "REFERENCE_RATE_HZ", "SensorReading", "input_hints"]

#: A trace whose lowest sample lies below this, V, swings both ways (a magnetic pickup's, not a
#: photoelectric sensor's 0–5 V square wave, whose low level sits at its noise above 0 V).
BIPOLAR_BELOW_V = -0.2
#: Sample rate of the reference rig's recordings and of the simulated baselines, Hz (DESIGN.md, "The drivetrain").
REFERENCE_RATE_HZ = 102_400.0
#: Sample rates data-acquisition front ends commonly run at (audio and vibration DAQ families), Hz; a
#: wrong header is most likely one of these. Tried in this order after the reference rate.
COMMON_RATES_HZ: tuple[float, ...] = (
    REFERENCE_RATE_HZ, 51_200.0, 204_800.0, 25_600.0, 100_000.0, 50_000.0, 200_000.0, 96_000.0,
    48_000.0, 192_000.0, 44_100.0, 10_240.0, 20_480.0, 10_000.0, 20_000.0, 12_800.0,
)


@dataclass(frozen=True)
class SensorReading:
    """Another way of reading a trace's pulse rate: a sensor of the asset.

    Attributes
    ----------
    name : str
        The sensor's name (as the user uploads it).
    pulses_per_rev : int
        Its holes or teeth per revolution of its shaft.
    crank_ratio : float
        Crankshaft over its shaft's frequency (47/22 on the reference rig's driven shaft, 1 on the crankshaft).
    bipolar : bool or None
        Whether its voltage swings both ways (a magnetic pickup, adaptive threshold: True; a
        photoelectric sensor with a fixed threshold: False; None: unknown).
    """

    name: str
    pulses_per_rev: int
    crank_ratio: float
    bipolar: bool | None = None


def _hz(x: float) -> str:
    return f"{x:.4g}"


def _khz(rate_hz: float) -> str:
    return f"{rate_hz / 1000.0:.4g} kHz"


def _inside(hz: float, lo: float, hi: float) -> bool:
    return lo <= hz <= hi


def _shape(signal_min_v: float | None, other: SensorReading) -> str:
    """The pulse shape as evidence for ``other``, where it tells (else nothing)."""
    if signal_min_v is None or other.bipolar is None:
        return ""
    bipolar = signal_min_v < BIPOLAR_BELOW_V
    if bipolar == other.bipolar:
        kind = "both ways, as a magnetic pickup's does" if bipolar else "one way only, as a photoelectric sensor's does"
        return f"; its voltage swings {kind} (lowest sample {signal_min_v:.3g} V), which fits {other.name!r}"
    return ""


def input_hints(*, crank_hz: float, pulses_per_rev: int, crank_ratio: float, sample_rate_hz: float,
                speed_range_hz: tuple[float, float] | None, others: Sequence[SensorReading] = (),
                rate_from_file: bool | None = None, signal_min_v: float | None = None,
                reference_rate_hz: float = REFERENCE_RATE_HZ) -> tuple[tuple[str, str], ...]:
    """The plausibility hints of one record: ``(code, sentence)`` pairs, most likely first.

    Parameters
    ----------
    crank_hz : float
        The crank speed the record gave, Hz.
    pulses_per_rev : int
        Pulses per revolution of the sensor it was read as.
    crank_ratio : float
        Crankshaft over that sensor's shaft frequency.
    sample_rate_hz : float
        The sample rate it was read at, Hz.
    speed_range_hz : (float, float) or None
        The baseline's crank-speed range, Hz (None: no baseline, so no range hints).
    others : sequence of SensorReading
        The other sensors of the asset (or the sensor presets), to test a sensor swap.
    rate_from_file : bool, optional
        Whether the rate came from the file's header (True) or was given with the upload (False);
        only names where to correct it.
    signal_min_v : float, optional
        The trace's lowest sample, V: a pulse-shape clue for a sensor swap (see :data:`BIPOLAR_BELOW_V`).
    reference_rate_hz : float
        The rate the baselines' records were made at, Hz.

    Returns
    -------
    tuple of (str, str)
        Empty when the record fits. A wrong rate and a swapped sensor are only suspected when the
        speed lies outside the range and the other reading would put it inside.
    """
    hints: list[tuple[str, str]] = []
    pulse_rate = crank_hz * pulses_per_rev / crank_ratio  # pulses per second, what the trace measures
    if speed_range_hz is not None and not _inside(crank_hz, *speed_range_hz):
        lo, hi = speed_range_hz
        where = ("the file's header" if rate_from_file else "the upload's sample_rate_hz"
                 if rate_from_file is False else "the sample rate")
        head = f"crank speed {_hz(crank_hz)} Hz is outside the baseline range {_hz(lo)}–{_hz(hi)} Hz"
        for rate in COMMON_RATES_HZ:
            if math.isclose(rate, sample_rate_hz, rel_tol=1e-6):
                continue
            speed = crank_hz * rate / sample_rate_hz
            if _inside(speed, lo, hi):
                hints.append(("suspect-sample-rate",
                              f"{head}, but read at {_khz(rate)} instead of {_khz(sample_rate_hz)} it would be "
                              f"{_hz(speed)} Hz, inside: {where} is likely wrong (a rate {rate / sample_rate_hz:.4g} "
                              f"times this one); give sample_rate_hz={rate:g} (--sample-rate-hz) if that is the "
                              "recorder's rate"))
                break
        for other in others:
            if other.pulses_per_rev == pulses_per_rev and math.isclose(other.crank_ratio, crank_ratio):
                continue
            speed = pulse_rate * other.crank_ratio / other.pulses_per_rev
            if _inside(speed, lo, hi):
                hints.append(("suspect-sensor",
                              f"{head}, but its {pulse_rate:.4g} pulses/s read as sensor {other.name!r} "
                              f"({other.pulses_per_rev} pulses per revolution, crank/shaft ratio "
                              f"{other.crank_ratio:.4g}) give {_hz(speed)} Hz, inside: the trace is likely from "
                              f"that sensor, not from this one ({pulses_per_rev} pulses per revolution, ratio "
                              f"{crank_ratio:.4g}){_shape(signal_min_v, other)}; upload it as {other.name!r}"))
    # a rate suspected wrong has no cost to state: it is the speed and the period that are off
    if sample_rate_hz < reference_rate_hz * (1.0 - 1e-6) and not any(c == "suspect-sample-rate" for c, _ in hints):
        period_s = 1.0 / pulse_rate if pulse_rate > 0 else math.inf
        share = (1.0 / sample_rate_hz) / period_s
        ratio = reference_rate_hz / sample_rate_hz
        hints.append(("low-sample-rate",
                      f"sampled at {_khz(sample_rate_hz)}, below the {_khz(reference_rate_hz)} of the reference "
                      f"rig and the simulated baselines: one sample is {1e6 / sample_rate_hz:.3g} µs, "
                      f"{100.0 * share:.2g} % of the {1e6 * period_s:.4g} µs pulse period at this speed "
                      f"({ratio:.3g} times the reference's {1e6 / reference_rate_hz:.3g} µs), so the edge-timing "
                      f"error and the IAS noise it causes can be up to {ratio:.3g} times the bands' (a timing "
                      f"error of one sample is a {100.0 * share:.2g} % error of that pulse's speed); "
                      "findings near their thresholds may be noise: record at 102.4 kHz where the recorder "
                      "allows"))
    return tuple(hints)
