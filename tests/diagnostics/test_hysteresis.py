"""The vectorised Schmitt trigger against a sample-by-sample state machine on random signals."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagnostics.hysteresis import edges_adaptive, edges_fixed, edges_fixed_with_range


def state_machine(x, level, band, silent):
    """The trigger stepped one sample at a time (per-sample level, band and silence)."""
    high = bool(x[0] >= level[0])
    run_start, after_silent, side = 0, False, high
    rises, falls = [], []
    for i, v in enumerate(x):
        if silent[i]:
            after_silent, side = True, None
            continue
        now = bool(v >= level[i])
        if now != side:
            if side is not None:
                after_silent = False
            run_start, side = i, now
        if now != high and abs(v - level[i]) >= band[i]:
            j = run_start - 1
            if after_silent or j < 0:
                t = float(run_start)
            else:
                x0, x1 = float(x[j]), float(x[j + 1])
                lev = np.interp(j, np.arange(len(level)), level)
                t = j + (np.clip((lev - x0) / (x1 - x0), 0.0, 1.0) if x1 != x0 else 0.5)
            if now:
                rises.append(t)
                falls.append(np.nan)
            elif rises:
                falls[-1] = t
            high = now
    return np.array(rises), np.array(falls)


def noisy_pulses(rng, n, noise):
    """Square pulses of random widths with linear edges, plus white noise, V."""
    edges = np.cumsum(rng.integers(5, 60, size=n // 5))
    v = np.zeros(n)
    for a, b in zip(edges[0::2], edges[1::2], strict=False):
        v[a:b] = 5.0
    v = np.convolve(v, np.ones(4) / 4, mode="same")
    return v + noise * rng.standard_normal(n)


@pytest.mark.parametrize("seed", range(8))
def test_fixed_level_matches_the_state_machine(seed):
    rng = np.random.default_rng(seed)
    x = noisy_pulses(rng, 20_000, noise=rng.uniform(0.0, 1.5))
    level, half = 2.5, rng.uniform(0.05, 1.0)
    n = x.size
    ref = state_machine(x, np.full(n, level), np.full(n, half), np.zeros(n, dtype=bool))
    rises, falls = edges_fixed(x, level, half)
    assert rises.size == ref[0].size > 100
    assert_allclose(rises, ref[0], rtol=0, atol=1e-9)
    assert_array_equal(np.isnan(falls), np.isnan(ref[1]))
    assert_allclose(falls, ref[1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_adaptive_level_with_silent_blocks_matches_the_state_machine(seed):
    rng = np.random.default_rng(100 + seed)
    n, block = 30_000, int(rng.integers(200, 900))
    x = noisy_pulses(rng, n, noise=0.3) * np.linspace(0.5, 2.0, n) + np.linspace(-1.0, 2.0, n)
    nk = -(-n // block)
    level = np.array([0.5 * (x[k * block:(k + 1) * block].max() + x[k * block:(k + 1) * block].min())
                      for k in range(nk)])
    band = rng.uniform(0.1, 0.6, nk)
    band[rng.random(nk) < 0.15] = np.nan
    centres = block // 2 + block * np.arange(nk)
    i = np.arange(n)
    k = np.clip((i - centres[0]) // block, 0, nk - 2)
    silent = np.where(i < centres[0], np.isnan(band[0]),
                      np.where(i >= centres[-1], np.isnan(band[-1]), np.isnan(band[k]) | np.isnan(band[k + 1])))
    per_level = np.interp(i, centres, level)
    per_band = np.interp(i, centres, np.nan_to_num(band))
    ref = state_machine(x, per_level, per_band, silent)
    rises, falls = edges_adaptive(x, level, band, block)
    assert rises.size == ref[0].size > 50
    assert_allclose(rises, ref[0], rtol=0, atol=1e-4)
    assert_array_equal(np.isnan(falls), np.isnan(ref[1]))
    assert_allclose(falls, ref[1], rtol=0, atol=1e-4)


def test_pulse_open_at_the_end_has_no_fall_and_an_initial_high_state_no_rise():
    x = np.array([5.0, 5.0, 0.0, 0.0, 5.0, 5.0, 0.0, 5.0, 5.0])
    rises, falls = edges_fixed(x, 2.5, 0.5)
    assert_allclose(rises, [3.5, 6.5])
    assert_allclose(falls, [5.5, np.nan])


def test_wiggles_inside_the_band_give_no_edge():
    x = 2.5 + 0.4 * np.sin(np.arange(1000) * 0.3)
    assert edges_fixed(x, 2.5, 0.5)[0].size == 0
    assert edges_fixed(x[:1], 2.5, 0.5)[0].size == 0


@pytest.mark.parametrize(("block", "noise", "seed"), [(512, 0.3, 0), (1000, 0.9, 1), (1024, 2.0, 2),
                                                      (64, 4.0, 3)])
def test_band_checked_at_every_fourth_sample_first_matches_the_state_machine(block, noise, seed):
    """Blocks that are multiples of 4 take the strided band check; chatter near the level is
    checked sample by sample (a little noise) or in one more pass (mostly noise)."""
    rng = np.random.default_rng(200 + seed)
    n = 40_000
    x = (noisy_pulses(rng, n, noise=noise) + np.linspace(0.0, 1.5, n)).astype(np.float32)
    nk = -(-n // block)
    level = 2.5 + 0.75 + 0.2 * rng.standard_normal(nk)
    band = rng.uniform(0.3, 1.2, nk)
    centres = block // 2 + block * np.arange(nk)
    i = np.arange(n)
    ref = state_machine(x, np.interp(i, centres, level), np.interp(i, centres, band), np.zeros(n, bool))
    rises, falls = edges_adaptive(x, level, band, block)
    assert rises.size == ref[0].size > 50
    assert_allclose(rises, ref[0], rtol=0, atol=1e-4)
    assert_allclose(falls, ref[1], rtol=0, atol=1e-4)


@pytest.mark.parametrize("noise", [0.4, 3.0])
def test_fixed_level_with_chatter_matches_the_state_machine(noise):
    rng = np.random.default_rng(7)
    x = noisy_pulses(rng, 50_000, noise=noise).astype(np.float32)
    n = x.size
    ref = state_machine(x, np.full(n, 2.5), np.full(n, 0.6), np.zeros(n, dtype=bool))
    rises, falls = edges_fixed(x, 2.5, 0.6)
    assert rises.size == ref[0].size > 100
    assert_allclose(rises, ref[0], rtol=0, atol=1e-6)
    assert_allclose(falls, ref[1], rtol=0, atol=1e-6)


@pytest.mark.parametrize(("noise", "seed"), [(0.05, 0), (0.6, 1)])
def test_fixed_level_with_range_matches_the_state_machine_and_the_extremes(noise, seed):
    """Each run checked first at its middle sample: plateaus settle it, chatter runs are
    checked sample by sample (mostly-noise traces, checked at every sample, are the chatter
    test's 3 V case above)."""
    rng = np.random.default_rng(300 + seed)
    x = (noisy_pulses(rng, 70_000, noise=noise) + 1.0).astype(np.float32)  # chunks of 65536 and a tail
    n = x.size
    ref = state_machine(x, np.full(n, 3.5), np.full(n, 0.4), np.zeros(n, dtype=bool))
    rises, falls, vmin, vmax = edges_fixed_with_range(x, 3.5, 0.4)
    assert rises.size == ref[0].size > 100
    assert_allclose(rises, ref[0], rtol=0, atol=1e-6)
    assert_allclose(falls, ref[1], rtol=0, atol=1e-6)
    assert (vmin, vmax) == (float(np.min(x)), float(np.max(x)))
    plain = edges_fixed(x, 3.5, 0.4)
    assert_array_equal(rises, plain[0])
    assert_array_equal(falls, plain[1])


def test_fixed_level_with_range_seeks_no_edges_outside_the_band_or_on_nan():
    x = 3.5 + 0.3 * np.sin(np.arange(5000) * 0.3)  # never leaves the band
    rises, falls, vmin, vmax = edges_fixed_with_range(x, 3.5, 0.4)
    assert rises.size == falls.size == 0
    assert (vmin, vmax) == (float(x.min()), float(x.max()))
    y = np.tile(np.r_[np.zeros(20), 5.0 * np.ones(20)], 200)
    y[1234] = np.nan
    rises, _, vmin, _ = edges_fixed_with_range(y, 3.5, 0.4)
    assert rises.size == 0 and np.isnan(vmin)


@pytest.mark.parametrize(("block", "noise"), [(1024, 0.2), (1000, 1.0)])
def test_rise_samples_are_the_sums_and_samples_at_each_rise(block, noise):
    """What the trigger hands the comb: sum(x[:i]), x[i], x[i + 1] at i = floor(rise)."""
    rng = np.random.default_rng(11)
    n = 120_000
    x = (noisy_pulses(rng, n, noise=noise) - 1.0).astype(np.float32)
    nk = -(-n // block)
    level, band = np.full(nk, 1.5), np.full(nk, 0.6)
    rises, falls, seen = edges_adaptive(x, level, band, block, samples=True)
    plain = edges_adaptive(x, level, band, block)
    assert_array_equal(rises, plain[0])
    assert_array_equal(falls, plain[1])
    i = np.minimum(rises.astype(np.int64), n - 2)
    exact = np.concatenate(([0.0], np.cumsum(x, dtype=np.float64)))[i]
    assert seen is not None and rises.size > 500 and not np.isnan(seen.prefix).any()
    assert_array_equal(seen.below, x[i])
    assert_array_equal(seen.above, x[i + 1])
    # float32 sums between rises, accumulated in float64: each pitch sum to float32 rounding
    # of its absolute sum (numpy's pairwise sum: a few ulps times log2 of the length)
    magnitude = np.diff(np.concatenate(([0.0], np.cumsum(np.abs(x), dtype=np.float64)))[i])
    assert np.all(np.abs(np.diff(seen.prefix) - np.diff(exact)) <= 16 * 2.0**-24 * magnitude)


def test_rise_samples_are_not_given_with_silent_blocks():
    x = np.tile(np.r_[np.zeros(20), 5.0 * np.ones(20)], 200).astype(np.float32)
    band = np.full(8, 0.5)
    band[3] = np.nan
    rises, _, seen = edges_adaptive(x, np.full(8, 2.5), band, 1000, samples=True)
    assert rises.size > 100 and seen is None
