"""In-cylinder gas pressure over the four-stroke cycle.

The paper drives its model with measured pressure curves that it does not
publish. iasmon models the pressure with a single-zone closed-cycle model:
polytropic compression from bottom dead centre, a Wiebe heat release around
firing TDC, polytropic expansion and an exponential blow-down to exhaust
pressure after exhaust-valve opening; intake and exhaust strokes sit at
constant pressure. The motored curve (no heat release) is the pressure of a
misfiring cylinder. As an alternative shape, a digitised curve of a real
diesel (``shared/data/cylinder-pressure``, Mendes et al.) can be used,
re-phased to firing TDC and rescaled to the Wiebe curve's peak.

Crank angle: ``theta = 0`` at firing TDC, the cycle spans [-2 pi, 2 pi)
(intake -2pi..-pi, compression -pi..0, expansion 0..pi, exhaust pi..2pi) and
repeats every 4 pi.

Notes
-----
Closed cycle (theta from -pi to the exhaust-valve opening)::

    dP/dtheta = -n P/V dV/dtheta + (n - 1)/V dQ/dtheta
    Q(theta)  = Q_tot (1 - exp(-a ((theta - theta_s)/dtheta)^(m+1)))   (Wiebe)

with n the polytropic index standing in for the ratio of specific heats and
the wall heat loss.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from simulator.cylinder import CylinderKinematics
from simulator.errors import ParameterError
from simulator.parameters import CylinderParameters, GasPressureParameters

__all__ = [
    "PressureCurve",
    "load_measured_curve",
    "pressure_curve",
]

#: Exhaust-valve opening, rad after firing TDC (assumed: 140 deg ATDC, typical diesel).
EVO_RAD = math.radians(140.0)
#: Blow-down time constant, rad of crank angle (assumed: 15 deg).
BLOWDOWN_RAD = math.radians(15.0)
#: Grid of the tabulated curve: points per 4 pi cycle (0.1 deg).
N_CYCLE = 7200

_ATMOSPHERE_PA = 1.013e5

#: The digitised diesel pressure curve shipped with the project's shared data.
DEFAULT_MEASURED_CURVE = Path(__file__).resolve().parent / "data" / "pressure_mendes.csv"


@dataclass(frozen=True)
class PressureCurve:
    """Absolute cylinder pressure tabulated over one 4 pi cycle.

    Attributes
    ----------
    theta : ndarray
        Crank angle grid over [-2 pi, 2 pi), rad (firing TDC at 0).
    fired, motored : ndarray
        Absolute pressure of a firing and of a motored (misfiring) cylinder, Pa.
    """

    theta: NDArray[np.float64]
    fired: NDArray[np.float64]
    motored: NDArray[np.float64]

    def at(self, theta: ArrayLike, *, fired: bool = True) -> NDArray[np.float64]:
        """Pressure at crank angle(s) ``theta`` (any real value, periodic 4 pi), Pa."""
        table = self.fired if fired else self.motored
        th = np.mod(np.asarray(theta, dtype=np.float64) + 2.0 * math.pi, 4.0 * math.pi) - 2.0 * math.pi
        return np.interp(th, self.theta, table, period=4.0 * math.pi)

    @property
    def peak_pa(self) -> float:
        """Peak firing pressure, Pa."""
        return float(self.fired.max())

    @property
    def peak_angle_deg(self) -> float:
        """Crank angle of the firing peak, deg after TDC."""
        return float(np.degrees(self.theta[np.argmax(self.fired)]))

    def imep_pa(self, cylinder: CylinderParameters, *, fired: bool = True) -> float:
        """Indicated mean effective pressure, closed + open cycle, Pa."""
        kin = CylinderKinematics(cylinder)
        volume = kin.piston_area * kin.piston_displacement(self.theta)
        p = self.fired if fired else self.motored
        dv = np.gradient(volume, self.theta)
        work = float(np.sum(p * dv) * (self.theta[1] - self.theta[0]))
        return work / kin.swept_volume


def _volume(kin: CylinderKinematics, compression_ratio: float, theta: ArrayLike) -> NDArray[np.float64]:
    clearance = kin.swept_volume / (compression_ratio - 1.0)
    return clearance + kin.piston_area * kin.piston_displacement(theta)


def _closed_cycle(
    kin: CylinderKinematics, gas: GasPressureParameters, theta: NDArray[np.float64], heat_j: float
) -> NDArray[np.float64]:
    """Pressure on ``theta`` within [-pi, EVO] from the single-zone model, Pa."""
    n = gas.polytropic_index
    cr = gas.compression_ratio
    th_s = math.radians(gas.combustion_start_deg)
    dth = math.radians(gas.combustion_duration_deg)
    a, m = gas.wiebe_a, gas.wiebe_m

    def dq(th: float) -> float:
        if heat_j == 0.0 or th <= th_s:
            return 0.0
        x = (th - th_s) / dth
        rate: float = heat_j * a * (m + 1.0) / dth * x**m * math.exp(-a * x ** (m + 1.0))
        return rate

    def rhs(th: float, y: NDArray[np.float64]) -> list[float]:
        v = float(_volume(kin, cr, th))
        eps = 1e-6
        dv = float((_volume(kin, cr, th + eps) - _volume(kin, cr, th - eps)) / (2 * eps))
        return [-n * y[0] / v * dv + (n - 1.0) / v * dq(th)]

    from scipy.integrate import solve_ivp  # lazy: scipy only when a curve is computed, not read from the cache

    sol = solve_ivp(
        rhs, (theta[0], theta[-1]), [gas.intake_pressure], t_eval=theta,
        rtol=1e-9, atol=1.0, max_step=math.radians(0.5),
    )
    if not sol.success:  # pragma: no cover - the model is smooth
        raise ParameterError(f"pressure model failed to integrate: {sol.message}")
    return np.asarray(sol.y[0], dtype=np.float64)


def _assemble_cycle(
    gas: GasPressureParameters, theta: NDArray[np.float64], closed: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Full-cycle pressure from the closed-cycle part on [-pi, EVO]."""
    p = np.empty_like(theta)
    intake = theta < -math.pi
    p[intake] = gas.intake_pressure
    in_closed = (theta >= -math.pi) & (theta <= EVO_RAD)
    p[in_closed] = closed
    after = theta > EVO_RAD
    p_evo = closed[-1]
    decay = np.exp(-(theta[after] - EVO_RAD) / BLOWDOWN_RAD)
    p[after] = gas.exhaust_pressure + (p_evo - gas.exhaust_pressure) * decay
    # Valve overlap: return smoothly to intake pressure over the last 20 deg of the exhaust stroke.
    overlap = theta > 2.0 * math.pi - math.radians(20.0)
    w = (theta[overlap] - (2.0 * math.pi - math.radians(20.0))) / math.radians(20.0)
    p[overlap] = (1 - w) * p[overlap] + w * gas.intake_pressure
    return p


def load_measured_curve(path: str | os.PathLike[str] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read a digitised pressure curve ``crank angle (deg, 0-720); pressure (MPa)``.

    Returns
    -------
    theta : ndarray
        Crank angle, rad, re-phased so that the firing peak region sits at 0
        (the file's firing TDC is at 360 deg).
    pressure : ndarray
        Absolute pressure, Pa.
    """
    path = DEFAULT_MEASURED_CURVE if path is None else Path(path)
    try:
        data = np.loadtxt(path, delimiter=";", dtype=float)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read pressure curve {os.fspath(path)}: {exc}") from exc
    if data.ndim != 2 or data.shape[1] != 2 or len(data) < 8:
        raise ParameterError(f"{os.fspath(path)}: expected two columns 'deg; MPa' with >= 8 rows")
    deg, mpa = data[:, 0], data[:, 1]
    if np.any(np.diff(deg) <= 0):
        raise ParameterError(f"{os.fspath(path)}: crank angles must increase")
    return np.radians(deg - 360.0), mpa * 1e6


_CURVES: dict[tuple[object, ...], PressureCurve] = {}


def pressure_curve(
    gas: GasPressureParameters,
    cylinder: CylinderParameters,
    *,
    measured_path: str | os.PathLike[str] | None = None,
) -> PressureCurve:
    """Tabulate the firing and motored pressure of one cylinder over a 4 pi cycle.

    Parameters
    ----------
    gas : GasPressureParameters
        Model parameters; ``gas.scale`` multiplies the combustion part
        (fired - motored) and ``gas.shape`` picks the Wiebe or measured shape.
    cylinder : CylinderParameters
        Geometry (bore, crank radius, rod length).
    measured_path : path, optional
        Digitised curve used when ``gas.shape == "measured"``.

    Returns
    -------
    PressureCurve
        Absolute pressures in Pa on a 0.1 deg grid (the unscaled curve is
        cached per parameter set: treat the arrays as read-only).
    """
    # The unscaled curve is cached per shape; the scale of the combustion part is applied here.
    unit = dataclasses.replace(gas, scale=1.0)
    path_key = None if measured_path is None else str(measured_path)
    key = (*dataclasses.astuple(unit), *dataclasses.astuple(cylinder), path_key)
    cached = _CURVES.get(key)
    if cached is None:
        cached = _CURVES[key] = _pressure_curve_cached(unit, cylinder, measured_path)
    if gas.scale == 1.0:
        return cached
    fired = cached.motored + gas.scale * (cached.fired - cached.motored)
    return PressureCurve(theta=cached.theta, fired=fired, motored=cached.motored)


def _pressure_curve_cached(
    gas: GasPressureParameters, cylinder: CylinderParameters, measured_path: str | os.PathLike[str] | None
) -> PressureCurve:
    """:func:`_pressure_curve` through the on-disk table cache (:mod:`simulator._tables`).

    The key holds the gas and cylinder parameters, the bytes of a measured
    curve when ``gas.shape == "measured"`` (an unreadable file is left to
    :func:`load_measured_curve` to report) and the package's source.
    """
    import hashlib

    from simulator._tables import cached_tables

    measured = None
    if gas.shape == "measured":
        try:
            path = DEFAULT_MEASURED_CURVE if measured_path is None else Path(measured_path)
            measured = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            return _pressure_curve(gas, cylinder, measured_path)

    def build() -> dict[str, NDArray[np.generic]]:
        c = _pressure_curve(gas, cylinder, measured_path)
        return {"theta": c.theta, "fired": c.fired, "motored": c.motored}

    inputs = (dataclasses.asdict(gas), dataclasses.asdict(cylinder), measured)
    a = cached_tables("pressure", inputs, build)
    return PressureCurve(theta=a["theta"].astype(np.float64), fired=a["fired"].astype(np.float64),
                         motored=a["motored"].astype(np.float64))


def _pressure_curve(
    gas: GasPressureParameters, cylinder: CylinderParameters, measured_path: str | os.PathLike[str] | None
) -> PressureCurve:
    kin = CylinderKinematics(cylinder)
    theta = np.linspace(-2.0 * math.pi, 2.0 * math.pi, N_CYCLE, endpoint=False)
    closed_mask = (theta >= -math.pi) & (theta <= EVO_RAD)
    closed_theta = theta[closed_mask]
    motored = _assemble_cycle(gas, theta, _closed_cycle(kin, gas, closed_theta, 0.0))
    fired = _assemble_cycle(gas, theta, _closed_cycle(kin, gas, closed_theta, gas.heat_release))
    if gas.shape == "measured":
        m_theta, m_p = load_measured_curve(measured_path)
        shape = np.interp(theta, m_theta, m_p, period=4.0 * math.pi)
        lo, hi = float(shape.min()), float(shape.max())
        fired = gas.intake_pressure + (shape - lo) * (fired.max() - gas.intake_pressure) / (hi - lo)
        fired = np.maximum(fired, motored)
    fired = motored + gas.scale * (fired - motored)
    return PressureCurve(theta=theta, fired=fired, motored=motored)


def gauge(pressure_pa: ArrayLike) -> NDArray[np.float64]:
    """Pressure above the crankcase (atmospheric), Pa."""
    return np.asarray(pressure_pa, dtype=np.float64) - _ATMOSPHERE_PA
