"""The operating point: one typed definition of the mean load and backlash, and the defaults it gives.

Truth: the simulator's own vocabulary (``Condition``'s defaults are the paper's unloaded,
backlash-free machine) and the published ISO/TR 10064-2 minimum backlash of the TMC40P stage.
"""

from __future__ import annotations

import typing

import pytest

from simulator import MEAN_LOADS, Condition, ConditionError, Imperfections, MeanLoad, OperatingPoint, check_mean_load


class TestOperatingPoint:
    def test_default_is_the_papers_machine(self) -> None:
        point = OperatingPoint()
        assert (point.mean_load, point.backlash_um) == (Condition(20.0).mean_load, Imperfections().backlash_um)
        assert point.to_dict() == {"mean_load": "none", "backlash_um": 0.0}

    def test_vocabulary_is_one_literal(self) -> None:
        assert MEAN_LOADS == typing.get_args(MeanLoad) == ("none", "propeller")
        for name in MEAN_LOADS:
            assert check_mean_load(name) == name

    @pytest.mark.parametrize("bad", ["heavy", "", None, 1])
    def test_unknown_mean_load_is_refused_with_its_name(self, bad: object) -> None:
        with pytest.raises(ConditionError, match="mean load must be one of none, propeller"):
            OperatingPoint(mean_load=bad)  # type: ignore[arg-type]

    @pytest.mark.parametrize("bad", [-1.0, 2500.0, float("nan")])
    def test_backlash_is_checked_by_the_imperfections_rules(self, bad: float) -> None:
        with pytest.raises(ConditionError, match="backlash_um"):
            OperatingPoint(backlash_um=bad)

    def test_apply_keeps_the_conditions_own_imperfections(self) -> None:
        cond = Condition(24.0, misfire_cylinder=2, misfire_fraction=0.5,
                         imperfections=Imperfections(hunting=0.001, pinion_te_um=3.0))
        loaded = OperatingPoint(mean_load="propeller", backlash_um=103.0).apply(cond)
        assert loaded.mean_load == "propeller" and loaded.imperfections.backlash_um == 103.0
        assert loaded.imperfections.hunting == 0.001 and loaded.imperfections.pinion_te_um == 3.0
        assert (loaded.speed_hz, loaded.misfire_cylinder, loaded.misfire_fraction) == (24.0, 2, 0.5)
        assert OperatingPoint().apply(cond) is cond

