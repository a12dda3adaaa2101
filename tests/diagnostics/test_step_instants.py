"""Edge instants from the area under the step (diagnostics.step_instants), and 51.2 kHz targets.

Truth: edges placed at known instants (hand-made ramps here; exact crossing instants of the
closed-form angle in :mod:`tests.diagnostics.drift_signals` for the full chain).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics import Trace, extract, sensor_config
from diagnostics.hysteresis import edges_fixed
from diagnostics.step_instants import EQUALISE_MIN_EDGES, edge_duration, equalise_phases, refine_rises
from tests.diagnostics.drift_signals import CRANK_RATIO, MIX, SpeedLaw, check_targets, order_trace, truth_amplitudes


def _ramps(centres: np.ndarray, tau: float, n: int) -> np.ndarray:
    """0.05 -> 5 V pulses 20 samples wide, linear edges of ``tau`` samples centred on ``centres``."""
    k = np.arange(n, dtype=np.float64)
    v = np.zeros(n)
    for c in centres:
        up = np.clip(0.5 + (k - c) / tau, 0.0, 1.0)
        down = np.clip(0.5 + (c + 20.0 - k) / tau, 0.0, 1.0)
        v = np.maximum(v, np.minimum(up, down))
    return 0.05 + 4.95 * v


def _many_ramps(centres: np.ndarray, tau: float, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """As :func:`_ramps` for many pulses at once (each pulse's window written on its own)."""
    n = int(centres[-1]) + 60
    v = np.zeros(n)
    idx = np.floor(centres).astype(np.int64)[:, None] + np.arange(-6, 28)[None, :]
    k = idx.astype(np.float64)
    up = np.clip(0.5 + (k - centres[:, None]) / tau, 0.0, 1.0)
    down = np.clip(0.5 + (centres[:, None] + 20.0 - k) / tau, 0.0, 1.0)
    v[idx] = np.minimum(up, down)
    return 0.05 + 4.95 * v + noise * np.random.default_rng(seed).standard_normal(n)


class TestEqualisedPhases:
    """Linear crossings with their bias undone by their own phase distribution, rise and fall averaged."""

    @pytest.mark.parametrize(("noise", "rms_max"), [(0.0, 0.003), (0.1, 0.025)])
    def test_short_edges_at_spread_phases(self, noise, rms_max):
        """1.024-sample edges (20 us at 51.2 kHz) at phases spread by an irrational pitch:
        linear interpolation is off by 0.06 samples RMS; with 0.1 V of noise (0.022 samples
        RMS on each linear crossing) the pair of equalised edges reads 0.022 (measured)."""
        centres = 30.0 + (45.0 + (math.sqrt(5.0) - 1.0) / 2.0) * np.arange(4000)
        x = _many_ramps(centres, 1.024, noise, seed=4)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        err = refine_rises(x, rises, falls) - centres
        err -= np.mean(err)
        assert np.std(err) < rms_max
        assert np.std(rises - centres) > 2.5 * np.std(err)

    def test_phases_locked_to_the_clock_are_left_alone(self):
        """Three phases only (a pulse rate locked to the sampling clock): no map is formed."""
        centres = 30.0 + (45.0 + 1.0 / 3.0) * np.arange(3000) + 0.2
        x = _many_ramps(centres, 1.024, 0.02, seed=5)
        rises, _ = edges_fixed(x, 3.5, 0.2)
        assert rises.size >= EQUALISE_MIN_EDGES
        assert equalise_phases(rises) is None

    def test_too_few_edges_are_left_alone(self):
        assert equalise_phases(np.arange(100) * 45.3 + 0.1) is None


class TestRefineRises:
    @pytest.mark.parametrize(("tau", "half", "rms_max", "gain_min"), [(1.024, None, 0.01, 10.0), (2.048, 3, 0.01, 2.0)])
    def test_short_linear_edges(self, tau, half, rms_max, gain_min):
        """20 us edges at 51.2 kHz (1.024 samples) and 102.4 kHz (2.048): RMS error in samples."""
        rng = np.random.default_rng(0)
        centres = 30.0 + 45.0 * np.arange(400) + rng.uniform(0, 1, 400)
        x = _ramps(centres, tau, int(centres[-1]) + 60)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        crossing = centres + (3.45 / 4.95 - 0.5) * tau  # where the ramp passes 3.5 V
        linear = np.std(rises - crossing)
        refined = refine_rises(x, rises, falls, half=half) - crossing
        assert np.std(refined) < rms_max
        assert linear > gain_min * np.std(refined)

    @pytest.mark.parametrize("tau", [0.5, 1.024, 1.5, 2.048, 3.0])
    def test_edge_duration(self, tau):
        rng = np.random.default_rng(1)
        centres = 30.0 + 45.0 * np.arange(400) + rng.uniform(0, 1, 400)
        x = _ramps(centres, tau, int(centres[-1]) + 60)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        assert abs(edge_duration(x, rises, falls) / tau - 1) < 0.1

    def test_edges_of_two_samples_or_more_keep_the_trigger_instants(self):
        rng = np.random.default_rng(2)
        centres = 30.0 + 45.0 * np.arange(100) + rng.uniform(0, 1, 100)
        x = _ramps(centres, 2.048, int(centres[-1]) + 60)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        assert np.array_equal(refine_rises(x, rises, falls), rises)

    def test_linear_edges_over_several_samples_are_exact(self):
        centres = 30.0 + 45.0 * np.arange(50) + 0.37 * np.sin(np.arange(50))
        x = _ramps(centres, 4.0, int(centres[-1]) + 60)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        np.testing.assert_allclose(refine_rises(x, rises, falls), rises, atol=1e-9)

    def test_no_room_keeps_the_trigger_instants(self):
        x = _ramps(np.array([4.0, 30.0]), 1.0, 40)  # first edge too close to the start
        rises, falls = edges_fixed(x, 3.5, 0.2)
        out = refine_rises(x, rises, falls)
        assert out.size == rises.size and np.all(np.isfinite(out))


@pytest.mark.parametrize("crank_hz", [40.0, 57.0])
def test_encoder_at_51k2_meets_targets(crank_hz):
    """40 Hz was the worst speed with linear interpolation (absent 1.06 deg/s, 2 deg/s tone -56 %)."""
    sensor = "driven-encoder"
    law = SpeedLaw("steady", 2 * math.pi * crank_hz / CRANK_RATIO[sensor], 40.0)
    v = order_trace(sensor, law, MIX, sample_rate_hz=51200.0, noise_v=0.02, seed=1)
    result = extract(Trace(v, 51200.0), sensor_config(sensor))
    err = check_targets(result.components, truth_amplitudes(MIX))
    assert err["strong"] <= 0.01 and err["weak"] <= 0.05 and err["absent"] < 0.2, err
