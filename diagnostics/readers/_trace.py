"""The trace a reader returns: samples, sample rate, channel, format and flags."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from diagnostics.errors import InvalidTraceError, MissingSampleRateError

#: Formats :func:`read_trace` understands (the names an upload or a command line may give).
TraceFormat = Literal["csv", "npy", "npz", "wav", "mat", "tdms", "hdf5"]
TRACE_FORMATS: tuple[TraceFormat, ...] = get_args(TraceFormat)


@dataclass(frozen=True)
class Trace:
    """A sampled voltage trace.

    Parameters
    ----------
    voltage : ndarray, shape (n,)
        Samples, V (or full-scale fraction for integer WAV). float32 input
        stays float32; may be a read-only memory map.
    sample_rate_hz : float
        Sample rate, Hz.
    channel : str or None
        Name of the channel it came from (``None`` for single-channel files).
    format : str
        The format it was read from (one of :data:`TRACE_FORMATS`, or
        ``"array"`` when built in memory).
    flags : tuple of str
        What the reader noticed and the user should act on:
        ``full-scale-units`` (integer samples read as fractions of full scale,
        not volts: give ``scale_v``). They join the extraction's flags.
    """

    voltage: np.ndarray
    sample_rate_hz: float
    channel: str | None = None
    format: str = "array"
    flags: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        v = self.voltage
        if not isinstance(v, np.ndarray):
            v = np.asarray(v)
            object.__setattr__(self, "voltage", v)
        if v.ndim != 1:
            raise InvalidTraceError(f"a trace must be 1-D, got shape {v.shape}")
        if v.dtype.kind not in "fiu":
            raise InvalidTraceError(f"a trace must be numeric, got dtype {v.dtype}")
        if v.size < 2:
            raise InvalidTraceError(f"the trace is empty or has a single sample ({v.size})")
        fs = self.sample_rate_hz
        if isinstance(fs, bool) or not isinstance(fs, int | float | np.floating | np.integer):
            raise MissingSampleRateError(f"sample_rate_hz must be a number, got {fs!r}")
        if not math.isfinite(float(fs)) or float(fs) <= 0:
            raise InvalidTraceError(f"sample_rate_hz must be finite and > 0, got {fs!r}")
        object.__setattr__(self, "sample_rate_hz", float(fs))

    @property
    def duration_s(self) -> float:
        """Record length, s."""
        return self.voltage.size / self.sample_rate_hz

    def __repr__(self) -> str:
        return (
            f"Trace({self.voltage.size} samples of {self.voltage.dtype}, "
            f"{self.sample_rate_hz:g} Hz, {self.duration_s:.6g} s, channel={self.channel!r}, "
            f"format={self.format!r})"
        )


