"""Every dataclass on the shared codec (:class:`plaindata.PlainData`) keeps its plain form and round-trips.

Truth: for each class an example built here, the keys of its JSON form written out by
hand in the order the files and ``--json`` outputs have always had (a stored baseline, a
diagnosis, a report must stay byte-identical), and the example itself, which must come
back equal after a trip through JSON text.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from diagnostics import (
    Band,
    CrackBreathing,
    DepthMap,
    Detectability,
    Diagnosis,
    Features,
    Finding,
    FitCheck,
    Margin,
    Provenance,
    RuleConfig,
    SensorConfig,
    SeverityCurve,
    SeverityModel,
    SeverityRelation,
    SpeedStatistics,
    ToleranceSpec,
)
from diagnostics.calibration import HoleCalibration
from diagnostics.extract import ExtractionQuality
from plaindata import PlainData
from simulator import Condition, Imperfections, ModalResult, OperatingPoint
from simulator.calibrate import CalibrationResult
from simulator.identify import IdentificationResult, RowCheck
from simulator.modal import ModeRange
from tests import plain_examples

BAND = Band(min=1.0, max=3.0, mean=2.0, std=0.5, count=4)
CURVE = SeverityCurve(crank_hz=20.0, measures=(1.0, 2.0, 4.0), severities=(0.0, 0.5, 1.0))
RELATION = SeverityRelation(fault="misfire", feature="0.5x", severity="misfire_fraction", measure="ratio_to_normal",
                            curves=(SeverityCurve(crank_hz=20.0, measures=(0.7, 1.0), severities=(1.0, 0.0)),))
FINDING = Finding(rule="misfire", feature="0.5x", value=0.5, band=BAND, margin=0.1, threshold=0.9,
                  direction="below", exceeded=True, severity={"misfire_fraction": 0.8, "flag": None})
FIT = FitCheck(checked=True, fits=False, factor=0.8, factors={"0.5x": 0.8, "1.5x": 0.79}, side="below",
               residual_ratio=0.1, turn_deg=2.0, findings=(FINDING,), reason="one factor")
QUALITY = ExtractionQuality(
    sensor="driven-encoder", pulses_per_rev=60, pulses_found=600, pulses_rejected=1, glitches_rejected=0,
    extra_pulses_removed=0, pulses_repaired=2, max_gap_pulses=1, pulses_used=598, revolutions=9.9,
    period_jitter=0.01, timing_noise_s=1e-6, harmonic_limit=15.0, harmonic_limit_hz=140.0,
    components_above_limit=("9fd",), threshold_v=3.5, adaptive_threshold=False, signal_min_v=0.0,
    signal_max_v=5.0, calibration_applied=False, calibration_offset=None, calibration_match=None,
    flags=("short",), notes=("a note",))

#: (example, the keys of its plain form in their order).
CASES: list[tuple[PlainData, list[str]]] = [
    (BAND, ["min", "max", "mean", "std", "count"]),
    (Provenance(source="simulation", seed=3, parameters={"variants": 20, "grid": [20.0, 24.0]},
                created_at="2026-12-12T05:30:00Z"), ["source", "seed", "parameters", "created_at"]),
    (CURVE, ["crank_hz", "measures", "severities"]),
    (RELATION, ["fault", "feature", "severity", "measure", "curves"]),
    (DepthMap(stiffness_ratios=(1.0, 0.9, 0.5), depths_mm=(0.0, 3.0, 8.0)), ["stiffness_ratios", "depths_mm"]),
    (CrackBreathing(crank_hz=24.0, crack_model="stress", stiffness_ratios=(1.0, 0.5), open_fractions=(0.0, 0.4),
                    mean_torque_nm=12.0),
     ["crank_hz", "crack_model", "stiffness_ratios", "open_fractions", "mean_torque_nm"]),
    (SeverityModel(relations=(RELATION,), crack_depth=DepthMap(stiffness_ratios=(1.0, 0.5), depths_mm=(0.0, 9.0)),
                   metadata={"seed": 1}), ["format", "version", "relations", "crack_depth", "metadata"]),
    (Detectability(crank_hz=20.0, misfire_fraction=0.3, misfire_note="", crack_stiffness_ratio=None,
                   crack_depth_mm=None, crack_note="not assessable"),
     ["crank_hz", "misfire_fraction", "misfire_note", "crack_stiffness_ratio", "crack_depth_mm", "crack_note",
      "crack_found_by"]),
    (ToleranceSpec(coverage=0.9, confidence=0.95), ["method", "coverage", "confidence"]),
    (Margin(width_fraction=0.1, edge_fraction=0.05, absolute=0.2), ["width_fraction", "edge_fraction", "absolute"]),
    (FINDING, ["rule", "feature", "value", "band", "margin", "threshold", "direction", "exceeded", "severity"]),
    (FIT, ["checked", "fits", "factor", "factors", "side", "residual_ratio", "turn_deg", "findings", "reason",
            "signature", "coherence", "mismatch"]),
    (Diagnosis(verdict="misfire", crank_hz=20.0, findings=(FINDING,), components={"0.5x": 0.5}, ripple_index=0.1,
               reason="0.5x below its band", warnings=("w",), warning_codes=("short-record",), conditions=("c",),
               notes=("n",), crack_assessable=False, cylinder=2, cylinder_reason="phase", fit=FIT),
     ["verdict", "crank_hz", "findings", "components", "ripple_index", "reason", "warnings", "warning_codes",
      "conditions", "notes", "crack_assessable", "cylinder", "cylinder_reason", "fit", "caveats", "explanation"]),
    (HoleCalibration(pulses_per_rev=4, spacing_rad=(math.pi / 2 + 0.01, math.pi / 2 - 0.01, math.pi / 2, math.pi / 2),
                     std_error_rad=(0.01,) * 4, revolutions=30,
                     sensor="driven-encoder", note="self-calibrated", blocked_holes=(2,)),
     ["format", "pulses_per_rev", "spacing_rad", "std_error_rad", "revolutions", "sensor", "note", "blocked_holes"]),
    (SensorConfig(name="s", pulses_per_rev=30, threshold_v=None, hysteresis_v=None, crank_ratio=1.0),
     ["name", "pulses_per_rev", "threshold_v", "hysteresis_v", "crank_ratio", "hysteresis_fraction",
      "adaptive_window_s", "min_amplitude_fraction", "glitch_fraction", "missing_ratio", "extra_ratio",
      "max_repair_pulses", "shaft"]),
    (QUALITY, list(QUALITY.__dataclass_fields__)),
    (SpeedStatistics(20.0, 19.9, 20.1, 0.001, 0.002, 0.01, True, "steady", 0.5, 9.5),
     ["mean_hz", "min_hz", "max_hz", "drift", "wander_rms", "range", "steady", "trend", "start_s", "end_s"]),
    (Features(20.0, {"0.5x": 100.0, "5fd": 1.5}, 0.2, {"sideband_index": 1.0}, 10.0),
     ["crank_hz", "components", "ripple_index", "indices", "duration_s", "caveats"]),
    (RowCheck(system="gearbox", mode=2, consistent=False, reason="needs a stiffer mesh", note="n"),
     ["system", "mode", "consistent", "reason", "note"]),
    (IdentificationResult(values={"Ip": 1e-3}, cost=0.5, errors={"gearbox": [{"mode": 1, "error": 0.01}]},
                          checks=[RowCheck("coupled", 1, True, "ok")], singular_values=[2.0, 1.0],
                          weakest_direction={"Ip": 1.0}, alternatives=[{"cost": 0.6}]),
     ["values", "cost", "errors", "checks", "singular_values", "weakest_direction", "alternatives"]),
    (CalibrationResult(values={"scale": 1.1}, fit=[{"speed_hz": 20.0}], physical_fit=[]),
     ["values", "fit", "physical_fit"]),
    (ModeRange(mode=1, min_hz=10.0, max_hz=11.0), ["mode", "min_hz", "max_hz"]),
    (ModalResult(crankshaft=[ModeRange(1, 10.0, 11.0)], gearbox=[], coupled=[ModeRange(2, 50.0, 52.0)]),
     ["crankshaft", "gearbox", "coupled"]),
    (OperatingPoint(mean_load="propeller", backlash_um=103.0), ["mean_load", "backlash_um"]),
    (Imperfections(hunting=0.001, coupling_order=2), list(Imperfections.__dataclass_fields__)),
    (plain_examples.grid_point(), ["crank_hz", "speed_range_hz", "bands"]),
    (plain_examples.baseline(), ["format", "version", "asset", "sensor", "provenance", "metadata", "grid",
                                 "severity", "record_s", "encoder_calibration"]),
]

#: Forms that are written, never read back: (example, the keys of its plain form in their order).
WRITTEN: list[tuple[PlainData, list[str]]] = [
    (plain_examples.extraction(), ["shaft_hz", "crank_hz", "quality", "components", "speed"]),
    (plain_examples.extraction(with_speed=False), ["shaft_hz", "crank_hz", "quality", "components"]),
    (plain_examples.order_map(), ["window_crank_revs", "time_s", "crank_hz", "components", "unit"]),
    (plain_examples.evaluation_report(), ["sensor", "cases", "baseline", "rules"]),
    (plain_examples.off_reference_report(), ["kind", "sensor", "setup", "targets", "machines", "sets"]),
    (plain_examples.machine(), ["index", "seed", "gas_scale", "largest_imperfection", "pressure_scale", "factors",
                                "imperfections"]),
    (plain_examples.machine_calibration(), [
        "values", "start", "sigma_log", "prior_sigma_log", "determined_by", "priors", "residuals",
        "rms_log_residual", "chi2_reduced", "records", "rounds", "notes", "identifiability", "parameters"]),
]

#: The one class whose plain form stays hand-written (its comment says why): the parameter file.
HAND_WRITTEN = {"simulator/parameters.py": 2}


def _ids() -> list[str]:
    return [type(obj).__name__ for obj, _ in CASES]


@pytest.mark.parametrize(("obj", "keys"), CASES, ids=_ids())
def test_plain_form_keeps_its_keys_in_order(obj: PlainData, keys: list[str]) -> None:
    assert list(obj.to_dict()) == keys


@pytest.mark.parametrize(("obj", "keys"), CASES, ids=_ids())
def test_round_trip_through_json_text(obj: PlainData, keys: list[str]) -> None:
    text = json.dumps(obj.to_dict())
    back = type(obj).from_dict(json.loads(text))
    assert back == obj
    assert json.dumps(back.to_dict()) == text


def test_nested_objects_are_written_by_their_own_form() -> None:
    d: dict[str, Any] = FIT.to_dict()
    assert d["findings"][0]["band"] == {"min": 1.0, "max": 3.0, "mean": 2.0, "std": 0.5, "count": 4}
    assert SeverityModel(relations=(RELATION,)).to_dict()["relations"][0]["curves"][0] == {
        "crank_hz": 20.0, "measures": [0.7, 1.0], "severities": [1.0, 0.0]}


def test_condition_round_trips_with_its_imperfections() -> None:
    cond = Condition(24.0, misfire_cylinder=1, misfire_fraction=0.5, imperfections=Imperfections(pinion_te_um=3.0))
    plain = json.loads(json.dumps(cond.to_dict()))
    assert plain["imperfections"]["pinion_te_um"] == 3.0 and next(iter(plain)) == "speed_hz"
    assert Condition(**plain) == cond


def test_rule_config_writes_every_field_with_margins_as_objects() -> None:
    rules = RuleConfig()
    plain = rules.to_dict()
    assert list(plain) == list(RuleConfig.__dataclass_fields__)
    assert RuleConfig.from_dict(json.loads(json.dumps(plain))) == rules


@pytest.mark.parametrize(("obj", "keys"), WRITTEN, ids=[type(o).__name__ for o, _ in WRITTEN])
def test_written_form_keeps_its_keys_in_order(obj: PlainData, keys: list[str]) -> None:
    plain = obj.to_dict()
    assert list(plain) == keys
    json.dumps(plain, allow_nan=False)  # plain JSON: arrays became lists


def test_order_map_writes_each_component_as_its_column() -> None:
    om = plain_examples.order_map()
    assert om.to_dict()["components"] == {"0.5x": [1.0, 1.5, 1.25], "1x": [2.0, 2.5, 2.25]}


def test_no_other_hand_written_pair() -> None:
    root = Path(__file__).resolve().parents[1]
    found: dict[str, int] = {}
    for pkg in ("simulator", "diagnostics", "service"):
        for path in (root / pkg).rglob("*.py"):
            n = len(re.findall(r"^\s+def (?:to_dict|from_dict|as_dict|to_json|from_json)\(", path.read_text(), re.M))
            if n:
                found[str(path.relative_to(root))] = n
    assert found == HAND_WRITTEN
