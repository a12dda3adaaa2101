"""Time-domain torsional response under normal, misfire and crack conditions.

:func:`simulate` integrates the coupled system with the Newmark kernel of
:mod:`simulator.newmark` and returns a :class:`Response`: the deviation phi
and its rate of every node after the start-up transient, the crack's state,
and the absolute angles of the flywheel and the driven shaft for encoder
synthesis. :func:`simulate_many` runs several conditions in parallel.

The start-up transient is kept short by starting from the periodic
steady state of the time-averaged linear system (harmonic balance of mean
M, C, K against the Fourier series of the excitation); what remains of it
decays during ``warmup_s`` and is dropped. Steady state is then *checked*,
not assumed: the amplitudes of the 0.5x, 1x and 1.5x orders are compared
between the two halves of the kept record (:attr:`Response.steady_state`;
the n f_driven lines sit too close to strong engine orders for a half-record
comparison to separate transient from leakage).
"""

from __future__ import annotations

import json
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from plaindata import PlainData
from simulator.assembly import CRANK_PHASE, DRIVEN, FLYWHEEL, GEAR, NODE_NAMES, DrivetrainModel, mean_matrices
from simulator.crack import CrackStiffness, crack_stiffness
from simulator.errors import BeyondModelledRangeWarning, ConditionError, UnsteadyResponseWarning
from simulator.governor import cylinder_difference
from simulator.imperfections import Imperfections, beyond_modelled_ranges
from simulator.machine import MachineInputs, MachineSettings, machine_inputs, static_deflection
from simulator.newmark import KernelInputs, integrate_batch_states, kernel_inputs
from simulator.operating_point import SPEED_RANGE_HZ
from simulator.parameters import DrivetrainParameters

__all__ = [
    "Condition",
    "Response",
    "engine_force_phasors",
    "mean_matrices",
    "simulate",
    "simulate_many",
    "steady_state_initial",
]

#: Engine harmonics (multiples of f/2) kept in the harmonic-balance start.
_HB_HARMONICS = 48
#: Relative change of component amplitudes between record halves accepted as steady.
STEADY_TOLERANCE = 0.01


@dataclass(frozen=True)
class Condition(PlainData):
    """An operating condition: speed, and any combination of misfire and crack.

    Parameters
    ----------
    speed_hz : float
        Crankshaft rotating frequency f, Hz (10-60).
    misfire_cylinder : int or None
        1 or 2; None for no misfire.
    misfire_fraction : float
        Fraction of the cylinder's combustion removed, 0-1 (1 = full misfire).
    crack_depth_mm : float or None
        Slant-crack depth, mm, through the faithful crack model.
    crack_stiffness_ratio : float or None
        Open-crack stiffness ratio K_open/Kd0 in (0, 1], given directly.
    gas_model : {"motored", "no-gas"}
        What a misfiring cylinder keeps of its pressure (see
        :meth:`simulator.assembly.DrivetrainModel.cylinder_torque_table`).
    combustion_imbalance : float
        Healthy cylinder-to-cylinder difference of combustion strength,
        relative: cylinder 1 burns 1 + d/2, cylinder 2 1 - d/2 (|d| < 0.5).
    crack_model : {"twist", "rotation", "stress"}
        The paper's twist-sign breathing crack, a rotation-governed one, or the
        stress-based one that opens with the normal stress on its plane
        (see :mod:`simulator.machine`, :mod:`simulator.crack_stress`).
    crack_breathing : {"switching", "cosine"}
        Breathing function of the rotation-governed crack (Gasch 1993; Mayes & Davies 1984).
    crack_phase_deg : float
        Phase of the rotation-governed crack's breathing, deg.
    mean_load : {"none", "propeller"}
        No mean load (the paper; default), or the propeller law T = c n^2 from the rated
        point (``load.rated_crank_hz``, :func:`simulator.machine.rated_torque_nm`).
    mean_load_nm : float or None
        Mean load torque at the driven shaft, N m (with ``mean_load="propeller"``);
        None follows the propeller law.
    imperfections : Imperfections
        The healthy drivetrain's imperfections (a dict is accepted).
    governor : {"refuel", "trim"}
        Under a mean load, whether the part-load governor refuels a misfire
        (:mod:`simulator.governor`) or leaves the loss to a flywheel trim torque.
    """

    PLAIN_WHAT = "condition"
    PLAIN_ERROR = ConditionError

    speed_hz: float
    misfire_cylinder: int | None = None
    misfire_fraction: float = 1.0
    crack_depth_mm: float | None = None
    crack_stiffness_ratio: float | None = None
    gas_model: str = "motored"
    combustion_imbalance: float = 0.0
    crack_model: str = "twist"
    crack_breathing: str = "switching"
    crack_phase_deg: float = 0.0
    mean_load: str = "none"
    mean_load_nm: float | None = None
    imperfections: Imperfections = field(default_factory=Imperfections)
    governor: str = "refuel"

    def __post_init__(self) -> None:
        if not isinstance(self.imperfections, Imperfections):
            object.__setattr__(self, "imperfections", Imperfections.from_dict(self.imperfections))
        self.machine()  # validates the new options
        if not abs(self.combustion_imbalance + self.imperfections.cylinder_imbalance) < 0.5:
            raise ConditionError("combustion imbalance and cylinder imbalance together must stay within +/-0.5")
        lo, hi = SPEED_RANGE_HZ
        if not (lo <= self.speed_hz <= hi):
            raise ConditionError(f"speed must be within {lo:g}-{hi:g} Hz, got {self.speed_hz:g} Hz")
        if self.misfire_cylinder not in (None, 1, 2):
            raise ConditionError(f"misfire cylinder must be 1 or 2, got {self.misfire_cylinder}")
        if not (0.0 <= self.misfire_fraction <= 1.0):
            raise ConditionError(f"misfire fraction must be within 0-1, got {self.misfire_fraction}")
        if self.crack_depth_mm is not None and self.crack_stiffness_ratio is not None:
            raise ConditionError("give the crack by its depth or by its stiffness ratio, not both")
        if self.crack_depth_mm is not None and self.crack_depth_mm < 0:
            raise ConditionError(f"crack depth must be >= 0 mm, got {self.crack_depth_mm}")
        if self.crack_stiffness_ratio is not None and not (0.0 < self.crack_stiffness_ratio <= 1.0):
            raise ConditionError(f"crack stiffness ratio must be in (0, 1], got {self.crack_stiffness_ratio}")
        if not (abs(self.combustion_imbalance) < 0.5):
            raise ConditionError(f"combustion imbalance must be within +/-0.5, got {self.combustion_imbalance}")
        if self.gas_model not in ("motored", "no-gas"):
            raise ConditionError(f"gas model must be 'motored' or 'no-gas', got {self.gas_model!r}")

    @property
    def has_misfire(self) -> bool:
        """True when a cylinder loses combustion."""
        return self.misfire_cylinder is not None and self.misfire_fraction > 0.0

    @property
    def has_crack(self) -> bool:
        """True when the driven shaft is cracked."""
        return bool(self.crack_depth_mm) or (self.crack_stiffness_ratio is not None and self.crack_stiffness_ratio < 1)

    @property
    def label(self) -> str:
        """``normal``, ``misfire``, ``crack`` or ``misfire+crack``."""
        parts = [name for name, on in (("misfire", self.has_misfire), ("crack", self.has_crack)) if on]
        return "+".join(parts) or "normal"

    def firing(self) -> tuple[float, float]:
        """Combustion fraction of cylinders 1 and 2 (imbalance, then misfire)."""
        f0, f1 = self.healthy_firing()
        f = [f0, f1]
        if self.misfire_cylinder is not None:
            f[self.misfire_cylinder - 1] *= 1.0 - self.misfire_fraction
        return f[0], f[1]

    def healthy_firing(self) -> tuple[float, float]:
        """Combustion fraction of cylinders 1 and 2 without the misfire (imbalances only)."""
        d = self.combustion_imbalance + self.imperfections.cylinder_imbalance
        return 1.0 + 0.5 * d, 1.0 - 0.5 * d

    def machine(self) -> MachineSettings:
        """Mean load, crack model and imperfections of this condition."""
        return MachineSettings(mean_load=self.mean_load, mean_load_nm=self.mean_load_nm,
                               crack_model=self.crack_model, crack_breathing=self.crack_breathing,
                               crack_phase_deg=self.crack_phase_deg, imperfections=self.imperfections,
                               governor=self.governor)

    def crack(self, params: DrivetrainParameters) -> CrackStiffness:
        """The driven shaft's stiffness law under this condition."""
        if self.crack_stiffness_ratio is not None:
            return CrackStiffness.from_ratio(self.crack_stiffness_ratio, params.shaft)
        if self.crack_depth_mm:
            return crack_stiffness(self.crack_depth_mm * 1e-3, params.shaft)
        return CrackStiffness.healthy_shaft(params.shaft)


@dataclass
class Response:
    """Steady-state response of one simulation.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Time of each sample since the start of the kept record, s.
    phi : ndarray, shape (n, 8)
        Torsional deviation of every node (model coordinates), rad.
    phi_dot : ndarray, shape (n, 8)
        Its rate, rad/s.
    crack_open : ndarray, shape (n,)
        1 where the crack is open.
    speed_hz : float
        Crankshaft frequency f, Hz.
    ratio : float
        f_driven / f.
    t0_s : float
        Time of the first kept sample since the integration started (warm-up), s.
    condition : dict
        The :class:`Condition`.
    metadata : dict
        Parameter-set name, dt, steady-state check, crack stiffness, ...
        and, when the machine adds anything (:mod:`simulator.machine`),
        ``machine``: mean load, crack model, imperfections on, contact loss.
    mesh_state : ndarray of int8, shape (n,), optional
        Mesh contact state with backlash: 1 drive flank, 0 out of mesh, -1 coast flank.
    """

    time_s: NDArray[np.float64]
    phi: NDArray[np.float64]
    phi_dot: NDArray[np.float64]
    crack_open: NDArray[np.int8]
    speed_hz: float
    ratio: float
    t0_s: float
    condition: dict[str, Any]
    metadata: dict[str, Any] = field(default_factory=dict)
    mesh_state: NDArray[np.int8] | None = None

    @property
    def sample_rate_hz(self) -> float:
        """Samples per second of the record."""
        return 1.0 / float(self.time_s[1] - self.time_s[0])

    @property
    def driven_hz(self) -> float:
        """Driven-shaft frequency f_driven, Hz."""
        return self.speed_hz * self.ratio

    @property
    def steady_state(self) -> dict[str, float]:
        """Relative change of the 0.5x, 1x and 1.5x amplitudes between the record's halves, per node."""
        return dict(self.metadata.get("steady_state", {}))

    def node_index(self, node: str) -> int:
        """Index of a node by name (``flywheel``, ``driven``, ...)."""
        try:
            return NODE_NAMES.index(node)
        except ValueError:
            raise ConditionError(f"unknown node {node!r}; one of {', '.join(NODE_NAMES)}") from None

    def ias_deg_s(self, node: str) -> NDArray[np.float64]:
        """IAS fluctuation of ``node`` in its own sense of rotation, deg/s.

        Gear-side nodes turn the other way in the model's coordinates (mesh
        deflection Rp phi_p + Rg phi_g), so their sign is flipped.
        """
        i = self.node_index(node)
        sign = -1.0 if i >= GEAR else 1.0
        return np.degrees(sign * self.phi_dot[:, i])

    def absolute_angle(self, node: str) -> NDArray[np.float64]:
        """Absolute shaft angle of ``node`` (rad, in its own sense), from the start of integration."""
        i = self.node_index(node)
        t = self.time_s + self.t0_s
        omega = 2.0 * math.pi * self.speed_hz
        if i >= GEAR:
            return self.ratio * omega * t - self.phi[:, i]
        return omega * t + self.phi[:, i]

    def component_amplitude(self, node: str, frequency_hz: float) -> float:
        """Amplitude (deg/s) of the IAS fluctuation of ``node`` at ``frequency_hz``.

        Hann-windowed projection at exactly that frequency (the simulator's own
        read-out, used by calibration and checks; measured traces go through
        :mod:`diagnostics.spectrum`).
        """
        return _component(self.ias_deg_s(node), self.sample_rate_hz, frequency_hz)

    # -- persistence --------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write an NPZ with the arrays and a JSON ``metadata`` entry."""
        meta = {"speed_hz": self.speed_hz, "ratio": self.ratio, "t0_s": self.t0_s,
                "condition": self.condition, "metadata": self.metadata, "nodes": list(NODE_NAMES)}
        arrays: dict[str, NDArray[Any]] = {"time_s": self.time_s, "phi": self.phi, "phi_dot": self.phi_dot,
                                           "crack_open": self.crack_open, "metadata": np.array(json.dumps(meta))}
        if self.mesh_state is not None:
            arrays["mesh_state"] = self.mesh_state
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Response:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["metadata"]))
                return cls(time_s=data["time_s"], phi=data["phi"], phi_dot=data["phi_dot"],
                           crack_open=data["crack_open"], speed_hz=float(meta["speed_hz"]),
                           ratio=float(meta["ratio"]), t0_s=float(meta["t0_s"]), condition=meta["condition"],
                           metadata=meta["metadata"],
                           mesh_state=data["mesh_state"] if "mesh_state" in data.files else None)
        except (OSError, KeyError, ValueError) as exc:
            raise ConditionError(f"{os.fspath(path)}: not a simulation result ({exc})") from exc


def engine_force_phasors(
    model: DrivetrainModel, condition: Condition, harmonics: Sequence[int],
    firing: tuple[float, float] | None = None,
) -> NDArray[np.complex128]:
    """Complex amplitudes (N m) of the cylinder torques at multiples h of f/2.

    Row ``j`` is the force vector of harmonic ``harmonics[j]``: the torque of
    both cylinders is ``sum_h Re(F_h exp(i h omega t / 2))`` (Fourier series
    of the tabulated torques over the 4 pi cycle, cylinder phases included).
    ``firing`` replaces the condition's combustion fractions (the governor's fuel).
    """
    omega = 2.0 * math.pi * condition.speed_hz
    out = np.zeros((len(harmonics), 8), complex)
    fractions = condition.firing() if firing is None else firing
    for cyl, fraction in zip((1, 2), fractions, strict=True):
        theta, torque = model.cylinder_torque_table(omega, firing=fraction, gas_model=condition.gas_model)
        coef = np.fft.rfft(torque) / len(torque)
        # torque(theta) = sum_h 2 Re(coef_h exp(i h (theta - theta[0]) / 2)); theta = omega t + xi.
        for j, h in enumerate(harmonics):
            out[j, cyl] = 2.0 * coef[h] * np.exp(1j * h * (CRANK_PHASE[cyl] - theta[0]) / 2.0)
    return out


def steady_state_initial(
    model: DrivetrainModel, condition: Condition, firing: tuple[float, float] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Initial (phi, phi_dot) on the periodic steady state of the time-averaged linear system.

    Harmonic balance of mean M, C, K (cylinder inertia Ie, mean Km, healthy
    Kd, with the governor) against the Fourier series of the cylinder torques (multiples of f/2)
    and of the propeller load.
    """
    omega = 2.0 * math.pi * condition.speed_hz
    m, c, k = mean_matrices(model)
    phi0 = np.zeros(8)
    v0 = np.zeros(8)
    harmonics = range(1, _HB_HARMONICS + 1)
    for h, f in zip(harmonics, engine_force_phasors(model, condition, harmonics, firing), strict=True):
        w = 0.5 * omega * h
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        phi0 += x.real
        v0 += (1j * w * x).real
    wd = omega * model.ratio
    for order, a in zip(model.params.load.harmonics, model.load_amplitudes(condition.speed_hz), strict=True):
        w = order * wd
        f = np.zeros(8, complex)
        f[DRIVEN] = -1j * a  # a sin(w t) = Re(-i a e^{i w t})
        x = np.linalg.solve(k - w * w * m + 1j * w * c, f)
        phi0 += x.real
        v0 += (1j * w * x).real
    return phi0, v0


def _component(signal: NDArray[np.float64], fs: float, freq: float) -> float:
    """Amplitude of a known frequency by projection over the record (steady-state check)."""
    t = np.arange(len(signal)) / fs
    w = np.hanning(len(signal))
    z = np.sum(signal * w * np.exp(-2j * math.pi * freq * t))
    return float(2.0 * abs(z) / np.sum(w))


def _tone_fit(signals: NDArray[np.float64], fs: float, freqs: Sequence[float]) -> NDArray[np.float64]:
    """Amplitudes of tones at known frequencies by a joint least-squares fit (with a mean).

    ``signals`` has shape (n, k): k records fitted at once; returns shape (len(freqs), k).

    Solved by the normal equations, formed with ``einsum``: over records of many
    periods the columns (a mean, cos and sin of each frequency) are nearly
    orthogonal (condition number about sqrt(2)), so this loses nothing against an
    SVD, and it keeps clear of LAPACK's threaded least squares, whose first call
    in a fresh process costs more (0.1-0.6 s on two busy cores) than the kernel.
    """
    t = np.arange(signals.shape[0]) / fs
    cols = [np.ones_like(t)]
    for f in freqs:
        cols += [np.cos(2.0 * math.pi * f * t), np.sin(2.0 * math.pi * f * t)]
    a = np.stack(cols, axis=1)
    try:
        coef = np.linalg.solve(np.einsum("ni,nj->ij", a, a), np.einsum("ni,nk->ik", a, signals))
    except np.linalg.LinAlgError:  # lines closer than the record resolves: the least-norm fit (SVD)
        coef = np.linalg.lstsq(a, signals, rcond=None)[0]
    amps: NDArray[np.float64] = np.hypot(coef[1::2], coef[2::2])
    return amps


def _steady_check(phi_dot: NDArray[np.float64], fs: float, speed_hz: float, ratio: float) -> dict[str, float]:
    """Relative change of the 0.5x, 1x, 1.5x amplitudes between the record's halves, per node.

    The orders are fitted jointly with the other engine orders and the first
    propeller harmonics, so that a line close by (1 f_driven beside 0.5x)
    does not leak into the comparison of short halves. The record is thinned
    to about 20 samples per period of the highest fitted line (both halves
    alike), which keeps the check cheap. Empty (not checked) when a half is
    shorter than one period of the slowest line.
    """
    labels = ("0.5x", "1x", "1.5x")
    freqs = [0.5 * k * speed_hz for k in range(1, 11)] + [k * speed_hz * ratio for k in (1, 2, 3)]
    step = max(1, int(fs / (20.0 * max(freqs))))
    thin = phi_dot[::step, [FLYWHEEL, DRIVEN]]
    n = len(thin) // 2
    if n * step / fs < 1.0 / min(freqs):  # a half shorter than one period of the slowest line: nothing to compare
        return {}
    # Both halves start their own clock, so they share one design matrix: fitted in one call.
    amps = _tone_fit(np.concatenate([thin[:n], thin[n:2 * n]], axis=1), fs / step, freqs)
    a1, a2 = amps[:, :2], amps[:, 2:]
    out: dict[str, float] = {}
    for col, node in enumerate(("flywheel", "driven")):
        for j, label in enumerate(labels):
            out[f"{node}:{label}"] = float(abs(a2[j, col] - a1[j, col]) / max(a1[j, col], a2[j, col], 1e-12))
    return out


def _outside_this_module() -> int:
    """``stacklevel`` of the first caller outside this module (simulate or simulate_many called by the user)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__") == __name__:
        frame, level = frame.f_back, level + 1  # type: ignore[assignment]
    return level


def _steady_warnings(steady: dict[str, float], condition: Condition) -> tuple[list[str], list[str]]:
    """Issue :class:`UnsteadyResponseWarning` when a main order changes by more than the tolerance.

    Returns the messages and codes issued, for the response's metadata.
    """
    if not steady:
        return [], []
    worst_key = max(steady, key=lambda k: steady[k])
    worst = steady[worst_key]
    if not worst > STEADY_TOLERANCE:
        return [], []
    message = (f"response not steady at {condition.speed_hz:g} Hz ({condition.label}): main orders change by "
               f"{100 * worst:.1f} % between record halves (worst {worst_key}, tolerance "
               f"{100 * STEADY_TOLERANCE:g} %); increase the warm-up")
    warnings.warn(message, UnsteadyResponseWarning, stacklevel=_outside_this_module())
    return [message], [UnsteadyResponseWarning.code]


# Over 80 lines by its numpydoc docstring (parameters and warnings); the body is about 55 lines.
def simulate_many(
    params: DrivetrainParameters | Sequence[DrivetrainParameters],
    conditions: list[Condition],
    *,
    duration_s: float = 10.0,
    dt: float = 1e-4,
    warmup_s: float = 2.0,
    progress: Callable[[float], None] | None = None,
) -> list[Response]:
    """Simulate several conditions in parallel (numba threads).

    Parameters
    ----------
    params : DrivetrainParameters or sequence of them
        The drivetrain, shared by all runs or one per condition.
    conditions : list of Condition
        One run each.
    duration_s : float
        Length of the kept record, s.
    dt : float
        Time step, s (1e-4 as in the paper).
    warmup_s : float
        Integrated and dropped before the record, s.
    progress : callable, optional
        Called with the fraction of the integration done.

    Returns
    -------
    list of Response
        Each response's ``metadata["warnings"]`` and ``metadata["warning_codes"]``
        repeat the warnings issued for it.

    Raises
    ------
    ConditionError
        Time step, duration or warm-up out of range; parameter sets and
        conditions of different counts.

    Warns
    -----
    UnsteadyResponseWarning
        (code ``unsteady-response``) When the 0.5x, 1x or 1.5x amplitude at the
        flywheel or the driven shaft changes by more than
        :data:`STEADY_TOLERANCE` between the two halves of a kept record
        (:attr:`Response.steady_state`): the start-up transient has not died
        out. Increase ``warmup_s``.
    BeyondModelledRangeWarning
        (code ``beyond-modelled-range``) When an imperfection lies beyond
        :data:`simulator.imperfections.MODELLED_RANGES`, or the engine cannot
        meet the mean load at full fuel.
    """
    if not conditions:
        return []
    if not (0 < dt <= 1e-3):
        raise ConditionError(f"time step must be in (0, 1e-3] s, got {dt}")
    if not (duration_s > 0 and math.isfinite(duration_s)) or duration_s > 600:
        raise ConditionError(f"duration must be in (0, 600] s, got {duration_s}")
    if warmup_s < 0:
        raise ConditionError(f"warm-up must be >= 0 s, got {warmup_s}")
    n_skip = round(warmup_s / dt)
    n_steps = n_skip + max(round(duration_s / dt), 2)
    per_run = [params] * len(conditions) if isinstance(params, DrivetrainParameters) else list(params)
    if len(per_run) != len(conditions):
        raise ConditionError(f"{len(per_run)} parameter sets for {len(conditions)} conditions")
    runs = [_prepared_run(cond, run_params, dt=dt, n_skip=n_skip, n_steps=n_steps)
             for cond, run_params in zip(conditions, per_run, strict=True)]
    batch = integrate_batch_states([r.inputs for r in runs], dt, n_steps, n_skip, np.array([r.x0 for r in runs]),
                                   np.array([r.v0 for r in runs]), progress=progress)
    time_s = np.arange(n_steps - n_skip, dtype=np.float64) * dt
    out = []
    for cond, run, x, v, op, ms in zip(conditions, runs, batch.x, batch.v, batch.crack_open, batch.mesh_state,
                                       strict=True):
        model, mi = run.model, run.machine
        assert model.crack is not None
        imp = cond.imperfections
        steady = {} if imp.varies_speed else _steady_check(v, 1.0 / dt, cond.speed_hz, model.ratio)
        meta: dict[str, Any] = {
            "parameters": model.params.name,
            "dt_s": dt,
            "warmup_s": n_skip * dt,
            "crack_open_stiffness_ratio": model.crack.open_ratio,
            "crack_depth_mm": None if model.crack.depth_m is None else model.crack.depth_m * 1e3,
            "crack_open_fraction": float(op.mean()),
            "steady_state": steady,
        }
        meta["warnings"], meta["warning_codes"] = _steady_warnings(steady, cond)
        beyond = _range_warnings(cond, mi)
        meta["warnings"] += beyond
        meta["warning_codes"] += [BeyondModelledRangeWarning.code] * len(beyond)
        mesh_state = None
        if mi is not None or imp.active:
            meta["machine"] = _machine_metadata(cond, mi, steady_checked=bool(steady))
            if imp.backlash_um > 0:
                mesh_state = ms.copy()
                meta["machine"]["contact_loss_fraction"] = float(np.mean(ms == 0))
                meta["machine"]["coast_flank_fraction"] = float(np.mean(ms == -1))
        out.append(Response(time_s=time_s, phi=x, phi_dot=v, crack_open=op, speed_hz=cond.speed_hz,
                            ratio=model.ratio, t0_s=n_skip * dt, condition=cond.to_dict(), metadata=meta,
                            mesh_state=mesh_state))
    return out


@dataclass(frozen=True)
class _PreparedRun:
    """One run of :func:`simulate_many` ready for the integrator: its model, inputs and start state."""

    model: DrivetrainModel
    machine: MachineInputs | None
    inputs: KernelInputs
    x0: NDArray[np.float64]
    v0: NDArray[np.float64]


def _prepared_run(cond: Condition, params: DrivetrainParameters, *, dt: float, n_skip: int,
                  n_steps: int) -> _PreparedRun:
    """The model, kernel inputs and periodic start (rad, rad/s) of one condition (``dt`` in s)."""
    model = DrivetrainModel(params, crack=cond.crack(params))
    base = kernel_inputs(model, cond.speed_hz, firing=cond.firing(), gas_model=cond.gas_model)
    settings = cond.machine()
    if settings.is_default:
        p0, q0 = steady_state_initial(model, cond)
        return _PreparedRun(model, None, base, p0, q0)
    mi = machine_inputs(model, base, settings, speed_hz=cond.speed_hz, firing=cond.firing(),
                        healthy_firing=cond.healthy_firing(), gas_model=cond.gas_model,
                        record_start_s=n_skip * dt, record_s=(n_steps - n_skip) * dt)
    p0, q0 = steady_state_initial(model, cond, mi.firing)
    p0 = p0 + static_deflection(model, mi.inputs.scalars)
    q0 = q0 + model.rigid_mode * (2.0 * math.pi * cond.speed_hz) * _set_point(cond.imperfections, n_skip * dt,
                                                                               (n_steps - n_skip) * dt)
    return _PreparedRun(model, mi, mi.inputs, p0, q0)


def _machine_metadata(cond: Condition, mi: MachineInputs | None, *, steady_checked: bool) -> dict[str, Any]:
    """What the machine added to a run: load (N m), governor, firing, imperfections, crack stresses (MPa)."""
    machine: dict[str, Any] = {
        "mean_load": cond.mean_load,
        "mean_load_nm": 0.0 if mi is None else mi.mean_load_nm,
        "propeller_c": 0.0 if mi is None else mi.propeller_c,
        "engine_mean_torque_nm": 0.0 if mi is None else mi.engine_mean_torque_nm,
        "governor_trim_nm": 0.0 if mi is None else mi.trim_nm,
        "crack_model": cond.crack_model,
        "crack_breathing": cond.crack_breathing if cond.crack_model == "rotation" else None,
        "governor": cond.governor,
        "fuel": 1.0 if mi is None else mi.fuel,
        "firing": list(cond.firing() if mi is None else mi.firing),
        "cylinder_difference": cylinder_difference(cond.firing() if mi is None else mi.firing),
        "imperfections": list(cond.imperfections.active),
        "steady_state_checked": steady_checked,
    }
    if mi is not None and mi.crack_stresses is not None:
        cs = mi.crack_stresses
        machine["crack_stresses"] = {"bending_mpa": cs.bending_pa * 1e-6, "axial_mpa": cs.axial_pa * 1e-6,
                                     "mean_shear_mpa": cs.mean_shear_pa * 1e-6,
                                     "mean_torque_nm": cs.mean_torque_nm,
                                     "bending_moment_nm": cs.bending_moment_nm,
                                     "stays_closed_statically": cs.stays_closed(cs.mean_torque_nm)}
    return machine


def _range_warnings(condition: Condition, machine: MachineInputs | None) -> list[str]:
    """Issue :class:`BeyondModelledRangeWarning` for inputs beyond the modelled ranges; the messages issued."""
    reasons = beyond_modelled_ranges(condition.imperfections)
    if machine is not None and machine.fuel >= 1.0 and machine.trim_nm > 1e-6 * max(abs(machine.mean_load_nm), 1.0):
        reasons.append(f"the engine at full fuel falls {machine.trim_nm:.3g} N m short of the "
                       f"{machine.mean_load_nm:.4g} N m load (the governor's trim torque supplies it)")
    if not reasons:
        return []
    message = (f"input beyond the modelled range at {condition.speed_hz:g} Hz ({condition.label}): "
               + "; ".join(reasons) + "; the result is an extrapolation")
    warnings.warn(message, BeyondModelledRangeWarning, stacklevel=_outside_this_module())
    return [message]


def _set_point(imp: Imperfections, record_start_s: float, record_s: float) -> float:
    """Relative speed set-point deviation s(0) at the start of integration (see :mod:`simulator.machine`)."""
    if not imp.varies_speed:
        return 0.0
    tc = record_start_s + 0.5 * record_s
    return imp.hunting * math.sin(math.radians(imp.hunting_phase_deg)) - imp.speed_ramp / record_s * tc


def simulate(
    params: DrivetrainParameters,
    condition: Condition,
    *,
    duration_s: float = 10.0,
    dt: float = 1e-4,
    warmup_s: float = 2.0,
    progress: Callable[[float], None] | None = None,
) -> Response:
    """Simulate one condition; see :func:`simulate_many` (its ``Raises`` and ``Warns`` hold here).

    Warns
    -----
    UnsteadyResponseWarning
        (code ``unsteady-response``) The kept record is not yet in steady state;
        increase ``warmup_s``.
    """
    return simulate_many(params, [condition], duration_s=duration_s, dt=dt, warmup_s=warmup_s, progress=progress)[0]
