"""Detection on machines that are not the reference, judged by three kinds of baseline.

Each held-out machine (:func:`service.pipeline.machines.draw_machine`) is another engine of
the type: its own gas torque, damping, inertias, stiffnesses and imperfections. It gives a
**commissioning set** (``commission_records`` healthy recordings per speed of
:data:`~service.pipeline.machines.COMMISSION_SPEEDS_HZ`, each another day), then new healthy
recordings (other days), misfires (full, half and quarter, of each cylinder) and a
rotation-governed breathing crack (:data:`CRACK_RATIOS`). The new recordings are judged
against

- ``reference``: the reference simulated baseline (the shipped one, or one given);
- ``commissioned``: a baseline built from the machine's own commissioning set
  (:func:`commissioned_baseline`, the one call to the commissioning of the libraries);
- ``calibrated``: a baseline simulated on a model calibrated to the machine's commissioning
  set — a plug (:data:`CalibratedBaselineFn`); without one the set is reported as not run.

Reported per set: the verdicts on the healthy recordings (a fault verdict is a *silent*
false alarm; any other verdict than ``normal``, e.g. one saying the baseline does not fit,
is counted apart by name), false alarms per machine, per speed, per gas-torque band and per the
machine's largest imperfection (the one nearest its range's bound),
misfire detection per fraction and cylinder, and the crack per speed and stiffness ratio,
also counted only where it changes the response by more than the machine's own spread
(:func:`beyond_own_spread`). Counts carry one-sided 95 % Clopper-Pearson bounds; the
targets (:data:`TARGETS`) are printed beside the figures.
"""

from __future__ import annotations

import re
import warnings
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from diagnostics import (
    DEFAULT_RULE_PRESET,
    VERDICTS,
    Baseline,
    Diagnosis,
    DiagnosticsError,
    DiagnosticsWarning,
    Features,
    Provenance,
    RuleConfig,
    ToleranceSpec,
    baseline_from_features,
    diagnose,
    rule_preset,
)
from plaindata import PlainData
from service.pipeline.evaluation import lower_bound_95, upper_bound_95, without_cycle_reference
from service.pipeline.machines import (
    COMMISSION_SPEEDS_HZ,
    DAY_IMBALANCE,
    MACHINE_SPREAD,
    SPEED_WITHIN_HZ,
    Machine,
    draw_machine,
    machine_record,
)
from service.pipeline.simulated import OperatingPoint, VariantSpec, simulate_features
from simulator import DrivetrainParameters, load_parameter_set

__all__ = [
    "BASELINE_SETS",
    "CALIBRATED_BASELINE",
    "CRACK_RATIOS",
    "DEVELOPMENT_SEED",
    "MISFIRE_FRACTIONS",
    "TARGETS",
    "CalibratedBaselineFn",
    "JudgedFn",
    "MachineCase",
    "OffReferenceReport",
    "beyond_own_spread",
    "commissioned_baseline",
    "evaluate_off_reference",
    "is_fault",
    "machine_cases",
]

#: The baselines judged against, in the report's order.
BASELINE_SETS: tuple[str, ...] = ("reference", "commissioned", "calibrated")
#: Misfire fractions of each cylinder, and their names in the report.
MISFIRE_FRACTIONS: dict[str, float] = {"full": 1.0, "half": 0.5, "quarter": 0.25}
#: Open-crack stiffness ratios K_open/Kd0 of the rotation-governed breathing crack.
CRACK_RATIOS: tuple[float, ...] = (0.5, 0.3)
#: The seed the evaluation and the rules were developed on; reported figures come from another,
#: drawn after the rules were fixed.
DEVELOPMENT_SEED = 2024
#: Crack breathing model of the crack recordings (:class:`simulator.response.Condition`).
CRACK_MODEL = "rotation"
#: Targets (issue "learn the user's machine", part 3): silent fault verdicts on healthy machines
#: against the reference baseline; false alarms per group, misfire detection per fraction and
#: crack detection where it moves the response beyond the machine's own spread, against a
#: baseline of the machine itself.
TARGETS: dict[str, float] = {
    "silent_fault_max": 0.01,
    "false_alarm_per_group_max": 0.01,
    "misfire_full_min": 0.99,
    "misfire_half_min": 0.95,
    "misfire_quarter_min": 0.80,
    "crack_beyond_spread_min": 0.90,
}

#: A baseline from a machine's commissioning recordings: ``(features, sensor, asset) -> Baseline``,
#: the features read through the sensor chain, without a cycle reference.
CalibratedBaselineFn = Callable[[Sequence[Features], str, str], Baseline]
#: Told of every judged recording: ``(set name, case, its features, its diagnosis)``.
JudgedFn = Callable[[str, "MachineCase", Features, Diagnosis], None]
#: The baseline of a model calibrated to the machine that ``iasmon evaluate --machines`` judges set
#: ``calibrated`` with by default: none (the set is reported as not run). ``--calibrated`` plugs in
#: :class:`service.pipeline.calibrated_evaluation.CalibratedPlug` (fit the model to the
#: commissioning features, simulate its fault signatures and lay them onto
#: :func:`commissioned_baseline`'s bands) through :func:`~service.pipeline.calibrated_evaluation.evaluate_calibrated`.
CALIBRATED_BASELINE: CalibratedBaselineFn | None = None


def is_fault(verdict: str) -> bool:
    """Whether ``verdict`` (one of :data:`diagnostics.rules.VERDICTS`) names a fault."""
    return "misfire" in verdict or "crack" in verdict


def commissioned_baseline(records: Sequence[Features], sensor: str, asset: str, *,
                          speeds_hz: Sequence[float] = COMMISSION_SPEEDS_HZ) -> Baseline:
    """The baseline of one machine from its own healthy commissioning recordings at ``speeds_hz``.

    The one call from the evaluation into commissioning: the tolerance-interval bands of
    ``iasmon baseline from-recordings`` (:class:`~diagnostics.ToleranceSpec`, p = 0.99 and
    γ = 0.95, at the commissioning speeds, at least 3 records a speed). The evaluation keeps the
    records' features only, so the encoder is not self-calibrated here: the bands hold the
    machine's encoder geometry as the healthy records read it.
    """
    return baseline_from_features(records, asset=asset, sensor=sensor, grid_hz=sorted(speeds_hz),
                                  tolerance_hz=1.0, min_count=3, tolerance=ToleranceSpec(),
                                  provenance=Provenance(source="recordings",
                                                        parameters={"records": len(records),
                                                                    "commissioning": "evaluation"}))


@dataclass(frozen=True)
class MachineCase:
    """One recording of an off-reference machine.

    ``role`` is ``commission`` (a record of the commissioning set), ``healthy``, ``misfire``
    or ``crack``; ``group`` its fault and severity (``misfire full``, ``crack 0.5``);
    ``set_hz`` the set speed (the recording's own lies within ``SPEED_WITHIN_HZ`` of it).
    """

    machine: int
    role: str
    group: str
    set_hz: float
    spec: VariantSpec
    cylinder: int | None = None


def machine_cases(machine: Machine, sensor: str, *, commission_records: int = 4, healthy_records: int = 2,
                  misfire_repeats: int = 1, crack_repeats: int = 1, speeds_hz: Sequence[float] = COMMISSION_SPEEDS_HZ,
                  operating: OperatingPoint = OperatingPoint()) -> list[MachineCase]:
    """Every recording of ``machine``: per speed ``commission_records`` commissioning records,
    ``healthy_records`` new healthy ones, ``misfire_repeats`` per misfire fraction and cylinder,
    ``crack_repeats`` per crack ratio; each recording another day."""
    cases: list[MachineCase] = []

    def add(role: str, group: str, speed: float, severity: float | None, cylinder: int | None = None,
            **fault: Any) -> None:
        spec = machine_record(machine, sensor, speed, len(cases), label=role, severity=severity,
                              operating=operating, **fault)
        cases.append(MachineCase(machine.index, role, group, speed, spec, cylinder))

    for speed in speeds_hz:
        for _ in range(commission_records):
            add("commission", "commission", speed, None)
        for _ in range(healthy_records):
            add("healthy", "healthy", speed, None)
        for name, frac in MISFIRE_FRACTIONS.items():
            for cyl in (1, 2):
                for _ in range(misfire_repeats):
                    add("misfire", f"misfire {name}", speed, frac, cyl, misfire_cylinder=cyl, misfire_fraction=frac)
        for ratio in CRACK_RATIOS:
            for _ in range(crack_repeats):
                add("crack", f"crack {ratio:g}", speed, ratio, crack_model=CRACK_MODEL, crack_stiffness_ratio=ratio)
    return cases


def beyond_own_spread(value: float, healthy: Sequence[float]) -> bool:
    """Whether ``value`` departs from the median of the machine's own ``healthy`` values at its
    speed by more than their spread (max - min): a change the machine's own variation cannot make."""
    h = np.asarray(healthy, float)
    return bool(abs(value - float(np.median(h))) > float(np.ptp(h)))


@dataclass
class OffReferenceReport(PlainData):
    """Counts and rates of the off-reference evaluation of one sensor, per baseline set.

    Its JSON form leads with ``kind`` (which tells it from the held-out evaluation's report) and
    carries the :data:`TARGETS` it was judged against (``targets``).
    """

    PLAIN_WHAT = "off-reference report"
    PLAIN_HEADER = MappingProxyType({"kind": "off-reference"})
    PLAIN_DERIVED = ("targets",)
    PLAIN_ORDER = ("sensor", "setup", "targets", "machines", "sets")

    sensor: str
    setup: dict[str, Any]
    machines: list[dict[str, Any]]
    sets: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def targets(self) -> dict[str, float]:
        """The detection targets of the evaluation (:data:`TARGETS`)."""
        return dict(TARGETS)


def _alarm_rates(judged: Sequence[tuple[MachineCase, str]]) -> dict[str, Any]:
    """Verdicts of healthy recordings: cases, fault alarms (misfire, crack) and every verdict by name."""
    n = len(judged)
    verdicts = Counter(v for _, v in judged)
    faults = sum(is_fault(v) for _, v in judged)
    mis = sum("misfire" in v for _, v in judged)
    cr = sum("crack" in v for _, v in judged)
    return {"cases": n, "verdicts": _in_vocabulary_order(verdicts),
            "fault": faults, "fault_rate": faults / n if n else None, "fault_upper_95": upper_bound_95(faults, n),
            "misfire": mis, "crack": cr}


def _in_vocabulary_order(counts: Counter[str]) -> dict[str, int]:
    ordered = [v for v in VERDICTS if counts[v]] + sorted(v for v in counts if v not in VERDICTS)
    return {v: counts[v] for v in ordered}


def _rate(found: int, n: int) -> dict[str, Any]:
    return {"cases": n, "detected": found, "rate": found / n if n else None, "lower_95": lower_bound_95(found, n)}


def _natural(name: str) -> tuple[tuple[int, str], ...]:
    """Sort key of a group name with its numbers in numeric order (``machine 2`` before ``machine 10``)."""
    return tuple((int(p), "") if p.isdigit() else (-1, p) for p in re.split(r"(\d+)", name) if p)


def _gas_band(scale: float) -> str:
    """The gas-torque band of a machine's scale relative to the reference."""
    if scale < 0.8:
        return "gas scale < 0.8"
    if scale > 1.2:
        return "gas scale > 1.2"
    return "gas scale 0.8-1.2"


def _set_report(judged: Sequence[tuple[MachineCase, str, bool | None]], machines: Mapping[int, Machine],
                beyond: Mapping[int, bool]) -> dict[str, Any]:
    """The figures of one baseline set from ``(case, verdict, crack_assessable)`` of every judged recording;
    ``beyond[id(case)]`` says whether a crack record is beyond the machine's own spread."""
    healthy = [(c, v) for c, v, _ in judged if c.role == "healthy"]
    groups: dict[str, dict[str, list[tuple[MachineCase, str]]]] = {"machine": defaultdict(list),
                                                                    "speed": defaultdict(list),
                                                                    "gas": defaultdict(list),
                                                                    "imperfection": defaultdict(list)}
    for c, v in healthy:
        groups["machine"][f"machine {c.machine}"].append((c, v))
        groups["speed"][f"{c.set_hz:g} Hz"].append((c, v))
        groups["gas"][_gas_band(machines[c.machine].gas_scale)].append((c, v))
        groups["imperfection"][f"largest: {machines[c.machine].largest_imperfection}"].append((c, v))
    by_group = {kind: {g: _alarm_rates(gs[g]) for g in sorted(gs, key=_natural)} for kind, gs in groups.items()}
    worst = max((r["fault_rate"] for gs in by_group.values() for r in gs.values() if r["fault_rate"] is not None),
                default=None)
    misfire: dict[str, Any] = {}
    for name in MISFIRE_FRACTIONS:
        rows = [(c, v) for c, v, _ in judged if c.group == f"misfire {name}"]
        misfire[name] = {**_rate(sum("misfire" in v for _, v in rows), len(rows)),
                         "verdicts": _in_vocabulary_order(Counter(v for _, v in rows)),
                         "by_cylinder": {f"cylinder {k}": _rate(sum("misfire" in v for c, v in rows if c.cylinder == k),
                                                                sum(c.cylinder == k for c, _ in rows))
                                         for k in (1, 2)}}
    crack: dict[str, dict[str, Any]] = defaultdict(dict)
    for ratio in CRACK_RATIOS:
        rows3 = [(c, v, a) for c, v, a in judged if c.group == f"crack {ratio:g}"]
        for speed in sorted({c.set_hz for c, _, _ in rows3}):
            here = [(c, v, a) for c, v, a in rows3 if c.set_hz == speed]
            out = [(c, v) for c, v, _ in here if beyond[id(c)]]
            crack[f"{speed:g}"][f"{ratio:g}"] = {
                **_rate(sum("crack" in v for _, v, _ in here), len(here)),
                "not_assessable": sum(a is False for _, _, a in here),
                "beyond_spread": len(out),
                "beyond_spread_detected": _rate(sum("crack" in v for _, v in out), len(out)),
            }
    pooled_beyond = [(c, v) for c, v, _ in judged if c.role == "crack" and beyond[id(c)]]
    return {"run": True, "healthy": _alarm_rates(healthy), "false_alarm_by": by_group,
            "worst_group_fault_rate": worst, "misfire": misfire, "crack_by_speed": dict(crack),
            "crack_beyond_spread_pooled": _rate(sum("crack" in v for _, v in pooled_beyond), len(pooled_beyond))}


# Over 80 lines: a 41-line numpydoc docstring and one pass over the machines that judges each case against
# every baseline set (the report itself is _set_report's).
def evaluate_off_reference(
    sensor: str,
    *,
    reference: Baseline,
    machines: int = 6,
    seed: int = DEVELOPMENT_SEED,
    commission_records: int = 4,
    healthy_records: int = 2,
    misfire_repeats: int = 1,
    crack_repeats: int = 1,
    duration_s: float = 10.0,
    parameters: str | DrivetrainParameters | None = None,
    rules: RuleConfig | str = DEFAULT_RULE_PRESET,
    calibrated: CalibratedBaselineFn | None = None,
    speeds_hz: Sequence[float] = COMMISSION_SPEEDS_HZ,
    spread: Mapping[str, float] | None = None,
    operating: OperatingPoint = OperatingPoint(),
    progress: Callable[[float], None] | None = None,
    workers: int | None = None,
    on_judged: JudgedFn | None = None,
) -> OffReferenceReport:
    """Evaluate the diagnosis of ``sensor`` on ``machines`` machines drawn around the reference.

    Parameters
    ----------
    sensor : str
        ``driven-encoder`` or ``flywheel-pickup``.
    reference : Baseline
        The reference simulated baseline (set ``reference``).
    machines : int
        Held-out machines drawn (seed ``seed``).
    seed : int
        Seed of the machines and of their every recording.
    commission_records, healthy_records : int
        Per speed and machine: commissioning records (set ``commissioned``) and new healthy records.
    misfire_repeats, crack_repeats : int
        Per speed and machine: records per misfire fraction and cylinder, per crack ratio.
    duration_s : float
        Record length, s.
    parameters : str or DrivetrainParameters, optional
        The reference parameters the machines are drawn around (default the ``paper`` set, the
        shipped reference baselines').
    rules : RuleConfig or str
        Rule set (a preset name or a configuration); the diagnosis runs without a cycle reference.
    calibrated : callable, optional
        ``(commissioning features, sensor, asset) -> Baseline`` of a model calibrated to the
        machine (set ``calibrated``); None reports that set as not run.
    speeds_hz : sequence of float
        Set speeds of every machine's recordings, Hz (the commissioning grid).
    spread : mapping, optional
        ``"group.field"`` -> relative half-width of the machines' draw (default
        :data:`~service.pipeline.machines.MACHINE_SPREAD`; ``{}`` gives the reference itself,
        with its own imperfections).
    operating : OperatingPoint
        Mean load and backlash of every recording.
    progress : callable, optional
        Called with the fraction done.
    workers : int, optional
        Worker threads of the simulations (:func:`service.pipeline.simulated.simulate_features`).
    on_judged : callable, optional
        ``(set name, case, features, diagnosis)`` of every judged recording, e.g. for figures of
        the calibrated set beyond this report's (:mod:`service.pipeline.calibrated_evaluation`).
    """
    if machines < 1:
        raise ValueError(f"at least one machine is needed, got {machines}")
    if commission_records < 3:
        raise ValueError(f"a commissioning set needs at least 3 records per speed, got {commission_records}")
    if min(healthy_records, misfire_repeats, crack_repeats) < 0:
        raise ValueError("record counts must not be negative")
    cfg = rule_preset(rules) if isinstance(rules, str) else rules
    base = parameters if isinstance(parameters, DrivetrainParameters) else load_parameter_set(parameters)
    if not speeds_hz or len(set(speeds_hz)) != len(speeds_hz):
        raise ValueError(f"give distinct set speeds, got {list(speeds_hz)}")
    spread = dict(MACHINE_SPREAD if spread is None else spread)
    drawn = {m: draw_machine(base, seed, m, spread=spread) for m in range(machines)}
    cases = [c for m in drawn.values() for c in machine_cases(
        m, sensor, commission_records=commission_records, healthy_records=healthy_records,
        misfire_repeats=misfire_repeats, crack_repeats=crack_repeats, speeds_hz=speeds_hz, operating=operating)]
    by_spec = {id(c.spec): c for c in cases}
    features: dict[int, Features] = {}
    share = 0.97  # the simulations; the rest is the diagnoses

    def report(fraction: float) -> None:
        if progress is not None:
            progress(min(fraction, 1.0))

    for spec, feats in simulate_features([c.spec for c in cases], sensor, duration_s=duration_s,
                                         progress=lambda f: report(share * f), workers=workers):
        features[id(by_spec[id(spec)])] = without_cycle_reference(feats)
    judged: dict[str, list[tuple[MachineCase, str, bool | None]]] = {"reference": [], "commissioned": [],
                                                                     "calibrated": []}
    not_built: dict[str, dict[str, str]] = {"commissioned": {}, "calibrated": {}}
    beyond: dict[int, bool] = {}
    warned: dict[str, Counter[str]] = defaultdict(Counter)
    for m, machine in drawn.items():
        own = [c for c in cases if c.machine == m]
        commissioning = [features[id(c)] for c in own if c.role == "commission"]
        asset = machine.params.name
        baselines: dict[str, Baseline | None] = {"reference": reference}
        try:
            baselines["commissioned"] = commissioned_baseline(commissioning, sensor, asset, speeds_hz=speeds_hz)
        except DiagnosticsError as exc:
            baselines["commissioned"] = None
            not_built["commissioned"][f"machine {m}"] = str(exc)
        baselines["calibrated"] = None
        if calibrated is not None:
            try:
                baselines["calibrated"] = calibrated(commissioning, sensor, asset)
            except (DiagnosticsError, ValueError) as exc:
                not_built["calibrated"][f"machine {m}"] = str(exc)
        for speed in {c.set_hz for c in own}:
            healthy_here = [features[id(c)] for c in own if c.set_hz == speed and c.role in ("commission", "healthy")]
            for c in own:
                if c.role == "crack" and c.set_hz == speed:
                    f = features[id(c)]
                    beyond[id(c)] = any(
                        beyond_own_spread(f.value(name), [h.value(name) for h in healthy_here])
                        for name in cfg.crack_features)
        for name, baseline in baselines.items():
            if baseline is None:
                continue
            for c in own:
                if c.role != "commission":
                    with warnings.catch_warnings():
                        # a record's warnings stay in its diagnosis; counted, not printed per record
                        warnings.simplefilter("ignore", DiagnosticsWarning)
                        d = diagnose(features[id(c)], baseline, rules=cfg)
                    judged[name].append((c, d.verdict, d.crack_assessable))
                    if on_judged is not None:
                        on_judged(name, c, features[id(c)], d)
                    warned[name].update(d.warning_codes)
    sets: dict[str, dict[str, Any]] = {}
    for name in BASELINE_SETS:
        if not judged[name]:
            if name == "calibrated" and calibrated is None:
                reason = ("not asked for: iasmon evaluate --machines N --calibrated runs it (a model calibrated to "
                          "each machine, plugged in through evaluate_off_reference(calibrated=...))")
            elif not_built.get(name):
                reason = "no baseline could be built for any machine"
            else:
                reason = "no recordings to judge beyond the commissioning set"
            sets[name] = {"run": False, "reason": reason, "not_built": not_built.get(name, {})}
            continue
        sets[name] = {**_set_report(judged[name], drawn, beyond), "not_built": not_built.get(name, {}),
                      "warning_codes": dict(warned[name])}
    setup = {
        "seed": seed, "development_seed": DEVELOPMENT_SEED, "machines": machines, "duration_s": duration_s,
        "parameters": base.name,
        "rules": cfg.to_dict(), "rules_name": rules if isinstance(rules, str) else None,
        "cycle_reference": None, "operating_point": operating.to_dict(),
        "speeds_hz": sorted(speeds_hz), "speed_within_hz": SPEED_WITHIN_HZ,
        "day_imbalance": DAY_IMBALANCE, "commission_records": commission_records,
        "healthy_records": healthy_records, "misfire_repeats": misfire_repeats, "crack_repeats": crack_repeats,
        "crack_model": CRACK_MODEL, "crack_ratios": list(CRACK_RATIOS),
        "misfire_fractions": dict(MISFIRE_FRACTIONS), "machine_spread": spread,
        "recordings": len(cases),
        "reference_baseline": {"source": reference.provenance.source, "seed": reference.provenance.seed,
                               "grid_hz": list(reference.grid_hz),
                               "parameter_set": (reference.provenance.parameters or {}).get("parameter_set")},
    }
    report(1.0)
    return OffReferenceReport(sensor=sensor, setup=setup, machines=[m.to_dict() for m in drawn.values()], sets=sets)
