"""The accuracy floor of a pulse trace: bare threshold crossings and a least-squares tone fit.

Independent of the code under test and of the simulator (numpy only). The traces
are the closed-form ones of :mod:`tests.diagnostics.drift_signals` (a steady mean
angle ``psi = w0 t`` and order-locked tones, ``theta = psi + sum_q A_q / (q w0)
sin(q psi + phi_q)``; encoder edges at the exact instants ``theta`` reaches
``2 pi j / N``), sampled with white noise and quantised by an ADC of ``adc_bits``
over ``0 .. adc_span_v`` V.

The *floor* is what the plainest reading of the same samples achieves:

1. bare crossings: a Schmitt trigger (``level -+ half_band``) and, for each rise, the
   crossing of ``level`` itself linearly interpolated between the two samples around
   it (the last upward crossing of the level before the trigger went high);
2. a least-squares fit of the edge angles ``2 pi k / N`` against the edge instants:
   a line (the mean speed) plus a cosine and a sine at every component's order, the
   present and the absent ones, all at once; the IAS amplitude of order ``q``
   (shaft orders, cycles per revolution) is ``q w |(c_q, s_q)|``.

Its absent components are the timing noise of those crossings projected on the
absent orders - what the chain under test must not exceed by more than its target.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tests.diagnostics.drift_signals import CRANK_RATIO, LABELS, PULSES, OrderTone, SpeedLaw, crank_order, order_trace

#: The driven encoder's trigger (fixed level and hysteresis band), V.
ENCODER_LEVEL_V = 3.5
ENCODER_HALF_BAND_V = 0.2


def quantise(v: np.ndarray, bits: int, span_v: float) -> np.ndarray:
    """``v`` rounded to the steps of an ADC of ``bits`` over ``0 .. span_v`` V (clipped), float32."""
    step = span_v / (2**bits)
    q = np.clip(np.rint(v / step), 0, 2**bits - 1) * step
    return q.astype(np.float32)


def encoder_trace(
    crank_hz: float,
    tones: Sequence[OrderTone],
    *,
    duration_s: float,
    sample_rate_hz: float,
    noise_v: float,
    seed: int,
    adc_bits: int = 12,
    adc_span_v: float = 10.0,
) -> np.ndarray:
    """Driven-encoder voltage (float32) at a steady ``crank_hz``: closed-form edges, noise, ADC."""
    sensor = "driven-encoder"
    law = SpeedLaw("steady", 2 * math.pi * crank_hz / CRANK_RATIO[sensor], duration_s)
    v = order_trace(sensor, law, tones, sample_rate_hz=sample_rate_hz).astype(np.float64)
    v += noise_v * np.random.default_rng(seed).standard_normal(v.size)
    return quantise(v, adc_bits, adc_span_v)


def bare_rises(x: np.ndarray, level: float, half_band: float) -> np.ndarray:
    """Rising crossings of ``level`` (samples, fractional) of a Schmitt trigger ``level -+ half_band``."""
    x = x.astype(np.float64)
    state = np.where(x >= level + half_band, 1, np.where(x <= level - half_band, 0, -1))
    idx = np.where(state >= 0, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)  # the last decided sample at or before each one
    held = state[idx]
    goes_high = np.flatnonzero((held[1:] == 1) & (held[:-1] == 0)) + 1
    up = np.flatnonzero((x[:-1] < level) & (x[1:] >= level))  # upward crossings of the level
    last = np.searchsorted(up, goes_high, side="left") - 1  # the last one before the trigger rose
    j = up[last[last >= 0]]
    out: np.ndarray = j + (level - x[j]) / (x[j + 1] - x[j])
    return out


def shaft_orders(sensor: str) -> dict[str, float]:
    """Every component label's order in cycles per revolution of the sensor's shaft."""
    return {lab: crank_order(lab) * CRANK_RATIO[sensor] for lab in LABELS}


def ls_components(times_s: np.ndarray, pulses_per_rev: int, orders: dict[str, float]) -> dict[str, float]:
    """IAS amplitude (deg/s) of every order from a joint least-squares fit of edge angle on time."""
    k = np.arange(times_s.size, dtype=np.float64)
    angle = 2 * math.pi * k / pulses_per_rev
    t = times_s - times_s.mean()
    w = float(np.polyfit(t, angle, 1)[0])  # mean speed, rad/s: the tones' reference
    labels = list(orders)
    cols = [np.ones_like(t), t]
    for lab in labels:
        ph = orders[lab] * w * t
        cols += [np.cos(ph), np.sin(ph)]
    a = np.stack(cols, axis=1)
    coef = np.linalg.lstsq(a, angle, rcond=None)[0]
    out = {}
    for i, lab in enumerate(labels):
        c, s = coef[2 + 2 * i], coef[3 + 2 * i]
        out[lab] = math.degrees(orders[lab] * w * math.hypot(c, s))
    return out


def absent_level(components: dict[str, float], truth: dict[str, float]) -> float:
    """RMS of the components the signal does not contain, deg/s."""
    vals = [components[lab] for lab, v in truth.items() if v == 0]
    return float(np.sqrt(np.mean(np.square(vals))))


def encoder_floor(x: np.ndarray, sample_rate_hz: float) -> dict[str, float]:
    """The floor's components of a driven-encoder trace (bare crossings + least squares), deg/s."""
    rises = bare_rises(x, ENCODER_LEVEL_V, ENCODER_HALF_BAND_V) / sample_rate_hz
    sensor = "driven-encoder"
    return ls_components(rises, PULSES[sensor], shaft_orders(sensor))
