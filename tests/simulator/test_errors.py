"""Codes of the simulator's errors and warnings, and the unsteady-response warning.

The model is :mod:`diagnostics.errors` and scipy.signal's ``test_warnings``:
every error kind has its own machine-readable code (kept by the REST
service's problem bodies), and a warning a user acts on has a class, a code,
a documented cause and a test with ``match=``. The physical truth behind the
warning: the start-up transient decays during the warm-up, so a record kept
from t = 0 is not steady while the same record after 4 s of warm-up is.
"""

from __future__ import annotations

import warnings

import pytest

from simulator import errors
from simulator.errors import (
    ConditionError,
    ParameterError,
    SimulatorError,
    SimulatorWarning,
    UnsteadyResponseWarning,
)
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from simulator.response import STEADY_TOLERANCE, Condition, simulate, simulate_many


class TestCodes:
    def test_every_error_and_warning_has_its_own_code(self) -> None:
        classes = [c for c in vars(errors).values()
                   if isinstance(c, type) and issubclass(c, SimulatorError | SimulatorWarning)]
        assert {c.__name__ for c in classes} == set(errors.__all__)
        codes = [c.code for c in classes]
        assert len(set(codes)) == len(codes)
        assert all(c and c == c.lower() and " " not in c for c in codes)

    def test_input_errors_are_value_errors_with_their_codes(self) -> None:
        with pytest.raises(ConditionError, match="speed must be within") as cond:
            Condition(5.0)
        assert cond.value.code == "invalid-condition" and isinstance(cond.value, ValueError)
        with pytest.raises(ParameterError, match="must be positive") as par:
            DrivetrainParameters.from_dict({"crankshaft": {"I0": -1.0}}).validate()
        assert par.value.code == "invalid-parameter" and isinstance(par.value, ValueError)


@pytest.fixture(scope="module")
def paper() -> DrivetrainParameters:
    return load_parameter_set("paper")


class TestUnsteadyResponseWarning:
    def test_warns_while_the_transient_lasts(self, paper: DrivetrainParameters) -> None:
        with pytest.warns(UnsteadyResponseWarning, match=r"response not steady at 20 Hz \(normal\)") as rec:
            r = simulate(paper, Condition(20.0), duration_s=2.0, warmup_s=0.0)
        assert max(r.steady_state.values()) > STEADY_TOLERANCE
        assert len(rec) == 1 and rec[0].filename == __file__  # points at the caller, not the library
        assert r.metadata["warning_codes"] == ["unsteady-response"]
        assert r.metadata["warnings"] == [str(rec[0].message)]
        assert "increase the warm-up" in r.metadata["warnings"][0]

    def test_silent_once_the_warm_up_has_removed_it(self, paper: DrivetrainParameters) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("error", UnsteadyResponseWarning)
            r = simulate(paper, Condition(20.0), duration_s=2.0, warmup_s=4.0)
        assert max(r.steady_state.values()) <= STEADY_TOLERANCE
        assert r.metadata["warnings"] == [] and r.metadata["warning_codes"] == []

    def test_a_record_too_short_to_compare_is_not_checked(self, paper: DrivetrainParameters) -> None:
        # 10 ms: each half is far shorter than a period of the slowest fitted line (1 f_driven, 107 ms
        # at 20 Hz); the check's lines are not separable there (its normal equations are singular)
        with warnings.catch_warnings():
            warnings.simplefilter("error", UnsteadyResponseWarning)
            r = simulate(paper, Condition(20.0), duration_s=0.01, warmup_s=0.0)
        assert r.steady_state == {} and r.metadata["warning_codes"] == []

    def test_one_warning_per_unsteady_run(self, paper: DrivetrainParameters) -> None:
        with pytest.warns(UnsteadyResponseWarning, match="not steady at 30 Hz") as rec:
            rs = simulate_many(paper, [Condition(30.0), Condition(30.0)], duration_s=1.0, warmup_s=0.0)
        unsteady = [w for w in rec if issubclass(w.category, UnsteadyResponseWarning)]  # not unrelated ones
        assert len(unsteady) == 2 and all(r.metadata["warning_codes"] == ["unsteady-response"] for r in rs)
