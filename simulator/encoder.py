"""Sensor signal synthesis: the voltage an encoder or a tooth pickup records.

From a shaft's absolute angle (typically on the simulator's 10 kHz grid) the
angle is interpolated (cubic spline) to the sensor's sample rate and turned
into the voltage of one of the rig's sensors:

``driven-encoder``
    Photoelectric sensor behind a 60-hole encoder on the driven shaft:
    square pulses, low ~0 V, high ~5 V, linear edges of ``rise_time_s``
    (20 us by default - the sensor's own edge plus the DAQ's anti-aliasing
    filter at 102.4 kHz), a hole open for ``duty`` of its pitch. Trigger
    3.5 V.
``flywheel-pickup``
    Magnetic (variable-reluctance) pickup facing the 86-tooth flywheel: the
    voltage is proportional to the rate of change of flux, so its amplitude
    grows with speed (``amplitude_v_per_hz`` volts per Hz of shaft speed,
    clipped at ``max_amplitude_v``); one near-sinusoidal cycle per tooth,
    crossing its mid-level upwards at the tooth's angle.

Faults: white noise, a DC offset (a float or an array per sample, i.e. a
drift), per-hole/per-tooth angular position errors (3D-printed holes,
uneven teeth) and dropped pulses (dirt on a hole, a weak tooth).

Angle convention: hole (tooth) ``j`` of ``N`` passes the sensor - a rising
edge - when the shaft angle is ``2 pi (j + m N) / N + geometric_error_rad[j]``.

The samples are computed in one compiled pass with the GIL released
(:mod:`simulator._encoder_kernel`): a baseline variant's 10 s trace at 102.4 kHz
in about 40 ms of CPU instead of 200 ms for the numpy array expressions it
replaced (``benchmarks/bench_baseline.py``), with the same samples to the bit
(``tests/simulator/test_encoder_kernel.py`` holds those expressions). In the
main thread that pass and the spline's tridiagonal solve run on their copy
compiled ahead of time (:mod:`simulator._aot`, kernel ``encoder``; the same
samples to the bit), so that a process writing a trace imports neither numba
nor scipy; other threads, or no compiled copy, take numba's JIT.
"""

from __future__ import annotations

import math
import os
import struct
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simulator import _aot
from simulator._encoder_layout import MAGNETIC, PHOTOELECTRIC
from simulator.errors import ParameterError

__all__ = ["ENCODER_PRESETS", "SENSOR_NODE", "EncoderSpec", "encoder_spec", "synthesize_trace", "write_trace"]


#: Which drivetrain node each reference sensor watches (the node names of :class:`~simulator.response.Response`).
SENSOR_NODE = {"driven-encoder": "driven", "flywheel-pickup": "flywheel"}


@dataclass(frozen=True)
class EncoderSpec:
    """What a sensor looks like electrically.

    Parameters
    ----------
    name : str
        Preset name or label.
    kind : str
        ``"photoelectric"`` (square pulses) or ``"magnetic"`` (speed-dependent
        near-sinusoid).
    pulses_per_rev : int
        Holes or teeth per revolution, N.
    high_v, low_v : float
        Photoelectric: the levels with the hole open / blocked, V.
    rise_time_s : float
        Photoelectric: duration of the linear edge, s.
    duty : float
        Photoelectric: fraction of the pitch the hole is open, in (0, 1).
    amplitude_v_per_hz : float
        Magnetic: peak amplitude per Hz of shaft speed, V/Hz.
    max_amplitude_v : float
        Magnetic: amplitude clip (sensor/DAQ range), V.
    harmonic : float
        Magnetic: relative second harmonic of the tooth waveform (tooth shape).
    """

    name: str
    kind: str
    pulses_per_rev: int
    high_v: float = 5.0
    low_v: float = 0.05
    rise_time_s: float = 20e-6
    duty: float = 0.5
    amplitude_v_per_hz: float = 0.1
    max_amplitude_v: float = 10.0
    harmonic: float = 0.15

    def __post_init__(self) -> None:
        if self.kind not in ("photoelectric", "magnetic"):
            raise ParameterError(f"kind must be 'photoelectric' or 'magnetic', got {self.kind!r}")
        n = self.pulses_per_rev
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ParameterError(f"pulses_per_rev must be a positive integer, got {n!r}")
        if not 0 < self.duty < 1:
            raise ParameterError(f"duty must lie in (0, 1), got {self.duty!r}")
        if not self.rise_time_s >= 0:
            raise ParameterError(f"rise_time_s must be >= 0, got {self.rise_time_s!r}")
        if not self.high_v > self.low_v:
            raise ParameterError("high_v must exceed low_v")
        if not (self.amplitude_v_per_hz > 0 and self.max_amplitude_v > 0):
            raise ParameterError("amplitude_v_per_hz and max_amplitude_v must be > 0")
        if not 0 <= self.harmonic < 0.5:
            raise ParameterError(f"harmonic must lie in [0, 0.5), got {self.harmonic!r}")


#: The rig's two sensors.
ENCODER_PRESETS: dict[str, EncoderSpec] = {
    "driven-encoder": EncoderSpec(name="driven-encoder", kind="photoelectric", pulses_per_rev=60),
    "flywheel-pickup": EncoderSpec(
        name="flywheel-pickup",
        kind="magnetic",
        pulses_per_rev=86,
        amplitude_v_per_hz=0.1,
        max_amplitude_v=10.0,
    ),
}


def encoder_spec(spec: EncoderSpec | str) -> EncoderSpec:
    """A preset by name, or the spec itself."""
    if isinstance(spec, EncoderSpec):
        return spec
    try:
        return ENCODER_PRESETS[spec]
    except (KeyError, TypeError):
        known = ", ".join(sorted(ENCODER_PRESETS))
        raise ParameterError(f"unknown sensor {spec!r}; known sensors: {known}") from None


# Over 80 lines by its numpydoc docstring; the body is about 60 lines.
def synthesize_trace(
    time_s: np.ndarray,
    angle_rad: np.ndarray,
    spec: EncoderSpec | str,
    *,
    sample_rate_hz: float = 102400.0,
    noise_v: float = 0.0,
    dc_offset_v: float | np.ndarray = 0.0,
    geometric_error_rad: np.ndarray | None = None,
    dropped_pulses: Iterable[int] = (),
    seed: int | None = None,
) -> np.ndarray:
    """Voltage trace a sensor records from a shaft's absolute angle.

    Parameters
    ----------
    time_s : ndarray, shape (T,)
        Increasing instants of the angle samples, s (e.g. the simulator's
        10 kHz grid).
    angle_rad : ndarray, shape (T,)
        Absolute shaft angle at ``time_s``, rad (increasing).
    spec : EncoderSpec or str
        The sensor, or a preset name (``"driven-encoder"``, ``"flywheel-pickup"``).
    sample_rate_hz : float
        Sensor sample rate, Hz. The trace covers ``[time_s[0], time_s[-1]]``;
        its sample ``i`` is at ``time_s[0] + i / sample_rate_hz``.
    noise_v : float
        RMS of white Gaussian noise added, V.
    dc_offset_v : float or ndarray, shape (samples,)
        Offset added, V (an array gives a drift).
    geometric_error_rad : ndarray, shape (N,), optional
        Angular position error of each hole/tooth, rad (``|e| < pi / N``).
    dropped_pulses : iterable of int
        Pulses that do not appear, counted from the first rising edge after
        ``time_s[0]`` (0-based).
    seed : int, optional
        Seed of the noise generator.

    Returns
    -------
    ndarray of float32, shape (samples,)
        Voltage, V.

    Raises
    ------
    ParameterError
        Bad shapes, non-increasing time, bad options.
    """
    sp = encoder_spec(spec)
    t = np.asarray(time_s, dtype=np.float64)
    a = np.asarray(angle_rad, dtype=np.float64)
    if t.ndim != 1 or a.shape != t.shape or t.size < 4:
        raise ParameterError("time_s and angle_rad must be 1-D of the same length (>= 4)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise ParameterError("time_s and angle_rad must be finite")
    if np.any(np.diff(t) <= 0):
        raise ParameterError("time_s must increase")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ParameterError(f"sample_rate_hz must be > 0, got {sample_rate_hz!r}")
    if not (math.isfinite(noise_v) and noise_v >= 0):
        raise ParameterError(f"noise_v must be >= 0, got {noise_v!r}")
    n = sp.pulses_per_rev
    err: np.ndarray | None = None
    if geometric_error_rad is not None:
        e = np.asarray(geometric_error_rad, dtype=np.float64)
        if e.shape != (n,):
            raise ParameterError(f"geometric_error_rad must hold {n} values, got shape {e.shape}")
        if np.any(np.abs(e) >= math.pi / n):
            raise ParameterError("geometric errors must stay below half a pitch (pi / N)")
        err = e * (n / (2 * math.pi))

    count = math.floor((t[-1] - t[0]) * sample_rate_hz) + 1
    coefficients = not_a_knot_spline(t, a)
    dropped = np.asarray(sorted(set(int(p) for p in dropped_pulses)), dtype=np.float64)
    volts = _kernel("sensor_volts", (
        float(t[0]), float(sample_rate_hz), int(count), _owned(t), coefficients, n / (2 * math.pi), n,
        np.zeros(n) if err is None else _owned(err), err is not None,
        PHOTOELECTRIC if sp.kind == "photoelectric" else MAGNETIC, float(sp.duty), float(sp.rise_time_s),
        float(sp.low_v), float(sp.high_v), float(sp.amplitude_v_per_hz), float(sp.max_amplitude_v),
        float(sp.harmonic), dropped))

    offset = np.asarray(dc_offset_v, dtype=np.float64)
    if offset.ndim == 0:
        volts = volts + float(offset)
    elif offset.shape == volts.shape:
        volts = volts + offset
    else:
        raise ParameterError(
            f"dc_offset_v must be a number or an array of {volts.size} samples, got {offset.shape}"
        )
    if noise_v > 0:
        rng = np.random.default_rng(seed)
        volts = volts + rng.normal(0.0, noise_v, volts.size)
    out: np.ndarray = volts.astype(np.float32)
    return out


def _owned(a: np.ndarray) -> np.ndarray:
    """``a`` as the compiled kernel takes an array: float64, C-contiguous and writeable (copied only if not)."""
    return np.require(a, np.float64, ["C_CONTIGUOUS", "WRITEABLE"])


def _kernel(function: str, args: tuple[Any, ...]) -> Any:
    """``function`` of :mod:`simulator._encoder_kernel` on ``args``: its copy compiled ahead of time
    (:mod:`simulator._aot`) in the main thread, else numba's JIT of the same source (same numbers).

    The compiled copy holds the GIL while it runs; a thread other than the main one (threads
    synthesising several traces at once) takes the JIT, which releases it.
    """
    if threading.current_thread() is threading.main_thread():
        done, result = _aot.call("encoder", function, args)
        if done:
            return result
    from simulator import _encoder_kernel

    return getattr(_encoder_kernel, function)(*args)


def not_a_knot_spline(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The coefficients of the not-a-knot cubic spline through ``(x, y)``: ``scipy.interpolate.CubicSpline``'s.

    The same arithmetic in the same order as scipy's ``CubicSpline(x, y)`` (1-D ``y``, at least 4
    points; scipy 1.17, ``_cubic.py``): the slopes from the tridiagonal system solved as
    ``scipy.linalg.solve_banded`` solves it (LAPACK ``dgtsv``, here
    :func:`simulator._encoder_kernel.solve_tridiagonal`), then the Hermite coefficients, so the
    coefficients are equal to the bit (``tests/simulator/test_encoder.py`` compares them). Neither
    ``scipy.interpolate`` nor ``scipy.linalg`` is imported: their import was most of a short
    ``iasmon simulate --trace-out``.

    Returns
    -------
    ndarray, shape (4, n - 1), C-contiguous
        ``c[k, i]``: the coefficient of ``(t - x[i]) ** (3 - k)`` on ``[x[i], x[i + 1]]``.

    Raises
    ------
    ParameterError
        The system is singular (as ``solve_banded``'s ``LinAlgError``; not for increasing,
        finite ``x``).
    """
    n = x.size
    dx = np.diff(x)
    slope = np.diff(y) / dx
    band = np.zeros((3, n))  # the tridiagonal system, banded: upper, diagonal, lower
    rhs = np.empty(n)
    band[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    band[0, 2:] = dx[:-1]
    band[-1, :-2] = dx[1:]
    rhs[1:-1] = 3 * (dx[1:] * slope[:-1] + dx[:-1] * slope[1:])
    band[1, 0] = dx[1]
    band[0, 1] = x[2] - x[0]
    d = x[2] - x[0]
    rhs[0] = ((dx[0] + 2 * d) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / d
    band[1, -1] = dx[-2]
    band[-1, -2] = x[-1] - x[-3]
    d = x[-1] - x[-3]
    rhs[-1] = (dx[-1] ** 2 * slope[-2] + (2 * d + dx[-1]) * dx[-2] * slope[-1]) / d
    # solve_banded's gtsv call: du = band[0, 1:], d = band[1], dl = band[2, :-1], all overwritten
    s = rhs
    info = _kernel("solve_tridiagonal", (band[2, :-1].copy(), band[1].copy(), band[0, 1:].copy(), s))
    if info != 0:
        raise ParameterError(f"the angle's spline system is singular (pivot {info})")
    t = (s[:-1] + s[1:] - 2 * slope) / dx
    return np.ascontiguousarray(np.stack((t / dx, (slope - s[:-1]) / dx - t, s[:-1], y[:-1])))


def write_trace(path: str | os.PathLike[str], voltage: np.ndarray, sample_rate_hz: float) -> Path:
    """Write a trace as WAV (float32, rate in the header) or NPZ, by suffix.

    The same samples give the same bytes (no time stamp in the file), so a
    simulated trace uploaded twice is recognised as the same recording.

    Parameters
    ----------
    path : str or path-like
        ``*.wav`` or ``*.npz``.
    voltage : ndarray, shape (n,)
        Samples, V.
    sample_rate_hz : float
        Sample rate, Hz (an integer for WAV, whose header holds whole Hz).

    Returns
    -------
    Path
        The file written.
    """
    p = Path(path)
    v = np.asarray(voltage, dtype=np.float32)
    if v.ndim != 1 or v.size == 0:
        raise ParameterError("voltage must be a non-empty 1-D array")
    suffix = p.suffix.lower()
    if suffix == ".wav":
        rate = round(sample_rate_hz)
        if abs(rate - sample_rate_hz) > 1e-9 * sample_rate_hz or rate <= 0:
            raise ParameterError(
                f"a WAV header holds a whole number of Hz; {sample_rate_hz!r} is not (use .npz)"
            )
        _write_float_wav(p, rate, v)
    elif suffix == ".npz":
        np.savez(p, voltage=v, sample_rate_hz=np.float64(sample_rate_hz))
    else:
        raise ParameterError(f"unknown trace suffix {p.suffix!r}: use .wav or .npz")
    return p


#: The largest data chunk of a plain RIFF file, bytes (its sizes are 32-bit; scipy writes RF64 beyond).
_RIFF_MAX_DATA = 0xFFFFFFFF - 38


def _write_float_wav(path: Path, rate: int, v: np.ndarray) -> None:
    """Write mono float32 samples as WAV: the bytes ``scipy.io.wavfile.write(path, rate, v)`` writes.

    A RIFF header, a ``fmt `` chunk of IEEE float (format 3, with its empty extension), a ``fact``
    chunk with the sample count, the little-endian samples; no PEAK chunk with a timestamp, so the
    same trace gives the same bytes. Written here rather than through scipy.io, whose import is a
    part of a short ``iasmon simulate --trace-out``; a trace beyond 4 GiB (RF64) goes to scipy.
    """
    samples = np.ascontiguousarray(v, dtype="<f4")
    if samples.nbytes > _RIFF_MAX_DATA:
        from scipy.io import wavfile

        wavfile.write(path, rate, v)
        return
    fmt = struct.pack("<HHIIHH", 3, 1, rate, rate * 4, 4, 32) + b"\x00\x00"
    header = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"fact" + struct.pack("<II", 4, samples.size)
    header += b"data" + struct.pack("<I", samples.nbytes)
    with open(path, "wb") as f:
        f.write(b"RIFF" + struct.pack("<I", len(header) + samples.nbytes) + header)
        f.write(samples.data)
