"""The sensor synthesis as numpy array expressions: the reference of the compiled pass.

This is ``simulator.encoder.synthesize_trace`` as it was written before the
compiled pass (:mod:`simulator._encoder_kernel`) replaced it, without the
argument checks: ``tests/simulator/test_encoder_kernel.py`` holds the compiled
pass to it sample for sample, and ``benchmarks/bench_baseline.py`` runs a
baseline through it as the former chain, to measure the speed-up in the same run.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from simulator.encoder import EncoderSpec, encoder_spec

__all__ = ["reference_trace"]


def _tooth_phase(u, n, error_pulses):
    k = np.floor(u)
    if error_pulses is None:
        return k, u - k, np.ones_like(u)

    def err(m):
        return error_pulses[np.mod(m, n).astype(np.int64)]

    phase = u - k - err(k)
    nxt = u - (k + 1) - err(k + 1)
    prv = u - (k - 1) - err(k - 1)
    after_next = nxt >= 0
    before = phase < 0
    k_out = np.where(after_next, k + 1, np.where(before, k - 1, k))
    phase_out = np.where(after_next, nxt, np.where(before, prv, phase))
    pitch = 1.0 + err(k_out + 1) - err(k_out)
    return k_out, phase_out, pitch


def reference_trace(t, a, spec: EncoderSpec | str, *, sample_rate_hz=102400.0, noise_v=0.0, dc_offset_v=0.0,
                    geometric_error_rad=None, dropped_pulses=(), seed=None):
    """The former numpy synthesis (no argument checks); the arguments of ``synthesize_trace``."""
    sp = encoder_spec(spec)
    t = np.asarray(t, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    n = sp.pulses_per_rev
    err = None if geometric_error_rad is None else geometric_error_rad * (n / (2 * math.pi))
    count = math.floor((t[-1] - t[0]) * sample_rate_hz) + 1
    ts = t[0] + np.arange(count) / sample_rate_hz
    spline = CubicSpline(t, a)
    u = spline(ts) * (n / (2 * math.pi))
    k, phase, pitch = _tooth_phase(u, n, err)
    rate = spline(ts, 1) * (n / (2 * math.pi))
    dropped = np.asarray(sorted(set(int(p) for p in dropped_pulses)), dtype=np.float64)
    is_dropped = None
    if dropped.size:
        first_edge = k[0] + 1
        nearer_next = (phase >= sp.duty) & (pitch - phase < phase - sp.duty)
        is_dropped = np.isin(k + nearer_next - first_edge, dropped)
    if sp.kind == "photoelectric":
        dist = np.minimum(phase, sp.duty - phase)
        outside = phase >= sp.duty
        dist = np.where(outside, -np.minimum(phase - sp.duty, pitch - phase), dist)
        dist_s = dist / np.maximum(rate, 1e-12)
        if sp.rise_time_s > 0:
            level = np.clip(0.5 + dist_s / sp.rise_time_s, 0.0, 1.0)
        else:
            level = (dist_s >= 0).astype(np.float64)
        if is_dropped is not None:
            level = np.where(is_dropped, 0.0, level)
        volts = sp.low_v + (sp.high_v - sp.low_v) * level
    else:
        shaft_hz = np.abs(rate) / n
        amp = np.minimum(sp.amplitude_v_per_hz * shaft_hz, sp.max_amplitude_v)
        cyc = phase / pitch
        wave = np.sin(2 * math.pi * cyc) + sp.harmonic * np.sin(4 * math.pi * cyc)
        volts = amp * wave / (1.0 + 2.0 * sp.harmonic)
        if is_dropped is not None:
            volts = np.where(is_dropped, 0.05 * volts, volts)
    volts = volts + np.asarray(dc_offset_v, dtype=np.float64)
    if noise_v > 0:
        volts = volts + np.random.default_rng(seed).normal(0.0, noise_v, volts.size)
    return volts.astype(np.float32)
