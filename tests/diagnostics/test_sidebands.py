"""The sideband features and the crack phasor rule, against signals and bands written here.

Independent truth: an IAS synthesised in this module from known tones (a 0.5x carrier, the 1fd
propeller line, whole orders and one crack sideband at 0.5x + 1fd of chosen size and phase), so
the first sideband's phasor W = (Z(sb) / Z(0.5x)) conj(Z(1fd)) / |Z(1fd)| has a closed form: size
the sideband's amplitude over the carrier's, angle the sideband's phase less the carriers'. White
noise of known variance added many times over gives the scatter the noise feature must predict
(a complex Gaussian move whose mean square is the noise RMS squared). The rule's threshold is the
closed form max(spread radius, k sqrt(own^2 + typical^2 / n)).

The index's own noise floor is checked against the law of its statistic under noise alone, drawn
here from numpy's gamma generator: each squared amplitude is exponential about the noise's mean
square, so the noise-subtracted excess over its estimated standard deviation is
``(G_s - (N_s/N_c) G_c) / ((G_c/N_c) sqrt(N_s + N_s^2/N_c))`` with ``G_s ~ Gamma(N_s)`` and
``G_c ~ Gamma(N_c)`` independent (the control frequencies estimate the mean square too).
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from diagnostics.baseline import Band
from diagnostics.features import Features
from diagnostics.phasor_rules import SIDEBAND_CHANGE_FEATURE, crack_phasor_check
from diagnostics.sidebands import (
    CONTROL_OFFSETS,
    SIDEBAND_FEATURE,
    SIDEBAND_INDEX_NOISE_FEATURE,
    SIDEBAND_NOISE_FEATURE,
    SIDEBAND_PHASOR_FEATURES,
    sideband_features,
    sideband_frequencies,
    sideband_index,
)

FS, CRANK, G, DURATION = 2000.0, 22.0, 22.0 / 47.0, 10.0
CARRIER, PARENT = 100.0, 10.0


def _ias(sideband: float, turn_rad: float, *, start_s: float = 0.0, noise_sd: float = 0.0,
         rng: np.random.Generator | None = None) -> np.ndarray:
    """A mean speed, 0.5x, 1x, 1.5x, 2x, 1fd, 2fd, and a sideband at 0.5x + 1fd whose phase is the
    carriers' phases plus ``turn_rad``; the record starts at ``start_s`` (every phase moves with it)."""
    t = start_s + np.arange(int(DURATION * FS)) / FS
    a, b = 0.4, -1.2  # the carriers' phases at t = 0
    x = 7920.0 + CARRIER * np.cos(2 * np.pi * 0.5 * CRANK * t + a) + PARENT * np.cos(2 * np.pi * G * CRANK * t + b)
    for order, amp, ph in ((1.0, 30.0, 0.7), (1.5, 40.0, 2.1), (2.0, 12.0, -0.3)):
        x = x + amp * np.cos(2 * np.pi * order * CRANK * t + ph)
    x = x + 2.0 * np.cos(2 * np.pi * 2 * G * CRANK * t + 0.9)
    x = x + sideband * np.cos(2 * np.pi * (0.5 + G) * CRANK * t + a + b + turn_rad)
    if noise_sd:
        assert rng is not None
        x = x + rng.normal(0.0, noise_sd, x.size)
    return x


def _w(out: dict[str, float]) -> complex:
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    return complex(out[re_name], out[im_name])


@pytest.mark.parametrize("turn_deg", [0.0, 75.0, -140.0])
@pytest.mark.parametrize("start_s", [0.0, 0.0123, 3.7])
def test_the_first_sidebands_phasor_is_its_size_over_the_carrier_at_its_turn(turn_deg: float, start_s: float) -> None:
    out = sideband_features(_ias(0.08, math.radians(turn_deg), start_s=start_s), FS, CRANK, gear_ratio=G)
    w = _w(out)
    assert abs(w) == pytest.approx(0.08 / CARRIER, rel=1e-6)
    assert math.degrees(cmath.phase(w)) == pytest.approx(turn_deg, abs=1e-4)
    # the index keeps its form: the one sideband's amplitude over the 1fd line, no noise to subtract
    assert out[SIDEBAND_FEATURE] == pytest.approx(0.08 / PARENT, rel=1e-5)
    assert sideband_index(_ias(0.08, math.radians(turn_deg), start_s=start_s), FS, CRANK,
                          gear_ratio=G) == out[SIDEBAND_FEATURE]


def test_the_noise_feature_is_the_rms_of_the_move_noise_makes() -> None:
    rng = np.random.default_rng(5)
    clean = _w(sideband_features(_ias(0.05, 0.3), FS, CRANK, gear_ratio=G))
    moves, noise = [], []
    for _ in range(150):
        out = sideband_features(_ias(0.05, 0.3, noise_sd=3.0, rng=rng), FS, CRANK, gear_ratio=G)
        moves.append(abs(_w(out) - clean) ** 2)
        noise.append(out[SIDEBAND_NOISE_FEATURE] ** 2)
    ratio = float(np.mean(moves)) / float(np.mean(noise))
    assert 0.75 < ratio < 1.33, ratio  # 150 exponential draws: the mean within ±25 % at 99.8 %


def test_noise_alone_passes_the_index_noise_floor_as_the_excess_law_says() -> None:
    n_s = len(sideband_frequencies(CRANK, gear_ratio=G, max_hz=0.45 * FS))
    n_c = len(sideband_frequencies(CRANK, gear_ratio=G, max_hz=0.45 * FS, offsets=CONTROL_OFFSETS))
    law = np.random.default_rng(0)
    g_s, g_c = law.gamma(n_s, 1.0, 10**6), law.gamma(n_c, 1.0, 10**6)
    t_law = (g_s - n_s / n_c * g_c) / (g_c / n_c * math.sqrt(n_s + n_s**2 / n_c))
    rng = np.random.default_rng(11)
    draws = 600
    ratio = np.empty(draws)
    for i in range(draws):  # no sideband: the index is noise alone
        out = sideband_features(_ias(0.0, 0.0, noise_sd=3.0, rng=rng), FS, CRANK, gear_ratio=G)
        ratio[i] = (out[SIDEBAND_FEATURE] / out[SIDEBAND_INDEX_NOISE_FEATURE]) ** 2  # the excess in its SDs
    for k in (1.0, 3.0):
        p = float(np.mean(t_law > k))
        tolerance = 4.0 * math.sqrt(p * (1.0 - p) / draws)  # binomial, 4 SD
        assert abs(float(np.mean(ratio > k)) - p) < tolerance, (k, float(np.mean(ratio > k)), p)


def test_the_index_noise_floor_scales_with_the_noise_over_the_parent_line() -> None:
    rng = np.random.default_rng(3)
    quiet = [sideband_features(_ias(0.0, 0.0, noise_sd=1.0, rng=rng), FS, CRANK, gear_ratio=G)
             [SIDEBAND_INDEX_NOISE_FEATURE] for _ in range(40)]
    loud = [sideband_features(_ias(0.0, 0.0, noise_sd=4.0, rng=rng), FS, CRANK, gear_ratio=G)
            [SIDEBAND_INDEX_NOISE_FEATURE] for _ in range(40)]
    # the floor is linear in the noise RMS (over a parent line of the same size)
    assert float(np.median(loud)) / float(np.median(quiet)) == pytest.approx(4.0, rel=0.15)


def test_without_a_propeller_line_there_is_no_phasor() -> None:
    t = np.arange(int(DURATION * FS)) / FS
    x = 7920.0 + CARRIER * np.cos(2 * np.pi * 0.5 * CRANK * t) + np.random.default_rng(1).normal(0.0, 0.5, t.size)
    out = sideband_features(x, FS, CRANK, gear_ratio=G)
    assert out == {SIDEBAND_FEATURE: 0.0}


def _bands(healthy: complex, half_width: float, noise: float, count: int = 4) -> dict[str, Band]:
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    return {re_name: Band(min=healthy.real - half_width, max=healthy.real + half_width, mean=healthy.real,
                          std=half_width / 4, count=count),
            im_name: Band(min=healthy.imag - half_width, max=healthy.imag + half_width, mean=healthy.imag,
                          std=half_width / 4, count=count),
            SIDEBAND_NOISE_FEATURE: Band(min=noise / 2, max=noise * 2, mean=noise, std=noise / 3, count=count)}


def _features(w: complex, noise: float) -> Features:
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    return Features(crank_hz=CRANK, components={"0.5x": CARRIER}, ripple_index=0.0,
                    indices={SIDEBAND_FEATURE: 0.01, re_name: w.real, im_name: w.imag, SIDEBAND_NOISE_FEATURE: noise})


@pytest.mark.parametrize("direction_deg", range(0, 360, 45))
def test_a_crack_vector_in_any_direction_passes_and_noise_does_not(direction_deg: int) -> None:
    healthy, half, noise = 2e-4 + 1e-4j, 1e-4, 5e-5
    bands = _bands(healthy, half, noise)
    spread = math.hypot(2 * half, 2 * half) / 2  # the box's half diagonal
    threshold = max(spread, 3.0 * math.sqrt(noise**2 + noise**2 / 4))
    turn = cmath.exp(1j * math.radians(direction_deg))
    crack = crack_phasor_check(_features(healthy + 8e-4 * turn, noise), bands, 3.0)
    assert crack is not None and crack.feature == SIDEBAND_CHANGE_FEATURE
    assert crack.threshold == pytest.approx(threshold) and crack.value == pytest.approx(8e-4) and crack.exceeded
    calm = crack_phasor_check(_features(healthy + 0.9 * threshold * turn, noise), bands, 3.0)
    assert calm is not None and not calm.exceeded


def test_a_noisy_record_needs_a_larger_move() -> None:
    healthy, half = 2e-4 + 0j, 2e-5
    bands = _bands(healthy, half, 1e-5)
    quiet = crack_phasor_check(_features(healthy + 3e-4j, 1e-5), bands, 3.0)
    loud = crack_phasor_check(_features(healthy + 3e-4j, 2e-4), bands, 3.0)
    assert quiet is not None and quiet.exceeded
    assert loud is not None and not loud.exceeded
    assert loud.threshold == pytest.approx(3.0 * math.sqrt(2e-4**2 + 1e-5**2 / 4))


def test_without_the_phasor_in_record_or_baseline_the_rule_is_not_applied() -> None:
    healthy = 2e-4 + 0j
    bands = _bands(healthy, 1e-5, 1e-5)
    plain = Features(crank_hz=CRANK, components={"0.5x": CARRIER}, ripple_index=0.0, indices={SIDEBAND_FEATURE: 0.01})
    assert crack_phasor_check(plain, bands, 3.0) is None
    assert crack_phasor_check(_features(healthy, 1e-5), {SIDEBAND_FEATURE: bands[SIDEBAND_NOISE_FEATURE]}, 3.0) is None
