"""The off-reference evaluation: a small run whose counts add up, a model-calibrated plug, and a
machine with the physical gas torque (scale 1.0) judged by the reference and by its own baseline.

Independent truth: the counts the test's own plan gives (machines x speeds x records); the 0.5x
order of a four-stroke engine comes from the gas torque alone (the inertia torques of the crank
mechanism are at whole orders), and the pressure is the motored curve plus the scale times the
combustion part, so in the linear model the 0.5x phasor is affine in the gas-torque scale: the
line through two engines predicts a third (the ``physical`` set's scale is the ``paper`` set's
divided by 2.3785, read from the parameter files).
"""

from __future__ import annotations

from collections.abc import Sequence

import pytest

from diagnostics.baseline import Baseline, baseline_from_features
from diagnostics.cylinders import CYCLE_PHASOR_FEATURES
from diagnostics.features import Features
from diagnostics.rules import VERDICTS
from service.pipeline.offreference import beyond_own_spread, evaluate_off_reference, is_fault
from service.pipeline.simulated import VariantSpec, simulate_features
from simulator.presets import load_parameter_set
from simulator.response import Condition

SPEEDS = (26.0, 34.0)
SENSOR = "driven-encoder"


class _Plug:
    """A stand-in for a calibrated model's baseline: plain bands of the records it is given."""

    def __init__(self) -> None:
        self.calls: list[tuple[int, str, str]] = []

    def __call__(self, records: Sequence[Features], sensor: str, asset: str) -> Baseline:
        self.calls.append((len(records), sensor, asset))
        return baseline_from_features(records, asset=asset, sensor=sensor, grid_hz=SPEEDS, speed_correction=False)


@pytest.fixture(scope="module")
def small(reference: Baseline) -> tuple[dict, _Plug]:
    plug = _Plug()
    rep = evaluate_off_reference(SENSOR, reference=reference, machines=2, seed=3, commission_records=3,
                                 healthy_records=1, misfire_repeats=1, crack_repeats=1, duration_s=2.0,
                                 speeds_hz=SPEEDS, calibrated=plug)
    return rep.to_dict(), plug


def test_counts_add_up(small: tuple[dict, _Plug]) -> None:
    rep, _ = small
    machines, speeds = 2, len(SPEEDS)
    # per machine and speed: 3 commissioning, 1 healthy, 3 fractions x 2 cylinders, 2 crack ratios
    assert rep["setup"]["recordings"] == machines * speeds * (3 + 1 + 6 + 2)
    assert len(rep["machines"]) == machines
    for name in ("reference", "commissioned", "calibrated"):
        s = rep["sets"][name]
        assert s["run"] is True, name
        h = s["healthy"]
        assert h["cases"] == machines * speeds * 1
        assert sum(h["verdicts"].values()) == h["cases"]
        assert h["fault"] == sum(n for v, n in h["verdicts"].items() if is_fault(v))
        assert h["fault"] <= h["misfire"] + h["crack"]
        for kind in ("machine", "speed", "gas", "imperfection"):
            groups = s["false_alarm_by"][kind]
            assert sum(g["cases"] for g in groups.values()) == h["cases"], kind
            assert sum(g["fault"] for g in groups.values()) == h["fault"], kind
        assert set(s["false_alarm_by"]["machine"]) == {"machine 0", "machine 1"}
        assert set(s["false_alarm_by"]["speed"]) == {"26 Hz", "34 Hz"}
        for frac in ("full", "half", "quarter"):
            m = s["misfire"][frac]
            assert m["cases"] == machines * speeds * 2
            assert sum(m["verdicts"].values()) == m["cases"]
            assert m["detected"] == sum(n for v, n in m["verdicts"].items() if "misfire" in v)
            assert [c["cases"] for c in m["by_cylinder"].values()] == [machines * speeds] * 2
            assert sum(c["detected"] for c in m["by_cylinder"].values()) == m["detected"]
        beyond = found_beyond = 0
        assert set(s["crack_by_speed"]) == {"26", "34"}
        for ratios in s["crack_by_speed"].values():
            assert set(ratios) == {"0.5", "0.3"}
            for c in ratios.values():
                assert c["cases"] == machines
                assert 0 <= c["not_assessable"] <= c["cases"] and 0 <= c["beyond_spread"] <= c["cases"]
                assert c["beyond_spread_detected"]["cases"] == c["beyond_spread"]
                assert c["beyond_spread_detected"]["detected"] <= min(c["detected"], c["beyond_spread"])
                beyond += c["beyond_spread"]
                found_beyond += c["beyond_spread_detected"]["detected"]
        pooled = s["crack_beyond_spread_pooled"]
        assert (pooled["cases"], pooled["detected"]) == (beyond, found_beyond)


def test_the_calibrated_plug_gets_each_machines_commissioning_set(small: tuple[dict, _Plug]) -> None:
    _, plug = small
    assert [(n, sensor) for n, sensor, _ in plug.calls] == [(3 * len(SPEEDS), SENSOR)] * 2
    assert len({asset for *_, asset in plug.calls}) == 2  # one baseline per machine


def test_without_a_calibrated_model_its_set_is_not_run(reference: Baseline) -> None:
    rep = evaluate_off_reference(SENSOR, reference=reference, machines=1, seed=4, commission_records=3,
                                 healthy_records=0, misfire_repeats=0, crack_repeats=0, duration_s=2.0,
                                 speeds_hz=(30.0,)).to_dict()
    assert rep["sets"]["calibrated"]["run"] is False
    assert "calibrated" in rep["sets"]["calibrated"]["reason"]
    assert rep["sets"]["commissioned"]["run"] is False  # nothing but commissioning records to judge
    assert rep["sets"]["commissioned"]["reason"] == "no recordings to judge beyond the commissioning set"


@pytest.mark.parametrize("kwargs", [{"machines": 0}, {"commission_records": 2}, {"speeds_hz": ()},
                                    {"healthy_records": -1}])
def test_bad_arguments_are_refused(reference: Baseline, kwargs: dict) -> None:
    with pytest.raises(ValueError):
        evaluate_off_reference(SENSOR, reference=reference, **kwargs)


def test_the_half_order_is_affine_in_the_gas_torque_scale() -> None:
    paper, physical = load_parameter_set("paper"), load_parameter_set("physical")
    assert physical.pressure.scale / paper.pressure.scale == pytest.approx(1 / 2.3785, rel=1e-3)
    low = paper.with_values({"pressure.scale": 0.5}, "test: a weaker engine")
    specs = [VariantSpec(Condition(30.0), p, 0.0, 1) for p in (low, paper, physical)]
    z = [complex(f.value(CYCLE_PHASOR_FEATURES[0]), f.value(CYCLE_PHASOR_FEATURES[1]))
         for _, f in simulate_features(specs, SENSOR, duration_s=2.0, workers=1)]
    # z(s) = z_motored + s z_combustion: the line through the two others predicts the physical engine's
    s_low, s_paper, s_phys = 0.5, paper.pressure.scale, physical.pressure.scale
    predicted = z[0] + (s_phys - s_low) / (s_paper - s_low) * (z[1] - z[0])
    assert abs(z[2] - predicted) < 0.03 * abs(z[2])
    assert abs(z[2]) < 0.5 * abs(z[1])  # about half the reference's 0.5x


def test_a_machine_with_the_physical_gas_torque_is_judged_by_both(reference: Baseline) -> None:
    physical = load_parameter_set("physical")
    rep = evaluate_off_reference(SENSOR, reference=reference, machines=1, seed=8, commission_records=3,
                                 healthy_records=2, misfire_repeats=1, crack_repeats=0, duration_s=2.0,
                                 speeds_hz=SPEEDS, parameters=physical, spread={}).to_dict()
    assert rep["machines"][0]["gas_scale"] == 1.0 and rep["machines"][0]["pressure_scale"] == physical.pressure.scale
    # the reference bands hold 0.5x of an engine 2.38 times stronger: its healthy 0.5x (under half
    # the reference's, test above) lies far below them, so the reference never calls this machine normal
    for speed in SPEEDS:
        band = reference.require_bands_at(speed)["0.5x"]
        assert band.min > 0.6 * band.mean  # room for the day-to-day spread, not for 0.42
    ref = rep["sets"]["reference"]
    assert ref["healthy"]["cases"] == 4 and ref["healthy"]["verdicts"].get("normal", 0) == 0
    # its own baseline holds its own 0.5x: a full misfire of either cylinder is found against it
    own = rep["sets"]["commissioned"]
    assert own["run"] is True and own["healthy"]["cases"] == 4
    assert own["misfire"]["full"]["cases"] == 4 and own["misfire"]["full"]["detected"] == 4


class TestBeyondOwnSpread:
    def test_departure_against_the_range(self) -> None:
        healthy = [1.0, 1.2, 1.1, 1.4]  # median 1.15, range 0.4
        assert beyond_own_spread(1.56, healthy) and beyond_own_spread(0.74, healthy)
        assert not beyond_own_spread(1.54, healthy) and not beyond_own_spread(0.76, healthy)

    def test_identical_healthy_records_make_any_change_beyond(self) -> None:
        assert beyond_own_spread(1.0 + 1e-9, [1.0, 1.0, 1.0]) and not beyond_own_spread(1.0, [1.0, 1.0])


def test_fault_verdicts_are_those_naming_a_fault() -> None:
    assert [v for v in VERDICTS if is_fault(v)] == ["misfire", "crack", "misfire+crack"]
    assert not is_fault("baseline-mismatch") and not is_fault("no-baseline") and not is_fault("normal")


def test_a_machine_drawn_here_commissioned_then_diagnosed(reference: Baseline) -> None:
    """A machine whose parameters this test sets (half the damping again, 0.7 of the gas torque, 5 %
    more flywheel inertia: a reshaped response, not a scaled one), commissioned from four records
    per speed, then new records of it judged against the reference and against its own baseline."""
    import dataclasses

    from diagnostics import diagnose, rule_preset
    from service.pipeline.evaluation import without_cycle_reference
    from service.pipeline.machines import Machine, machine_record
    from service.pipeline.offreference import commissioned_baseline
    from simulator import Imperfections

    paper = load_parameter_set("paper")
    factors = {"damping.C1": 1.5, "damping.C2": 1.5, "damping.absorber_damping": 0.5, "pressure.scale": 0.7,
               "crankshaft.I3": 1.05}
    params = paper.with_values({k: float(paper.get(k)) * f for k, f in factors.items()}, "drawn by the test")
    machine = Machine(index=0, seed=77, params=params, factors=factors, imperfections=Imperfections())
    plan: list[tuple[str, VariantSpec]] = []
    for speed in SPEEDS:
        plan += [("commission", machine_record(machine, SENSOR, speed, len(plan) + i)) for i in range(4)]
        plan += [("healthy", machine_record(machine, SENSOR, speed, 100 + len(plan) + i)) for i in range(2)]
        plan.append(("misfire", machine_record(machine, SENSOR, speed, 200 + len(plan), misfire_cylinder=1,
                                               misfire_fraction=1.0)))
    # a healthy record 0.9 Hz above the top commissioned speed: beyond the speeds its records ran at
    # (±0.4 Hz), within the grouping tolerance (1 Hz) the covered range states
    edge = machine_record(machine, SENSOR, SPEEDS[-1], 300)
    plan.append(("edge", dataclasses.replace(edge, condition=dataclasses.replace(edge.condition,
                                                                                 speed_hz=SPEEDS[-1] + 0.9))))
    feats = [without_cycle_reference(f) for _, f in simulate_features([s for _, s in plan], SENSOR, duration_s=4.0)]
    own = commissioned_baseline([f for (role, _), f in zip(plan, feats, strict=True) if role == "commission"],
                                SENSOR, machine.params.name, speeds_hz=SPEEDS)
    assert own.metadata["tolerance"]["pooled"]["dof"] == 6  # 8 records at 2 speeds
    rules = rule_preset("sideband")
    for (role, _), f in zip(plan, feats, strict=True):
        if role == "commission":
            continue
        against_own = diagnose(f, own, rules=rules).verdict
        against_reference = diagnose(f, reference, rules=rules).verdict
        if role == "misfire":
            assert against_own == "misfire" and against_reference == "misfire", (against_own, against_reference)
        else:
            assert against_own == "normal", (role, f.crank_hz, against_own)
            assert not is_fault(against_reference), (role, against_reference)


def test_a_rotation_crack_at_low_speed_is_seen_by_the_flywheel_pickup_against_its_own_baseline() -> None:
    """A machine whose imperfections this test sets (a weak 0.4 % coupling modulation, whose healthy
    0.5x+1fd line the day's noise rivals, hunting, a cylinder imbalance), commissioned from four
    flywheel-pickup records at 22 and 26 Hz: new healthy records stay normal, and a rotation-governed
    crack of K_open/Kd0 = 0.5 (the simulator's, not the diagnosis') is a crack at both speeds, its first
    sideband's phasor moved beyond its threshold."""
    from diagnostics import diagnose, rule_preset
    from service.pipeline.evaluation import without_cycle_reference
    from service.pipeline.machines import Machine, machine_record
    from service.pipeline.offreference import commissioned_baseline
    from simulator import Imperfections

    sensor, speeds = "flywheel-pickup", (22.0, 26.0)
    paper = load_parameter_set("paper")
    factors = {"damping.coupling_damping": 1.3, "pressure.scale": 0.8}
    params = paper.with_values({k: float(paper.get(k)) * f for k, f in factors.items()}, "drawn by the test")
    imperfections = Imperfections(coupling_modulation=0.004, coupling_phase_deg=120.0, hunting=0.001, hunting_hz=0.5,
                                  cylinder_imbalance=0.03)
    machine = Machine(index=0, seed=91, params=params, factors=factors, imperfections=imperfections)
    plan: list[tuple[str, VariantSpec]] = []
    for speed in speeds:
        plan += [("commission", machine_record(machine, sensor, speed, len(plan) + i)) for i in range(4)]
        plan += [("healthy", machine_record(machine, sensor, speed, 100 + len(plan) + i)) for i in range(2)]
        plan.append(("crack", machine_record(machine, sensor, speed, 200 + len(plan), crack_model="rotation",
                                             crack_stiffness_ratio=0.5)))
    feats = [without_cycle_reference(f) for _, f in simulate_features([s for _, s in plan], sensor)]
    own = commissioned_baseline([f for (role, _), f in zip(plan, feats, strict=True) if role == "commission"],
                                sensor, machine.params.name, speeds_hz=speeds)
    rules = rule_preset("sideband")
    for (role, spec), f in zip(plan, feats, strict=True):
        if role == "commission":
            continue
        d = diagnose(f, own, rules=rules)
        (moved,) = [x for x in d.findings if x.feature == "0.5x+1fd_change"]
        if role == "healthy":
            assert d.verdict == "normal" and not moved.exceeded, (spec.condition.speed_hz, d.verdict, moved)
        else:
            assert d.verdict == "crack" and moved.exceeded, (spec.condition.speed_hz, d.verdict, moved)
