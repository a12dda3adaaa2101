"""Evaluation part (c): each off-reference machine judged by a baseline of a model calibrated to it.

The plug of :func:`service.pipeline.offreference.evaluate_off_reference` (``calibrated=``):
:class:`CalibratedPlug` fits the simulator to a machine's commissioning features
(:func:`service.pipeline.calibration.calibrate_machine`, started from the reference set: a warm
start), builds the commissioned bands of the same records
(:func:`~service.pipeline.offreference.commissioned_baseline`), and lays the misfire and crack
signatures simulated on the fitted model onto them
(:func:`~service.pipeline.machine_signatures.with_machine_signatures`), so every diagnosis
states the machine's minimum detectable faults. :func:`evaluate_calibrated` runs the
off-reference evaluation with that plug and adds what only (c) has:

- ``calibration_accuracy``: true against fitted parameters over the machines (the truth is the
  machine's drawn value; the propeller-load factor's truth is 1, the machines do not draw it),
  per parameter the median and 90th-percentile |fitted/true - 1|, the share within +/-10 % and
  the share the fit says the recordings (not the prior) set;
- ``minimum_detectable_crack``: per machine and speed, crack recordings at the stated minimum
  detectable K_open/Kd0 of the calibrated baseline and at half of it (half the stiffness loss:
  K = (1 + K_min) / 2), with their detection rates against :data:`MINIMUM_DETECTABLE_TARGETS` and
  the rates the baseline predicts for them (:func:`diagnostics.crack_detection_at`: 0.9 at the
  level by construction; ``predicted_mean`` over the stated rows, ``predicted`` per row);
- ``crack_where_assessable``: the crack of each ratio counted where the diagnosis said it could
  assess a crack, and where the stated minimum detectable crack is at least that mild;
- the time each machine's calibration and signatures took.

Costs (measured, docs/evaluation.md): the fit uses the commissioning speeds given by
``fit_speeds_hz`` (default three of the five) and :data:`FIT_ROUNDS` rounds of the sensor-chain
correction; the signatures are simulated for :data:`SIGNATURE_DURATION_S` s.
"""

from __future__ import annotations

import math
import time
import warnings
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from diagnostics import (
    DEFAULT_RULE_PRESET,
    Baseline,
    Diagnosis,
    DiagnosticsWarning,
    Features,
    RuleConfig,
    crack_detection_at,
    diagnose,
    minimum_detectable,
    rule_preset,
)
from service.pipeline.calibration import MACHINE_PARAMETERS, CalibrationRecord, MachineCalibration, calibrate_machine
from service.pipeline.evaluation import lower_bound_95, upper_bound_95, without_cycle_reference
from service.pipeline.machine_signatures import with_machine_signatures
from service.pipeline.machines import COMMISSION_SPEEDS_HZ, MACHINE_SPREAD, Machine, draw_machine, machine_record
from service.pipeline.offreference import (
    CRACK_MODEL,
    DEVELOPMENT_SEED,
    MachineCase,
    OffReferenceReport,
    commissioned_baseline,
    evaluate_off_reference,
)
from service.pipeline.simulated import OperatingPoint, simulate_features
from simulator import DrivetrainParameters, load_parameter_set

__all__ = [
    "FIT_ROUNDS",
    "FIT_SPEEDS_HZ",
    "MINIMUM_DETECTABLE_TARGETS",
    "SIGNATURE_DURATION_S",
    "CalibratedPlug",
    "calibration_accuracy",
    "evaluate_calibrated",
    "half_crack",
]

#: Commissioning speeds the fit reads, Hz: three of the five (the ends and the middle; the orders'
#: speed dependence is smooth, and each fitted speed costs a chain simulation per round).
FIT_SPEEDS_HZ: tuple[float, ...] = (22.0, 30.0, 38.0)
#: Rounds of the sensor-chain correction in the evaluation's fits (docs/calibration.md: two leave a
#: bias of about 1 % in the gas-torque scale, well inside the +/-10 % target).
FIT_ROUNDS = 2
#: Length of each simulated signature run, s (noise-free steady runs: the order amplitudes of a
#: 4 s record match a 10 s one's to the chain's resolution, docs/evaluation.md).
SIGNATURE_DURATION_S = 4.0
#: Targets of the stated minimum detectable crack: found at that level in >= 90 %, at half of it
#: (half the stiffness loss) in <= 10 %.
MINIMUM_DETECTABLE_TARGETS: dict[str, float] = {"at_level_min": 0.90, "at_half_max": 0.10}
#: First record number of the minimum-detectable crack recordings (other days than the evaluation's).
_EXTRA_RECORD_BASE = 100_000


def half_crack(ratio: float) -> float:
    """The crack of half the stiffness loss of ``ratio`` (K_open/Kd0): ``(1 + ratio) / 2``.

    >>> half_crack(0.5), half_crack(0.9)
    (0.75, 0.95)
    """
    return 0.5 * (1.0 + float(ratio))


@dataclass
class CalibratedPlug:
    """``(commissioning features, sensor, asset) -> Baseline`` of a model calibrated to the machine.

    Keeps every machine's calibration (``calibrations``), baseline (``baselines``) and the time
    each step took (``timings``, s), by asset name. The crack signatures breathe by
    ``crack_model``: by default that of the evaluation's crack recordings
    (:data:`service.pipeline.offreference.CRACK_MODEL`), so the stated minimum detectable crack
    speaks of the crack the machines are given.
    """

    base: DrivetrainParameters
    speeds_hz: Sequence[float] = COMMISSION_SPEEDS_HZ
    fit_speeds_hz: Sequence[float] | None = FIT_SPEEDS_HZ
    rounds: int = FIT_ROUNDS
    signature_duration_s: float = SIGNATURE_DURATION_S
    operating: OperatingPoint = field(default_factory=OperatingPoint)
    rules: str = DEFAULT_RULE_PRESET
    crack_model: str = CRACK_MODEL
    calibrations: dict[str, MachineCalibration] = field(default_factory=dict)
    baselines: dict[str, Baseline] = field(default_factory=dict)
    timings: dict[str, dict[str, float]] = field(default_factory=dict)

    def _fit_records(self, features: Sequence[Features], sensor: str, asset: str) -> list[CalibrationRecord]:
        speeds = self.fit_speeds_hz
        keep = [f for f in features
                if speeds is None or min(abs(f.crank_hz - s) for s in speeds) <= 1.0]
        return [CalibrationRecord(sensor=sensor, features=f, name=f"{asset} commissioning record {i}")
                for i, f in enumerate(keep or features)]

    def __call__(self, features: Sequence[Features], sensor: str, asset: str) -> Baseline:
        """Calibrate to ``features``, commission their bands, lay the fitted model's signatures onto them."""
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            calibration = calibrate_machine(self._fit_records(features, sensor, asset), self.base,
                                            rounds=self.rounds)
        t1 = time.perf_counter()
        bands = commissioned_baseline(features, sensor, asset, speeds_hz=self.speeds_hz)
        baseline = with_machine_signatures(bands, calibration.parameters, duration_s=self.signature_duration_s,
                                           rules=self.rules, operating=self.operating,
                                           crack_model=self.crack_model)
        t2 = time.perf_counter()
        self.calibrations[asset] = calibration
        self.baselines[asset] = baseline
        self.timings[asset] = {"calibrate_s": t1 - t0, "signatures_s": t2 - t1}
        return baseline


def _truth(machine: Machine, key: str) -> float:
    """The machine's true value of a fitted parameter (the load factor: 1, not drawn)."""
    return 1.0 if key == "load.amplitudes" else float(machine.params.get(key))


def calibration_accuracy(plug: CalibratedPlug, machines: Sequence[Machine]) -> dict[str, Any]:
    """True against fitted parameters over ``machines``: per parameter the median and 90th-percentile
    |fitted/true - 1|, the share within +/-10 %, the share set by the recordings; per machine the errors."""
    rows: list[dict[str, Any]] = []
    for m in machines:
        cal = plug.calibrations.get(m.params.name)
        if cal is None:
            continue
        rows.append({"machine": m.index, "error": {k: cal.values[k] / _truth(m, k) - 1.0 for k in cal.values},
                     "determined_by": dict(cal.determined_by), "sigma_log": dict(cal.sigma_log),
                     "rms_log_residual": cal.rms_log_residual, **plug.timings.get(m.params.name, {})})
    per: dict[str, dict[str, Any]] = {}
    for p in MACHINE_PARAMETERS:
        errs = np.abs([r["error"][p.key] for r in rows if p.key in r["error"]])
        if not errs.size:
            continue
        drawn = p.key in MACHINE_SPREAD or p.key == "load.amplitudes"
        per[p.key] = {"machines": int(errs.size), "median_abs_error": float(np.median(errs)),
                      "p90_abs_error": float(np.percentile(errs, 90)), "within_10pct": float(np.mean(errs <= 0.10)),
                      "by_recordings": float(np.mean([r["determined_by"].get(p.key) == "recordings" for r in rows])),
                      "drawn": drawn}
    times = [r["calibrate_s"] for r in rows if "calibrate_s" in r]
    sig_times = [r["signatures_s"] for r in rows if "signatures_s" in r]
    return {"parameters": per, "machines": rows,
            "calibrate_s_median": float(np.median(times)) if times else None,
            "signatures_s_median": float(np.median(sig_times)) if sig_times else None,
            "fit": {"speeds_hz": None if plug.fit_speeds_hz is None else list(plug.fit_speeds_hz),
                    "rounds": plug.rounds, "signature_duration_s": plug.signature_duration_s,
                    "started_from": plug.base.name}}


def _rate(found: int, n: int) -> dict[str, Any]:
    return {"cases": n, "detected": found, "rate": found / n if n else None, "lower_95": lower_bound_95(found, n),
            "upper_95": upper_bound_95(found, n)}


def _minimum_detectable_cases(plug: CalibratedPlug, machines: Sequence[Machine], sensor: str, cfg: RuleConfig,
                              repeats: int, speeds_hz: Sequence[float], operating: OperatingPoint,
                              ) -> tuple[list[MachineCase], dict[int, float], list[dict[str, Any]]]:
    """Crack cases at each machine's stated minimum detectable crack and at half of it, per set speed."""
    cases: list[MachineCase] = []
    stated: dict[int, float] = {}
    rows: list[dict[str, Any]] = []
    for m in machines:
        baseline = plug.baselines.get(m.params.name)
        if baseline is None:
            continue
        for speed in speeds_hz:
            d = minimum_detectable(baseline, cfg, speed)
            ratio = None if d is None else d.crack_stiffness_ratio
            rows.append({"machine": m.index, "speed_hz": speed, "stiffness_ratio": ratio,
                         "depth_mm": None if d is None else d.crack_depth_mm,
                         "predicted": None if ratio is None else {
                             "at level": crack_detection_at(baseline, cfg, speed, ratio),
                             "at half": crack_detection_at(baseline, cfg, speed, half_crack(ratio))}})
            if ratio is None:
                continue
            for level, r in (("at level", ratio), ("at half", half_crack(ratio))):
                for _ in range(repeats):
                    spec = machine_record(m, sensor, speed, _EXTRA_RECORD_BASE + len(cases), label="crack",
                                          severity=r, operating=operating, crack_model=plug.crack_model,
                                          crack_stiffness_ratio=r)
                    case = MachineCase(m.index, "crack", f"minimum detectable crack {level}", speed, spec)
                    stated[id(case)] = ratio
                    cases.append(case)
    return cases, stated, rows


# Over 80 lines with its docstring and keyword parameters; the body is about 65 lines.
def evaluate_calibrated(
    sensor: str,
    *,
    reference: Baseline,
    machines: int = 6,
    seed: int = DEVELOPMENT_SEED,
    parameters: str | DrivetrainParameters | None = None,
    rules: RuleConfig | str = DEFAULT_RULE_PRESET,
    speeds_hz: Sequence[float] = COMMISSION_SPEEDS_HZ,
    fit_speeds_hz: Sequence[float] | None = FIT_SPEEDS_HZ,
    rounds: int = FIT_ROUNDS,
    signature_duration_s: float = SIGNATURE_DURATION_S,
    detectable_repeats: int = 1,
    duration_s: float = 10.0,
    operating: OperatingPoint = OperatingPoint(),
    progress: Callable[[float], None] | None = None,
    workers: int | None = None,
    **kwargs: Any,
) -> OffReferenceReport:
    """:func:`~service.pipeline.offreference.evaluate_off_reference` with set (c) run by a model calibrated
    to each machine, and the figures only (c) has (module docstring) under ``sets["calibrated"]``.

    ``kwargs`` go to :func:`~service.pipeline.offreference.evaluate_off_reference` (record counts, spread);
    ``detectable_repeats``: records per machine, speed and level of the minimum-detectable crack cases.
    """
    cfg = rule_preset(rules) if isinstance(rules, str) else rules
    base = parameters if isinstance(parameters, DrivetrainParameters) else load_parameter_set(parameters)
    plug = CalibratedPlug(base=base, speeds_hz=speeds_hz, fit_speeds_hz=fit_speeds_hz, rounds=rounds,
                          signature_duration_s=signature_duration_s, operating=operating,
                          rules=rules if isinstance(rules, str) else DEFAULT_RULE_PRESET)
    seen: list[tuple[MachineCase, Features, Diagnosis]] = []

    def keep(name: str, case: MachineCase, feats: Features, d: Diagnosis) -> None:
        if name == "calibrated" and case.role == "crack":
            seen.append((case, feats, d))

    share = 0.9

    def report(f: float) -> None:
        if progress is not None:
            progress(min(1.0, f))

    rep = evaluate_off_reference(sensor, reference=reference, machines=machines, seed=seed, parameters=base,
                                 rules=cfg, calibrated=plug, speeds_hz=speeds_hz, operating=operating,
                                 duration_s=duration_s, progress=lambda f: report(share * f), workers=workers,
                                 on_judged=keep, **kwargs)
    if rules and isinstance(rules, str):
        rep.setup["rules_name"] = rules
    calibrated = rep.sets.get("calibrated", {})
    if not calibrated.get("run"):
        report(1.0)
        return rep
    spread = kwargs.get("spread")
    drawn = [draw_machine(base, seed, m, spread=dict(MACHINE_SPREAD if spread is None else spread))
             for m in range(machines)]
    calibrated["calibration_accuracy"] = calibration_accuracy(plug, drawn)
    calibrated["crack_where_assessable"] = _where_assessable(seen, plug, drawn, cfg)
    cases, _stated, rows = _minimum_detectable_cases(plug, drawn, sensor, cfg, detectable_repeats, speeds_hz,
                                                    operating)
    judged: dict[str, list[tuple[MachineCase, str]]] = defaultdict(list)
    by_spec = {id(c.spec): c for c in cases}
    for spec, feats in simulate_features([c.spec for c in cases], sensor, duration_s=duration_s,
                                         progress=lambda f: report(share + (1 - share) * f), workers=workers):
        case = by_spec[id(spec)]
        baseline = plug.baselines[drawn[case.machine].params.name]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DiagnosticsWarning)
            d = diagnose(without_cycle_reference(feats), baseline, rules=cfg)
        judged[case.group].append((case, d.verdict))
    levels = {}
    for level in ("at level", "at half"):
        rows_here = judged.get(f"minimum detectable crack {level}", [])
        by_speed = defaultdict(list)
        for c, v in rows_here:
            by_speed[f"{c.set_hz:g}"].append("crack" in v)
        predicted = [r["predicted"][level] for r in rows if r.get("predicted") and r["predicted"][level] is not None]
        levels[level] = {**_rate(sum("crack" in v for _, v in rows_here), len(rows_here)),
                         "predicted_mean": float(np.mean(predicted)) if predicted else None,
                         "verdicts": dict(Counter(v for _, v in rows_here)),
                         "by_speed": {s: _rate(sum(x), len(x)) for s, x in sorted(by_speed.items(),
                                                                                  key=lambda kv: float(kv[0]))}}
    calibrated["minimum_detectable_crack"] = {
        "targets": dict(MINIMUM_DETECTABLE_TARGETS), "crack_model": plug.crack_model,
        "repeats": detectable_repeats, "stated": rows, "levels": levels,
        "not_stated": sum(r["stiffness_ratio"] is None for r in rows),
    }
    rep.setup["calibrated"] = {"fit_speeds_hz": None if fit_speeds_hz is None else list(fit_speeds_hz),
                               "rounds": rounds, "signature_duration_s": signature_duration_s,
                               "detectable_repeats": detectable_repeats,
                               "recordings": rep.setup["recordings"] + len(cases)}
    report(1.0)
    return rep


def _where_assessable(seen: Sequence[tuple[MachineCase, Features, Diagnosis]], plug: CalibratedPlug,
                      machines: Sequence[Machine], cfg: RuleConfig) -> dict[str, Any]:
    """The crack cases of set (c) per ratio: detected where the diagnosis could assess a crack, and where
    the calibrated baseline's stated minimum detectable crack (at the record's speed) is at least as mild."""
    out: dict[str, Any] = {}
    ratios = sorted({float(c.spec.severity or 0.0) for c, _, _ in seen}, reverse=True)
    for ratio in ratios:
        here = [(c, f, d) for c, f, d in seen if math.isclose(float(c.spec.severity or 0.0), ratio)]
        gate = [d for _, _, d in here if d.crack_assessable is not False]
        stated = []
        for c, f, d in here:
            md = minimum_detectable(plug.baselines[machines[c.machine].params.name], cfg, f.crank_hz)
            if md is not None and md.crack_stiffness_ratio is not None and md.crack_stiffness_ratio >= ratio:
                stated.append(d)
        out[f"{ratio:g}"] = {"cases": len(here),
                             "gate_assessable": _rate(sum("crack" in d.verdict for d in gate), len(gate)),
                             "stated_detectable": _rate(sum("crack" in d.verdict for d in stated), len(stated))}
    return out
