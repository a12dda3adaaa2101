"""Pulse detection: hysteresis, glitches, extra and missing pulses on hand-made square waves."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from diagnostics import Trace, detect_pulses, sensor_config

FS = 100000.0


def square(edges_s, widths_s, duration_s, high=5.0, low=0.0):
    """A square wave with pulses starting at ``edges_s`` (linear 4-sample edges)."""
    t = np.arange(int(duration_s * FS)) / FS
    v = np.full(t.size, low)
    for e, w in zip(edges_s, widths_s, strict=False):
        up = np.clip((t - e) * FS / 4 + 0.5, 0, 1)
        down = np.clip((e + w - t) * FS / 4 + 0.5, 0, 1)
        mask = (t > e - 3 / FS) & (t < e + w + 3 / FS)
        v[mask] = np.maximum(v[mask], low + (high - low) * np.minimum(up, down)[mask])
    return v.astype(np.float32)


PERIOD = 1e-3
EDGES = 0.0005 + PERIOD * np.arange(300) + 0.3e-6 * np.sin(np.arange(300))  # sub-sample offsets


def test_subsample_edge_instants():
    v = square(EDGES, [0.5 * PERIOD] * EDGES.size, 0.301)
    p = detect_pulses(Trace(v, FS), sensor_config("driven-encoder"))
    # a 4-sample linear edge crosses 3.5 V at 0.7 of its way up: 0.8 samples after its centre
    assert_allclose(p.times_s, EDGES + 0.8 / FS, atol=1e-9)


def test_hysteresis_ignores_ringing_inside_the_band():
    v = square(EDGES, [0.5 * PERIOD] * EDGES.size, 0.301)
    t = np.arange(v.size) / FS
    ringing = 0.15 * np.sin(2 * np.pi * 20000 * t)  # +-0.15 V: inside the 0.4 V band at 3.5 V
    v2 = np.where(np.abs(v - 3.5) < 1.0, v, v).astype(np.float32)
    v2 = (v + np.where(v > 4.9, -1.4, 0.0) + ringing * (v > 4.9)).astype(np.float32)  # sag to 3.6
    p = detect_pulses(Trace(v2, FS), sensor_config("driven-encoder"))
    assert p.times_s.size == EDGES.size and p.glitches_rejected == 0


def test_extra_pulse_is_removed():
    edges = np.sort(np.concatenate([EDGES, [EDGES[100] + 0.665 * PERIOD]]))
    widths = [0.5 * PERIOD] * edges.size
    k = int(np.flatnonzero(edges > EDGES[100])[0])
    widths[k] = 0.17 * PERIOD  # an extra pulse, wider than a glitch, in the middle of a gap
    v = square(edges, widths, 0.301)
    p = detect_pulses(Trace(v, FS), sensor_config("driven-encoder", glitch_fraction=0.3))
    assert p.extra_removed == 1 and p.pulses_found == EDGES.size + 1
    assert_allclose(p.times_s, EDGES + 0.8 / FS, atol=1e-9)


def test_missing_pulses_are_repaired_by_interpolation():
    """Edges of a steadily slowing shaft (quadratic in pulse number): cubic repair is exact."""
    k = np.arange(300)
    edges = 0.0005 + PERIOD * k + 1e-8 * k**2
    keep = np.ones(edges.size, dtype=bool)
    keep[[50, 120, 121, 200]] = False
    v = square(edges[keep], [0.5 * PERIOD] * int(keep.sum()), 0.302)
    p = detect_pulses(Trace(v, FS), sensor_config("driven-encoder"))
    assert p.pulses_repaired == 4 and p.max_gap_pulses == 2
    assert p.repaired.sum() == 4 and np.all(p.repaired[[50, 120, 121, 200]])
    assert_allclose(p.times_s, edges + 0.8 / FS, atol=1e-9)


def test_long_gap_is_flagged():
    keep = np.ones(EDGES.size, dtype=bool)
    keep[100:110] = False
    v = square(EDGES[keep], [0.5 * PERIOD] * int(keep.sum()), 0.301)
    p = detect_pulses(Trace(v, FS), sensor_config("driven-encoder"))
    assert p.pulses_repaired == 10 and "long-gap" in p.flags
