"""The machine calibration recovers the parameters of machines this test draws.

Truth: the drawn parameters of each machine (tests/service/pipeline/machines.py), whose
healthy recordings are simulated and read through the sensor chain; the fit only sees
their features. Bounds: gas-torque scale within +/-10 % (the issue's target), the damping
the orders respond to within +/-25 %, and every uncertainty a real one (the truth within
3 sigma or the stated prior).
"""

from __future__ import annotations

import math

import pytest

from service.pipeline.calibration import (
    MACHINE_PARAMETERS,
    CalibrationRecord,
    calibrate_machine,
    propeller_identifiability,
)
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from tests.service.pipeline.machines import draw_machine, healthy_records, relative_errors

SPEEDS_HZ = (20.0, 35.0)


@pytest.fixture(scope="module")
def base() -> DrivetrainParameters:
    return load_parameter_set("paper")


@pytest.mark.parametrize("seed", [1, 2])
def test_drawn_machines_are_recovered(base: DrivetrainParameters, seed: int) -> None:
    machine, truth = draw_machine(base, seed)
    records = [CalibrationRecord(sensor=s, features=f, name=n, sha256=f"{seed:064x}")
               for s, f, n in healthy_records(machine, SPEEDS_HZ, ("driven-encoder", "flywheel-pickup"), seed=seed)]
    result = calibrate_machine(records, base)
    err = relative_errors(result.values, truth)
    assert abs(err["pressure.scale"]) < 0.10, err
    assert abs(err["damping.absorber_damping"]) < 0.25, err
    assert abs(err["damping.coupling_damping"]) < 0.25, err
    # the uncertainty is honest where the recordings determine a value: the truth lies within 3 sigma
    for key in ("pressure.scale", "damping.absorber_damping", "damping.coupling_damping"):
        error_log = abs(math.log(result.values[key] / truth[key]))
        assert error_log < 3.0 * result.sigma_log[key], (key, error_log, result.sigma_log)
    # the fitted file keeps the format and says where its values come from
    params = DrivetrainParameters.from_dict(result.parameters.to_dict())
    assert params.pressure.scale == pytest.approx(result.values["pressure.scale"])
    assert params.source("pressure.scale").startswith("fitted to recordings")
    assert params.source("cylinder.bore") == base.source("cylinder.bore")  # what is not fitted keeps its own
    assert result.rms_log_residual < 0.05
    assert set(result.values) == {p.key for p in MACHINE_PARAMETERS}


def test_reference_machine_stays_at_the_reference(base: DrivetrainParameters) -> None:
    """Recordings of the starting set itself: the fit stays there (the priors' centre is the truth)."""
    records = [CalibrationRecord(sensor=s, features=f, name=n)
               for s, f, n in healthy_records(base, (25.0,), ("flywheel-pickup",), seed=3)]
    result = calibrate_machine(records, base, rounds=1)
    assert result.values["pressure.scale"] == pytest.approx(base.pressure.scale, rel=0.03)


def test_bad_input_is_refused(base: DrivetrainParameters) -> None:
    with pytest.raises(ValueError, match="at least one"):
        calibrate_machine([], base)
    records = healthy_records(base, (25.0,), ("flywheel-pickup",), duration_s=1.0, seed=4)
    with pytest.raises(ValueError, match="unknown sensor"):
        calibrate_machine([CalibrationRecord(sensor="tacho", features=records[0][1])], base)
    with pytest.raises(ValueError, match="rounds"):
        calibrate_machine([CalibrationRecord(sensor="flywheel-pickup", features=records[0][1])], base, rounds=0)


def test_the_propeller_coefficient_is_not_identifiable(base: DrivetrainParameters) -> None:
    """Where the physics says no: the propeller law's c (T = c n²) leaves the calibration's model untouched
    (a mean torque is a static twist of the linear drivetrain: zero harmonic-balance sensitivity, exactly),
    and through the sensor chain, under the part-load governor, it moves the orders as the gas-torque scale
    does (c changes the fuel, the fuel the gas torque): their Jacobian columns are nearly collinear."""
    result = propeller_identifiability(base, (22.0, 34.0), "driven-encoder")
    assert result["harmonic_balance_column"] == 0.0
    assert result["correlation"] > 0.95, result["correlation"]
    assert result["fisher_condition"] > 50.0
    assert result["identifiable"] is False
    assert "not identifiable" in result["reason"]
    # the calibration report says so instead of giving a number
    records = [CalibrationRecord(sensor=s, features=f, name=n)
               for s, f, n in healthy_records(base, (25.0,), ("flywheel-pickup",), duration_s=2.0, seed=6)]
    report = calibrate_machine(records, base, rounds=1).to_dict()
    assert report["identifiability"]["load.rated_torque_nm"]["identifiable"] is False
    assert "c n²" in report["identifiability"]["load.rated_torque_nm"]["reason"]
    assert "load.rated_torque_nm" not in report["values"]
