"""Calibration of the unknown excitation and damping against the normal rows of Table 7.

The paper does not give its measured pressure curves nor the damping of the
torsional absorber, the elastic coupling and the gear stage. They are chosen
here so that the 0.5x amplitudes of the IAS fluctuation at the flywheel and at
the driven shaft, at 20 and 40 Hz, match the normal rows of Table 7:

- ``paper``: pressure scale (the combustion part of the pressure curve),
  absorber damping and coupling damping fitted to all four values. The fitted
  scale is reported as such: it is an *effective* gas-torque scale, about 2.5
  times the plausible engine's (IMEP ~18 bar for a naturally aspirated IDI
  engine whose real full load is ~7.4 bar).
- ``physical``: the same damping with the plausible pressure (scale 1); its
  errors against Table 7 are reported, not hidden.

The 0.5x line is a low-frequency, mainly linear response, so the fit runs on
the harmonic-balance solution of the time-averaged system (fast), and is then
refined on the time-domain response with the Newmark kernel. The gear-stage
(mesh) damping does not influence 0.5x (the mesh modes lie above 500 Hz) and
keeps its assumed value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from plaindata import PlainData
from simulator.assembly import DRIVEN, FLYWHEEL, DrivetrainModel
from simulator.parameters import DrivetrainParameters
from simulator.response import Condition, engine_force_phasors, mean_matrices, simulate_many

__all__ = ["PAPER_TABLE7", "CalibrationResult", "calibrate", "half_order_response"]

#: Paper Table 7, IAS fluctuation amplitudes (deg/s): condition -> speed -> node -> component.
PAPER_TABLE7: dict[str, dict[float, dict[str, dict[str, float]]]] = {
    "normal": {
        20.0: {"flywheel": {"0.5x": 182.30, "5fd": 0.12}, "driven": {"0.5x": 110.70, "5fd": 1.85}},
        40.0: {"flywheel": {"0.5x": 122.5, "5fd": 0.92}, "driven": {"0.5x": 39.58, "5fd": 3.15}},
    },
    "misfire": {
        20.0: {"flywheel": {"0.5x": 134.00, "5fd": 0.12}, "driven": {"0.5x": 81.32, "5fd": 1.85}},
        40.0: {"flywheel": {"0.5x": 86.94, "5fd": 0.92}, "driven": {"0.5x": 28.17, "5fd": 3.15}},
    },
    "crack": {
        20.0: {"flywheel": {"0.5x": 182.20, "5fd": 0.15}, "driven": {"0.5x": 111.70, "5fd": 13.04}},
        40.0: {"flywheel": {"0.5x": 122.5, "5fd": 1.86}, "driven": {"0.5x": 40.21, "5fd": 221.1}},
    },
}

#: The calibrated parameters, as "group.field".
CALIBRATED = ("pressure.scale", "damping.absorber_damping", "damping.coupling_damping")


def half_order_response(params: DrivetrainParameters, speed_hz: float) -> tuple[float, float]:
    """0.5x IAS amplitude (deg/s) at flywheel and driven shaft from harmonic balance.

    The time-averaged linear system driven by the first harmonic (f/2) of both
    cylinder torques.
    """
    model = DrivetrainModel(params)
    omega = 2.0 * math.pi * speed_hz
    m, c, k = mean_matrices(model)
    w = 0.5 * omega
    (force,) = engine_force_phasors(model, Condition(speed_hz), [1])
    x = np.linalg.solve(k - w * w * m + 1j * w * c, force)
    v = np.degrees(np.abs(1j * w * x))
    return float(v[FLYWHEEL]), float(v[DRIVEN])


def _targets() -> list[tuple[float, str, float]]:
    rows = PAPER_TABLE7["normal"]
    return [(speed, node, rows[speed][node]["0.5x"]) for speed in sorted(rows) for node in ("flywheel", "driven")]


def _apply(base: DrivetrainParameters, values: dict[str, float]) -> DrivetrainParameters:
    out = base
    for key, value in values.items():
        group, name = key.split(".", 1)
        out = dataclasses.replace(out, **{group: dataclasses.replace(getattr(out, group), **{name: value})})
    return out


def time_domain_half_order(params: DrivetrainParameters, speeds_hz: list[float], *, duration_s: float = 4.0,
                           warmup_s: float = 2.0) -> dict[float, tuple[float, float]]:
    """0.5x amplitude (deg/s) at flywheel and driven shaft from the Newmark response, per speed."""
    responses = simulate_many(params, [Condition(s) for s in speeds_hz], duration_s=duration_s, warmup_s=warmup_s)
    return {
        s: (r.component_amplitude("flywheel", 0.5 * s), r.component_amplitude("driven", 0.5 * s))
        for s, r in zip(speeds_hz, responses, strict=True)
    }


@dataclass
class CalibrationResult(PlainData):
    """Calibrated values and the fit of each Table 7 target."""

    PLAIN_WHAT = "calibration"

    values: dict[str, float]
    fit: list[dict[str, Any]]
    physical_fit: list[dict[str, Any]]


def _fit_rows(params: DrivetrainParameters) -> list[dict[str, Any]]:
    speeds = sorted({t[0] for t in _targets()})
    td = time_domain_half_order(params, speeds, duration_s=10.0)
    rows = []
    for speed, node, target in _targets():
        value = td[speed][0 if node == "flywheel" else 1]
        rows.append({"speed_hz": speed, "node": node, "component": "0.5x", "paper": target,
                     "model": value, "error": value / target - 1.0})
    return rows


def calibrate(
    base: DrivetrainParameters | None = None,
    *,
    refine: bool = True,
    progress: Callable[[float], None] | None = None,
) -> CalibrationResult:
    """Fit pressure scale, absorber and coupling damping to the normal 0.5x rows of Table 7.

    Parameters
    ----------
    base : DrivetrainParameters, optional
        Identified parameters to start from (default: the reference drivetrain).
    refine : bool
        Refine the harmonic-balance fit on the time-domain response.
    progress : callable, optional
        Called with the fraction done.

    Returns
    -------
    CalibrationResult
        ``values`` for the ``paper`` set; ``fit`` its time-domain errors;
        ``physical_fit`` the errors of the same damping with scale 1.
    """
    base = DrivetrainParameters() if base is None else base
    targets = _targets()
    lower = np.log([0.3, 1e-3, 1e-3])
    upper = np.log([6.0, 100.0, 100.0])

    def values_of(x: NDArray[np.float64]) -> dict[str, float]:
        return dict(zip(CALIBRATED, np.exp(x).tolist(), strict=True))

    def residual_hb(x: NDArray[np.float64]) -> NDArray[np.float64]:
        p = _apply(base, values_of(x))
        cache = {s: half_order_response(p, s) for s in {t[0] for t in targets}}
        return np.array([math.log(cache[s][0 if n == "flywheel" else 1] / v) for s, n, v in targets])

    best = None
    rng = np.random.default_rng(0)
    for i in range(6):
        x0 = np.log([2.0, 1.0, 5.0]) + (0 if i == 0 else rng.normal(0.0, 1.0, 3))
        sol = least_squares(residual_hb, np.clip(x0, lower + 1e-6, upper - 1e-6), bounds=(lower, upper))
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    x = best.x
    if progress is not None:
        progress(0.4)
    if refine:
        speeds = sorted({t[0] for t in targets})

        def residual_td(xx: NDArray[np.float64]) -> NDArray[np.float64]:
            td = time_domain_half_order(_apply(base, values_of(xx)), speeds)
            return np.array([math.log(td[s][0 if n == "flywheel" else 1] / v) for s, n, v in targets])

        x = least_squares(residual_td, x, bounds=(lower, upper), diff_step=1e-3, max_nfev=20).x
    if progress is not None:
        progress(0.8)
    values = values_of(x)
    paper = _apply(base, values)
    physical = _apply(paper, {"pressure.scale": 1.0})
    result = CalibrationResult(values=values, fit=_fit_rows(paper), physical_fit=_fit_rows(physical))
    if progress is not None:
        progress(1.0)
    return result
