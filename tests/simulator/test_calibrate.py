"""Calibration against Table 7 and the shipped parameter sets."""

import pytest

from simulator.calibrate import PAPER_TABLE7, calibrate, half_order_response
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set


def test_shipped_sets_differ_only_in_pressure_scale():
    paper, physical = load_parameter_set("paper"), load_parameter_set("physical")
    assert physical.pressure.scale == 1.0
    assert paper.pressure.scale > 2.0
    assert paper.source("pressure.scale").startswith("fitted")
    a, b = paper.to_dict(), physical.to_dict()
    diff = [(g, k) for g in paper.GROUPS for k in a[g] if a[g][k]["value"] != b[g][k]["value"]]
    assert diff == [("pressure", "scale")]


def test_harmonic_balance_fit_reproduces_the_shipped_calibration():
    result = calibrate(DrivetrainParameters(), refine=False)
    shipped = load_parameter_set("paper")
    assert result.values["pressure.scale"] == pytest.approx(shipped.pressure.scale, rel=0.05)
    assert result.values["damping.coupling_damping"] == pytest.approx(shipped.damping.coupling_damping, rel=0.05)
    for row in result.fit:
        assert abs(row["error"]) < 0.10


def test_half_order_response_scales_with_gas_torque_at_40hz():
    # At 40 Hz the 0.5x line is mass-controlled: the response follows the gas-torque scale almost linearly.
    base = load_parameter_set("physical")
    fly1, _ = half_order_response(base, 40.0)
    fly2, _ = half_order_response(base.with_values({"pressure.scale": 2.0}, "test"), 40.0)
    assert 1.7 < fly2 / fly1 < 2.2
    assert fly1 < 0.6 * PAPER_TABLE7["normal"][40.0]["flywheel"]["0.5x"]
