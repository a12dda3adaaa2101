"""The minimum detectable misfire stated for a commissioned baseline with the machine's signatures holds:
misfires of 1.5 times it are diagnosed ``misfire``, of half of it ``normal``.

Truth: the rules' own verdicts (diagnostics.rules.diagnose, which the detectability module does not
call) on recordings simulated with those misfires on the machine this test draws; the drawn
parameters stand in for the calibrated model.
"""

from __future__ import annotations

import warnings

import pytest

from diagnostics.baseline import baseline_from_features
from diagnostics.detectability import minimum_detectable
from diagnostics.rules import diagnose, rule_preset
from service.pipeline.machine_signatures import with_machine_signatures
from service.pipeline.simulated import features_of
from simulator.errors import UnsteadyResponseWarning
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate_many
from tests.service.pipeline.machines import draw_machine, healthy_records

SENSOR = "flywheel-pickup"
SPEED_HZ = 25.0


def test_stated_minimum_misfire_separates_found_from_missed() -> None:
    machine, _ = draw_machine(load_parameter_set("paper"), 31)
    healthy = [f for _, f, _ in healthy_records(machine, [SPEED_HZ] * 6, (SENSOR,), duration_s=3.0, seed=31)]
    commissioned = baseline_from_features(healthy, asset="m31", sensor=SENSOR, min_count=3)
    baseline = with_machine_signatures(commissioned, machine, duration_s=3.0)
    (stated,) = baseline.metadata["minimum_detectable"]
    assert baseline.metadata["signatures_from"]["parameters"] == machine.name
    rules = rule_preset("paper")  # the 0.5x drop alone, as the stated figure is defined
    d = minimum_detectable(baseline, rules, SPEED_HZ)
    assert d is not None and d.misfire_fraction is not None and 0.0 < d.misfire_fraction < 0.6
    assert stated["crank_hz"] == pytest.approx(baseline.grid_hz[0])
    found, missed = min(1.0, 1.5 * d.misfire_fraction), 0.5 * d.misfire_fraction
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        runs = simulate_many(machine, [Condition(SPEED_HZ, misfire_cylinder=1, misfire_fraction=m)
                                       for m in (found, missed)], duration_s=3.0, warmup_s=2.0)
    verdicts = [diagnose(features_of(r, SENSOR, noise_v=0.005, seed=i), baseline, rules=rules).verdict
                for i, r in enumerate(runs)]
    assert verdicts == ["misfire", "normal"], (d, verdicts)
