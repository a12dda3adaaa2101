"""The severity tables' cracks breathe as the operating point lets them (the stress-based crack).

Truth: a crack that never opens leaves every feature exactly as the healthy shaft's (the
ratio-1 row of the same table); the rated torque from the engine's own full-fuel mean torque;
an unloaded shaft's crack breathes with the vibration's torsion.
"""

import math

import pytest

from service.pipeline.simulated import CRACK_RATIOS, MISFIRE_FRACTIONS, OperatingPoint, severity_model
from simulator.assembly import DrivetrainModel
from simulator.presets import load_parameter_set


@pytest.fixture(scope="module")
def paper():
    return load_parameter_set("paper")


def test_under_the_rated_torque_the_crack_stays_closed_and_the_gate_says_so(paper):
    # a propeller matched to the engine at 20 Hz: the full-fuel torque there (at 60 Hz the inertia
    # torques' swing exceeds the mean and the crack opens about 40 % of the time)
    params = paper.with_values({"load.rated_crank_hz": 20.0}, "test: propeller rated at 20 Hz")
    model = severity_model(params, "driven-encoder", [20.0], duration_s=2.0, workers=1,
                           operating=OperatingPoint(mean_load="propeller"))
    assert model.metadata["crack_model"] == "stress"
    breathing = model.crack_breathing(20.0)
    assert breathing is not None and breathing.crack_model == "stress"
    m = DrivetrainModel(params)
    _theta, full = m.cylinder_torque(2 * math.pi * 20.0, firing=1.0)
    assert breathing.mean_torque_nm == pytest.approx(2 * full.mean() / m.ratio, rel=1e-9)  # 144.9 N m
    assert set(breathing.open_fractions) == {0.0}
    assert model.hidden_crack_reason(0.3, 20.0).startswith("under 145 N m mean torque this crack stays closed")
    # a crack that never opens changes nothing: every ratio's features are the healthy shaft's
    for feature in ("5fd", "sideband_index"):
        (row,) = model.metadata["crack_signatures"][feature]
        assert row["stiffness_ratios"] == list(CRACK_RATIOS)
        assert len(set(row["values"])) == 1
    # at full fuel the governor cannot make up a misfire
    (comp,) = model.metadata["misfire_compensation"]
    assert comp["misfire_fractions"] == [f for f in MISFIRE_FRACTIONS if f > 0]
    assert comp["compensated"] == [False] * len(comp["misfire_fractions"])


def test_unloaded_the_crack_breathes_with_the_vibration(paper):
    model = severity_model(paper, "driven-encoder", [20.0], duration_s=2.0, workers=1)
    breathing = model.crack_breathing(20.0)
    assert breathing is not None and breathing.mean_torque_nm == 0.0
    cracked = [f for r, f in zip(breathing.stiffness_ratios, breathing.open_fractions, strict=True) if r < 1.0]
    assert all(0.3 < f < 0.9 for f in cracked)
    assert model.hidden_crack_reason(0.3, 20.0).startswith("the healthy machine's own spread hides it")
    assert model.metadata["misfire_compensation"][0]["compensated"] == [False] * 4  # nothing refuels unloaded


def test_a_loaded_breathing_crack_beyond_the_spread_is_a_crack(paper):
    """Under the propeller law a stress crack that breathes moves the sidebands beyond the (idealised) spread."""
    from diagnostics.rules import diagnose, rule_preset
    from service.pipeline.simulated import features_of, simulate_baseline
    from simulator.response import Condition, simulate_many

    loaded = OperatingPoint(mean_load="propeller")
    bl = simulate_baseline(None, "driven-encoder", (20.0, 24.0), variants=6, seed=3, duration_s=6.0,
                           imperfections=False, operating=loaded)
    conds = [Condition(22.0, crack_stiffness_ratio=0.3, crack_model="stress", mean_load="propeller"),
             Condition(22.0, mean_load="propeller")]
    cracked, healthy = (features_of(r, "driven-encoder", noise_v=0.01, seed=5)
                        for r in simulate_many(paper, conds, duration_s=6.0))
    d = diagnose(cracked, bl, rules=rule_preset("sideband"))
    assert d.verdict == "crack" and d.crack_assessable is True
    h = diagnose(healthy, bl, rules=rule_preset("sideband"))
    assert h.verdict == "normal"
