"""Identification of the gearbox-side parameters the paper does not give.

The paper gives the crankshaft (Tables 1-2), the gear geometry (Table 3) and
the driven shaft (Table 4) but not the inertias of pinion, gear, coupling and
driven shaft (Ip, Ig, Ic, Id), the coupling stiffness Kc, nor the face width
b that scales the mesh stiffness. They are identified here against the
natural frequencies of the gearbox and coupled systems of Table 5 by
multi-start least squares on the logarithms of the parameters (residuals:
log(f_model / f_paper) of every min and max).

Before fitting, the table is checked for values that no parameter set can
meet (:func:`consistency_checks`); such rows are listed with the reason and
left out of the fit instead of bending the model to them.

Notes
-----
Two exact bounds make the checks (M fixed, K = K0 + Km B, K0 and B positive
semi-definite):

- Rayleigh/Courant-Fischer: restricting the coupled system to vectors that
  vanish on the crank nodes gives the gearbox system plus K3 on the pinion,
  so at equal Km the highest coupled frequency is >= the highest gearbox
  frequency.
- Scaling: K0 + c Km B <= c (K0 + Km B) for c >= 1, hence
  f_max / f_min <= sqrt(Km_max / Km_min) for every mode: a row whose
  frequency spread exceeds the root of the mesh-stiffness spread cannot be
  met by that mesh stiffness.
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
from simulator.assembly import DrivetrainModel
from simulator.modal import ModalResult, modal_analysis
from simulator.parameters import DrivetrainParameters

__all__ = [
    "IDENTIFIED",
    "PAPER_TABLE5",
    "IdentificationResult",
    "RowCheck",
    "consistency_checks",
    "identify",
    "table5_errors",
]

#: Paper Table 5, (min, max) in Hz of modes 2.. (mode 1 is the rigid-body mode, 0 Hz).
PAPER_TABLE5: dict[str, list[tuple[float, float]]] = {
    "crankshaft": [(10.2056, 10.2199), (89.5642, 91.8855), (212.5541, 218.9472)],
    "gearbox": [(12.8444, 12.8456), (481.0334, 481.0334), (539.6331, 816.8027)],
    "coupled": [
        (9.2242, 9.2268), (10.8390, 10.8523), (87.1720, 89.3821), (112.7953, 113.4727),
        (212.6147, 219.0022), (481.0334, 481.0334), (544.7207, 721.3047),
    ],
}

#: The parameters identified, as "group.field".
IDENTIFIED = ("gearbox.Ip", "gearbox.Ig", "gearbox.Ic", "gearbox.Id", "gearbox.Kc", "gearbox.face_width")

IDENTIFIED_SOURCE = "identified: iasmon identify, paper Table 5 gearbox and coupled rows"


@dataclass(frozen=True)
class RowCheck(PlainData):
    """Whether a row of Table 5 can be met at all, and why not."""

    PLAIN_WHAT = "row check"

    system: str
    mode: int
    consistent: bool
    reason: str
    note: str = ""


def consistency_checks(km_ratio: float) -> list[RowCheck]:
    """Check every gearbox and coupled row of Table 5 against the two exact bounds.

    Parameters
    ----------
    km_ratio : float
        Km_max / Km_min of the mesh stiffness the model produces.

    Returns
    -------
    list of RowCheck
        One entry per gearbox/coupled row (modes numbered from 1, rigid mode excluded).
    """
    checks: list[RowCheck] = []
    top_coupled = PAPER_TABLE5["coupled"][-1][1]
    for system in ("gearbox", "coupled"):
        for i, (lo, hi) in enumerate(PAPER_TABLE5[system]):
            mode = i + 2
            reasons = []
            needed = (hi / lo) ** 2
            if needed > km_ratio * (1 + 1e-9):
                reasons.append(
                    f"its spread {hi:.4f}/{lo:.4f} Hz needs Km_max/Km_min >= {needed:.3f}, "
                    f"the potential-energy mesh stiffness gives {km_ratio:.3f}"
                )
            if system == "gearbox" and hi > top_coupled:
                reasons.append(
                    f"its maximum {hi:.4f} Hz exceeds the highest coupled frequency "
                    f"{top_coupled:.4f} Hz, which Rayleigh's principle forbids "
                    "(adding the crankshaft and K3 cannot lower the top frequency)"
                )
            note = ""
            if lo == hi:
                note = (
                    "min = max to 4 decimals: exactly zero mesh participation is impossible in "
                    "this chain, but a mode localised on coupling and driven shaft varies by "
                    "< 1e-4 relative and meets the row within tolerance"
                )
            checks.append(RowCheck(
                system=system, mode=mode, consistent=not reasons, reason="; ".join(reasons), note=note,
            ))
    return checks


def table5_errors(result: ModalResult) -> dict[str, list[dict[str, float | int]]]:
    """Relative error (model / paper - 1) of each min and max of Table 5, per system."""
    out: dict[str, list[dict[str, float | int]]] = {}
    for system, rows in PAPER_TABLE5.items():
        modes = getattr(result, system)[1:]
        out[system] = [
            {
                "mode": m.mode, "paper_min_hz": lo, "paper_max_hz": hi,
                "min_hz": m.min_hz, "max_hz": m.max_hz,
                "min_error": m.min_hz / lo - 1.0, "max_error": m.max_hz / hi - 1.0,
            }
            for (lo, hi), m in zip(rows, modes, strict=True)
        ]
    return out


@dataclass
class IdentificationResult(PlainData):
    """Identified values, their fit, and what the data can and cannot determine."""

    PLAIN_WHAT = "identification"

    values: dict[str, float]
    cost: float
    errors: dict[str, list[dict[str, float | int]]]
    checks: list[RowCheck]
    singular_values: list[float]
    weakest_direction: dict[str, float]
    alternatives: list[dict[str, Any]]

    def apply(self, params: DrivetrainParameters) -> DrivetrainParameters:
        """``params`` with the identified values (provenance ``identified``)."""
        return params.with_values(self.values, IDENTIFIED_SOURCE)


def _with(base: DrivetrainParameters, x: NDArray[np.float64]) -> DrivetrainParameters:
    values: dict[str, Any] = {k.split(".", 1)[1]: float(v) for k, v in zip(IDENTIFIED, np.exp(x), strict=True)}
    return dataclasses.replace(base, gearbox=dataclasses.replace(base.gearbox, **values))


# Over 80 lines by its numpydoc docstring; the body is about 60 lines.
def identify(
    base: DrivetrainParameters | None = None,
    *,
    starts: int = 8,
    seed: int = 0,
    x0: dict[str, float] | None = None,
    progress: Callable[[float], None] | None = None,
) -> IdentificationResult:
    """Identify Ip, Ig, Ic, Id, Kc and the face width against Table 5.

    Parameters
    ----------
    base : DrivetrainParameters, optional
        Parameters whose other values are kept (default: the reference drivetrain).
    starts : int
        Number of least-squares starts: the first from ``x0`` or ``base``, the
        second with Ic and Id swapped, the others log-normally scattered
        around the first (seeded).
    seed : int
        Seed of the scatter.
    x0 : dict, optional
        Starting values ``{"gearbox.Ip": ..., ...}``.
    progress : callable, optional
        Called with the fraction done after each start.

    Returns
    -------
    IdentificationResult
    """
    base = DrivetrainParameters() if base is None else base
    model0 = DrivetrainModel(base)
    checks = consistency_checks(model0.mesh.max / model0.mesh.min)
    used = {(c.system, c.mode) for c in checks if c.consistent}

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        res = modal_analysis(DrivetrainModel(_with(base, x)), crank_samples=90)
        out = []
        for system in ("gearbox", "coupled"):
            for (lo, hi), m in zip(PAPER_TABLE5[system], getattr(res, system)[1:], strict=True):
                if (system, m.mode) in used:
                    out += [math.log(m.min_hz / lo), math.log(m.max_hz / hi)]
        return np.array(out)

    start = np.log([float((x0 or {}).get(k, base.get(k))) for k in IDENTIFIED])
    rng = np.random.default_rng(seed)
    solutions = []
    for i in range(starts):
        if i == 0:
            xs = start
        elif i == 1:
            # Coupling and driven shaft sit symmetrically about Kd: try them swapped.
            xs = start.copy()
            ic, id_ = IDENTIFIED.index("gearbox.Ic"), IDENTIFIED.index("gearbox.Id")
            xs[[ic, id_]] = xs[[id_, ic]]
        else:
            xs = start + rng.normal(0.0, 1.5, len(IDENTIFIED))
        sol = least_squares(residuals, xs, diff_step=1e-4)
        solutions.append(sol)
        if progress is not None:
            progress((i + 1) / starts)
    solutions.sort(key=lambda s: s.cost)
    best = solutions[0]
    params = _with(base, best.x)
    errors = table5_errors(modal_analysis(DrivetrainModel(params)))
    _, sv, vt = np.linalg.svd(best.jac)
    alternatives: list[dict[str, Any]] = []
    for s in solutions[1:]:
        if s.cost < 2.0 * best.cost and np.max(np.abs(s.x - best.x)) > 0.1:
            values = dict(zip(IDENTIFIED, np.exp(s.x).tolist(), strict=True))
            if all(np.max(np.abs(np.log(list(values.values())) - np.log(list(a["values"].values())))) > 0.1
                   for a in alternatives):
                alternatives.append({"values": values, "cost": float(s.cost)})
    return IdentificationResult(
        values=dict(zip(IDENTIFIED, np.exp(best.x).tolist(), strict=True)),
        cost=float(best.cost),
        errors=errors,
        checks=checks,
        singular_values=sv.tolist(),
        weakest_direction=dict(zip(IDENTIFIED, vt[-1].tolist(), strict=True)),
        alternatives=alternatives,
    )
