"""Traces of a drifting or ramping speed carrying order-locked tones, in closed form (issue 10).

Independent of the code under test and of the simulator: numpy only.

Truth
-----
The *mean angle* ``psi(t)`` of the sensor shaft follows a closed-form speed law
(:class:`SpeedLaw`: steady, sinusoidal drift, linear drift, linear ramp of
crank speed, ramp down to a stop). A component of order ``q`` (cycles per
sensor-shaft revolution) and amplitude ``A`` (deg/s) is the IAS term
``A cos(q psi + phi)``; the true shaft angle is

    theta(t) = psi(t) + sum_q (A_q(t) / (q psi'(t))) sin(q psi(t) + phi_q)     (A in rad/s),

so the IAS ``theta'(t) = psi' + sum_q A_q cos(q psi + phi_q) + sum_q (A_q / (q psi'))' sin(...)``.
The last term is the slow change of the angle amplitude, below 1e-4 of ``A_q``
for the laws here; the order amplitude is ``A_q`` (``A_q(t)`` when the amplitude
scales with speed: ``A_q(t) = A_q0 * (psi'(t) / psi'_ref) ** power``, power 0 or 1).

Voltages
--------
- photoelectric encoder (60 holes): the edges are the exact instants where
  ``theta`` reaches ``2 pi j / N`` (rise) and ``2 pi (j + duty) / N`` (fall),
  found by Newton's method on the closed form; the voltage ramps linearly
  over ``rise_time_s`` centred on each edge between 0.05 and 5 V.
- magnetic pickup (86 teeth): ``v = a(t) (sin(2 pi u) + 0.15 sin(4 pi u))``, ``u = N theta / 2 pi``,
  ``a = 0.1 V/Hz`` times the shaft speed: it rises through zero at every tooth angle exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

GEAR = 22.0 / 47.0
CRANK_RATIO = {"driven-encoder": 47.0 / 22.0, "flywheel-pickup": 1.0}
PULSES = {"driven-encoder": 60, "flywheel-pickup": 86}
LABELS = tuple(f"{k / 2:g}x" for k in range(1, 11)) + tuple(f"{n}fd" for n in range(1, 11))


def crank_order(label: str) -> float:
    """Crank order of a component label (0.5x -> 0.5, 1fd -> 22/47)."""
    if label.endswith("fd"):
        return int(label[:-2]) * GEAR
    return float(label[:-1])


@dataclass(frozen=True)
class SpeedLaw:
    """Mean speed of the sensor shaft against time, in closed form.

    ``kind``: ``"steady"``; ``"sine"`` (``w0 (1 + rel sin(2 pi t / period + phase))``);
    ``"linear"`` (``w0 (1 + rel (2 t / T - 1))``, i.e. -rel to +rel over ``T``);
    ``"ramp"`` (``w0 + (w1 - w0) t / T``); ``"stop"`` (``w0 (1 - t / T)`` until ``T``, then 0).
    ``w0``, ``w1`` in rad/s of the sensor shaft.
    """

    kind: str
    w0: float
    duration_s: float
    rel: float = 0.0
    period_s: float = 1.0
    phase: float = 0.0
    w1: float = 0.0

    def angle(self, t: np.ndarray) -> np.ndarray:
        """psi(t), rad."""
        w0, big_t = self.w0, self.duration_s
        if self.kind == "steady":
            return w0 * t
        if self.kind == "sine":
            om = 2 * math.pi / self.period_s
            return w0 * (t - self.rel / om * (np.cos(om * t + self.phase) - math.cos(self.phase)))
        if self.kind == "linear":
            return w0 * (t + self.rel * (t * t / big_t - t))
        if self.kind == "ramp":
            return w0 * t + 0.5 * (self.w1 - w0) * t * t / big_t
        if self.kind == "stop":
            tc = np.minimum(t, big_t)
            return w0 * (tc - 0.5 * tc * tc / big_t)
        raise ValueError(self.kind)

    def speed(self, t: np.ndarray) -> np.ndarray:
        """psi'(t), rad/s."""
        w0, big_t = self.w0, self.duration_s
        if self.kind == "steady":
            return np.full(np.shape(t), w0)
        if self.kind == "sine":
            return w0 * (1 + self.rel * np.sin(2 * math.pi / self.period_s * t + self.phase))
        if self.kind == "linear":
            return w0 * (1 + self.rel * (2 * t / big_t - 1))
        if self.kind == "ramp":
            return w0 + (self.w1 - w0) * t / big_t
        if self.kind == "stop":
            return np.where(t < big_t, w0 * (1 - t / big_t), 0.0)
        raise ValueError(self.kind)


@dataclass(frozen=True)
class OrderTone:
    """One order-locked component: label, amplitude deg/s (at ``w_ref``), phase rad, power of speed."""

    label: str
    amp_deg_s: float
    phase: float = 0.0
    power: int = 0


def _theta(t: np.ndarray, law: SpeedLaw, tones: Sequence[OrderTone], crank_ratio: float,
           w_ref: float) -> tuple[np.ndarray, np.ndarray]:
    """theta(t) (rad) and an approximation of theta'(t) (rad/s, for Newton steps)."""
    psi = law.angle(t)
    w = law.speed(t)
    theta = psi.copy()
    rate = w.copy()
    for tone in tones:
        q = crank_order(tone.label) * crank_ratio
        a = math.radians(tone.amp_deg_s)
        if tone.power == 0:
            ang_amp = a / (q * np.maximum(w, 1e-9))
        else:  # amplitude proportional to speed: angle amplitude constant
            ang_amp = np.full(np.shape(t), a / (q * w_ref))
        arg = q * psi + tone.phase
        theta += ang_amp * np.sin(arg)
        rate += ang_amp * q * w * np.cos(arg)
    return theta, rate


def encoder_edges(law: SpeedLaw, tones: Sequence[OrderTone], crank_ratio: float, pulses: int,
                  *, duty: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Exact edge instants (s) of an encoder of ``pulses`` holes, in time order, and which are rises.

    A rise where ``theta`` reaches ``2 pi j / N``, a fall at ``2 pi (j + duty) / N``: Newton's
    method on the closed form, started from a coarse interpolation.
    """
    coarse = np.arange(0.0, law.duration_s + 1e-3, 1e-4)
    th_c, _ = _theta(coarse, law, tones, crank_ratio, law.w0)
    th_c = np.maximum.accumulate(th_c)
    n = pulses
    j = np.arange(math.ceil(th_c[0] * n / (2 * math.pi)), math.floor(th_c[-1] * n / (2 * math.pi)))
    targets = np.concatenate([2 * math.pi * j / n, 2 * math.pi * (j + duty) / n])
    is_rise = np.concatenate([np.ones(j.size, bool), np.zeros(j.size, bool)])
    keep = targets < th_c[-1]
    targets, is_rise = targets[keep], is_rise[keep]
    te = np.interp(targets, th_c, coarse)
    for _ in range(6):
        th, rate = _theta(te, law, tones, crank_ratio, law.w0)
        te = te - (th - targets) / rate
    order = np.argsort(te)
    return te[order], is_rise[order]


def order_trace(
    sensor: str,
    law: SpeedLaw,
    tones: Sequence[OrderTone],
    *,
    sample_rate_hz: float = 102400.0,
    noise_v: float = 0.0,
    seed: int = 0,
    rise_time_s: float = 20e-6,
    duty: float = 0.5,
) -> np.ndarray:
    """Voltage (float32) of ``sensor`` over ``law.duration_s`` s for the mean speed law and tones."""
    ratio = CRANK_RATIO[sensor]
    n = PULSES[sensor]
    w_ref = law.w0
    count = math.floor(law.duration_s * sample_rate_hz)
    ts = np.arange(count) / sample_rate_hz
    rng = np.random.default_rng(seed)
    if sensor == "flywheel-pickup":
        theta, _ = _theta(ts, law, tones, ratio, w_ref)
        u = theta * (n / (2 * math.pi))
        amp = 0.1 * law.speed(ts) / (2 * math.pi)
        v = amp * (np.sin(2 * math.pi * u) + 0.15 * np.sin(4 * math.pi * u))
    else:
        te, is_rise = encoder_edges(law, tones, ratio, n, duty=duty)
        idx = np.searchsorted(te, ts)
        prev_t = np.where(idx > 0, te[np.maximum(idx - 1, 0)], -np.inf)
        next_t = np.where(idx < te.size, te[np.minimum(idx, te.size - 1)], np.inf)
        # high after a rise (and before the first edge if that one is a fall)
        high = np.where(idx > 0, is_rise[np.maximum(idx - 1, 0)], not is_rise[0])
        dist = np.minimum(ts - prev_t, next_t - ts)
        level = np.clip(0.5 + np.where(high, dist, -dist) / rise_time_s, 0.0, 1.0)
        v = 0.05 + 4.95 * level
    if noise_v:
        v = v + noise_v * rng.standard_normal(v.size)
    return v.astype(np.float32)


def truth_amplitudes(tones: Sequence[OrderTone]) -> dict[str, float]:
    """Every label's true amplitude at the reference speed (0 for absent ones), deg/s."""
    out = dict.fromkeys(LABELS, 0.0)
    out.update({t.label: t.amp_deg_s for t in tones})
    return out


def true_speed_stats(law: SpeedLaw, crank_ratio: float, start_s: float = 0.0,
                     end_s: float | None = None) -> dict[str, float]:
    """Mean (over the whole record), and over ``[start_s, end_s]`` the min, max (crank Hz),
    drift (line's change over the span) and wander (RMS about the line), relative to the mean."""
    end = law.duration_s if end_s is None else end_s
    t = np.linspace(start_s, end, 200001)
    hz = law.speed(t) * crank_ratio / (2 * math.pi)
    mean = float((law.angle(np.array([law.duration_s]))[0] - law.angle(np.array([0.0]))[0])
                 / law.duration_s * crank_ratio / (2 * math.pi))
    slope, icpt = np.polyfit(t, hz, 1)
    resid = hz - (slope * t + icpt)
    return {
        "mean_hz": mean,
        "min_hz": float(hz.min()),
        "max_hz": float(hz.max()),
        "drift": float(slope * (end - start_s) / mean),
        "wander_rms": float(np.sqrt(np.mean(resid**2)) / mean),
    }


#: A representative mix, as in ``signals.MIX``: strong 0.5x and 1x, mid 2.5x, 5x and 2fd, weak 5fd, 9fd.
MIX: tuple[OrderTone, ...] = (
    OrderTone("0.5x", 120.0, 0.3),
    OrderTone("1x", 40.0, 1.1),
    OrderTone("2.5x", 10.0, 2.0),
    OrderTone("5x", 12.0, 0.5),
    OrderTone("2fd", 15.0, -0.7),
    OrderTone("5fd", 2.0, 2.2),
    OrderTone("9fd", 2.0, -2.0),
)


def check_targets(components: dict[str, float], truth: dict[str, float]) -> dict[str, float]:
    """Worst relative errors per target class (>= 10, 2-10 deg/s) and the largest absent component."""
    strong = [abs(components[k] / v - 1) for k, v in truth.items() if v >= 10]
    weak = [abs(components[k] / v - 1) for k, v in truth.items() if 0 < v < 10]
    absent = [components[k] for k, v in truth.items() if v == 0]
    return {"strong": max(strong, default=0.0), "weak": max(weak, default=0.0),
            "absent": max(absent, default=0.0)}
