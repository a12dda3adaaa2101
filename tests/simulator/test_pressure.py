"""Gas pressure model: closed forms of the motored curve, energy and the measured shape."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from simulator.cylinder import CylinderKinematics
from simulator.errors import ParameterError
from simulator.parameters import CylinderParameters, GasPressureParameters
from simulator.pressure import load_measured_curve, pressure_curve


@pytest.fixture(scope="module")
def curve():
    return pressure_curve(GasPressureParameters(), CylinderParameters())


def test_motored_curve_is_polytropic(curve):
    gas, cyl = GasPressureParameters(), CylinderParameters()
    kin = CylinderKinematics(cyl)
    vc = kin.swept_volume / (gas.compression_ratio - 1)
    th = curve.theta
    mask = (th >= -math.pi) & (th <= math.radians(130))
    v = vc + kin.piston_area * kin.piston_displacement(th[mask])
    expected = gas.intake_pressure * ((vc + kin.swept_volume) / v) ** gas.polytropic_index
    assert_allclose(curve.motored[mask], expected, rtol=1e-5)
    assert_allclose(curve.motored.max(), gas.intake_pressure * gas.compression_ratio**gas.polytropic_index, rtol=1e-3)


def test_firing_curve_is_plausible_for_an_idi_diesel(curve):
    cyl = CylinderParameters()
    assert 55e5 < curve.peak_pa < 90e5
    assert 0 < curve.peak_angle_deg < 20
    assert 6.5e5 < curve.imep_pa(cyl) < 8.5e5
    assert abs(curve.imep_pa(cyl, fired=False)) < 0.3e5  # pumping + closed-cycle loss only


def test_scale_multiplies_combustion_part(curve):
    gas = dataclasses.replace(GasPressureParameters(), scale=2.0)
    c2 = pressure_curve(gas, CylinderParameters())
    assert_allclose(c2.fired - c2.motored, 2 * (curve.fired - curve.motored), rtol=1e-9, atol=1e-6)


def test_measured_shape_keeps_peak_and_phase(curve):
    gas = dataclasses.replace(GasPressureParameters(), shape="measured")
    c = pressure_curve(gas, CylinderParameters())
    assert_allclose(c.peak_pa, curve.peak_pa, rtol=1e-6)
    assert abs(c.peak_angle_deg) < 20
    assert np.all(c.fired >= c.motored - 1e-9)


def test_measured_file_errors(tmp_path):
    bad = tmp_path / "p.csv"
    bad.write_text("0; 1\n10; 2\n")
    with pytest.raises(ParameterError, match="two columns"):
        load_measured_curve(bad)
    with pytest.raises(ParameterError, match="cannot read"):
        load_measured_curve(tmp_path / "missing.csv")


def test_periodic_lookup(curve):
    assert_allclose(curve.at(0.3), curve.at(0.3 + 4 * math.pi), rtol=1e-12)
