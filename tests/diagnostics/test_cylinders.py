"""Naming the misfiring cylinder from the cycle-referenced 0.5x phasor, and from the 0.5x
phasor referenced to the record's own 1.5 order.

Truth comes from generators here: tones of known phase (closed form), a trace synthesised
from a known shaft angle whose cylinder-1 TDC instants are known, and the orders of a
two-cylinder pulse train (cylinder 1 firing at 0°, cylinder 2 at 540°, each with a
compression pulse that a misfire leaves) computed by a plain DFT over one 720° cycle, for
any pulse shape and any transfer phase.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from diagnostics import extract
from diagnostics.cylinders import (
    CYCLE_PHASOR_FEATURES,
    ORDER_PHASOR_FEATURES,
    cycle_phasor_resolved,
    ideal_order_change,
    name_cylinder,
    order_referenced,
)
from diagnostics.errors import FeatureError
from diagnostics.features import features_from_extraction
from diagnostics.sensors import sensor_config
from diagnostics.spectrum import tone_phasors
from tests.diagnostics.signals import MIX, component_trace


def test_tone_phasors_closed_form() -> None:
    fs = 1000.0
    t = np.arange(3000) / fs
    x = 3.0 + 2.0 * np.cos(2 * np.pi * 12.34 * t + 0.3) + 0.5 * np.sin(2 * np.pi * 80.1 * t) + 0.1 * t
    z = tone_phasors(x, fs, [12.34, 80.1])
    assert abs(z[0] - 2.0 * cmath.exp(0.3j)) < 1e-9
    assert abs(z[1] - 0.5 * cmath.exp(-0.5j * math.pi)) < 1e-9


@pytest.mark.parametrize("freqs", [[], [10.0, 10.0], [600.0]])
def test_tone_phasors_refuses_bad_frequencies(freqs: list[float]) -> None:
    from diagnostics.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError):
        tone_phasors(np.ones(100), 1000.0, freqs)


@pytest.fixture(scope="module")
def chain() -> tuple[object, float]:
    """A driven-encoder trace whose crank angle is 2π f t (cylinder 1 at TDC at t = 0, 2/f, …)."""
    crank_hz = 25.0
    trace, _ = component_trace("driven-encoder", crank_hz, MIX, duration_s=8.0, noise_v=0.02, seed=4)
    return extract(trace, sensor_config("driven-encoder")), crank_hz


def test_cycle_phasor_through_the_sensor_chain(chain: tuple[object, float]) -> None:
    extraction, f = chain
    amp, phase = MIX[0][1], MIX[0][2]  # the 0.5x tone: amp cos(π f t + phase)
    re, im = CYCLE_PHASOR_FEATURES
    for k in (20, 41, 90):  # any cylinder-1 firing TDC in the record gives the same phasor
        feats = features_from_extraction(extraction, cycle_reference_s=2.0 * k / f)
        z = complex(feats.indices[re], feats.indices[im])
        assert abs(abs(z) / amp - 1.0) < 0.01
        assert abs(math.degrees(cmath.phase(z / cmath.exp(1j * phase)))) < 1.0
    # its gas-exchange TDC (360° of crank later) flips the half order's sign
    feats = features_from_extraction(extraction, cycle_reference_s=2.0 * 40 / f + 1.0 / f)
    z = complex(feats.indices[re], feats.indices[im])
    assert abs(z + amp * cmath.exp(1j * phase)) < 0.02 * amp
    assert abs(cycle_phasor_resolved(z, amp * cmath.exp(1j * phase)) - amp * cmath.exp(1j * phase)) < 0.02 * amp


def test_cycle_reference_outside_the_record_is_refused(chain: tuple[object, float]) -> None:
    extraction, _ = chain
    with pytest.raises(FeatureError, match="outside"):
        features_from_extraction(extraction, cycle_reference_s=60.0)


def _half_order(firing: tuple[float, float], *, pulse_deg: float, width_deg: float, transfer: complex,
                other: complex) -> complex:
    """0.5x phasor (cosine phase at cylinder 1's firing TDC) of a two-cylinder pulse train.

    Each firing cylinder puts a Gaussian torque pulse ``pulse_deg`` after its firing TDC
    (cylinder 1 at 0°, cylinder 2 at 540°); ``transfer`` stands for the drivetrain's gain and
    phase at 0.5x, ``other`` for what does not depend on combustion (e.g. compression).
    """
    theta = np.arange(7200) * 0.1  # one cycle, degrees
    torque = np.zeros_like(theta)
    for frac, tdc in zip(firing, (0.0, 540.0), strict=True):
        d = (theta - tdc - pulse_deg + 360.0) % 720.0 - 360.0
        torque += frac * np.exp(-0.5 * (d / width_deg) ** 2)
    # x(θ) = Re(z exp(iθ/2)) -> z = (2/N) Σ x exp(-iθ/2)
    z = 2.0 / theta.size * np.sum(torque * np.exp(-0.5j * np.deg2rad(theta)))
    return complex(transfer * z + other)


@pytest.mark.parametrize("transfer_deg", [-170.0, -90.0, 0.0, 45.0, 120.0])
@pytest.mark.parametrize("pulse_deg", [10.0, 30.0])
def test_the_cylinder_is_named_whatever_the_transfer_phase(transfer_deg: float, pulse_deg: float) -> None:
    transfer = 3.0 * cmath.exp(1j * math.radians(transfer_deg))
    other = 0.1 * transfer  # non-combustion part, in phase with the healthy sum's drivetrain path
    healthy = _half_order((1.0, 1.0), pulse_deg=pulse_deg, width_deg=25.0, transfer=transfer, other=other)
    for m in (0.25, 0.5, 0.75, 1.0):
        for cyl in (1, 2):
            firing = (1.0 - m, 1.0) if cyl == 1 else (1.0, 1.0 - m)
            z = _half_order(firing, pulse_deg=pulse_deg, width_deg=25.0, transfer=transfer, other=other)
            call = name_cylinder(z, healthy)
            assert call.cylinder == cyl, (m, cyl, call)
            assert call.angle_deg is not None and abs(abs(call.angle_deg) - 135.0) < 20.0
            # a once-per-revolution reference: the phasor's sign is open, the name is not
            assert name_cylinder(-z, healthy).cylinder == cyl


def test_a_small_change_names_no_cylinder() -> None:
    healthy = 10.0 + 10.0j
    call = name_cylinder(healthy * (1.0 + 0.03j), healthy)
    assert call.cylinder is None and call.reason and "too little" in call.reason
    assert name_cylinder(1.0 + 0.0j, 0.0j).cylinder is None


def _orders(firing: tuple[float, float], orders: tuple[float, ...], *, pulse_deg: float, width_deg: float,
            compression: float, transfers: tuple[complex, ...]) -> list[complex]:
    """Phasors (cosine phase at cylinder 1's firing TDC) of a two-cylinder torque at ``orders``.

    Each cylinder (TDC at 0° and 540°) puts an antisymmetric compression pulse at its TDC
    (``compression`` times the combustion pulse's height, there whether it fires or not) and,
    scaled by its firing fraction, a Gaussian combustion pulse ``pulse_deg`` after TDC; each
    order goes through its own drivetrain ``transfers`` (gain and phase).
    """
    theta = np.arange(7200) * 0.1  # one cycle, degrees
    torque = np.zeros_like(theta)
    for frac, tdc in zip(firing, (0.0, 540.0), strict=True):
        d = (theta - tdc + 360.0) % 720.0 - 360.0
        torque += compression * (d / width_deg) * np.exp(-0.5 * (d / width_deg) ** 2)
        d = (theta - tdc - pulse_deg + 360.0) % 720.0 - 360.0
        torque += frac * np.exp(-0.5 * (d / width_deg) ** 2)
    return [complex(h * 2.0 / theta.size * np.sum(torque * np.exp(-1j * k * np.deg2rad(theta))))
            for k, h in zip(orders, transfers, strict=True)]


def test_the_order_referenced_phasor_does_not_depend_on_the_time_origin() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        z05, z15 = complex(*rng.normal(size=2)), complex(*rng.normal(size=2))
        w = order_referenced(z05, z15)
        assert abs(abs(w) - abs(z05)) < 1e-12
        assert abs(cmath.phase(w / cmath.exp(1j * (3 * cmath.phase(z05) - cmath.phase(z15))))) < 1e-12
        for shift in rng.uniform(-10.0, 10.0, 3):  # crank angle of the first sample, rad
            moved = order_referenced(z05 * cmath.exp(0.5j * shift), z15 * cmath.exp(1.5j * shift))
            assert abs(moved - w) < 1e-12 * abs(w)
    assert order_referenced(0j, 1.0 + 0j) == 0j and order_referenced(1.0 + 0j, 0j) == 0j


@pytest.mark.parametrize("transfer_deg", [(-170.0, 60.0), (0.0, 0.0), (45.0, -120.0), (120.0, 170.0)])
@pytest.mark.parametrize("pulse_deg", [10.0, 30.0])
@pytest.mark.parametrize("compression", [0.0, 0.3])
def test_the_cylinder_is_named_without_a_reference(transfer_deg: tuple[float, float], pulse_deg: float,
                                                   compression: float) -> None:
    transfers = tuple(g * cmath.exp(1j * math.radians(a)) for g, a in zip((3.0, 1.5), transfer_deg, strict=True))

    def w(firing: tuple[float, float]) -> complex:
        z05, z15 = _orders(firing, (0.5, 1.5), pulse_deg=pulse_deg, width_deg=25.0, compression=compression,
                           transfers=transfers)
        return order_referenced(z05, z15)

    healthy = w((1.0, 1.0))
    for m in (0.25, 0.5, 0.75, 1.0):
        for cyl in (1, 2):
            z = w((1.0 - m, 1.0) if cyl == 1 else (1.0, 1.0 - m))
            call = name_cylinder(z, healthy, resolve=False)
            if m < 1.0:
                assert call.cylinder == cyl, (m, cyl, call)
            elif compression == 0.0:  # nothing left of the misfiring cylinder: w turns by 180° either way
                assert call.angle_deg is not None and abs(abs(call.angle_deg) - 180.0) < 1e-6
                assert call.cylinder is None and call.reason and "straight back" in call.reason
            else:  # compression's share keeps the two apart, by a few degrees: never the other cylinder
                assert call.cylinder in (cyl, None), (m, cyl, call)
            # the change lowers the phasor along the healthy one (the misfire rule's direction)
            assert ((z - healthy) / healthy).real < 0.0


def test_order_phasor_through_the_sensor_chain() -> None:
    """Tones of known phase at 0.5x and 1.5x through synthesis and extraction: the features hold
    ``order_referenced`` of the true phasors, wherever the record starts."""
    crank_hz = 25.0
    tones = (("0.5x", 120.0, 0.3), ("1.5x", 30.0, -1.0), ("1x", 20.0, 1.1), ("2fd", 15.0, -0.7))
    truth = order_referenced(120.0 * cmath.exp(0.3j), 30.0 * cmath.exp(-1.0j))
    re, im = ORDER_PHASOR_FEATURES
    for start in (0.0, 1.234):  # the record starts elsewhere on the shaft: the same phasor
        trace, _ = component_trace("driven-encoder", crank_hz, tones, duration_s=8.0, noise_v=0.02, seed=4,
                                   start_angle_rad=start)
        feats = features_from_extraction(extract(trace, sensor_config("driven-encoder")))
        w = complex(feats.indices[re], feats.indices[im])
        assert abs(abs(w) / abs(truth) - 1.0) < 0.01
        assert abs(math.degrees(cmath.phase(w / truth))) < 2.0


@pytest.mark.parametrize("pulse_deg", [10.0, 30.0])
def test_the_ideal_order_change_is_the_two_cylinder_trains(pulse_deg: float) -> None:
    """With only combustion told apart (no compression), any pulse shape gives the closed form."""
    def w(firing: tuple[float, float]) -> complex:
        z05, z15 = _orders(firing, (0.5, 1.5), pulse_deg=pulse_deg, width_deg=25.0, compression=0.0,
                           transfers=(1.0, 1.0))
        return order_referenced(z05, z15)

    healthy = w((1.0, 1.0))
    for m in (0.25, 0.5, 0.75, 1.0):
        for firing in ((1.0 - m, 1.0), (1.0, 1.0 - m)):
            assert abs(abs(w(firing) - healthy) / abs(healthy) - ideal_order_change(m)) < 1e-9
