"""Baselines from simulation: normal-condition variants through the sensor chain.

For each grid speed, ``variants`` healthy drivetrains are simulated, each
with its own draw of what really varies on a healthy engine (see
:data:`HEALTHY_SPREAD`): combustion strength, propeller-load amplitudes,
absorber and coupling damping, a small offset of the running speed, and the
sensor's noise, and a small cylinder-to-cylinder difference of combustion.
Each variant also carries its own draw of the imperfections every real
drivetrain has (:data:`HEALTHY_IMPERFECTIONS`): encoder disc
eccentricity and hole errors, pinion and gear transmission error, coupling
misalignment, governor hunting and slow speed wander, and a cylinder
imbalance — so the bands hold a real machine, not the idealised one. The
draw is seeded and written in the baseline's provenance. A baseline from
the machine's own healthy recordings (``iasmon baseline from-recordings``)
remains the recommended production path: it holds that machine's actual
imperfections, not a range of plausible ones.

Each response passes through the sensor chain as a real
recording would — encoder or pickup voltage synthesised at 102.4 kHz
(:func:`simulator.encoder.synthesize_trace`), then pulses, IAS, components,
ripple and sideband indices (:mod:`diagnostics`) — so the bands hold the
sensor's own quantisation, band limit and noise, which the direct simulated
IAS would not. No cheaper path replaces the voltage: its synthesis is a
compiled pass (GIL released) that gives the former samples to the bit, and
after it the synthesis and the pulse trigger together are about 40 % of a
variant's CPU time (``benchmarks/bench_baseline.py``) — all that timing the
edges straight from the angle could save, against bands that would then be
only a statistical copy of the chain's (its noise and sampling act on the edge
instants through the trigger's interpolation).

A severity model rides along: at every grid speed the nominal drivetrain is
simulated with misfire fractions and open-crack stiffness ratios, and the
tables feature -> severity are stored with the baseline, together with the
faithful crack model's map from stiffness ratio to depth.

Everything is seeded: the same seed gives the same baseline. The runs are
spread over the machine's cores in worker processes (:func:`simulate_features`,
:mod:`service.pipeline.pool`); the result does not depend on how many.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from diagnostics import (
    CRACK_PHASOR_MOVES,
    DEFAULT_GRID_HZ,
    DEFAULT_RULE_PRESET,
    SIDEBAND_FEATURE,
    SIDEBAND_PHASOR_FEATURES,
    Baseline,
    CrackBreathing,
    DepthMap,
    Features,
    Provenance,
    SeverityCurve,
    SeverityModel,
    SeverityModelError,
    SeverityRelation,
    Trace,
    baseline_detectability,
    build_baseline,
    extract,
    features_from_extraction,
    rule_preset,
    sensor_config,
)
from service.pipeline.encoder_errors import has_encoder_errors, trace_hole_errors
from service.pipeline.pool import ordered_results, pool_size, shared_pool
from simulator import (
    MODELLED_RANGES,
    PARAMETER_SETS,
    SENSOR_NODE,
    BeyondModelledRangeWarning,
    Condition,
    DrivetrainParameters,
    Imperfections,
    OperatingPoint,
    Response,
    UnsteadyResponseWarning,
    crack_stiffness,
    load_parameter_set,
    simulate_many,
    synthesize_trace,
)

__all__ = [
    "HEALTHY_IMPERFECTIONS",
    "HEALTHY_SPREAD",
    "OperatingPoint",
    "VariantSpec",
    "features_of",
    "has_encoder_errors",
    "healthy_imperfections",
    "severity_model",
    "simulate_baseline",
    "simulate_features",
    "state_detectability",
    "trace_hole_errors",
]

#: Sample rate of the synthesised sensor traces, Hz (the rig's DAQ).
TRACE_RATE_HZ = 102_400.0
#: Healthy spread of a variant (assumed): relative half-widths of uniform draws.
HEALTHY_SPREAD: dict[str, float] = {
    "pressure.scale": 0.05,          # combustion strength, record-averaged
    "load.amplitudes": 0.15,         # propeller load in the circulating water
    "damping.absorber_damping": 0.10,
    "damping.coupling_damping": 0.10,
    "speed": 0.005,                  # running speed about its set point
    "combustion_imbalance": 0.04,    # cylinder-to-cylinder difference (absolute, of the relative strength)
}
#: Imperfections of a healthy drivetrain drawn into every variant: uniform on (low, high), field of
#: :class:`simulator.imperfections.Imperfections` -> range; the simulator's modelled ranges (their
#: provenance is there), beyond which a simulation warns. Phases uniform over a turn.
HEALTHY_IMPERFECTIONS: dict[str, tuple[float, float]] = MODELLED_RANGES
_PHASES = ("encoder_eccentricity_phase_deg", "pinion_te_phase_deg", "gear_te_phase_deg", "coupling_phase_deg",
           "hunting_phase_deg")
#: Sensor noise of a variant, V RMS, drawn uniformly from (0, max) (assumed).
NOISE_MAX_V = {"driven-encoder": 0.05, "flywheel-pickup": 0.02}
#: Severity tables: misfire fractions and open-crack stiffness ratios simulated at each grid speed.
MISFIRE_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
CRACK_RATIOS = (1.0, 0.9, 0.7, 0.5, 0.3, 0.1)
#: Breathing model of the severity tables' cracks: the stress-based one, which opens the crack where the
#: normal stress on its plane is tensile at the operating point's own torque, bending and thrust (unloaded
#: the torsion of the vibration governs it, under a propeller load the mean torque may keep it closed).
CRACK_MODEL = "stress"
#: Components whose simulated misfire values the severity tables keep (``metadata["misfire_signatures"]``):
#: the misfire rule's rise features (the ``sideband`` preset's ``1x``), for the minimum detectable misfire.
MISFIRE_SIGNATURE_FEATURES = ("1x",)
#: Crack depths (mm) of the faithful model's depth map.
DEPTH_MAP_MM = (0.0, 0.1, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 11.0, 14.0)
#: Simulated runs handed to the integrator at once (threads).
BATCH = 12

ProgressFn = Callable[[float], None]


@dataclass(frozen=True)
class VariantSpec:
    """One simulated recording: its condition, drivetrain and sensor draw."""

    condition: Condition
    params: DrivetrainParameters
    noise_v: float
    seed: int
    label: str = "normal"
    severity: float | None = None


def healthy_variant(base: DrivetrainParameters, rng: np.random.Generator) -> tuple[DrivetrainParameters, float, float]:
    """A healthy drivetrain drawn around ``base``, its relative speed offset and combustion imbalance."""

    def factor(key: str) -> float:
        return 1.0 + rng.uniform(-HEALTHY_SPREAD[key], HEALTHY_SPREAD[key])

    p = base
    scale = p.pressure.scale * factor("pressure.scale")
    p = dataclasses.replace(p, pressure=dataclasses.replace(p.pressure, scale=scale))
    amps = tuple(a * factor("load.amplitudes") for a in p.load.amplitudes)
    p = dataclasses.replace(p, load=dataclasses.replace(p.load, amplitudes=amps))
    p = dataclasses.replace(p, damping=dataclasses.replace(
        p.damping,
        absorber_damping=p.damping.absorber_damping * factor("damping.absorber_damping"),
        coupling_damping=p.damping.coupling_damping * factor("damping.coupling_damping"),
    ))
    offset = factor("speed") - 1.0
    spread = HEALTHY_SPREAD["combustion_imbalance"]
    return p, offset, float(rng.uniform(-spread, spread))


def healthy_imperfections(
    rng: np.random.Generator, ranges: Mapping[str, tuple[float, float]] | None = None, *, scale: float = 1.0,
) -> Imperfections:
    """One healthy drivetrain's imperfections drawn from ``ranges`` (default :data:`HEALTHY_IMPERFECTIONS`).

    Parameters
    ----------
    rng : numpy.random.Generator
        The draw's generator (phases and the hole-error seed come from it too).
    ranges : mapping, optional
        Field of :class:`~simulator.imperfections.Imperfections` -> (low, high) of a uniform draw.
    scale : float
        Multiplies every range's bounds (not ``hunting_hz``): 1 the stated ranges.
    """
    spec = HEALTHY_IMPERFECTIONS if ranges is None else ranges
    values: dict[str, Any] = {}
    for name, (lo, hi) in spec.items():
        k = 1.0 if name == "hunting_hz" else scale
        values[name] = float(rng.uniform(k * lo, k * hi))
    for name in _PHASES:
        values[name] = float(rng.uniform(0.0, 360.0))
    values["hole_error_seed"] = int(rng.integers(2**31))
    return Imperfections(**values)


def state_detectability(baseline: Baseline, *, rules: str = DEFAULT_RULE_PRESET) -> Baseline:
    """``baseline`` with ``metadata["minimum_detectable"]`` (per grid speed; empty without signatures)."""
    rows = baseline_detectability(baseline, rule_preset(rules))
    return dataclasses.replace(baseline, metadata={**baseline.metadata, "minimum_detectable": rows,
                                                    "minimum_detectable_rules": rules})


def features_of(response: Response, sensor: str, *, noise_v: float, seed: int,
                imperfections: Imperfections | None = None) -> Features:
    """Features of a simulated response as the sensor chain would deliver them.

    ``imperfections`` (default: those of the response's condition) adds the driven encoder's
    eccentricity and hole errors to the synthesis; the flywheel pickup has none.
    """
    node = SENSOR_NODE[sensor]
    if imperfections is None:
        imperfections = Imperfections.from_dict(response.condition.get("imperfections"))
    holes = trace_hole_errors(sensor, imperfections)
    voltage = synthesize_trace(response.time_s, response.absolute_angle(node), sensor,
                               sample_rate_hz=TRACE_RATE_HZ, noise_v=noise_v, seed=seed,
                               geometric_error_rad=holes)
    trace = Trace(voltage=voltage, sample_rate_hz=TRACE_RATE_HZ, channel=None, format="simulated")
    extraction = extract(trace, sensor_config(sensor), gear_ratio=response.ratio)
    return features_from_extraction(extraction, gear_ratio=response.ratio,
                                    cycle_reference_s=cylinder1_tdc_s(response))


def cylinder1_tdc_s(response: Response, *, stroke: str = "firing") -> float:
    """The simulator's own cycle reference: the instant (s, on the record's time axis) of
    cylinder 1's firing TDC nearest the record's middle (``stroke="exchange"``: its
    gas-exchange TDC, 360° later or earlier, what a once-per-revolution mark cannot tell apart).

    Cylinder 1 fires at crank angle 0 mod 4π (:mod:`simulator.cylinder`).
    """
    theta = response.absolute_angle("cylinder1")
    offset = 0.0 if stroke == "firing" else 2.0 * math.pi
    k = round((float(theta[theta.size // 2]) - offset) / (4.0 * math.pi))
    target = 4.0 * math.pi * k + offset
    return float(np.interp(target, theta, response.time_s))


def _worker_start() -> None:
    """Each worker process: each run's steadiness stays in its metadata (the warning would print
    once per variant), and so does a misfire full fuel cannot refuel."""
    warnings.simplefilter("ignore", UnsteadyResponseWarning)
    warnings.simplefilter("ignore", BeyondModelledRangeWarning)


def _run_features(task: tuple[VariantSpec, str, float, float]) -> tuple[Features, dict[str, float]]:
    """One run in a worker process: its features and :func:`_run_summary` (never its time history).

    One run per task takes the integrator compiled ahead of time (:mod:`simulator._aot`); the
    same kernel and numbers as the serial path's batches.
    """
    spec, sensor, duration_s, warmup_s = task
    (result,) = _chunk_features([spec], sensor, duration_s, warmup_s)
    return result


def _chunk_features(chunk: Sequence[VariantSpec], sensor: str, duration_s: float,
                    warmup_s: float) -> list[tuple[Features, dict[str, float]]]:
    responses = simulate_many([s.params for s in chunk], [s.condition for s in chunk],
                              duration_s=duration_s, warmup_s=warmup_s)
    return [(features_of(r, sensor, noise_v=s.noise_v, seed=s.seed), _run_summary(r))
            for s, r in zip(chunk, responses, strict=True)]


def _run_summary(response: Response) -> dict[str, float]:
    """The crack's open fraction over the record, the driven shaft's mean torque (N m, load positive), the
    governor's fuel (relative) and its trim torque (N m; 0 where the fuel met the load)."""
    machine = response.metadata.get("machine") or {}
    return {"open_fraction": float(response.metadata["crack_open_fraction"]),
            "mean_torque_nm": float(machine.get("mean_load_nm", 0.0)),
            "fuel": float(machine.get("fuel", 1.0)), "trim_nm": float(machine.get("governor_trim_nm", 0.0))}


def simulate_features(
    specs: Sequence[VariantSpec],
    sensor: str,
    *,
    duration_s: float = 10.0,
    warmup_s: float = 2.0,
    progress: ProgressFn | None = None,
    workers: int | None = None,
) -> Iterator[tuple[VariantSpec, Features]]:
    """Simulate every spec and yield it, in order, with the features of its sensor trace.

    Parameters
    ----------
    specs : sequence of VariantSpec
        The runs.
    sensor : str
        Sensor preset of the traces.
    duration_s, warmup_s : float
        Kept record and dropped warm-up of each run, s.
    progress : callable, optional
        Called with the fraction done.
    workers : int, optional
        Worker processes (:mod:`service.pipeline.pool`: spawned, one run per task, at most
        one per spec). Default: the usable cores, each with at least
        :data:`~service.pipeline.pool.MIN_TASKS_PER_WORKER` runs; 1 (or a daemonic caller,
        which may not start processes) runs in this thread, :data:`BATCH` runs at a time
        through the integrator on numba threads. The features do not depend on it.
    """
    for spec, feats, _summary in _simulate_chain(specs, sensor, duration_s, warmup_s, progress, workers):
        yield spec, feats


def _simulate_chain(specs: Sequence[VariantSpec], sensor: str, duration_s: float, warmup_s: float,
                    progress: ProgressFn | None, workers: int | None,
                    ) -> Iterator[tuple[VariantSpec, Features, dict[str, float]]]:
    """:func:`simulate_features` with each run's crack breathing and fuel (:func:`_run_summary`)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        warnings.simplefilter("ignore", BeyondModelledRangeWarning)  # e.g. a misfire full fuel cannot refuel
        yield from _features_in_workers(specs, sensor, duration_s, warmup_s, progress, workers)


def _features_in_workers(specs: Sequence[VariantSpec], sensor: str, duration_s: float, warmup_s: float,
                         progress: ProgressFn | None, workers: int | None,
                         ) -> Iterator[tuple[VariantSpec, Features, dict[str, float]]]:
    n_workers = pool_size(workers, len(specs))
    if n_workers <= 1:
        for start in range(0, len(specs), BATCH):
            chunk = list(specs[start:start + BATCH])
            for i, (spec, (feats, summary)) in enumerate(zip(chunk, _chunk_features(chunk, sensor, duration_s,
                                                                                   warmup_s), strict=True)):
                yield spec, feats, summary
                if progress is not None:
                    progress((start + i + 1) / len(specs))
        return
    tasks = [(spec, sensor, duration_s, warmup_s) for spec in specs]
    for done, (spec, (feats, summary)) in enumerate(zip(specs, ordered_results(
            _run_features, tasks, n_workers, initializer=_worker_start), strict=True), start=1):
        yield spec, feats, summary
        if progress is not None:
            progress(done / len(specs))


def _resolve_parameters(asset_params: Mapping[str, Any] | None) -> DrivetrainParameters:
    spec = (asset_params or {}).get("parameters")
    if isinstance(spec, DrivetrainParameters):
        return spec
    if isinstance(spec, Mapping):
        return DrivetrainParameters.from_dict(dict(spec))
    if isinstance(spec, str) and spec not in PARAMETER_SETS:
        # Never a path: a service client must not make the server read its files.
        raise ValueError(f"unknown parameter set {spec!r}; one of {', '.join(PARAMETER_SETS)} "
                         "or an inline parameter object")
    return load_parameter_set(spec if isinstance(spec, str) else None)


def _monotone_curve(speed: float, measures: Sequence[float], severities: Sequence[float]) -> SeverityCurve | None:
    """A severity table from simulated pairs, or None where the measure is not monotone in severity."""
    xs = np.asarray(measures, float)
    ys = np.asarray(severities, float)
    order = np.argsort(ys)
    dx = np.diff(xs[order])
    if not (np.all(dx > 0) or np.all(dx < 0)):
        return None
    try:
        return SeverityCurve(crank_hz=speed, measures=tuple(xs), severities=tuple(ys))
    except SeverityModelError:
        return None


# Over 80 lines with its docstring; the body is about 75 lines.
def severity_model(
    params: DrivetrainParameters,
    sensor: str,
    speeds_hz: Sequence[float],
    *,
    duration_s: float = 10.0,
    progress: ProgressFn | None = None,
    workers: int | None = None,
    operating: OperatingPoint = OperatingPoint(),
    crack_model: str = CRACK_MODEL,
) -> SeverityModel:
    """Simulated feature -> severity tables at each speed, and the crack depth map.

    Misfire: ``0.5x`` relative to its normal value against the misfire
    fraction of cylinder 1. Crack: ``5fd`` and the sideband index against the
    open-crack stiffness ratio. A relation keeps only the speeds where the
    simulated measure is strictly monotone in the severity (a feature that
    does not respond to the fault at a speed cannot grade it there). The raw
    crack features at every speed and ratio are kept in the metadata
    (``crack_signatures``): the rules read from them whether a crack can be
    assessed at a speed (:func:`diagnostics.rules.crack_signature`). Every run is at ``operating``;
    the crack breathes by ``crack_model`` (:class:`simulator.response.Condition`; default
    :data:`CRACK_MODEL`).
    """
    specs = []
    run = operating.apply
    for speed in speeds_hz:
        specs += [VariantSpec(run(Condition(speed, misfire_cylinder=1, misfire_fraction=m) if m else Condition(speed)),
                              params, 0.0, 0, "misfire", m) for m in MISFIRE_FRACTIONS]
        specs += [VariantSpec(run(Condition(speed, crack_stiffness_ratio=r, crack_model=crack_model)), params, 0.0,
                              0, "crack", r) for r in CRACK_RATIOS]
    table: dict[tuple[float, str], list[tuple[float, Features]]] = {}
    breathing: dict[float, list[dict[str, Any]]] = {}
    refuel: dict[float, list[tuple[float, dict[str, float]]]] = {}
    for spec, feats, response in _simulate_chain(specs, sensor, duration_s, 2.0, progress, workers):
        table.setdefault((spec.condition.speed_hz, spec.label), []).append((float(spec.severity or 0.0), feats))
        if spec.label == "crack":
            breathing.setdefault(spec.condition.speed_hz, []).append({"stiffness_ratio": spec.severity, **response})
        elif spec.condition.has_misfire:
            refuel.setdefault(spec.condition.speed_hz, []).append((float(spec.severity or 0.0), response))
    relations = []
    skipped: dict[str, list[float]] = {}
    for fault, feature, severity_name, measure in (
        ("misfire", "0.5x", "misfire_fraction", "ratio_to_normal"),
        ("crack", "5fd", "stiffness_ratio", "value"),
        ("crack", SIDEBAND_FEATURE, "stiffness_ratio", "value"),
    ):
        curves = []
        for speed in speeds_hz:
            rows = table[(speed, fault)]
            sev = [r[0] for r in rows]
            values = [r[1].value(feature) for r in rows]
            if measure == "ratio_to_normal":
                normal = values[sev.index(0.0)]
                values = [v / normal for v in values]
            curve = _monotone_curve(speed, values, sev)
            if curve is None:
                skipped.setdefault(f"{fault}:{feature}", []).append(speed)
            else:
                curves.append(curve)
        if curves:
            relations.append(SeverityRelation(fault=fault, feature=feature, severity=severity_name,
                                              measure=measure, curves=tuple(curves)))
    signatures = {feature: [{"crank_hz": speed,
                             "stiffness_ratios": [r[0] for r in table[(speed, "crack")]],
                             "values": [r[1].value(feature) for r in table[(speed, "crack")]]}
                            for speed in speeds_hz]
                  for feature in ("5fd", SIDEBAND_FEATURE)}
    phasor_moves = [t for t in (_phasor_moves(speed, table[(speed, "crack")]) for speed in speeds_hz) if t is not None]
    ratios = [crack_stiffness(d * 1e-3, params.shaft).open_ratio for d in DEPTH_MAP_MM]
    depth_map = DepthMap(stiffness_ratios=tuple(ratios), depths_mm=DEPTH_MAP_MM)
    crack_breathing = [CrackBreathing(crank_hz=speed, crack_model=crack_model,
                                      stiffness_ratios=tuple(float(b["stiffness_ratio"]) for b in rows),
                                      open_fractions=tuple(float(b["open_fraction"]) for b in rows),
                                      mean_torque_nm=float(rows[0]["mean_torque_nm"])).to_dict()
                       for speed, rows in sorted(breathing.items())]
    return SeverityModel(relations=tuple(relations), crack_depth=depth_map,
                         metadata={"parameters": params.name, "sensor": sensor,
                                   "not_monotone_at_hz": skipped,
                                   "misfire_fractions": list(MISFIRE_FRACTIONS),
                                   "crack_stiffness_ratios": list(CRACK_RATIOS),
                                   "crack_signatures": signatures,
                                   CRACK_PHASOR_MOVES: phasor_moves,
                                   "misfire_signatures": {
                                       feature: [{"crank_hz": speed,
                                                  "misfire_fractions": [r[0] for r in table[(speed, "misfire")]],
                                                  "values": [r[1].value(feature) for r in table[(speed, "misfire")]]}
                                                 for speed in speeds_hz]
                                       for feature in MISFIRE_SIGNATURE_FEATURES},
                                   "crack_model": crack_model,
                                   "operating_point": operating.to_dict(),
                                   "crack_breathing": crack_breathing,
                                   "misfire_compensation": [
                                       {"crank_hz": speed, "misfire_fractions": [m for m, _ in sorted(rows)],
                                        "compensated": [_refuelled(r) for _, r in sorted(rows)]}
                                       for speed, rows in sorted(refuel.items())]})


def _phasor_moves(speed: float, rows: Sequence[tuple[float, Features]]) -> dict[str, Any] | None:
    """The simulated crack's move ``|W(r) - W(1)|`` of the first crack sideband's phasor at one speed
    (:data:`diagnostics.severity.CRACK_PHASOR_MOVES`), or None where the healthy run does not hold W (its
    1fd line or 0.5x carrier not read, the sideband above the sensor's limit); ratios whose run lacks W are
    left out."""
    re_name, im_name = SIDEBAND_PHASOR_FEATURES
    w = {r: complex(f.values()[re_name], f.values()[im_name]) for r, f in rows
         if re_name in f.values() and im_name in f.values()}
    if 1.0 not in w or len(w) < 2:
        return None
    ratios = sorted(w, reverse=True)
    return {"crank_hz": speed, "stiffness_ratios": ratios, "moves": [abs(w[r] - w[1.0]) for r in ratios]}


def _refuelled(summary: Mapping[str, float]) -> bool:
    """True where a mean load's governor made up a misfire's loss by fuel (no trim torque needed)."""
    return summary["mean_torque_nm"] > 0.0 and abs(summary["trim_nm"]) <= 1e-6 * summary["mean_torque_nm"]


def normal_variants(base: DrivetrainParameters, sensor: str, speeds_hz: Sequence[float], variants: int,
                    seed: int, *, imperfections: bool = True,
                    operating: OperatingPoint = OperatingPoint()) -> list[VariantSpec]:
    """The seeded healthy variants of a baseline (one generator per speed and variant).

    With ``imperfections`` each variant also draws :func:`healthy_imperfections` from its own
    generator (``[seed, i, k, 12]``), and its cylinder imbalance comes from that draw (±8 %)
    instead of the idealised ±4 %; without, the variants are those of the idealised machine.
    Every variant runs at ``operating``.
    """
    specs = []
    for i, speed in enumerate(speeds_hz):
        for k in range(variants):
            rng = np.random.default_rng([seed, i, k])
            params, offset, imbalance = healthy_variant(base, rng)
            noise = float(rng.uniform(0.0, NOISE_MAX_V[sensor]))
            imp = Imperfections()
            if imperfections:
                imp = healthy_imperfections(np.random.default_rng([seed, i, k, 12]))
                imbalance = 0.0
            cond = Condition(speed * (1.0 + offset), combustion_imbalance=imbalance, imperfections=imp)
            specs.append(VariantSpec(operating.apply(cond), params, noise, int(rng.integers(2**31)), "normal", None))
    return specs


# Over 80 lines by its numpydoc docstring; the body is about 55 lines.
def simulate_baseline(
    asset_params: Mapping[str, Any] | None,
    sensor: str,
    speeds_hz: Sequence[float] = DEFAULT_GRID_HZ,
    variants: int = 20,
    seed: int = 0,
    progress: ProgressFn | None = None,
    *,
    duration_s: float = 10.0,
    with_severity: bool = True,
    imperfections: bool = True,
    workers: int | None = None,
    operating: OperatingPoint = OperatingPoint(),
) -> Baseline:
    """A baseline for ``sensor`` from simulated normal variants.

    Parameters
    ----------
    asset_params : mapping, optional
        ``{"asset": name, "parameters": set name | parameter dict}``;
        default the reference asset with the ``paper`` parameter set.
    sensor : {"driven-encoder", "flywheel-pickup"}
        Sensor preset the traces are synthesised and read with.
    speeds_hz : sequence of float
        Grid crank speeds, Hz.
    variants : int
        Healthy variants per grid speed.
    seed : int
        Seed of every draw.
    progress : callable, optional
        Called with the fraction done (0-1).
    duration_s : float
        Record length of each variant, s.
    with_severity : bool
        Also simulate the severity tables (adds 11 runs per grid speed).
    imperfections : bool
        Draw the imperfections of a healthy drivetrain into every variant
        (:data:`HEALTHY_IMPERFECTIONS`; default). False gives the idealised
        machine's bands.
    workers : int, optional
        Worker processes of the simulations (:func:`simulate_features`; default the usable cores).
    operating : OperatingPoint
        Mean load and backlash of every run, variants and severity tables (default: the
        paper's unloaded, backlash-free machine); written in the provenance.

    Returns
    -------
    Baseline
    """
    if sensor not in SENSOR_NODE:
        raise ValueError(f"unknown sensor {sensor!r}; one of {', '.join(SENSOR_NODE)}")
    if variants < 2:
        raise ValueError(f"a baseline needs at least 2 variants per speed, got {variants}")
    speeds = sorted(float(s) for s in speeds_hz)
    if not speeds or any(not (10.0 <= s <= 60.0) for s in speeds):
        raise ValueError(f"grid speeds must lie in 10-60 Hz, got {speeds}")
    base = _resolve_parameters(asset_params)
    asset = str((asset_params or {}).get("asset", "beta14-tmc40p"))
    specs = normal_variants(base, sensor, speeds, variants, seed, imperfections=imperfections, operating=operating)
    n_severity = len(speeds) * (len(MISFIRE_FRACTIONS) + len(CRACK_RATIOS)) if with_severity else 0
    total = len(specs) + n_severity

    def report(done: int) -> None:
        if progress is not None:
            progress(min(done / total, 1.0))

    grouped: dict[float, list[Features]] = {s: [] for s in speeds}
    severity = None
    with shared_pool(pool_size(workers, len(specs)), initializer=_worker_start):  # one start-up for both parts
        for n, (spec, feats) in enumerate(simulate_features(specs, sensor, duration_s=duration_s, workers=workers)):
            grid = min(speeds, key=lambda s: abs(s - spec.condition.speed_hz))
            grouped[grid].append(feats)
            report(n + 1)
        if with_severity:
            severity = severity_model(base, sensor, speeds, duration_s=duration_s, workers=workers,
                                      operating=operating,
                                      progress=lambda f: report(len(specs) + math.ceil(f * n_severity)))
    provenance = Provenance(source="simulation", seed=seed, parameters={
        "parameter_set": base.name, "variants": variants, "speeds_hz": speeds, "duration_s": duration_s,
        "healthy_spread": HEALTHY_SPREAD, "noise_max_v": NOISE_MAX_V[sensor], "trace_rate_hz": TRACE_RATE_HZ,
        "operating_point": operating.to_dict(),
        "imperfections": ({"ranges": {k: list(v) for k, v in HEALTHY_IMPERFECTIONS.items()},
                           "phases": "uniform 0-360 deg", "seed": "[seed, speed index, variant, 12]",
                           "cylinder_imbalance_replaces": "healthy_spread.combustion_imbalance",
                           "encoder_errors_in_synthesis": has_encoder_errors(sensor)} if imperfections else None),
        "recommended": "a baseline from the machine's own healthy recordings (baseline from-recordings)",
        "chain": "simulator.encoder.synthesize_trace -> diagnostics.extract -> diagnostics.features",
    })
    baseline = build_baseline(grouped, asset=asset, sensor=sensor, provenance=provenance, severity=severity,
                              metadata={"parameters": base.to_dict()})
    return state_detectability(baseline) if severity is not None else baseline
