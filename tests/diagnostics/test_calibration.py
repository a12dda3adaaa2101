"""Per-hole calibration: estimated on one recording, applied to another.

Truth: the holes of a simulated encoder are displaced by known errors; the
reference recording carries only crankshaft orders (not synchronous with the
driven shaft), the later one the full mix including n*f_driven tones and starts
17 holes further on.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics import HoleCalibration, estimate_hole_calibration, extract, sensor_config
from diagnostics.errors import CalibrationError

from .signals import MIX, check_targets, component_trace

N = 60
ERRORS = np.random.default_rng(21).normal(0.0, np.deg2rad(0.25), N)  # 0.25 deg RMS hole error
SENSOR = sensor_config("driven-encoder")
START = 2 * np.pi * 17 / N + 0.01  # the later recording starts 17 holes and a bit further on


def first_hole(start_angle_rad: float) -> int:
    """The hole of the first complete edge after the start angle.

    An edge within a twentieth of a pitch of the start is already half-way up at the
    first sample, so the trigger cannot see it rise.
    """
    m = np.arange(-2, 2 * N)
    edge = 2 * np.pi * m / N + ERRORS[m % N]
    return int(m[np.flatnonzero(edge >= start_angle_rad + 0.05 * 2 * np.pi / N)[0]] % N)


@pytest.fixture(scope="module")
def calibration():
    ref, _ = component_trace(
        "driven-encoder", 31.0, [("0.5x", 80.0, 0.0), ("1x", 30.0, 1.0)], duration_s=20.0,
        geometric_error_rad=ERRORS, noise_v=0.02, seed=1,
    )
    return estimate_hole_calibration(ref, SENSOR, note="test reference")


@pytest.fixture(scope="module")
def recording():
    from diagnostics import component_frequencies

    # start 17 holes on: the alignment must be found from the data
    trace, truth = component_trace(
        "driven-encoder", 20.0137, MIX, geometric_error_rad=ERRORS, noise_v=0.02, seed=2,
        start_angle_rad=START,
    )
    assert component_frequencies  # (imported for the fixture's readers)
    return trace, truth


def test_estimated_spacing_matches_the_geometry(calibration):
    # spacing from hole j to j + 1 is nominal + e_{j+1} - e_j; the calibration's hole 0 is
    # the first hole whose edge the reference recording saw
    true = np.roll(2 * np.pi / N + np.roll(ERRORS, -1) - ERRORS, -first_hole(0.0))
    assert calibration.pulses_per_rev == N
    assert_allclose(np.sum(calibration.spacing_rad), 2 * np.pi, rtol=1e-12)
    assert_allclose(calibration.spacing_rad, true, atol=1e-5)  # rad; the errors are ~6e-3
    # the standard error (from the scatter over revolutions, which the crankshaft orders
    # inflate) is a conservative bound on the actual error
    std = np.asarray(calibration.std_error_rad)
    assert np.all(np.abs(np.asarray(calibration.spacing_rad) - true) < std)
    assert np.all(std < 2e-4)


def test_uncalibrated_geometry_swamps_the_driven_harmonics(recording):
    trace, truth = recording
    result = extract(trace, SENSOR)
    err = check_targets(result.components, truth)
    assert err["absent"] > 1.0  # hole errors put several deg/s on n*f_driven


def test_calibration_restores_the_targets(calibration, recording):
    trace, truth = recording
    result = extract(trace, SENSOR, calibration=calibration)
    q = result.quality
    assert q.calibration_applied and q.calibration_match > 0.99
    assert q.calibration_offset == (first_hole(START) - first_hole(0.0)) % N
    err = check_targets(result.components, truth)
    assert err["strong"] <= 0.01, err
    assert err["weak"] <= 0.05, err
    assert err["absent"] < 0.2, err


def test_json_round_trip(calibration, tmp_path):
    path = tmp_path / "cal.json"
    calibration.save(path)
    loaded = HoleCalibration.load(path)
    assert loaded == calibration
    assert json.loads(path.read_text())["format"] == "iasmon-hole-calibration/1"


def test_malformed_calibrations(tmp_path, calibration):
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    with pytest.raises(CalibrationError, match="not JSON"):
        HoleCalibration.load(path)
    with pytest.raises(CalibrationError, match="no such"):
        HoleCalibration.load(tmp_path / "missing.json")
    data = calibration.to_dict()
    data["spacing_rad"] = data["spacing_rad"][:-1]
    with pytest.raises(CalibrationError, match="60 values"):
        HoleCalibration.from_dict(data)
    data = calibration.to_dict()
    data["spacing_rad"][0] += 0.1
    with pytest.raises(CalibrationError, match="sum to 2 pi"):
        HoleCalibration.from_dict(data)


def test_calibration_for_another_encoder(calibration, recording):
    trace, _ = recording
    with pytest.raises(CalibrationError, match="60 holes, the sensor has 30"):
        extract(trace, sensor_config("driven-encoder", pulses_per_rev=30), calibration=calibration)


def test_too_short_a_reference():
    ref, _ = component_trace("driven-encoder", 20.0, (), duration_s=1.5)
    with pytest.raises(CalibrationError, match="revolutions"):
        estimate_hole_calibration(ref, SENSOR, min_revolutions=20)
