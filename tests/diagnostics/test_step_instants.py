"""Edge instants from the area under the step (diagnostics.step_instants), and 51.2 kHz targets.

Truth: edges placed at known instants (hand-made ramps here; exact crossing instants of the
closed-form angle in :mod:`tests.diagnostics.drift_signals` for the full chain).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from diagnostics import Trace, extract, sensor_config
from diagnostics.hysteresis import edges_fixed
from diagnostics.step_instants import EQUALISE_MIN_EDGES, edge_duration, equalise_phases, ramp_centres, refine_rises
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


def _neighbours(rises: np.ndarray, falls: np.ndarray) -> tuple[np.ndarray, ...]:
    """The opposite edges either side of each rise and of each fall (``-inf`` / ``nan`` where none)."""
    return (np.concatenate(([-np.inf], falls[:-1])), falls, rises, np.concatenate((rises[1:], [np.nan])))


class TestRampCentres:
    """Each edge's centre fitted by a linear ramp of known duration (the maximum-likelihood centre)."""

    def test_an_edge_between_two_samples_is_placed_midway(self):
        """0.6-sample edges: where a sample lies on the ramp the centre is exact; where none does,
        every centre in the gap fits alike and the middle of it is taken (within 0.2 samples)."""
        tau = 0.6
        rng = np.random.default_rng(6)
        centres = 30.0 + 45.0 * np.arange(300) + rng.uniform(0, 1, 300)
        x = _many_ramps(centres, tau)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        before_r, after_r, _, _ = _neighbours(rises, falls)
        err = ramp_centres(x, rises, before_r, after_r, tau, rising=True) - centres
        phase = centres % 1.0
        on_ramp = (phase < 0.5 * tau) | (phase > 1 - 0.5 * tau)
        assert on_ramp.any() and (~on_ramp).any()
        assert np.abs(err[on_ramp]).max() < 1e-9
        assert np.abs(err[~on_ramp]).max() <= 0.5 * (1 - tau) + 1e-9
        np.testing.assert_allclose(err[~on_ramp], 0.5 - phase[~on_ramp], atol=1e-9)

    @pytest.mark.parametrize("tau", [1.024, 1.3])
    def test_noise_free_linear_edges_are_exact(self, tau):
        rng = np.random.default_rng(6)
        centres = 30.0 + 45.0 * np.arange(300) + rng.uniform(0, 1, 300)
        x = _many_ramps(centres, tau)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        before_r, after_r, before_f, after_f = _neighbours(rises, falls)
        up = ramp_centres(x, rises, before_r, after_r, tau, rising=True)
        down = ramp_centres(x, falls, before_f, after_f, tau, rising=False)
        np.testing.assert_allclose(up, centres, atol=1e-9)
        # _many_ramps: falls 20 samples on; the last has no next rise to bound its room
        np.testing.assert_allclose(down[:-1], centres[:-1] + 20.0, atol=1e-9)
        assert np.isnan(down[-1])

    def test_white_noise_reads_at_the_ramp_samples_bound(self):
        """0.2 V of noise on a 4.95 V swing, 1.024-sample edges: one sample on the ramp carries
        the timing, ``tau sigma / swing`` = 0.041 samples RMS; the fit reads 0.043 (measured),
        the equalised linear crossing (what the chain timed before) 0.058: it also carries the
        noise of the plateau sample beside the ramp sample, stretched where the map stretches."""
        tau, noise = 1.024, 0.2
        centres = 30.0 + (45.0 + (math.sqrt(5.0) - 1.0) / 2.0) * np.arange(6000)
        x = _many_ramps(centres, tau, noise, seed=8)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        before_r, after_r, _, _ = _neighbours(rises, falls)
        fitted = ramp_centres(x, rises, before_r, after_r, tau, rising=True) - centres
        assert np.isfinite(fitted).all()
        bound = tau * noise / 4.95
        assert abs(float(np.mean(fitted))) < 0.003
        assert float(np.std(fitted)) < 1.1 * bound
        equalised = equalise_phases(rises)
        assert equalised is not None
        linear = equalised - centres
        assert float(np.std(linear - np.mean(linear))) > 1.25 * float(np.std(fitted))

    def test_edges_that_are_not_linear_ramps_keep_the_equalised_crossings(self):
        """RC edges (``1 - exp(-3 u)`` from the edge's start, 0.02 V of noise): fitted by a linear
        ramp they read 0.13 samples RMS (measured; the fitted phases bunch, so equalisation
        cannot undo the error); their residuals at the same phase give them away (0.043 of the
        swing, against at most 0.006 for linear edges), and the pair of equalised crossings is
        kept: 0.008 samples RMS."""
        centres = 30.0 + (45.0 + (math.sqrt(5.0) - 1.0) / 2.0) * np.arange(6000)
        n = int(centres[-1]) + 60
        idx = np.floor(centres).astype(np.int64)[:, None] + np.arange(-6, 28)[None, :]
        k = idx.astype(np.float64)

        def rc(u: np.ndarray) -> np.ndarray:
            return np.where(u < -0.5, 0.0, 1.0 - np.exp(-3.0 * (u + 0.5)))

        v = np.zeros(n)
        v[idx] = np.minimum(rc(k - centres[:, None]), rc(centres[:, None] + 20.0 - k))
        x = 0.05 + 4.95 * v + 0.02 * np.random.default_rng(3).standard_normal(n)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        err = refine_rises(x, rises, falls) - centres
        assert float(np.std(err - np.mean(err))) < 0.01
        before_r, after_r, _, _ = _neighbours(rises, falls)
        fitted = ramp_centres(x, rises, before_r, after_r, edge_duration(x, rises, falls), rising=True)
        ok = np.isfinite(fitted)
        assert float(np.std(fitted[ok] - centres[ok])) > 0.1

    def test_no_room_gives_nan(self):
        x = _ramps(np.array([2.5, 30.0]), 1.0, 60)  # the first edge too close to the start
        rises, falls = edges_fixed(x, 3.5, 0.2)
        before_r, after_r, _, _ = _neighbours(rises, falls)
        out = ramp_centres(x, rises, before_r, after_r, 1.0, rising=True)
        assert rises.size == 2 and np.isnan(out[0]) and abs(out[1] - 30.0) < 1e-9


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

    def test_a_square_wave_is_timed_without_a_warning(self):
        """Steps within one sample (a square wave, edge duration 0): each rise lies between the last
        low and the first high sample, and the fit's zero-width ramp raises no division warning."""
        rng = np.random.default_rng(3)
        centres = 30.0 + 45.0 * np.arange(400) + rng.uniform(0, 1, 400)
        k = np.arange(int(centres[-1]) + 60)
        phase = (k[None, :] - centres[:, None])
        x = 0.05 + 4.95 * ((phase >= 0) & (phase < 20)).any(axis=0) + 0.02 * rng.standard_normal(k.size)
        rises, falls = edges_fixed(x, 3.5, 0.2)
        assert edge_duration(x, rises, falls) == 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            refined = refine_rises(x, rises, falls)
        assert refined.size == centres.size
        assert np.all((refined > np.ceil(centres) - 1.0) & (refined <= np.ceil(centres)))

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
