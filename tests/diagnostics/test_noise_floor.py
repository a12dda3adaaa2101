"""Accuracy at the noise floor: the 51.2 kHz encoder against bare crossings, hum on an engine order.

Truth, two tiers:

- the **floor** of :mod:`tests.diagnostics.floor_signals`: the same samples read by a
  bare Schmitt trigger with linearly interpolated crossings and a joint least-squares
  fit of edge angle on time at every component's order (present and absent). The
  traces are the closed-form ones of :mod:`tests.diagnostics.drift_signals` (exact
  edge instants of a known angle), with white noise and a 12-bit ADC over 0-10 V.
  Target: the chain's absent components (RMS over the 13 absent labels, pooled over
  three seeds) at most 1.1 x the floor's on the same traces.
- the **closed-form pickup** of :mod:`tests.diagnostics.real_signals` (Faraday's law
  on a known angle, 4x = 3.0 deg/s) with mains hum of known amplitude added to the
  voltage: at idle (12.5 Hz crank) 50 Hz is exactly 4x, at 15 Hz 60 Hz is. Target:
  4x within 3 % and no ``mains-interference`` flag once the comb removed the hum;
  the flag kept where it cannot be removed (a mains harmonic close to the tooth band,
  where the comb passes a share of it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics import Trace, extract, sensor_config
from diagnostics.hysteresis import edges_fixed
from diagnostics.pulses import detect_pulses
from diagnostics.step_instants import equalise_phases
from tests.diagnostics.drift_signals import (
    CRANK_RATIO,
    MIX,
    PULSES,
    SpeedLaw,
    check_targets,
    encoder_edges,
    truth_amplitudes,
)
from tests.diagnostics.floor_signals import (
    ENCODER_HALF_BAND_V,
    ENCODER_LEVEL_V,
    absent_level,
    encoder_floor,
    encoder_trace,
    ls_components,
    shaft_orders,
)
from tests.diagnostics.real_signals import MIX as PICKUP_MIX
from tests.diagnostics.real_signals import PICKUP_V_PER_RAD_S, pickup_trace

ENCODER = sensor_config("driven-encoder")
PICKUP = sensor_config("flywheel-pickup")
FS_LOW = 51200.0
SEEDS = (1, 2, 3)
#: Half the sensitivity of real_signals: 0.62 V peaks at idle, as a weak or distant pickup.
WEAK_PICKUP = 0.5 * PICKUP_V_PER_RAD_S


class TestEncoderAt51k2AgainstTheFloor:
    @pytest.mark.parametrize(("crank_hz", "noise_v"), [(20.0137, 0.1), (20.0137, 0.2), (31.0, 0.1), (40.0, 0.02)])
    def test_absent_components_within_1p1_of_the_floor(self, crank_hz, noise_v):
        truth = truth_amplitudes(MIX)
        ours, floor = [], []
        for seed in SEEDS:
            x = encoder_trace(crank_hz, MIX, duration_s=20.0, sample_rate_hz=FS_LOW, noise_v=noise_v, seed=seed)
            comps = extract(Trace(x, FS_LOW), ENCODER).components
            err = check_targets(comps, truth)
            assert err["strong"] < 0.01 and err["weak"] < 0.05, (seed, err)
            ours += [comps[k] for k, v in truth.items() if v == 0]
            floor += [encoder_floor(x, FS_LOW)[k] for k, v in truth.items() if v == 0]
        level = absent_level(dict(enumerate(ours)), dict.fromkeys(range(len(ours)), 0.0))
        bare = absent_level(dict(enumerate(floor)), dict.fromkeys(range(len(floor)), 0.0))
        assert level <= 1.1 * bare, (level, bare)


def _nearest_index(estimates: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Index of the nearest of the (increasing) ``truth`` instants to each estimate."""
    i = np.clip(np.searchsorted(truth, estimates), 1, truth.size - 1)
    out: np.ndarray = np.where(np.abs(truth[i - 1] - estimates) < np.abs(truth[i] - estimates), i - 1, i)
    return out


def _nearest(estimates: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``estimates`` less the nearest of the (increasing) ``truth`` instants."""
    out: np.ndarray = estimates - truth[_nearest_index(estimates, truth)]
    return out


class TestEdgeTimingAt51k2:
    """The 51.2 kHz encoder's edge instants against the closed-form ones (not the components).

    A systematic error between the rising and the falling edge (once put at 0.053 samples RMS)
    would beat into the pair's instants; measured against the exact edges of the generator,
    there is none. Nor are the pulse instants' errors correlated from pulse to pulse beyond
    the bent-path term: the chain reads them as it reads white timing noise of their RMS.
    What set the 0.2 V case (1.11 x the floor before) was their RMS, that of equalised linear
    crossings (0.058 samples per edge); each edge's centre is now fitted from its own samples
    first (0.043, the one ramp sample's noise).
    """

    CRANK_HZ = 20.0137

    def _edges(self, duration_s: float, duty: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
        sensor = "driven-encoder"
        law = SpeedLaw("steady", 2 * math.pi * self.CRANK_HZ / CRANK_RATIO[sensor], duration_s)
        te, is_rise = encoder_edges(law, MIX, CRANK_RATIO[sensor], PULSES[sensor], duty=duty)
        return te[is_rise] * FS_LOW, te[~is_rise] * FS_LOW

    def test_equalised_rise_and_fall_have_no_relative_bias(self):
        """0.02 V of noise: each equalised edge is off by 0.006 samples RMS (measured), the
        rise-minus-fall difference by sqrt(2) times that (independent errors, nothing
        systematic), and the hole's own duration, which the speed tones change by 1.2 samples
        RMS, is read to that difference."""
        x = encoder_trace(self.CRANK_HZ, MIX, duration_s=20.0, sample_rate_hz=FS_LOW, noise_v=0.02, seed=1)
        true_rise, true_fall = self._edges(20.0)
        rises, falls = edges_fixed(x, ENCODER_LEVEL_V, ENCODER_HALF_BAND_V)
        assert np.isfinite(falls[:-1]).all()
        rise_eq, fall_eq = equalise_phases(rises[:-1]), equalise_phases(falls[:-1])
        assert rise_eq is not None and fall_eq is not None
        e_rise, e_fall = _nearest(rise_eq, true_rise), _nearest(fall_eq, true_fall)
        # the trigger's convention: the 3.5 V crossing, 0.2 samples after (rise) or before (fall) the centre
        e_rise -= np.median(e_rise)
        e_fall -= np.median(e_fall)
        per_edge = math.hypot(float(np.std(e_rise)), float(np.std(e_fall)))
        diff = e_fall - e_rise
        assert float(np.std(e_rise)) < 0.01 and float(np.std(e_fall)) < 0.01
        assert float(np.std(diff)) < 1.2 * per_edge  # no systematic part beside the noise
        assert float(np.std(diff)) < 0.015
        # by true sub-sample phase of the rise: the difference's mean in every eighth of a sample
        phase = np.floor(8 * (true_rise[: diff.size] % 1.0)).astype(int)
        bias = [abs(float(np.mean(diff[phase == b]))) for b in range(8)]
        assert max(bias) < 0.003, bias
        high = fall_eq - rise_eq
        true_high = (true_fall - true_rise)[: high.size]
        assert float(np.std(true_high)) > 1.0  # the hole's duration does change, by 1.2 samples RMS
        assert float(np.std((high - np.median(high)) - (true_high - np.median(true_high)))) < 0.015

    def test_pulse_instants_are_white_at_the_ramp_samples_noise(self):
        """0.2 V of noise: each pulse's instant against the instant the closed-form angle reaches
        the middle of its hole (a quarter pitch after the rise, duty 0.5). The pair of fitted
        edges reads 0.032 samples RMS (measured; 0.041 / sqrt(2) and the bent-path term),
        before 0.044 (the pair of equalised linear crossings). The only correlation between
        neighbours is the bent-path term's, ``x - c (x[k+1] - 2 x[k] + x[k-1])`` with
        ``c = d^2 / 8`` (duty d = 1/2 pulse): lag 1 ``-2c (1 + 2c) / ((1 + 2c)^2 + 2 c^2)``
        = -0.058, lags 2 and 3 ``c^2``-small."""
        sensor = "driven-encoder"
        law = SpeedLaw("steady", 2 * math.pi * self.CRANK_HZ / CRANK_RATIO[sensor], 20.0)
        te, is_rise = encoder_edges(law, MIX, CRANK_RATIO[sensor], PULSES[sensor], duty=0.25)
        true_rise, true_middle = te[is_rise] * FS_LOW, te[~is_rise] * FS_LOW
        c = 0.5**2 / 8.0
        lag1 = -2 * c * (1 + 2 * c) / ((1 + 2 * c) ** 2 + 2 * c * c)
        for seed in SEEDS:
            x = encoder_trace(self.CRANK_HZ, MIX, duration_s=20.0, sample_rate_hz=FS_LOW, noise_v=0.2, seed=seed)
            times = detect_pulses(Trace(x, FS_LOW), ENCODER).times_s * FS_LOW
            # each pulse's hole: the true rise nearest its instant once the convention's offset is out
            k = _nearest_index(times - np.median(_nearest(times, true_rise)), true_rise)
            assert k.max() < true_middle.size and np.all(np.diff(k) == 1)
            err = times - true_middle[k]
            err -= np.median(err)
            assert float(np.std(err)) < 0.036, float(np.std(err))
            e = err - err.mean()
            r = [float(np.dot(e[:-m], e[m:]) / np.dot(e, e)) for m in (1, 2, 3)]
            assert abs(r[0] - lag1) < 0.03 and abs(r[1]) < 0.03 and abs(r[2]) < 0.03, r

    def test_pulse_instants_are_below_the_floor_at_the_absent_orders(self):
        """0.2 V of noise, three seeds pooled: the chain's pulse instants, read by the floor's own
        least-squares fit, give 0.49 x the floor's absent components (measured; 0.69 with the
        equalised linear crossings); the chain's components, read from the same instants, 0.68 x
        (the Hann-weighted tone fit's noise gain is sqrt(1.5) a rectangular fit's)."""
        truth = truth_amplitudes(MIX)
        orders = shaft_orders("driven-encoder")
        ours, floor = [], []
        for seed in SEEDS:
            x = encoder_trace(self.CRANK_HZ, MIX, duration_s=20.0, sample_rate_hz=FS_LOW, noise_v=0.2, seed=seed)
            times = detect_pulses(Trace(x, FS_LOW), ENCODER).times_s
            fitted = ls_components(times, PULSES["driven-encoder"], orders)
            ours += [fitted[k] for k, v in truth.items() if v == 0]
            floor += [encoder_floor(x, FS_LOW)[k] for k, v in truth.items() if v == 0]
        level = float(np.sqrt(np.mean(np.square(ours))))
        bare = float(np.sqrt(np.mean(np.square(floor))))
        assert level <= 0.6 * bare, (level, bare)


class TestHumOnAnEngineOrder:
    @pytest.mark.parametrize(("crank_hz", "mains_hz"), [(12.5, 50.0), (15.0, 60.0)])
    @pytest.mark.parametrize("noise_v", [0.002, 0.01])
    def test_hum_on_4x_is_removed(self, crank_hz, mains_hz, noise_v):
        """Before: 4x read 4.68 for 3.0 at 12.5 Hz with 0.01 V of noise, flagged: 4 % of the
        edges kept the trigger's hum-shifted instant (the comb's root search hopped)."""
        assert mains_hz == 4 * crank_hz
        trace, truth = pickup_trace(crank_hz, PICKUP_MIX, duration_s=10.0, hum_v=0.1, hum_hz=mains_hz,
                                    noise_v=noise_v, v_per_rad_s=WEAK_PICKUP)
        r = extract(trace, PICKUP)
        assert abs(r.components["4x"] / truth["4x"] - 1) < 0.03, r.components["4x"]
        assert "mains-interference" not in r.quality.flags

    def test_hum_near_the_tooth_band_stays_flagged(self):
        """The comb passes a 250 Hz line at 1075 teeth/s by 2 % (its residual grows as
        ``(pi f / f_tooth)^4``): 0.1 V leaves > 0.1 deg/s, which is flagged."""
        trace, _ = pickup_trace(12.5, PICKUP_MIX, duration_s=10.0, hum_v=0.1, hum_hz=50.0,
                                hum_harmonics=((5, 0.1),), noise_v=0.01, v_per_rad_s=WEAK_PICKUP)
        r = extract(trace, PICKUP)
        assert "mains-interference" in r.quality.flags
        assert abs(r.components["4x"] / 3.0 - 1) < 0.03  # the 50 Hz line itself is still removed
