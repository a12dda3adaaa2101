"""A model calibrated to the machine: the simulator's uncertain parameters fitted to its healthy recordings.

What is fitted (:data:`MACHINE_PARAMETERS`): the gas-torque scale, the absorber and
coupling damping, a common factor on the propeller-load amplitudes, and the
inertias and stiffnesses the orders respond to, each within a stated prior
(log-normal, regularised toward the starting value; bounds as factors). The
data are the features the diagnostics already extract from each recording
(:mod:`diagnostics.features`): per speed and sensor, the amplitudes of the
engine orders that do not cancel between the two cylinders (``0.5x``, ``1.5x``,
``2x``, ``2.5x``, ``3.5x``, ``4x``, ``4.5x`` where the sensor reads them), the phase
of the 0.5x phasor referenced to the record's own 1.5 order (time-shift free,
:data:`diagnostics.cylinders.ORDER_PHASOR_FEATURES`), and the propeller lines ``2fd``,
``3fd`` of the flywheel pickup only (:data:`LOAD_LINE_SENSORS`). Recordings of both sensors
at the same speeds are fitted together.

Method (output space mapping). The model of every feature is the harmonic
balance of the time-averaged linear drivetrain (:mod:`simulator.order_response`;
milliseconds per evaluation) plus a per-feature correction: the difference,
in log amplitude and in phase, between the time-domain response read through
the sensor chain (:func:`service.pipeline.simulated.features_of`: voltage
synthesis, pulses, IAS, orders) and the harmonic balance, both of the current
parameters at the group's speed. ``scipy.optimize.least_squares`` (bounded, on
log-parameters) fits the corrected model; the correction is then recomputed at
the fitted parameters and the fit repeated (``rounds``). The corrections carry
what the linear picture leaves out (variable inertia, mesh stiffness variation,
the chain's filters and windows), and they change slowly with the parameters.

Residuals are weighted by the record-to-record spread of each feature at that
speed (log amplitude, phase), never below a model floor (:data:`MODEL_FLOOR_LOG`,
:data:`MODEL_FLOOR_PHASE_RAD`). Uncertainties come from the Jacobian at the
optimum: covariance = s^2 (J^T J)^-1 on the log-parameters, s^2 the reduced
chi-square (at least 1); a parameter whose posterior spread stays near its
prior's is reported as set by the prior, not by the recordings.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from diagnostics import DEG_PER_S, ORDER_PHASOR_FEATURES, Features
from plaindata import PlainData
from service.schemas import DEFAULT_CALIBRATION_ROUNDS
from simulator import (
    SENSOR_NODE,
    DrivetrainModel,
    DrivetrainParameters,
    OrderExcitation,
    mean_matrices,
    order_excitation,
    order_phasors,
)

__all__ = [
    "MACHINE_PARAMETERS",
    "NOT_IDENTIFIABLE",
    "CalibrationRecord",
    "FittedParameter",
    "MachineCalibration",
    "calibrate_machine",
    "fitted_provenance",
    "propeller_identifiability",
]

ProgressFn = Callable[[float], None]


@dataclass(frozen=True)
class FittedParameter:
    """One parameter the calibration fits, with its prior.

    Attributes
    ----------
    key : str
        ``"group.field"`` of :class:`~simulator.parameters.DrivetrainParameters`;
        ``"load.amplitudes"`` is fitted as one factor on all the starting amplitudes.
    prior_sigma_log : float or None
        One-sigma width of the log-normal prior around the starting value (0.05 is
        about +/-5 %); None for no prior (only the bounds).
    bound_factor : float
        The value stays within [start / factor, start x factor].
    prior : str
        Provenance of the prior.
    """

    key: str
    prior_sigma_log: float | None
    bound_factor: float
    prior: str


#: What the calibration fits and the priors it fits within.
MACHINE_PARAMETERS: tuple[FittedParameter, ...] = (
    FittedParameter("pressure.scale", None, 5.0,
                    "none: combustion strength differs engine to engine (bounds x/÷ 5)"),
    FittedParameter("damping.absorber_damping", 1.0, 30.0,
                    "assumed: weak log-normal prior, one sigma a factor e (the paper gives no absorber damping)"),
    FittedParameter("damping.coupling_damping", 1.0, 30.0,
                    "assumed: weak log-normal prior, one sigma a factor e (rubber couplings vary widely)"),
    FittedParameter("load.amplitudes", 1.0, 10.0,
                    "assumed: weak log-normal prior on the common factor, one sigma a factor e"),
    FittedParameter("crankshaft.I0", 0.05, 1.25, "paper Table 1, +/-5 % one sigma (casting and machining)"),
    FittedParameter("crankshaft.I3", 0.05, 1.25, "paper Table 1, +/-5 % one sigma"),
    FittedParameter("gearbox.Ig", 0.05, 1.25, "identified from Table 5, +/-5 % one sigma"),
    FittedParameter("gearbox.Id", 0.05, 1.25, "identified from Table 5, +/-5 % one sigma (shaft + propeller)"),
    FittedParameter("crankshaft.K0", 0.10, 1.5, "paper Table 1, +/-10 % one sigma (absorber rubber)"),
    FittedParameter("crankshaft.K3", 0.10, 1.5, "paper Table 1, +/-10 % one sigma"),
    FittedParameter("gearbox.Kc", 0.10, 1.5, "identified from Table 5, +/-10 % one sigma (elastic coupling)"),
)

#: Engine harmonics h (order h/2) fitted: those the two cylinders do not cancel (a 180° twin
#: firing 540°/180° cancels h = 2, 6, 10 — 1x, 3x, 5x — which only imbalance and imperfections make).
FITTED_HARMONICS: tuple[int, ...] = (1, 3, 4, 5, 7, 8, 9)
#: Propeller-load harmonics fitted (lines k f_driven): not 1fd, where the gear's transmission error
#: (runout once per turn) and the coupling's stiffness modulation put lines of their own.
FITTED_LOAD_LINES: tuple[int, ...] = (2, 3)
#: Sensors whose propeller lines are fitted: the flywheel pickup only. The driven encoder's hole
#: errors and eccentricity repeat every turn of its shaft and so fall exactly on every n f_driven.
LOAD_LINE_SENSORS: tuple[str, ...] = ("flywheel-pickup",)
#: Smallest order amplitude fitted, relative to the group's 0.5x (below it noise and leakage rule).
MIN_RELATIVE_AMPLITUDE = 0.01
#: Floor of the log-amplitude weight: what the linear model with its correction can claim (assumed).
MODEL_FLOOR_LOG = 0.03
#: Floor of the log-amplitude weight of the propeller lines, which every encoder's geometry and the
#: coupling also make (assumed).
LOAD_LINE_FLOOR_LOG = 0.3
#: Floor of the phase weight, rad (assumed: 3 degrees).
MODEL_FLOOR_PHASE_RAD = math.radians(3.0)
#: Records within this distance of a speed group's first record belong to it, Hz.
SPEED_GROUP_HZ = 1.0
#: Posterior over prior spread above which a parameter counts as set by its prior.
PRIOR_DOMINATED = 0.7
#: What the calibration does not fit because IAS order amplitudes cannot tell it, and why
#: (measured by :func:`propeller_identifiability`, docs/calibration.md).
NOT_IDENTIFIABLE: dict[str, str] = {
    "load.rated_torque_nm": (
        "the propeller law's coefficient c (T = c n², from the rated torque) is not identifiable from IAS order "
        "amplitudes: the orders respond to the fluctuating torques, not to the mean c n², which the linear "
        "drivetrain carries as a static twist (its harmonic-balance sensitivity is zero); under the part-load "
        "governor c changes only the fuel, and so the gas torque, nearly as the gas-torque scale does at every "
        "order (cosine 0.98 between their sensitivities, docs/calibration.md): set it from the rated point, "
        "do not fit it"),
}


@dataclass(frozen=True)
class CalibrationRecord:
    """One healthy recording's features, with the sensor that read them and the file they came from."""

    sensor: str
    features: Features
    name: str = ""
    sha256: str = ""


@dataclass
class _Group:
    sensor: str
    crank_hz: float
    count: int
    labels: list[str]
    log_amp: NDArray[np.float64]
    sigma_log: NDArray[np.float64]
    phase_rad: float | None
    sigma_phase: float


@dataclass
class MachineCalibration(PlainData):
    """The fitted parameters, their uncertainty and the fit of every feature.

    Attributes
    ----------
    parameters : DrivetrainParameters
        The starting set with the fitted values (provenance "fitted to recordings ...").
    start : dict
        Starting value of each fitted parameter.
    values : dict
        Fitted value of each (``load.amplitudes``: the factor on the starting amplitudes).
    sigma_log : dict
        One-sigma uncertainty of each fitted value on the log scale (0.05: about +/-5 %).
    prior_sigma_log : dict
        Its prior's (None: no prior).
    determined_by : dict
        ``"recordings"`` or ``"prior"`` per parameter (posterior/prior spread above
        :data:`PRIOR_DOMINATED`, or an unregularised spread above a factor 1.5).
    residuals : list of dict
        Per speed, sensor and feature: measured, model, weight and the weighted residual.
    rms_log_residual : float
        RMS of the log-amplitude misfits (model / measured), unweighted.
    chi2_reduced : float
        Sum of squared weighted data residuals over (data - parameters).
    records : list of dict
        ``name``, ``sha256``, ``sensor``, ``crank_hz`` of each recording used.
    rounds : int
        Chain-correction rounds run.
    """

    PLAIN_WHAT = "machine calibration"
    #: The JSON form: the fit first, the parameter file (its own form) last, with the priors and
    #: what is not identifiable beside the fields.
    PLAIN_DERIVED = ("priors", "identifiability")
    PLAIN_ORDER = ("values", "start", "sigma_log", "prior_sigma_log", "determined_by", "priors", "residuals",
                   "rms_log_residual", "chi2_reduced", "records", "rounds", "notes", "identifiability",
                   "parameters")

    parameters: DrivetrainParameters
    start: dict[str, float]
    values: dict[str, float]
    sigma_log: dict[str, float]
    prior_sigma_log: dict[str, float | None]
    determined_by: dict[str, str]
    residuals: list[dict[str, Any]]
    rms_log_residual: float
    chi2_reduced: float
    records: list[dict[str, Any]]
    rounds: int
    notes: list[str] = field(default_factory=list)

    @property
    def priors(self) -> dict[str, str]:
        """The prior of each fitted parameter (:data:`MACHINE_PARAMETERS`)."""
        return {p.key: p.prior for p in MACHINE_PARAMETERS}

    @staticmethod
    def identifiability() -> dict[str, dict[str, Any]]:
        """``{key: {"identifiable": False, "reason": ...}}`` of what is not fitted because the recordings
        cannot tell it (:data:`NOT_IDENTIFIABLE`); no value is reported for those."""
        return {k: {"identifiable": False, "reason": why} for k, why in NOT_IDENTIFIABLE.items()}


def _label(h: int) -> str:
    return f"{h / 2:g}x"


def _circular_mean(angles: Sequence[float]) -> float:
    return float(np.angle(np.mean(np.exp(1j * np.asarray(angles, float)))))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _order_phase(feats: Features) -> float | None:
    re_name, im_name = ORDER_PHASOR_FEATURES
    if re_name not in feats.indices or im_name not in feats.indices:
        return None
    w = complex(feats.indices[re_name], feats.indices[im_name])
    return None if w == 0 else float(np.angle(w))


def _speed_groups(records: Sequence[CalibrationRecord]) -> list[list[CalibrationRecord]]:
    """Records clustered by speed (within :data:`SPEED_GROUP_HZ` of a cluster's slowest)."""
    ordered = sorted(records, key=lambda r: r.features.crank_hz)
    clusters: list[list[CalibrationRecord]] = []
    for r in ordered:
        if clusters and r.features.crank_hz - clusters[-1][0].features.crank_hz <= SPEED_GROUP_HZ:
            clusters[-1].append(r)
        else:
            clusters.append([r])
    return clusters


def _targets(cluster: Sequence[CalibrationRecord], crank_hz: float) -> list[_Group]:
    groups = []
    for sensor in sorted({r.sensor for r in cluster}):
        recs = [r.features for r in cluster if r.sensor == sensor]
        labels = [_label(h) for h in FITTED_HARMONICS]
        if sensor in LOAD_LINE_SENSORS:
            labels += [f"{k}fd" for k in FITTED_LOAD_LINES]
        keep, logs, sigmas = [], [], []
        half = [f.components.get("0.5x", 0.0) for f in recs]
        if min(half) <= 0.0:
            continue
        for label in labels:
            values = [f.components.get(label) for f in recs]
            if any(v is None for v in values):
                continue
            amps = np.asarray(values, float)
            if np.any(amps <= MIN_RELATIVE_AMPLITUDE * np.asarray(half)):
                continue
            la = np.log(amps)
            floor = LOAD_LINE_FLOOR_LOG if label.endswith("fd") else MODEL_FLOOR_LOG
            spread = float(np.std(la, ddof=1)) if len(la) > 1 else 0.0
            keep.append(label)
            logs.append(float(np.mean(la)))
            sigmas.append(math.hypot(spread, floor))
        phases = [_order_phase(f) for f in recs]
        phase = None
        sigma_phase = MODEL_FLOOR_PHASE_RAD
        if all(p is not None for p in phases) and "0.5x" in keep and "1.5x" in keep:
            ph = [float(p) for p in phases if p is not None]
            phase = _circular_mean(ph)
            spread = float(np.std([_wrap(p - phase) for p in ph], ddof=1)) if len(ph) > 1 else 0.0
            sigma_phase = math.hypot(spread, MODEL_FLOOR_PHASE_RAD)
        groups.append(_Group(sensor=sensor, crank_hz=crank_hz, count=len(recs), labels=keep,
                             log_amp=np.asarray(logs), sigma_log=np.asarray(sigmas), phase_rad=phase,
                             sigma_phase=sigma_phase))
    return groups


def _apply(base: DrivetrainParameters, values: Mapping[str, float], load0: tuple[float, ...]) -> DrivetrainParameters:
    """``base`` with the fitted values (plain replacement, no provenance: the fast path of the fit)."""
    out = base
    for key, value in values.items():
        group, name = key.split(".", 1)
        v: Any = tuple(a * value for a in load0) if key == "load.amplitudes" else value
        out = dataclasses.replace(out, **{group: dataclasses.replace(getattr(out, group), **{name: v})})
    return out


def _hb_features(params: DrivetrainParameters, excitations: Mapping[float, OrderExcitation], scale: float,
                 load_factor: float, group: _Group) -> tuple[NDArray[np.float64], float | None]:
    """Harmonic-balance log amplitudes of ``group``'s labels and its 0.5x-against-1.5x phase."""
    matrices = mean_matrices(DrivetrainModel(params))
    exc = excitations[group.crank_hz]
    engine, load = order_phasors(matrices, exc, SENSOR_NODE[group.sensor], scale=scale, load_factor=load_factor)
    by_label = {_label(h): z for h, z in zip(exc.harmonics, engine, strict=True)}
    by_label.update({f"{int(k)}fd": z for k, z in zip(exc.load_orders, load, strict=True)})
    logs = np.array([math.log(max(abs(by_label[label]), 1e-300)) for label in group.labels])
    phase = None
    if group.phase_rad is not None:
        z05, z15 = by_label["0.5x"], by_label["1.5x"]
        phase = _wrap(3.0 * float(np.angle(z05)) - float(np.angle(z15)))
    return logs, phase


def _chain_features(params: DrivetrainParameters, speeds: Sequence[float], sensors: Sequence[set[str]],
                    duration_s: float, warmup_s: float) -> list[dict[str, Features]]:
    """Features through the sensor chain of the healthy model at each speed, for each of its sensors."""
    # imported here: the sensor chain (and its numba kernels) only when a fit runs
    from service.pipeline.simulated import features_of
    from simulator import Condition, UnsteadyResponseWarning, simulate_many

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        responses = simulate_many(params, [Condition(s) for s in speeds], duration_s=duration_s, warmup_s=warmup_s)
    return [{sensor: features_of(r, sensor, noise_v=0.0, seed=0) for sensor in sorted(names)}
            for r, names in zip(responses, sensors, strict=True)]


def _corrections(params: DrivetrainParameters, groups: Sequence[_Group], excitations: Mapping[float, OrderExcitation],
                 scale: float, load_factor: float, chain: Sequence[dict[str, Features]],
                 speeds: Sequence[float]) -> list[tuple[NDArray[np.float64], float]]:
    """Chain minus harmonic balance per group: log amplitudes and the phase."""
    out = []
    for g in groups:
        feats = chain[list(speeds).index(g.crank_hz)][g.sensor]
        hb_log, hb_phase = _hb_features(params, excitations, scale, load_factor, g)
        td = np.array([math.log(max(feats.components.get(label, 0.0), 1e-300)) for label in g.labels])
        phase_corr = 0.0
        td_phase = _order_phase(feats)
        if hb_phase is not None and td_phase is not None:
            phase_corr = _wrap(td_phase - hb_phase)
        out.append((td - hb_log, phase_corr))
    return out


def fitted_provenance(records: Sequence[CalibrationRecord]) -> str:
    """The provenance of a fitted value: the recordings by name and content hash."""
    digest = hashlib.sha256("".join(sorted(r.sha256 or r.name for r in records)).encode()).hexdigest()[:16]
    named = [f"{r.name} ({r.sha256[:12]})" if r.sha256 else r.name for r in records if r.name]
    shown = ", ".join(named[:4]) + (f" and {len(named) - 4} more" if len(named) > 4 else "")
    return (f"fitted to recordings: {len(records)} healthy recording(s)"
            + (f" {shown}" if shown else "") + f"; set digest sha256 {digest} (iasmon model calibrate)")


# Over 80 lines on purpose: one fit; its residual functions close over the groups, excitations and start, and
# the steps around it are helpers.
def calibrate_machine(
    records: Sequence[CalibrationRecord],
    base_parameters: DrivetrainParameters,
    *,
    rounds: int = DEFAULT_CALIBRATION_ROUNDS,
    chain_duration_s: float = 3.0,
    chain_warmup_s: float = 1.0,
    fitted: Sequence[FittedParameter] = MACHINE_PARAMETERS,
    progress: ProgressFn | None = None,
) -> MachineCalibration:
    """Fit the simulator's uncertain parameters to a machine's healthy recordings.

    Parameters
    ----------
    records : sequence of CalibrationRecord
        Features of healthy recordings (driven encoder, flywheel pickup or both), at one or
        more steady speeds.
    base_parameters : DrivetrainParameters
        The starting set and the centre of the priors (e.g. ``paper``).
    rounds : int
        Rounds of the sensor-chain correction (each simulates one record per speed).
    chain_duration_s, chain_warmup_s : float
        Kept record and warm-up of those simulations, s.
    fitted : sequence of FittedParameter
        What is fitted, with its prior (default :data:`MACHINE_PARAMETERS`).
    progress : callable, optional
        Called with the fraction done (0-1).

    Returns
    -------
    MachineCalibration

    Raises
    ------
    ValueError
        No records, an unknown sensor, or no usable feature in the records.
    """
    if not records:
        raise ValueError("calibration needs at least one healthy recording")
    for r in records:
        if r.sensor not in SENSOR_NODE:
            raise ValueError(f"unknown sensor {r.sensor!r}; one of {', '.join(SENSOR_NODE)}")
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    report = progress or (lambda _f: None)
    load0 = tuple(base_parameters.load.amplitudes)
    start = _start_values(fitted, base_parameters)
    keys = [p.key for p in fitted]
    x0 = np.log([start[k] for k in keys])
    lower = x0 - np.log([p.bound_factor for p in fitted])
    upper = x0 + np.log([p.bound_factor for p in fitted])
    prior_idx = [i for i, p in enumerate(fitted) if p.prior_sigma_log is not None]
    prior_sig = np.array([fitted[i].prior_sigma_log for i in prior_idx], float)

    clusters = _speed_groups(records)
    speeds = [float(np.mean([r.features.crank_hz for r in c])) for c in clusters]
    groups: list[_Group] = []
    for c, s in zip(clusters, speeds, strict=True):
        groups += _targets(c, s)
    if not groups or not any(len(g.labels) for g in groups):
        raise ValueError("the recordings hold no order amplitude to fit (no 0.5x?)")
    sensors = [{g.sensor for g in groups if g.crank_hz == s} for s in speeds]
    base_model = DrivetrainModel(base_parameters if base_parameters.pressure.scale > 0
                                 else _apply(base_parameters, {"pressure.scale": start["pressure.scale"]}, load0))
    harmonics = FITTED_HARMONICS
    excitations = {s: order_excitation(base_model, s, harmonics) for s in speeds}
    scale_i = keys.index("pressure.scale") if "pressure.scale" in keys else None
    load_i = keys.index("load.amplitudes") if "load.amplitudes" in keys else None
    structural = [i for i, k in enumerate(keys) if k not in ("pressure.scale", "load.amplitudes")]

    def params_of(x: NDArray[np.float64]) -> DrivetrainParameters:
        return _apply(base_parameters, {keys[i]: float(math.exp(x[i])) for i in structural}, load0)

    def scale_of(x: NDArray[np.float64]) -> float:
        return float(math.exp(x[scale_i])) if scale_i is not None else float(base_parameters.pressure.scale)

    def load_of(x: NDArray[np.float64]) -> float:
        return float(math.exp(x[load_i])) if load_i is not None else 1.0

    def data_residuals(x: NDArray[np.float64], corr: Sequence[tuple[NDArray[np.float64], float]]
                       ) -> NDArray[np.float64]:
        params = params_of(x)
        out: list[NDArray[np.float64]] = []
        for g, (c_log, c_phase) in zip(groups, corr, strict=True):
            logs, phase = _hb_features(params, excitations, scale_of(x), load_of(x), g)
            out.append((logs + c_log - g.log_amp) / g.sigma_log)
            if phase is not None and g.phase_rad is not None:
                out.append(np.array([_wrap(phase + c_phase - g.phase_rad) / g.sigma_phase]))
        return np.concatenate(out)

    def residuals(x: NDArray[np.float64], corr: Sequence[tuple[NDArray[np.float64], float]]) -> NDArray[np.float64]:
        prior = (x[prior_idx] - x0[prior_idx]) / prior_sig
        return np.concatenate([data_residuals(x, corr), prior])

    x = x0.copy()
    steps = 2 * rounds
    # scipy.optimize (0.3-0.7 s to import) only when a fit runs: `iasmon model --help` imports this module
    from scipy.optimize import least_squares

    for rnd in range(rounds):
        chain = _chain_features(_apply(params_of(x), {"pressure.scale": scale_of(x), "load.amplitudes": load_of(x)},
                                       load0),
                                speeds, sensors, chain_duration_s, chain_warmup_s)
        report((2 * rnd + 1) / (steps + 1))
        corr = _corrections(params_of(x), groups, excitations, scale_of(x), load_of(x), chain, speeds)
        starts = [x] if rnd else [x0 + d for d in _starts(keys)]
        best = None
        for xs in starts:
            sol = least_squares(residuals, np.clip(xs, lower + 1e-9, upper - 1e-9), bounds=(lower, upper),
                                args=(corr,), diff_step=1e-4, x_scale=1.0)
            if best is None or sol.cost < best.cost:
                best = sol
        assert best is not None
        x = best.x
        report((2 * rnd + 2) / (steps + 1))

    assert best is not None
    chi2, sig = _spread(best.jac, data_residuals(x, corr), len(keys))
    values = {k: float(math.exp(v)) for k, v in zip(keys, x, strict=True)}
    sigma_log = {k: float(s) for k, s in zip(keys, sig, strict=True)}
    prior_sigma = {p.key: p.prior_sigma_log for p in fitted}
    determined = _determined_by(fitted, sigma_log)
    rows, misfits = _residual_rows(groups, corr, x, params_of, scale_of, load_of, excitations)
    misfits = [m for m in misfits if math.isfinite(m)]
    fitted_params = _fitted_parameter_set(base_parameters, values, load0, records)
    notes = [f"{k} is set by its prior, not by these recordings (posterior spread "
             f"{100 * sigma_log[k]:.0f} % against the prior's "
             + ("none" if prior_sigma[k] is None else f"{100 * float(prior_sigma[k] or 0):.0f} %") + ")"
             for k in keys if determined[k] == "prior"]
    report(1.0)
    return MachineCalibration(
        parameters=fitted_params, start=start, values=values, sigma_log=sigma_log, prior_sigma_log=prior_sigma,
        determined_by=determined, residuals=rows,
        rms_log_residual=float(np.sqrt(np.mean(np.square(misfits)))) if misfits else 0.0,
        chi2_reduced=chi2,
        records=[{"name": r.name, "sha256": r.sha256, "sensor": r.sensor, "crank_hz": r.features.crank_hz}
                 for r in records],
        rounds=rounds, notes=notes)


def _start_values(fitted: Sequence[FittedParameter], base: DrivetrainParameters) -> dict[str, float]:
    """Each fitted parameter's start: its value in ``base`` (the load amplitudes as a factor 1)."""
    start: dict[str, float] = {}
    for p in fitted:
        v = 1.0 if p.key == "load.amplitudes" else float(base.get(p.key))
        # a parameter that is zero in the starting set (no absorber damping) starts from a small value
        start[p.key] = v if v > 0.0 else 1e-2
    return start


def _spread(jac: NDArray[np.float64], data: NDArray[np.float64], n_fitted: int) -> tuple[float, NDArray[np.float64]]:
    """Reduced chi-square of the data residuals and the fitted log-parameters' standard errors.

    The covariance is the Gauss-Newton ``pinv(J^T J)``, inflated by the reduced chi-square
    when that exceeds 1 (a fit worse than its stated sigmas).
    """
    chi2 = float(np.sum(data**2) / max(1, data.size - n_fitted))
    cov = max(1.0, chi2) * np.linalg.pinv(jac.T @ jac)
    return chi2, np.sqrt(np.clip(np.diag(cov), 0.0, None))


def _determined_by(fitted: Sequence[FittedParameter], sigma_log: Mapping[str, float]) -> dict[str, str]:
    """Per fitted parameter, ``"recordings"`` when the fit narrowed it, else ``"prior"``.

    Without a prior, narrowed means a posterior spread below a factor 1.5; with one, below
    :data:`PRIOR_DOMINATED` of the prior's (both as natural-log spreads).
    """
    determined = {}
    for p in fitted:
        if p.prior_sigma_log is None:
            determined[p.key] = "recordings" if sigma_log[p.key] < math.log(1.5) else "prior"
        else:
            determined[p.key] = "recordings" if sigma_log[p.key] < PRIOR_DOMINATED * p.prior_sigma_log else "prior"
    return determined


def _fitted_parameter_set(base: DrivetrainParameters, values: Mapping[str, float], load0: tuple[float, ...],
                          records: Sequence[CalibrationRecord]) -> DrivetrainParameters:
    """``base`` with the fitted ``values`` (the load amplitudes scaled from ``load0``, N m), and its provenance."""
    file_values: dict[str, Any] = {k: v for k, v in values.items() if k != "load.amplitudes"}
    if "load.amplitudes" in values:
        file_values["load.amplitudes"] = tuple(a * values["load.amplitudes"] for a in load0)
    fitted_params = base.with_values(file_values, fitted_provenance(records))
    fitted_params.description = (
        (base.description + "\n" if base.description else "")
        + f"Calibrated from {base.name} to {len(records)} healthy recording(s): "
        + "; ".join(f"{r.name or 'unnamed'} sha256 {r.sha256 or '?'}" for r in records)
    )
    return fitted_params


def _starts(keys: Sequence[str]) -> list[NDArray[np.float64]]:
    """Offsets (log) of the first round's starts: the gas-torque scale from 0.6 to 1.6 of the start."""
    out = []
    for f in (1.0, 0.6, 1.6):
        d = np.zeros(len(keys))
        if "pressure.scale" in keys:
            d[keys.index("pressure.scale")] = math.log(f)
        out.append(d)
    return out


def _residual_rows(groups: Sequence[_Group], corr: Sequence[tuple[NDArray[np.float64], float]],
                   x: NDArray[np.float64], params_of: Callable[[NDArray[np.float64]], DrivetrainParameters],
                   scale_of: Callable[[NDArray[np.float64]], float], load_of: Callable[[NDArray[np.float64]], float],
                   excitations: Mapping[float, OrderExcitation]) -> tuple[list[dict[str, Any]], list[float]]:
    rows: list[dict[str, Any]] = []
    misfits: list[float] = []
    params = params_of(x)
    for g, (c_log, c_phase) in zip(groups, corr, strict=True):
        logs, phase = _hb_features(params, excitations, scale_of(x), load_of(x), g)
        model = logs + c_log
        for label, meas, mod, s in zip(g.labels, g.log_amp, model, g.sigma_log, strict=True):
            rows.append({"sensor": g.sensor, "crank_hz": g.crank_hz, "records": g.count, "feature": label,
                         "unit": DEG_PER_S, "measured": math.exp(float(meas)), "model": math.exp(float(mod)),
                         "relative_error": math.exp(mod - meas) - 1.0, "weight_log": float(s),
                         "weighted_residual": float((mod - meas) / s)})
            misfits.append(float(mod - meas))
        if phase is not None and g.phase_rad is not None:
            err = _wrap(phase + c_phase - g.phase_rad)
            rows.append({"sensor": g.sensor, "crank_hz": g.crank_hz, "records": g.count,
                         "feature": "0.5x_vs_1.5x_phase", "unit": "deg", "measured": math.degrees(g.phase_rad),
                         "model": math.degrees(_wrap(phase + c_phase)), "error_deg": math.degrees(err),
                         "weight_deg": math.degrees(g.sigma_phase), "weighted_residual": err / g.sigma_phase})
    return rows, misfits


def propeller_identifiability(params: DrivetrainParameters, speeds_hz: Sequence[float], sensor: str, *,
                              step: float = 0.2, duration_s: float = 3.0, warmup_s: float = 2.0) -> dict[str, Any]:
    """Whether IAS order amplitudes can tell the propeller law's coefficient c from the gas-torque scale.

    The Jacobian columns, per unit log-parameter, of the log amplitudes of the fitted engine
    orders (:data:`FITTED_HARMONICS`) at ``speeds_hz``: from the harmonic balance (the
    calibration's model) and through the sensor chain of time-domain runs under the propeller
    law with the part-load governor (central differences of ``step`` on the log scale of
    ``load.rated_torque_nm`` and of ``pressure.scale``). Weighted by the model floor
    :data:`MODEL_FLOOR_LOG`, they make the Fisher information of the pair.

    Returns
    -------
    dict
        ``harmonic_balance_column``: the largest |d log amplitude / d log c| of the harmonic
        balance (0: the mean load does not enter it); ``correlation``: the cosine between the
        chain's c and gas-scale columns; ``orthogonal_over_floor``: the norm of the part of the
        c column the gas-scale column cannot make, over the model floor (below 1: no fit can
        tell c from the scale); ``fisher_condition``: the 2x2 Fisher information's condition
        number; ``identifiable`` and ``reason``; per-feature columns.
    """
    from service.pipeline.simulated import features_of
    from simulator import Condition, UnsteadyResponseWarning, rated_torque_nm, simulate_many

    if sensor not in SENSOR_NODE:
        raise ValueError(f"unknown sensor {sensor!r}; one of {', '.join(SENSOR_NODE)}")
    rated = rated_torque_nm(DrivetrainModel(params))
    h = math.log1p(step)

    def variant(key: str, sign: int) -> DrivetrainParameters:
        base = rated if key == "load.rated_torque_nm" else float(params.get(key))
        return params.with_values({key: base * math.exp(sign * h)}, "identifiability probe")

    keys = ("load.rated_torque_nm", "pressure.scale")
    runs = [(k, sgn) for k in keys for sgn in (1, -1)]
    labels = [_label(k) for k in FITTED_HARMONICS]
    columns: dict[str, list[float]] = {k: [] for k in keys}
    rows: list[str] = []
    hb_column = 0.0
    for speed in speeds_hz:
        feats = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnsteadyResponseWarning)
            for k, sgn in runs:
                (r,) = simulate_many(variant(k, sgn), [Condition(speed, mean_load="propeller")],
                                     duration_s=duration_s, warmup_s=warmup_s)
                feats.append(features_of(r, sensor, noise_v=0.0, seed=0))
        by_run = dict(zip(runs, feats, strict=True))
        half = feats[0].components.get("0.5x", 0.0)
        for label in labels:
            vals = [by_run[run].components.get(label, 0.0) for run in runs]
            if min(vals) <= MIN_RELATIVE_AMPLITUDE * half:
                continue
            rows.append(f"{label} at {speed:g} Hz")
            for k in keys:
                up, down = by_run[(k, 1)].components[label], by_run[(k, -1)].components[label]
                columns[k].append((math.log(up) - math.log(down)) / (2.0 * h) / MODEL_FLOOR_LOG)
        # the calibration's own model: the harmonic balance of the mean linear drivetrain
        exc = {speed: order_excitation(DrivetrainModel(params), speed, FITTED_HARMONICS)}
        g = _Group(sensor=sensor, crank_hz=speed, count=1, labels=labels, log_amp=np.zeros(len(labels)),
                   sigma_log=np.ones(len(labels)), phase_rad=None, sigma_phase=1.0)
        hb_up, _ = _hb_features(variant("load.rated_torque_nm", 1), exc, float(params.pressure.scale), 1.0, g)
        hb_down, _ = _hb_features(variant("load.rated_torque_nm", -1), exc, float(params.pressure.scale), 1.0, g)
        hb_column = max(hb_column, float(np.max(np.abs(hb_up - hb_down))) / (2.0 * h))
    jc, js = np.asarray(columns["load.rated_torque_nm"]), np.asarray(columns["pressure.scale"])
    correlation = float(jc @ js / (np.linalg.norm(jc) * np.linalg.norm(js))) if jc.size else float("nan")
    orthogonal = float(np.linalg.norm(jc - (jc @ js) / (js @ js) * js)) if jc.size else float("nan")
    fisher = np.array([[js @ js, js @ jc], [js @ jc, jc @ jc]])
    eig = np.linalg.eigvalsh(fisher)
    condition = float(eig[-1] / eig[0]) if eig[0] > 0 else float("inf")
    identifiable = bool(hb_column > 0.0 and orthogonal >= 1.0)
    return {"parameter": "load.rated_torque_nm", "rated_torque_nm": rated, "speeds_hz": list(speeds_hz),
            "sensor": sensor, "step": step, "features": rows,
            "columns_over_floor": {k: list(v) for k, v in columns.items()},
            "harmonic_balance_column": hb_column, "correlation": correlation,
            "orthogonal_over_floor": orthogonal, "fisher_condition": condition, "identifiable": identifiable,
            "reason": None if identifiable else NOT_IDENTIFIABLE["load.rated_torque_nm"]}
