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

import pytest

from diagnostics import Trace, extract, sensor_config
from tests.diagnostics.drift_signals import MIX, check_targets, truth_amplitudes
from tests.diagnostics.floor_signals import absent_level, encoder_floor, encoder_trace
from tests.diagnostics.real_signals import MIX as PICKUP_MIX
from tests.diagnostics.real_signals import PICKUP_V_PER_RAD_S, pickup_trace

ENCODER = sensor_config("driven-encoder")
PICKUP = sensor_config("flywheel-pickup")
FS_LOW = 51200.0
SEEDS = (1, 2, 3)
#: Half the sensitivity of real_signals: 0.62 V peaks at idle, as a weak or distant pickup.
WEAK_PICKUP = 0.5 * PICKUP_V_PER_RAD_S


class TestEncoderAt51k2AgainstTheFloor:
    @pytest.mark.parametrize(("crank_hz", "noise_v"), [(20.0137, 0.1), (31.0, 0.1), (40.0, 0.02)])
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
