"""Detection performance of the diagnosis, measured on a held-out simulated set.

:func:`evaluate` builds (or takes) a simulated baseline for a sensor, then
generates a labelled set that the baseline never saw — other seeds, speeds
between and outside the grid points, misfires of either cylinder at
fractions 0.25-1, cracks given by depth (faithful model) and by open-crack
stiffness ratio, each with its own healthy-variation draw and sensor noise —
runs every recording through the sensor chain and the rules, and counts.

Reported: the confusion matrix (true condition x verdict), detection rate per
condition and severity, false-alarm rates on normal recordings (misfire and
crack alarms apart), the mildest crack (highest stiffness ratio) and the
smallest misfire fraction detected in >= 90 % of their cases, and the crack
evidence (median crack-feature value per group against its median threshold,
the normal recordings' median being the floor), each for every rule set
evaluated.

The machines are real ones, imperfect as a healthy drivetrain is: by default every held-out recording —
normal, misfire or crack — is of a drivetrain with its own draw of the healthy
imperfections (:func:`service.pipeline.simulated.healthy_imperfections`, from a
generator the baseline's never meets), and a further normal set puts one
imperfection at a time on the idealised machine, at half and at the full bound
of its range, so that false alarms are reported per imperfection and magnitude.
Misfire detection is also reported per cylinder, and the crack's assessable
window (the fraction of recordings per speed where the rule may give a crack
verdict at all, :attr:`diagnostics.rules.Diagnosis.crack_assessable`).

Every rule set is diagnosed without a cycle reference (the simulated features' cylinder-1
TDC phasor removed); a rule set with a phasor rule is diagnosed again with it
(``<name> + cycle reference``), reporting which cylinder the diagnosis names, also with the
reference at cylinder 1's gas-exchange TDC (what a once-per-revolution mark gives). False
alarms carry their one-sided 95 % upper confidence bound (:func:`upper_bound_95`), per group
and per imperfection pooled over its magnitudes.

Machines that are not the reference (other gas torque, damping, inertias, stiffnesses), each
judged by the reference baseline and by one commissioned from its own recordings:
:mod:`service.pipeline.offreference`.
"""

from __future__ import annotations

import dataclasses
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from diagnostics import (
    CYCLE_PHASOR_FEATURES,
    DEFAULT_GRID_HZ,
    RULE_PRESETS,
    VERDICTS,
    Baseline,
    Diagnosis,
    Features,
    RuleConfig,
    diagnose,
)
from plaindata import PlainData
from service.pipeline.simulated import (
    HEALTHY_IMPERFECTIONS,
    NOISE_MAX_V,
    VariantSpec,
    healthy_imperfections,
    healthy_variant,
    simulate_baseline,
    simulate_features,
)
from simulator import Condition, Imperfections, OperatingPoint, crack_stiffness, load_parameter_set

__all__ = ["CYCLE_REFERENCE_SUFFIX", "RULE_SETS", "Case", "EvaluationReport", "crack_evidence", "evaluate",
           "heldout_cases", "lower_bound_95", "upper_bound_95", "without_cycle_reference"]

#: Rule sets evaluated: every preset of :data:`diagnostics.rules.RULE_PRESETS`. The sideband
#: rule's margin (0.35 of the band width) was chosen on a development set (held-out seed 2024
#: against baseline seed 0, driven encoder, 10 s records): 0.25 gave 2.5 % crack false alarms,
#: 0.35 gave 0.8 % with 97 % of the K_open/Kd0 = 0.5 cracks found, 0.5 gave 0 % and 73 %.
#: The reported figures come from another held-out seed (``iasmon evaluate --seed``).
RULE_SETS: dict[str, RuleConfig] = dict(RULE_PRESETS)

#: Held-out speeds inside the default grid (between and on neither grid point) and outside it.
INSIDE_HZ = (21.0, 23.0, 25.0, 27.0, 29.0, 31.0, 33.0, 35.0, 37.0, 39.0)
OUTSIDE_HZ = (17.0, 43.0)
MISFIRE_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
CRACK_RATIOS = (0.99, 0.9, 0.7, 0.5, 0.3)
CRACK_DEPTHS_MM = (0.1, 1.0, 3.0)
#: Magnitudes of the one-at-a-time imperfection set, as fractions of each range's largest bound.
IMPERFECTION_MAGNITUDES = (0.5, 1.0)


@dataclass(frozen=True)
class Case:
    """One labelled held-out recording."""

    spec: VariantSpec
    truth: str
    group: str
    in_grid: bool


def _one_imperfection(name: str, magnitude: float, rng: np.random.Generator) -> Imperfections:
    """Only ``name`` on, at ``magnitude`` times the bound of largest size of its range, random phase."""
    lo, hi = HEALTHY_IMPERFECTIONS[name]
    bound = hi if abs(hi) >= abs(lo) else lo
    values: dict[str, Any] = {name: magnitude * bound}
    phase = {"encoder_eccentricity_um": "encoder_eccentricity_phase_deg", "pinion_te_um": "pinion_te_phase_deg",
             "gear_te_um": "gear_te_phase_deg", "coupling_modulation": "coupling_phase_deg",
             "hunting": "hunting_phase_deg"}.get(name)
    if phase is not None:
        values[phase] = float(rng.uniform(0.0, 360.0))
    if name == "hole_error_deg":
        values["hole_error_seed"] = int(rng.integers(2**31))
    return Imperfections(**values)


#: The imperfections of the one-at-a-time set (every drawn one but the hunting frequency).
SINGLE_IMPERFECTIONS = tuple(n for n in HEALTHY_IMPERFECTIONS if n != "hunting_hz")


def heldout_cases(sensor: str, *, seed: int, normals: int = 12, repeats: int = 3,
                  inside_hz: Sequence[float] = INSIDE_HZ, outside_hz: Sequence[float] = OUTSIDE_HZ,
                  parameters: str | None = None, imperfections: bool = True,
                  single_imperfections: int = 1, misfire_repeats: int | None = None,
                  operating: OperatingPoint = OperatingPoint()) -> list[Case]:
    """The labelled set: per inside speed ``normals`` normal recordings, ``repeats`` per misfire
    fraction and per crack ratio, one per crack depth; a few recordings outside the grid.

    With ``imperfections`` every recording is of a machine with its own draw of the healthy
    imperfections (generator ``[seed, 7919, n, 12]``; its cylinder imbalance replaces the
    idealised one), and ``single_imperfections`` normal recordings per inside speed, imperfection
    and magnitude put one imperfection alone on the idealised machine (group
    ``imperfection <name> <magnitude>``). ``misfire_repeats`` (default ``repeats``) sets the
    misfire recordings per fraction and speed apart, alternating the cylinder. Every recording
    runs at ``operating`` (mean load, backlash).
    """
    base = load_parameter_set(parameters)
    cases: list[Case] = []
    counter = 0

    def add(cond: Condition, truth: str, group: str, in_grid: bool, severity: float | None,
            single: Imperfections | None = None) -> None:
        nonlocal counter
        rng = np.random.default_rng([seed, 7919, counter])
        imp_rng = np.random.default_rng([seed, 7919, counter, 12])
        counter += 1
        params, offset, imbalance = healthy_variant(base, rng)
        imp = Imperfections()
        if single is not None:
            imp, imbalance = single, 0.0
        elif imperfections:
            imp, imbalance = healthy_imperfections(imp_rng), 0.0
        cond = operating.apply(Condition(**{**cond.to_dict(), "speed_hz": cond.speed_hz * (1.0 + offset),
                                            "combustion_imbalance": imbalance, "imperfections": imp}))
        noise = float(rng.uniform(0.0, NOISE_MAX_V[sensor]))
        spec = VariantSpec(cond, params, noise, int(rng.integers(2**31)), truth, severity)
        cases.append(Case(spec=spec, truth=truth, group=group, in_grid=in_grid))

    for speed in inside_hz:
        for _ in range(normals):
            add(Condition(speed), "normal", "normal", True, None)
        for frac in MISFIRE_FRACTIONS:
            for k in range(repeats if misfire_repeats is None else misfire_repeats):
                cyl = 1 + (k % 2)
                add(Condition(speed, misfire_cylinder=cyl, misfire_fraction=frac), "misfire",
                    f"misfire {frac:g}", True, frac)
        for ratio in CRACK_RATIOS:
            for _ in range(repeats):
                add(Condition(speed, crack_stiffness_ratio=ratio), "crack", f"crack ratio {ratio:g}", True, ratio)
        for depth in CRACK_DEPTHS_MM:
            add(Condition(speed, crack_depth_mm=depth), "crack", f"crack {depth:g} mm", True, depth)
        if imperfections:
            for name in SINGLE_IMPERFECTIONS:
                for mag in IMPERFECTION_MAGNITUDES:
                    for _ in range(single_imperfections):
                        one = _one_imperfection(name, mag, np.random.default_rng([seed, 7919, counter, 13]))
                        add(Condition(speed), "normal", f"imperfection {name} {mag:g}", True, None, single=one)
    for speed in outside_hz:
        add(Condition(speed), "normal", "outside grid", False, None)
        add(Condition(speed, misfire_cylinder=1), "misfire", "outside grid", False, 1.0)
    return cases


@dataclass
class EvaluationReport(PlainData):
    """Counts and rates of one sensor's evaluation, per rule set."""

    PLAIN_WHAT = "evaluation report"
    PLAIN_ORDER = ("sensor", "cases", "baseline", "rules")  # the report's order, not the fields'

    sensor: str
    cases: int
    rules: dict[str, dict[str, Any]] = field(default_factory=dict)
    baseline: dict[str, Any] = field(default_factory=dict)


def crack_evidence(diagnoses: Sequence[tuple[Case, Diagnosis]]) -> dict[str, dict[str, dict[str, float]]]:
    """Per crack feature and group: median value and median threshold of the crack findings.

    The normal recordings' median is the floor a crack's signature must rise out of; a
    group whose median sits at that floor is invisible to the rule, one above the
    threshold is found in more than half of its cases.
    """
    values: dict[str, dict[str, list[tuple[float, float]]]] = defaultdict(lambda: defaultdict(list))
    for case, d in diagnoses:
        if not case.in_grid or case.truth == "misfire":
            continue
        for f in d.findings:
            if f.rule == "crack":
                values[f.feature][case.group].append((f.value, f.threshold))
    return {feature: {group: {"median": float(np.median([v for v, _ in pairs])),
                              "threshold_median": float(np.median([t for _, t in pairs])), "cases": len(pairs)}
                      for group, pairs in sorted(groups.items())}
            for feature, groups in values.items()}


def _real_machine_rates(diagnoses: Sequence[tuple[Case, Diagnosis]]) -> dict[str, Any]:
    """False alarms per normal group (imperfection and magnitude), misfire detection per cylinder,
    and the crack's assessable window per held-out speed."""
    false: dict[str, list[tuple[bool, bool]]] = defaultdict(list)
    cylinders: dict[str, list[bool]] = defaultdict(list)
    window: dict[float, list[bool | None]] = defaultdict(list)
    found_when_assessable: dict[str, list[bool]] = defaultdict(list)
    imbalance: dict[str, list[bool]] = defaultdict(list)
    named: dict[str, list[int | None]] = defaultdict(list)
    for case, d in diagnoses:
        if not case.in_grid:
            continue
        cond = case.spec.condition
        nominal = float(round(cond.speed_hz))
        if case.truth == "normal":
            false[case.group].append(("misfire" in d.verdict, "crack" in d.verdict))
            imbalance[case.group].append("cylinder-imbalance" in d.conditions)
        elif case.truth == "misfire":
            key = f"{case.group} cylinder {cond.misfire_cylinder}"
            cylinders[key].append("misfire" in d.verdict)
            if "misfire" in d.verdict:
                named[key].append(d.cylinder)
        else:
            window[nominal].append(d.crack_assessable)
            if d.crack_assessable is not False:
                found_when_assessable[case.group].append("crack" in d.verdict)
    pooled: dict[str, list[tuple[bool, bool]]] = defaultdict(list)
    for g, v in false.items():
        if g.startswith("imperfection "):
            pooled[g.split()[1]].extend(v)
            pooled["any one alone (all pooled)"].extend(v)

    def rates(v: list[tuple[bool, bool]]) -> dict[str, Any]:
        mis, cr = sum(m for m, _ in v), sum(c for _, c in v)
        return {"misfire": mis / len(v), "crack": cr / len(v), "cases": len(v),
                "misfire_upper_95": upper_bound_95(mis, len(v)), "crack_upper_95": upper_bound_95(cr, len(v))}

    return {
        "false_alarm_by_group": {g: {**rates(v), "cylinder_imbalance_reported": float(np.mean(imbalance[g]))}
                                 for g, v in sorted(false.items())},
        "false_alarm_by_imperfection": {name: rates(v) for name, v in sorted(pooled.items())},
        "misfire_detection_by_cylinder": {g: float(np.mean(v)) for g, v in sorted(cylinders.items())},
        "misfire_detection_by_cylinder_cases": {g: len(v) for g, v in sorted(cylinders.items())},
        "misfire_detection_by_cylinder_lower_95": {g: lower_bound_95(sum(v), len(v))
                                                   for g, v in sorted(cylinders.items())},
        "misfire_cylinder_named": {g: {"detected": len(v),
                                       "right": sum(c == int(g.rsplit(" ", 1)[1]) for c in v),
                                       "wrong": sum(c is not None and c != int(g.rsplit(" ", 1)[1]) for c in v),
                                       "not_identifiable": sum(c is None for c in v)}
                                   for g, v in sorted(named.items())},
        "crack_assessable_by_speed": {f"{s:g}": (None if all(x is None for x in v)
                                                 else float(np.mean([x is not False for x in v])))
                                      for s, v in sorted(window.items())},
        "crack_detection_where_assessable": {g: {"rate": float(np.mean(v)), "cases": len(v)}
                                             for g, v in sorted(found_when_assessable.items())},
    }


def upper_bound_95(alarms: int, cases: int) -> float | None:
    """One-sided 95 % upper confidence bound of a rate seen as ``alarms`` of ``cases``
    (Clopper-Pearson; 0 of n gives 1 − 0.05^(1/n) ≈ 3/n)."""
    if cases <= 0:
        return None
    if alarms >= cases:
        return 1.0
    from scipy.stats import beta

    return float(beta.ppf(0.95, alarms + 1, cases - alarms))


def lower_bound_95(found: int, cases: int) -> float | None:
    """One-sided 95 % lower confidence bound of a rate seen as ``found`` of ``cases``
    (Clopper-Pearson; n of n gives 0.05^(1/n): 300 of 300 shows >= 99.0 %)."""
    upper_missed = upper_bound_95(cases - found, cases)
    return None if upper_missed is None else 1.0 - upper_missed


def _rates(records: Sequence[tuple[Case, str]], baseline: Baseline) -> dict[str, Any]:
    confusion: dict[str, Counter[str]] = defaultdict(Counter)
    groups: dict[str, list[bool]] = defaultdict(list)
    false_misfire = false_crack = normals = 0
    outside_no_baseline = outside = 0
    for case, verdict in records:
        confusion[case.truth if case.in_grid else "outside grid"][verdict] += 1
        if not case.in_grid:
            outside += 1
            outside_no_baseline += verdict == "no-baseline"
            continue
        if case.truth == "normal":
            normals += 1
            false_misfire += "misfire" in verdict
            false_crack += "crack" in verdict
        else:
            groups[case.group].append(case.truth in verdict)
    detection = {g: float(np.mean(v)) for g, v in sorted(groups.items())}
    pooled_groups = {
        "misfire (all fractions)": [g for g in groups if g.startswith("misfire ")],
        "crack K_open/Kd0 <= 0.5": [g for g in groups if g.startswith("crack ratio ")
                                    and float(g.split()[-1]) <= 0.5],
        "crack (faithful depths)": [g for g in groups if g.startswith("crack ") and g.endswith(" mm")],
    }
    pooled = {name: float(np.mean([x for g in gs for x in groups[g]])) for name, gs in pooled_groups.items() if gs}

    def mildest(prefix: str, values: Sequence[float], better: Callable[[float, float], bool]) -> float | None:
        best = None
        for v in values:
            rate = detection.get(f"{prefix} {v:g}")
            if rate is not None and rate >= 0.9 and (best is None or better(v, best)):
                best = v
        return best

    ratio = mildest("crack ratio", CRACK_RATIOS, lambda a, b: a > b)
    depth_map = baseline.severity.crack_depth if baseline.severity is not None else None
    depth = None
    if ratio is not None and depth_map is not None:
        depth = depth_map.depth_mm(ratio)[0]
    return {
        "confusion": {t: {v: c[v] for v in VERDICTS if c[v]} for t, c in confusion.items()},
        "detection_rate": detection,
        "detection_rate_pooled": pooled,
        "false_alarm_rate": {"misfire": false_misfire / max(normals, 1), "crack": false_crack / max(normals, 1),
                             "normal_cases": normals},
        "outside_grid_no_baseline_rate": outside_no_baseline / max(outside, 1),
        "mildest_crack_detected_90": {"stiffness_ratio": ratio, "depth_mm_faithful_model": depth},
        "smallest_misfire_detected_90": mildest("misfire", MISFIRE_FRACTIONS, lambda a, b: a < b),
    }


# Over 80 lines by its numpydoc docstring; the body is about 70 lines.
def evaluate(
    sensor: str,
    *,
    baseline: Baseline | None = None,
    seed: int = 2024,
    baseline_seed: int = 0,
    variants: int = 20,
    duration_s: float = 10.0,
    normals: int = 12,
    repeats: int = 3,
    rule_sets: Mapping[str, RuleConfig] | None = None,
    parameters: str | None = None,
    progress: Callable[[float], None] | None = None,
    imperfections: bool = True,
    single_imperfections: int = 1,
    misfire_repeats: int | None = None,
    cycle_reference: bool = True,
    operating: OperatingPoint = OperatingPoint(),
) -> EvaluationReport:
    """Evaluate the diagnosis for ``sensor`` on a held-out simulated set.

    Parameters
    ----------
    sensor : str
        ``driven-encoder`` or ``flywheel-pickup``.
    baseline : Baseline, optional
        Default: simulated now with ``baseline_seed`` (its seeds never meet ``seed``'s).
    seed : int
        Seed of the held-out set.
    variants, duration_s : int, float
        Baseline variants per grid speed; record length of every recording, s.
    normals, repeats : int
        Normal recordings per held-out speed; recordings per misfire fraction and crack ratio.
    rule_sets : mapping, optional
        Name -> RuleConfig; default :data:`RULE_SETS`.
    parameters : str, optional
        Parameter set of the simulations.
    progress : callable, optional
        Called with the fraction done.
    imperfections : bool
        Real machines (default): the baseline's variants and the held-out recordings draw the
        healthy imperfections independently, plus the one-at-a-time imperfection set. False:
        the idealised machine throughout.
    single_imperfections : int
        Normal recordings per held-out speed, imperfection and magnitude of the one-at-a-time set.
    misfire_repeats : int, optional
        Misfire recordings per fraction and speed (default ``repeats``).
    cycle_reference : bool
        Also evaluate the rule sets with a phasor rule (:attr:`RuleConfig.misfire_phasor_change`)
        given the simulator's cycle reference (cylinder 1's firing TDC), under the name
        ``<rule set> + cycle reference``; the plain names are diagnosed without any reference.
    operating : OperatingPoint
        Mean load and backlash of the baseline's runs and of every held-out recording.
    """
    if seed == baseline_seed:
        raise ValueError("the held-out seed must differ from the baseline's")
    rule_sets = dict(RULE_SETS if rule_sets is None else rule_sets)
    cases = heldout_cases(sensor, seed=seed, normals=normals, repeats=repeats, parameters=parameters,
                          imperfections=imperfections, single_imperfections=single_imperfections,
                          misfire_repeats=misfire_repeats, operating=operating)
    share = 0.3 if baseline is None else 0.0

    def report(fraction: float) -> None:
        if progress is not None:
            progress(min(fraction, 1.0))

    if baseline is None:
        baseline = simulate_baseline({"parameters": parameters}, sensor, DEFAULT_GRID_HZ, variants, baseline_seed,
                                     lambda f: report(share * f), duration_s=duration_s, imperfections=imperfections,
                                     operating=operating)
    features: list[tuple[Case, Features]] = []
    by_spec = {id(c.spec): c for c in cases}
    for spec, feats in simulate_features([c.spec for c in cases], sensor, duration_s=duration_s,
                                         progress=lambda f: report(share + (1 - share) * f)):
        features.append((by_spec[id(spec)], feats))
    out = EvaluationReport(sensor=sensor, cases=len(cases), baseline={
        "seed": baseline.provenance.seed, "grid_hz": list(baseline.grid_hz),
        "variants": baseline.provenance.parameters.get("variants"), "held_out_seed": seed,
        "duration_s": duration_s, "parameters": load_parameter_set(parameters).name,
        "imperfections": imperfections,
        "operating_point": operating.to_dict(),
        # the baseline's own (a simulated one records it; None for one from recordings or older)
        "baseline_operating_point": (baseline.provenance.parameters or {}).get("operating_point"),
        "imperfection_ranges": {k: list(v) for k, v in HEALTHY_IMPERFECTIONS.items()} if imperfections else None,
        "crack_depth_for_ratio": _depth_note(parameters),
        # the held-out set's size per inside speed, so that a reduced run says it is one
        "held_out_counts": {"normals": normals, "repeats": repeats, "single_imperfections": single_imperfections,
                            "misfire_repeats": repeats if misfire_repeats is None else misfire_repeats},
        "baseline_source": baseline.provenance.source,
    })
    plain = [(case, without_cycle_reference(f)) for case, f in features]
    runs: list[tuple[str, RuleConfig, list[tuple[Case, Features]], str | None]] = [
        (name, cfg, plain, None) for name, cfg in rule_sets.items()]
    if cycle_reference:
        runs += [(f"{name}{CYCLE_REFERENCE_SUFFIX}", cfg, features, "firing")
                 for name, cfg in rule_sets.items() if cfg.misfire_phasor_change is not None]
    for name, cfg, run_features, ref in runs:
        diagnoses = [(case, diagnose(f, baseline, rules=cfg)) for case, f in run_features]
        records = [(case, d.verdict) for case, d in diagnoses]
        out.rules[name] = {"config": cfg.to_dict(), "cycle_reference": ref, **_rates(records, baseline),
                           "crack_evidence": crack_evidence(diagnoses), **_real_machine_rates(diagnoses)}
        if ref is not None:
            # the same recordings referenced to cylinder 1's gas-exchange TDC (360° later): what a
            # once-per-revolution mark gives; the 0.5x phasor's sign flips, the rule must resolve it
            flipped = [(case, diagnose(_flip_cycle_phasor(f), baseline, rules=cfg)) for case, f in run_features]
            out.rules[name]["misfire_cylinder_named_exchange_tdc"] = _real_machine_rates(flipped)[
                "misfire_cylinder_named"]
            out.rules[name]["verdicts_equal_exchange_tdc"] = all(
                a.verdict == b.verdict for (_, a), (_, b) in zip(diagnoses, flipped, strict=True))
    report(1.0)
    return out


#: Suffix of the rule sets evaluated with the simulator's cycle reference (cylinder 1's firing TDC).
CYCLE_REFERENCE_SUFFIX = " + cycle reference"


def without_cycle_reference(features: Features) -> Features:
    """``features`` without the cycle-referenced 0.5x phasor (a recording with no TDC reference)."""
    indices = {k: v for k, v in features.indices.items() if k not in CYCLE_PHASOR_FEATURES}
    return dataclasses.replace(features, indices=indices)


def _flip_cycle_phasor(features: Features) -> Features:
    """The phasor referenced 360° of crank later (cylinder 1's other TDC): z -> -z."""
    indices = {k: (-v if k in CYCLE_PHASOR_FEATURES else v) for k, v in features.indices.items()}
    return dataclasses.replace(features, indices=indices)


def _depth_note(parameters: str | None) -> dict[str, float]:
    """Stiffness ratio of the faithful model at a few depths (for reading the ratio results)."""
    shaft = load_parameter_set(parameters).shaft
    return {f"{d:g} mm": crack_stiffness(d * 1e-3, shaft).open_ratio for d in (0.1, 1.0, 3.0, 8.0, 14.0)}
