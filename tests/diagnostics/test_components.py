"""Component labels, frequencies and reading."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.components import (
    COMPONENT_LABELS,
    CRANK_ORDERS,
    DRIVEN_HARMONICS,
    component_frequencies,
    read_components,
)
from diagnostics.errors import InvalidArgumentError


def test_labels():
    assert CRANK_ORDERS == ("0.5x", "1x", "1.5x", "2x", "2.5x", "3x", "3.5x", "4x", "4.5x", "5x")
    assert DRIVEN_HARMONICS == tuple(f"{n}fd" for n in range(1, 11))
    assert COMPONENT_LABELS == CRANK_ORDERS + DRIVEN_HARMONICS


def test_frequencies():
    fr = component_frequencies(40.0)
    assert_allclose(fr["0.5x"], 20.0)
    assert_allclose(fr["5x"], 200.0)
    assert_allclose(fr["1fd"], 40.0 * 22 / 47)
    assert_allclose(fr["10fd"], 400.0 * 22 / 47)
    assert_allclose(component_frequencies(10.0, gear_ratio=0.5)["3fd"], 15.0)


def test_read_components_recovers_known_amplitudes():
    fs, crank = 2000.0, 23.7
    t = np.arange(int(30 * fs)) / fs
    fr = component_frequencies(crank)
    rng = np.random.default_rng(3)
    amps = dict(zip(COMPONENT_LABELS, rng.uniform(0.1, 150, len(COMPONENT_LABELS)), strict=False))
    x = 8000.0 + sum(a * np.cos(2 * np.pi * fr[k] * t + rng.uniform(0, 6)) for k, a in amps.items())
    got = read_components(x, fs, crank)
    assert list(got) == list(COMPONENT_LABELS)
    assert_allclose([got[k] for k in amps], list(amps.values()), rtol=1e-7)


def test_components_beyond_nyquist_are_nan():
    fs, crank = 100.0, 20.0  # Nyquist 50 Hz: 5x = 100 Hz is beyond
    t = np.arange(2000) / fs
    got = read_components(np.cos(2 * np.pi * 10.0 * t), fs, crank)
    assert_allclose(got["0.5x"], 1.0, rtol=1e-9)
    assert math.isnan(got["5x"]) and math.isnan(got["2.5x"])
    assert not math.isnan(got["2x"])


@pytest.mark.parametrize("bad", [0.0, -3.0, np.inf, "x"])
def test_bad_crank(bad):
    with pytest.raises(InvalidArgumentError, match="crank_hz"):
        component_frequencies(bad)
