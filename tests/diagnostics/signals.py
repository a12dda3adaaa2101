"""Traces of known content for the extraction tests.

The true shaft angle is known in closed form: a steady rotation plus tones,

    theta(t) = 2 pi f_shaft t + sum_i (A_i / (2 pi f_i)) sin(2 pi f_i t + p_i),

so the true IAS is ``360 f_shaft + sum_i A_i cos(2 pi f_i t + p_i)`` deg/s (A_i in
deg/s). The voltage is synthesised by :func:`simulator.encoder.synthesize_trace`
from that angle on a 10 kHz grid.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from diagnostics import Trace, component_frequencies
from simulator.encoder import synthesize_trace

FS = 102400.0
CRANK_RATIO = {"driven-encoder": 47.0 / 22.0, "flywheel-pickup": 1.0}

Tone = tuple[str, float, float]  # component label, amplitude deg/s, phase rad


def closed_form_angle(t: np.ndarray, shaft_hz: float, tones: Sequence[tuple[float, float, float]]):
    """Angle (rad) of a steady rotation plus tones given as (amplitude deg/s, Hz, phase)."""
    a = 2 * np.pi * shaft_hz * t
    for amp, freq, phase in tones:
        a = a + np.deg2rad(amp) / (2 * np.pi * freq) * np.sin(2 * np.pi * freq * t + phase)
    return a


def component_trace(
    sensor: str,
    crank_hz: float,
    tones: Sequence[Tone],
    *,
    duration_s: float = 40.0,
    start_angle_rad: float = 0.0,
    **synth,
) -> tuple[Trace, dict[str, float]]:
    """A trace whose sensor-shaft IAS carries the given components; returns it and the truth."""
    freqs = component_frequencies(crank_hz)
    shaft_hz = crank_hz / CRANK_RATIO[sensor]
    t = np.arange(0.0, duration_s + 1e-9, 1e-4)
    angle = start_angle_rad + closed_form_angle(
        t, shaft_hz, [(a, freqs[lab], p) for lab, a, p in tones]
    )
    volts = synthesize_trace(t, angle, sensor, sample_rate_hz=FS, **synth)
    truth = dict.fromkeys(freqs, 0.0)
    truth.update({lab: a for lab, a, _ in tones})
    return Trace(volts, FS), truth


#: A representative mix: strong 0.5x and 1x, mid 5x and 2fd, the weak 2 deg/s 5fd.
MIX: tuple[Tone, ...] = (
    ("0.5x", 120.0, 0.3),
    ("1x", 40.0, 1.1),
    ("2.5x", 10.0, 2.0),
    ("5x", 12.0, 0.5),
    ("2fd", 15.0, -0.7),
    ("5fd", 2.0, 2.2),
    ("9fd", 2.0, -2.0),
)


def check_targets(components: dict[str, float], truth: dict[str, float]) -> dict[str, float]:
    """Worst relative errors per target class and the largest absent component."""
    strong = [abs(components[k] / v - 1) for k, v in truth.items() if v >= 10]
    weak = [abs(components[k] / v - 1) for k, v in truth.items() if 0 < v < 10]
    absent = [components[k] for k, v in truth.items() if v == 0]
    return {
        "strong": max(strong, default=0.0),
        "weak": max(weak, default=0.0),
        "absent": max(absent, default=0.0),
    }
