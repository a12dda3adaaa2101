"""Evaluation part (c): a model calibrated to each drawn machine, its signatures on the machine's bands.

Truth from outside the code under test: the parameters :func:`service.pipeline.machines.draw_machine`
drew for each machine (the fit sees only the features of its simulated commissioning records), and
crack recordings simulated on the *true* machine, not on the fitted model, at the crack the
calibrated baseline states as its minimum detectable one.
"""

from __future__ import annotations

from typing import Any

import pytest

from diagnostics import Baseline, rule_preset
from service.pipeline.calibrated_evaluation import CalibratedPlug, evaluate_calibrated, half_crack
from service.pipeline.machines import draw_machine
from service.pipeline.offreference import machine_cases
from service.pipeline.simulated import simulate_features
from simulator import load_parameter_set

SPEEDS_HZ = (22.0, 34.0)
SENSOR = "driven-encoder"


def test_the_plug_recovers_the_drawn_machines_and_states_their_minimum_detectable_faults() -> None:
    base = load_parameter_set("paper")
    plug = CalibratedPlug(base=base, speeds_hz=SPEEDS_HZ, fit_speeds_hz=None)
    for index in (0, 1):
        machine = draw_machine(base, 77, index)
        cases = [c for c in machine_cases(machine, SENSOR, commission_records=4, healthy_records=0, misfire_repeats=0,
                                          crack_repeats=0, speeds_hz=SPEEDS_HZ) if c.role == "commission"]
        features = [f for _, f in simulate_features([c.spec for c in cases], SENSOR, duration_s=4.0)]
        baseline = plug(features, SENSOR, machine.params.name)
        fitted = plug.calibrations[machine.params.name].values
        # the gas-torque scale within +/-10 % of the drawn one (the target), the damping the orders
        # respond to within +/-25 %
        assert fitted["pressure.scale"] / machine.params.pressure.scale == pytest.approx(1.0, abs=0.10)
        for key in ("damping.absorber_damping", "damping.coupling_damping"):
            assert fitted[key] / float(machine.params.get(key)) == pytest.approx(1.0, abs=0.25), key
        # the signatures are the fitted model's, re-based on the machine's own bands, and state what they detect
        assert baseline.severity is not None
        assert baseline.severity.metadata["crack_signatures_basis"].startswith("commissioned")
        assert baseline.metadata["signatures_from"]["pressure.scale"].startswith("fitted to recordings")
        stated = baseline.metadata["minimum_detectable"]
        assert [round(r["crank_hz"]) for r in stated] == [22, 34]
        assert all(r["misfire_fraction"] is not None for r in stated), stated


@pytest.fixture(scope="module")
def part_c(reference: Baseline) -> dict[str, Any]:
    rep = evaluate_calibrated(SENSOR, reference=reference, machines=2, seed=77, speeds_hz=SPEEDS_HZ,
                              fit_speeds_hz=None, commission_records=4, healthy_records=1, misfire_repeats=1,
                              crack_repeats=1, detectable_repeats=2, duration_s=4.0)
    rule_preset(rep.setup["rules_name"])  # the report names the rule set it judged with
    assert rep.setup["calibrated"]["detectable_repeats"] == 2
    return rep.to_dict()["sets"]["calibrated"]


def test_evaluation_part_c_on_two_drawn_machines(part_c: dict[str, Any]) -> None:
    c = part_c
    assert c["run"] is True
    acc = c["calibration_accuracy"]
    assert acc["parameters"]["pressure.scale"]["within_10pct"] == 1.0
    assert len(acc["machines"]) == 2
    md = c["minimum_detectable_crack"]
    at, half = md["levels"]["at level"], md["levels"]["at half"]
    stated = [r for r in md["stated"] if r["stiffness_ratio"] is not None]
    assert at["cases"] == half["cases"] == 2 * len(stated) > 0
    for r in stated:
        assert half_crack(r["stiffness_ratio"]) > r["stiffness_ratio"]
    assert set(c["crack_where_assessable"]) == {"0.5", "0.3"}


def test_the_stated_minimum_detectable_crack_is_found_more_often_than_half_of_it(part_c: dict[str, Any]) -> None:
    """Found at the stated level more often than at half of it: the statement is a crack found with
    probability 0.9 by either crack rule — the sideband index's rise or the first sideband's phasor's move,
    each with its stated spread (docs/crack.md) — and the crack gate reads the same signatures at the grid's
    ends (every recording here lies within 0.4 Hz of 22 or 34 Hz, where the gate used to withhold the verdict
    for want of a table speed). Measured: 6/6 at the level, 0/6 at half (6/6 and 6/6 while the statement
    read the index alone)."""
    md = part_c["minimum_detectable_crack"]
    assert md["levels"]["at level"]["rate"] > md["levels"]["at half"]["rate"]


def test_half_of_the_stated_crack_is_mostly_missed(part_c: dict[str, Any]) -> None:
    """Half the stated stiffness loss halves the phasor's move, which the Rice law then finds in a few per
    cent of recordings where the rule's threshold stands 4.5 or more healthy-scatter deviations out
    (docs/crack.md, "The crack phasor rule's own detectability"). Measured: 0/6 here."""
    assert part_c["minimum_detectable_crack"]["levels"]["at half"]["rate"] <= 0.25
