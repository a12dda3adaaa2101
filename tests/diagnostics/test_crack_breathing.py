"""The crack gate's reason: the severity model's record of how its simulated cracks breathed.

Truth: hand-made breathing records (a crack open 0 % of the time under a stated mean torque,
and one open 40 %) and hand-made bands; the sentences are the ones the record implies.
"""

from __future__ import annotations

import pytest

from diagnostics.baseline import Band, Baseline, GridPoint, Provenance
from diagnostics.errors import SeverityModelError
from diagnostics.features import Features
from diagnostics.rules import diagnose, rule_preset
from diagnostics.severity import CrackBreathing, SeverityCurve, SeverityModel, SeverityRelation


def _band(lo: float, hi: float) -> Band:
    return Band(min=lo, max=hi, mean=0.5 * (lo + hi), std=(hi - lo) / 4, count=20)


def _baseline(breathing: list[CrackBreathing] | None) -> Baseline:
    """Sideband band 0.001-0.005 (threshold 0.0064); a K 0.3 crack gives sideband_index 0.004 at 20 Hz."""
    bands = {"0.5x": _band(100.0, 110.0), "1x": _band(0.5, 1.5), "5fd": _band(1.8, 2.0),
             "ripple_index": _band(-0.002, 0.004), "sideband_index": _band(0.001, 0.005)}
    curves = (SeverityCurve(20.0, (0.001, 0.004, 0.006), (1.0, 0.3, 0.1)),
              SeverityCurve(40.0, (0.002, 0.02, 0.03), (1.0, 0.3, 0.1)))
    meta = {} if breathing is None else {"crack_breathing": [b.to_dict() for b in breathing]}
    model = SeverityModel(relations=(SeverityRelation("crack", "sideband_index", "stiffness_ratio", "value", curves),),
                          metadata=meta)
    return Baseline(asset="a", sensor="driven-encoder", grid=(GridPoint(20.0, bands), GridPoint(40.0, bands)),
                    provenance=Provenance(source="simulation", seed=1, created_at="2026-12-24T05:00:00Z"),
                    severity=model)


SLOW = Features(crank_hz=20.0, components={"0.5x": 105.0, "1x": 1.0, "5fd": 1.9}, ripple_index=0.001,
                indices={"sideband_index": 0.003})


class TestCrackBreathing:
    def test_round_trip_and_nearest_crack(self) -> None:
        b = CrackBreathing(20.0, "stress", (1.0, 0.9, 0.3), (0.0, 0.2, 0.35), 144.9)
        assert CrackBreathing.from_dict(b.to_dict()) == b
        assert b.open_fraction(0.3) == 0.35
        assert b.open_fraction(0.8) == 0.2  # nearest cracked ratio; the healthy shaft's row is not a crack

    @pytest.mark.parametrize("bad", [dict(open_fractions=(0.0, 1.5)), dict(stiffness_ratios=(1.0,)),
                                     dict(crack_model="")])
    def test_malformed_records_are_refused(self, bad: dict) -> None:
        args = dict(crank_hz=20.0, crack_model="stress", stiffness_ratios=(1.0, 0.3), open_fractions=(0.0, 0.0),
                    mean_torque_nm=10.0) | bad
        with pytest.raises(SeverityModelError):
            CrackBreathing(**args)

    def test_reason_stays_closed_or_spread(self) -> None:
        closed = CrackBreathing(20.0, "stress", (1.0, 0.3), (0.0, 0.0), 144.9)
        assert closed.hidden_reason(0.3).startswith("under 145 N m mean torque this crack stays closed")
        breathing = CrackBreathing(20.0, "stress", (1.0, 0.3), (0.0, 0.4), 16.1)
        assert breathing.hidden_reason(0.3).startswith("the healthy machine's own spread hides it")
        unloaded = CrackBreathing(20.0, "twist", (1.0, 0.3), (0.0, 0.0), 0.0)
        assert unloaded.hidden_reason(0.3).startswith("without a mean torque this crack stays closed")


class TestGateReason:
    def test_the_note_names_the_closed_crack(self) -> None:
        bl = _baseline([CrackBreathing(20.0, "stress", (1.0, 0.3), (0.0, 0.0), 144.9),
                        CrackBreathing(40.0, "stress", (1.0, 0.3), (0.0, 0.3), 144.9)])
        d = diagnose(SLOW, bl, rules=rule_preset("sideband"))
        assert d.crack_assessable is False and d.conditions == ("crack-not-assessable",)
        assert "under 145 N m mean torque this crack stays closed" in d.notes[0]
        assert "spread" not in d.notes[0]

    def test_the_note_names_the_spread_where_the_crack_breathes(self) -> None:
        bl = _baseline([CrackBreathing(20.0, "stress", (1.0, 0.3), (0.0, 0.45), 16.1)])
        d = diagnose(SLOW, bl, rules=rule_preset("sideband"))
        assert d.crack_assessable is False
        assert "the healthy machine's own spread hides it (the crack is open 45 % of the time" in d.notes[0]

    def test_a_model_without_the_record_keeps_the_old_sentence(self) -> None:
        d = diagnose(SLOW, _baseline(None), rules=rule_preset("sideband"))
        assert d.notes[0].endswith("the healthy machine's own spread hides it")


class TestCylinderDifference:
    def test_graded_from_the_misfire_fraction(self) -> None:
        # a misfire of fraction m leaves the cylinder g (1 - m) against the other's g: 2 m / (2 - m) of their mean
        model = SeverityModel()
        for m in (0.25, 0.5, 1.0):
            assert model.cylinder_difference(m, 20.0)["cylinder_difference"] == pytest.approx(2 * m / (2 - m))
        assert model.cylinder_difference(0.25, 20.0)["compensated"] is None

    def test_compensation_is_read_at_the_nearest_speed_and_fraction(self) -> None:
        meta = {"misfire_compensation": [
            {"crank_hz": 20.0, "misfire_fractions": [0.25, 0.5, 1.0], "compensated": [True, True, True]},
            {"crank_hz": 50.0, "misfire_fractions": [0.25, 0.5, 1.0], "compensated": [True, True, False]}]}
        curves = (SeverityCurve(20.0, (0.2, 0.6, 1.0), (1.0, 0.5, 0.0)),
                  SeverityCurve(50.0, (0.2, 0.6, 1.0), (1.0, 0.5, 0.0)))
        model = SeverityModel(relations=(SeverityRelation("misfire", "0.5x", "misfire_fraction", "ratio_to_normal",
                                                          curves),), metadata=meta)
        est = model.estimate("misfire", "0.5x", 20.0, 48.0, normal_mean=100.0)  # ratio 0.2: a full misfire
        assert est is not None and est["misfire_fraction"] == pytest.approx(1.0)
        assert est["cylinder_difference"] == pytest.approx(2.0) and est["compensated"] is False
        est = model.estimate("misfire", "0.5x", 60.0, 21.0, normal_mean=100.0)  # ratio 0.6: half
        assert est is not None and est["compensated"] is True
        assert est["cylinder_difference"] == pytest.approx(2 / 3)
