"""Breathing slant crack: flexibility integral and the open/closed rule."""

import dataclasses
import itertools
import math

import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad

from simulator.crack import CrackStiffness, crack_flexibility, crack_stiffness
from simulator.errors import ConditionError
from simulator.parameters import DrivenShaftParameters

SHAFT = DrivenShaftParameters()


def test_healthy_stiffness_closed_form():
    g = 2.1e11 / (2 * 1.3)
    assert_allclose(SHAFT.stiffness, g * math.pi * 0.015**4 / 2 / 0.150, rtol=1e-12)


def test_zero_depth_has_no_flexibility():
    assert crack_flexibility(0.0, SHAFT) == 0.0
    assert crack_stiffness(0.0, SHAFT).open_ratio == 1.0


def test_flexibility_increases_with_depth():
    depths = [0.1e-3, 0.3e-3, 1e-3, 2e-3, 3e-3, 5e-3]
    mus = [crack_flexibility(a, SHAFT) for a in depths]
    assert all(b > a > 0 for a, b in itertools.pairwise(mus))


def test_faithful_3mm_crack_is_a_few_tenths_of_a_percent():
    ratio = crack_stiffness(3e-3, SHAFT).open_ratio
    assert 0.99 < ratio < 0.999
    stress = crack_stiffness(3e-3, dataclasses.replace(SHAFT, plane_strain=False)).open_ratio
    assert stress < ratio  # plane stress E' = E is the more compliant choice


def test_shallow_crack_limit():
    # For a -> 0, s -> 0, F_I -> 1.122, F_III -> 1 and the crack is a thin strip near the
    # surface: J ~ (2T/(pi R^4))^2 pi xi [1.122^2 x^2 + (1+nu)(R^2 - x^2)] / E'.
    a = 1e-5
    r, nu = SHAFT.radius, SHAFT.poisson_ratio
    e_eff = SHAFT.youngs_modulus / (1 - nu**2)
    c = 2 / (math.pi * r**4)

    def strip(x):
        depth = math.sqrt(r**2 - x**2) - (r - a)
        return c**2 * math.pi * depth**2 / 2 * (1.122**2 * x**2 + (1 + nu) * (r**2 - x**2)) / e_eff

    b = math.sqrt(r**2 - (r - a) ** 2)
    expected = 2 * quad(strip, -b, b, epsrel=1e-10)[0]
    assert_allclose(crack_flexibility(a, SHAFT), expected, rtol=2e-3)


def test_open_closed_rule():
    crack = CrackStiffness.from_ratio(0.5, SHAFT)
    assert crack.stiffness(+1e-4) == SHAFT.stiffness
    assert crack.stiffness(0.0) == SHAFT.stiffness
    assert_allclose(crack.stiffness(-1e-4), 0.5 * SHAFT.stiffness)
    assert_allclose(1 / crack.open, 1 / SHAFT.stiffness + crack.flexibility, rtol=1e-12)


@pytest.mark.parametrize("ratio", [0.0, -0.1, 1.5, float("nan")])
def test_bad_ratio(ratio):
    with pytest.raises(ConditionError, match="ratio"):
        CrackStiffness.from_ratio(ratio, SHAFT)


@pytest.mark.parametrize("depth", [-1e-3, 0.015, 0.02])
def test_bad_depth(depth):
    with pytest.raises(ConditionError, match="depth"):
        crack_flexibility(depth, SHAFT)
