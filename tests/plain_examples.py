"""One example object of every class with a plain JSON form, and the exact text that form had.

The texts under ``tests/plain_golden/`` were written by this module from the code as it was
*before* the classes moved onto the shared codec (:mod:`plaindata`), each by the method the
files, job parameters, API bodies and ``--json`` outputs are written with; they are the
contract the converted classes must still meet byte for byte
(``tests/test_plain_golden.py``). Regenerate only for a deliberate change of a published form:
``.venv/bin/python -m tests.plain_examples --write``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).resolve().parent / "plain_golden"


def _dumps(plain: Any) -> str:
    return json.dumps(plain, indent=2) + "\n"


def _band(lo: float, hi: float) -> Any:
    from diagnostics import Band
    return Band(min=lo, max=hi, mean=(lo + hi) / 2, std=(hi - lo) / 4, count=12)


def _calibration() -> Any:
    from diagnostics.calibration import HoleCalibration
    return HoleCalibration(pulses_per_rev=4, spacing_rad=(math.pi / 2 + 0.01, math.pi / 2 - 0.01, math.pi / 2,
                                                          math.pi / 2),
                           std_error_rad=(0.001, 0.002, 0.001, 0.003), revolutions=40, sensor="driven-encoder",
                           note="self-calibrated", blocked_holes=(3,))


def _severity() -> Any:
    from diagnostics import DepthMap, SeverityCurve, SeverityModel, SeverityRelation
    rel = SeverityRelation("misfire", "0.5x", "misfire_fraction", "ratio_to_normal",
                           (SeverityCurve(20.0, (0.72, 1.0), (1.0, 0.0)),))
    return SeverityModel(relations=(rel,), crack_depth=DepthMap((1.0, 0.5), (0.0, 9.0)),
                         metadata={"seed": 7, "parameter_set": "beta14-tmc40p"})


def grid_point() -> Any:
    from diagnostics.baseline import GridPoint
    return GridPoint(crank_hz=20.0, bands={"0.5x": _band(100.0, 110.0), "5fd": _band(1.0, 1.5)},
                     speed_range_hz=(19.8, 20.3))


def grid_point_unset_range() -> Any:
    from diagnostics.baseline import GridPoint
    return GridPoint(crank_hz=30.0, bands={"0.5x": _band(90.0, 95.0)})


def baseline() -> Any:
    from diagnostics import Baseline, Provenance
    return Baseline(asset="engine-7", sensor="driven-encoder", grid=(grid_point(), grid_point_unset_range()),
                    provenance=Provenance(source="recordings", seed=None, parameters={"records": 6},
                                          created_at="2026-12-20T08:00:00Z"),
                    metadata={"note": "golden", "tolerance": {"coverage": 0.9}}, severity=_severity(),
                    record_s=9.5, encoder_calibration=_calibration())


def baseline_plain() -> Any:
    from diagnostics import Baseline, Provenance
    return Baseline(asset="engine-8", sensor="flywheel-pickup", grid=(grid_point_unset_range(),),
                    provenance=Provenance(source="simulation", seed=3, parameters={"duration_s": 10.0},
                                          created_at="2026-12-20T08:00:00Z"))


def features() -> Any:
    from diagnostics import Features
    return Features(24.0, {"0.5x": 101.5, "1x": 12.25, "5fd": 1.125}, 0.0625, {"sideband_index": 0.5}, 9.75,
                    ("a run-up",))


def imperfections() -> Any:
    from simulator import Imperfections
    return Imperfections(encoder_eccentricity_um=20.0, hole_error_deg=0.05, hole_error_seed=4, backlash_um=103.0,
                         coupling_order=2, hunting=0.002, speed_ramp=-0.004, cylinder_imbalance=0.05)


def parameters() -> Any:
    from simulator import DrivetrainParameters
    return DrivetrainParameters().with_values({"gearbox.Kc": 2.5e5, "load.amplitudes": (1.0, 0.5, 0.25)},
                                              "fitted to recordings (golden)")


def rule_config() -> Any:
    from diagnostics import rule_preset
    return rule_preset("sideband")


def margin() -> Any:
    from diagnostics import Margin
    return Margin(0.3, 0.05, 1.0)


def diagnosis() -> Any:
    from diagnostics import Diagnosis, Finding
    finding = Finding(rule="misfire", feature="0.5x", value=80.0, band=_band(100.0, 110.0), margin=2.5,
                      threshold=97.5, direction="below", exceeded=True, severity={"misfire_fraction": 0.5})
    return Diagnosis(verdict="misfire", crank_hz=20.0, findings=(finding,), components={"0.5x": 80.0},
                     ripple_index=0.1, reason="0.5x below its band", cylinder=1, cylinder_reason="phase")


def _quality() -> Any:
    from diagnostics.extract import ExtractionQuality
    return ExtractionQuality(
        sensor="driven-encoder", pulses_per_rev=60, pulses_found=600, pulses_rejected=1, glitches_rejected=0,
        extra_pulses_removed=0, pulses_repaired=2, max_gap_pulses=1, pulses_used=598, revolutions=9.9,
        period_jitter=0.01, timing_noise_s=1e-6, harmonic_limit=15.0, harmonic_limit_hz=140.0,
        components_above_limit=("9fd",), threshold_v=3.5, adaptive_threshold=False, signal_min_v=0.0,
        signal_max_v=5.0, calibration_applied=True, calibration_offset=3, calibration_match=0.98,
        flags=("short",), notes=("a note",))


def extraction(with_speed: bool = True) -> Any:
    from diagnostics import SpeedStatistics
    from diagnostics.extract import Extraction
    speed = SpeedStatistics(20.0, 19.9, 20.1, 0.001, 0.002, 0.01, True, "steady", 0.5, 9.5) if with_speed else None
    return Extraction(shaft_hz=6.0, crank_hz=20.0, quality=_quality(), components={"0.5x": 100.0, "5fd": 1.5},
                      ias_time_s=np.linspace(0.0, 1.0, 5), ias_deg_s=np.full(5, 2160.0), ias_sample_rate_hz=360.0,
                      pulse_times_s=np.linspace(0.0, 1.0, 7), speed=speed, crank_ratio=10 / 3)


def order_map() -> Any:
    from diagnostics.orders import OrderMap
    return OrderMap(time_s=np.array([0.5, 1.0, 1.5]), crank_hz=np.array([19.75, 20.0, 20.25]),
                    orders=np.array([0.0, 0.5, 1.0]), amplitude_deg_s=np.arange(9.0).reshape(3, 3),
                    labels=("0.5x", "1x"), components_deg_s=np.array([[1.0, 2.0], [1.5, 2.5], [1.25, 2.25]]),
                    window_crank_revs=8.0)


def evaluation_report() -> Any:
    from service.pipeline.evaluation import EvaluationReport
    return EvaluationReport(sensor="driven-encoder", cases=12, rules={"paper": {"false_alarm_rate": 0.0}},
                            baseline={"grid_hz": [20.0, 30.0]})


def off_reference_report() -> Any:
    from service.pipeline.offreference import OffReferenceReport
    return OffReferenceReport(sensor="flywheel-pickup", setup={"machines": 2},
                              machines=[{"index": 0}, {"index": 1}], sets={"own": {"cases": 4}})


def machine() -> Any:
    from service.pipeline.machines import draw_machine
    from simulator import DrivetrainParameters
    return draw_machine(DrivetrainParameters(), 2024, 1)


def machine_calibration() -> Any:
    from service.pipeline.calibration import MachineCalibration
    return MachineCalibration(parameters=parameters(), start={"gearbox.Kc": 2.0e5}, values={"gearbox.Kc": 2.5e5},
                              sigma_log={"gearbox.Kc": 0.05}, prior_sigma_log={"gearbox.Kc": None},
                              determined_by={"gearbox.Kc": "recordings"},
                              residuals=[{"crank_hz": 20.0, "feature": "0.5x", "residual": 0.1}],
                              rms_log_residual=0.02, chi2_reduced=1.1,
                              records=[{"name": "a.wav", "sha256": "00", "sensor": "driven-encoder",
                                        "crank_hz": 20.0}], rounds=2, notes=["one note"])


#: File name -> (builder, how the published text is written from the object).
EXAMPLES: dict[str, tuple[Callable[[], Any], Callable[[Any], str]]] = {
    "grid_point.json": (grid_point, lambda o: _dumps(o.to_dict())),
    "grid_point_unset_range.json": (grid_point_unset_range, lambda o: _dumps(o.to_dict())),
    "baseline.json": (baseline, lambda o: o.to_json()),
    "baseline_plain.json": (baseline_plain, lambda o: o.to_json()),
    "features.json": (features, lambda o: o.to_json()),
    "imperfections.json": (imperfections, lambda o: _dumps(o.to_dict())),
    "parameters.json": (parameters, lambda o: _dumps(o.to_dict())),
    "hole_calibration.json": (_calibration, lambda o: _dumps(o.to_dict())),
    "severity_model.json": (_severity, lambda o: _dumps(o.to_dict())),
    "rule_config.json": (rule_config, lambda o: _dumps(o.to_dict())),
    "margin.json": (margin, lambda o: _dumps(o.to_dict())),
    "diagnosis.json": (diagnosis, lambda o: _dumps(o.to_dict())),
    "extraction.json": (extraction, lambda o: _dumps(o.to_dict())),
    "extraction_no_speed.json": (lambda: extraction(False), lambda o: _dumps(o.to_dict())),
    "order_map.json": (order_map, lambda o: _dumps(o.to_dict())),
    "evaluation_report.json": (evaluation_report, lambda o: _dumps(o.to_dict())),
    "off_reference_report.json": (off_reference_report, lambda o: _dumps(o.to_dict())),
    "machine.json": (machine, lambda o: _dumps(o.to_dict())),
    "machine_calibration.json": (machine_calibration, lambda o: _dumps(o.to_dict())),
}


def text(name: str) -> str:
    """The published text of example ``name`` as the code now writes it."""
    build, write = EXAMPLES[name]
    return write(build())


def main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print("usage: python -m tests.plain_examples --write", file=sys.stderr)
        return 2
    GOLDEN.mkdir(exist_ok=True)
    for name in EXAMPLES:
        (GOLDEN / name).write_text(text(name), encoding="utf-8")
        print(GOLDEN / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
