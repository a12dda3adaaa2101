"""Pickup and encoder voltages of a real test cell, generated independently of the library.

The shaft angle is the closed form of :func:`tests.diagnostics.signals.closed_form_angle`
(steady rotation plus tones), its rate the exact derivative. A variable-reluctance
pickup facing N teeth sees a flux ``Phi0 cos(N theta)``; its voltage is
``-dPhi/dt = Phi0 N theta'(t) sin(N theta)``, evaluated on the sample grid directly
(no interpolation, no simulator code). Interference is added in closed form: mains
hum ``a sin(2 pi f_mains t + p)``, ignition spikes (a decaying ringing
``b exp(-s / tau) sin(2 pi f_ring s)`` starting at each firing angle of the two
cylinders, crank angles 0 and 3 pi mod 4 pi), white noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from diagnostics import Trace, component_frequencies

FS = 102400.0
N_TEETH = 86
#: Pickup sensitivity, V per (rad/s) of shaft speed: 2.5 V peak at 1500 rpm.
PICKUP_V_PER_RAD_S = 2.5 / (2 * np.pi * 25.0)

Tone = tuple[str, float, float]


def _angle_and_rate(t: np.ndarray, shaft_hz: float, tones: Sequence[tuple[float, float, float]]):
    a = 2 * np.pi * shaft_hz * t
    w = np.full(t.shape, 2 * np.pi * shaft_hz)
    for amp, freq, phase in tones:
        a = a + np.deg2rad(amp) / (2 * np.pi * freq) * np.sin(2 * np.pi * freq * t + phase)
        w = w + np.deg2rad(amp) * np.cos(2 * np.pi * freq * t + phase)
    return a, w


def pickup_trace(
    crank_hz: float,
    tones: Sequence[Tone],
    *,
    duration_s: float = 10.0,
    sample_rate_hz: float = FS,
    hum_v: float = 0.0,
    hum_hz: float = 50.0,
    hum_harmonics: Sequence[tuple[int, float]] = (),
    spike_v: float = 0.0,
    spike_offset_rad: float = 0.0,
    noise_v: float = 0.0,
    seed: int = 0,
    v_per_rad_s: float = PICKUP_V_PER_RAD_S,
) -> tuple[Trace, dict[str, float]]:
    """An 86-tooth flywheel pickup on the crankshaft; returns the trace and the true components.

    ``hum_harmonics`` adds (harmonic number, amplitude V) lines of the mains;
    ``v_per_rad_s`` is the pickup's sensitivity, V per rad/s of shaft speed.
    """
    freqs = component_frequencies(crank_hz)
    t = np.arange(round(duration_s * sample_rate_hz)) / sample_rate_hz
    theta, rate = _angle_and_rate(t, crank_hz, [(a, freqs[lab], p) for lab, a, p in tones])
    v = v_per_rad_s * rate * np.sin(N_TEETH * theta)
    if hum_v:
        v += hum_v * np.sin(2 * np.pi * hum_hz * t + 0.4)
    for h, amp in hum_harmonics:
        v += amp * np.sin(2 * np.pi * h * hum_hz * t + 0.4 * h + 1.0)
    if spike_v:
        v += ignition_spikes(t, theta, spike_v, offset_rad=spike_offset_rad)
    if noise_v:
        v += noise_v * np.random.default_rng(seed).standard_normal(t.size)
    truth = dict.fromkeys(freqs, 0.0)
    truth.update({lab: a for lab, a, _ in tones})
    return Trace(v.astype(np.float32), sample_rate_hz), truth


def ignition_spikes(
    t: np.ndarray, theta: np.ndarray, amp_v: float, *, tau_s: float = 30e-6,
    ring_hz: float = 12e3, offset_rad: float = 0.0,
) -> np.ndarray:
    """Ringing spikes starting where the crank angle passes a firing angle (0, 3 pi mod 4 pi).

    ``offset_rad`` shifts the firing angles (0 puts each spike on a tooth edge).
    """
    out = np.zeros(t.size)
    for fire in (offset_rad, 3 * np.pi + offset_rad):
        cycles = np.floor((theta - fire) / (4 * np.pi))
        starts = np.flatnonzero(np.diff(cycles) > 0) + 1
        width = int(10 * tau_s * (1.0 / (t[1] - t[0])))
        for s in starts:
            seg = slice(s, min(t.size, s + width))
            dt = t[seg] - t[s]
            out[seg] += amp_v * np.exp(-dt / tau_s) * np.sin(2 * np.pi * ring_hz * dt)
    return out


#: Crank orders of an engine plus driven-shaft harmonics, as in :data:`signals.MIX`.
MIX: tuple[Tone, ...] = (
    ("0.5x", 120.0, 0.3),
    ("1x", 40.0, 1.1),
    ("2.5x", 10.5, 2.0),
    ("4x", 3.0, 0.9),
    ("5x", 12.0, 0.5),
    ("2fd", 15.0, -0.7),
    ("5fd", 2.0, 2.2),
    ("9fd", 2.0, -2.0),
)
