"""The sample rate: from scalar metadata, a time axis, or the caller, and their agreement."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import (
    InvalidTraceError,
    MissingSampleRateError,
    SampleRateConflictError,
    SampleRateRangeError,
)
from diagnostics.readers._names import norm_name

#: Normalised names of a sample-rate scalar and of a sample-interval scalar.
RATE_KEYS = ("sample_rate_hz", "sample_rate", "sampling_rate", "samplerate", "fs", "fs_hz", "sr",
              "rate", "sampling_frequency", "samplingrate")
DT_KEYS = ("dt", "dt_s", "wf_increment", "sample_interval", "sampling_interval", "increment")


class UnitlessTimeRate(float):
    """A rate from a time axis whose name gives no unit (seconds assumed, maybe ms or us)."""


def resolve_rate(file_rate: float | None, caller_rate: float | None, label: str) -> float:
    if isinstance(file_rate, UnitlessTimeRate) and math.isfinite(file_rate) and file_rate > 0:
        lo, hi = checks.SAMPLE_RATE_RANGE_HZ
        if caller_rate is not None:
            for factor in (1.0, 1e3, 1e6):  # the axis in s, ms or us
                if abs(float(caller_rate) - factor * file_rate) <= 1e-6 * factor * file_rate:
                    checks.check_sample_rate(float(caller_rate), label, source="the caller")
                    return float(caller_rate)
        elif not lo <= file_rate <= hi:
            guesses = [f"{f * file_rate:.6g} Hz if in {u}" for u, f in (("ms", 1e3), ("us", 1e6))
                       if lo <= f * file_rate <= hi]
            hint = f" ({'; '.join(guesses)})" if guesses else ""
            raise SampleRateRangeError(
                f"{label}: the time axis steps {1 / file_rate:.6g} per sample, i.e. "
                f"{float(file_rate):.6g} Hz if in seconds, outside {lo:g} Hz to {hi:g} Hz"
                f"{hint}; name its unit (e.g. 'Time [ms]', 't_ms') or give the sample rate"
            )
        file_rate = float(file_rate)
    if file_rate is not None:
        if not math.isfinite(file_rate) or file_rate <= 0:
            raise InvalidTraceError(f"{label}: the file's sample rate {file_rate!r} is not valid")
        if caller_rate is not None and abs(float(caller_rate) - file_rate) > 1e-6 * file_rate:
            raise SampleRateConflictError(
                f"{label}: sample rate given as {float(caller_rate):g} Hz but the file says "
                f"{file_rate:g} Hz"
            )
        checks.check_sample_rate(float(file_rate), label, source="from the file")
        return float(file_rate)
    if caller_rate is None:
        raise MissingSampleRateError(
            f"{label}: the file does not store its sample rate; give it (sample_rate_hz / "
            f"--sample-rate-hz)"
        )
    checks.check_sample_rate(float(caller_rate), label, source="given by the caller")
    return float(caller_rate)


def rate_from_scalars(scalars: Mapping[str, Any]) -> float | None:
    """A sample rate from scalar metadata: rate keys first, then intervals."""
    normed = {norm_name(k): v for k, v in scalars.items()}
    for key in RATE_KEYS:
        if key in normed:
            val = scalar_value(normed[key])
            if val is not None:
                return val
    for key in DT_KEYS:
        if key in normed:
            val = scalar_value(normed[key])
            if val is not None and val > 0:
                return 1.0 / val
    return None


def scalar_value(value: Any) -> float | None:
    try:
        arr = np.asarray(value)
        if arr.size != 1 or arr.dtype.kind not in "fiu":
            return None
        return float(arr.reshape(()))
    except (TypeError, ValueError):
        return None


def rate_from_time(t: np.ndarray, label: str, name: str = "t") -> float:
    """The rate of a uniform time axis, in the unit its ``name`` gives (unitless: seconds, marked)."""
    unit = checks.time_unit_s(name)[1]
    t = np.asarray(t, dtype=np.float64).ravel()
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise InvalidTraceError(f"{label}: the time column is too short or not finite")
    span = t[-1] - t[0]
    if span <= 0:
        raise InvalidTraceError(f"{label}: the time column does not increase")
    dt = span / (t.size - 1)
    dev = np.max(np.abs(t - (t[0] + dt * np.arange(t.size))))
    if dev > 0.5 * dt:
        raise InvalidTraceError(
            f"{label}: the time column is not uniformly sampled (deviation {dev / dt:.2g} samples)"
        )
    if unit is None:
        return UnitlessTimeRate(1.0 / dt)
    return 1.0 / (float(dt) * unit)


