"""The part-load governor: fuel set to the propeller's demand, and refuelled when a cylinder misfires.

A cylinder's mean (indicated) torque is linear in its combustion fraction
``f`` (:meth:`simulator.assembly.DrivetrainModel.cylinder_torque` blends the
firing and the motored pressure linearly): ``m0 + f (m1 - m0)``, with ``m0``
the motored and ``m1`` the full-fuel mean. The governor scales the fuel of
both cylinders by ``g`` (1 = full fuel) so that the engine's mean torque meets
the demand ``T_e = (Np / Ng) T_L`` of the load::

    g = (T_e - 2 m0) / ((f1 + f2) (m1 - m0)),   g <= 1

At part load a misfire (cylinder 1 keeps ``1 - m`` of its combustion) is
refuelled: ``g`` rises so that the mean torque is restored, and the misfire
becomes a *compensated misfire*: cylinder 1 burns ``g (1 - m)``, cylinder 2
``g``, a cylinder difference ``m / (1 - m / 2)`` of the mean combustion (a
quarter misfire gives 28.6 %) — a healthy engine with that cylinder imbalance
runs the same cycle. Where full fuel cannot meet the demand (``g`` would
exceed 1) the fuel stays at 1 and the remaining deficit is the trim torque the
model's speed governor supplies at the flywheel (a stand-in for the speed a
real engine would lose). With ``refuel=False`` the fuel is that of the healthy
engine and the whole loss is that trim (the model before the part-load governor).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Fuelling", "cylinder_difference", "part_load_fuel"]


@dataclass(frozen=True)
class Fuelling:
    """What the governor sets for one run.

    Attributes
    ----------
    fuel : float
        Fuel of both cylinders relative to full fuel, 0-1.
    firing : (float, float)
        Combustion fractions of cylinders 1 and 2 as run (the condition's times ``fuel``).
    engine_torque_nm : float
        Mean torque of both cylinders as run, N m.
    deficit_nm : float
        Demand the fuel does not meet (made up by the trim torque), N m; negative where even
        no fuel gives more than the demand.
    """

    fuel: float
    firing: tuple[float, float]
    engine_torque_nm: float
    deficit_nm: float


def part_load_fuel(motored_nm: float, full_nm: float, firing: tuple[float, float],
                   healthy_firing: tuple[float, float], demand_nm: float, *, refuel: bool = True) -> Fuelling:
    """Fuel for a demand ``demand_nm`` (N m at the crankshaft) given one cylinder's motored and full means.

    Parameters
    ----------
    motored_nm, full_nm : float
        One cylinder's mean torque without combustion and at full fuel, N m.
    firing : (float, float)
        Combustion fractions of the condition at full fuel (imbalance and misfire).
    healthy_firing : (float, float)
        The same without the misfire.
    demand_nm : float
        Mean torque the load asks of the engine, N m.
    refuel : bool
        Refuel a misfire (the part-load governor); False keeps the healthy engine's fuel.

    Examples
    --------
    A quarter misfire at half load, refuelled:

    >>> f = part_load_fuel(0.0, 10.0, (0.75, 1.0), (1.0, 1.0), 10.0)
    >>> round(f.fuel, 4), round(f.engine_torque_nm, 6), f.deficit_nm
    (0.5714, 10.0, 0.0)
    """
    gain = full_nm - motored_nm
    basis = firing if refuel else healthy_firing
    fuel = 1.0 if gain <= 0.0 else (demand_nm - 2.0 * motored_nm) / (sum(basis) * gain)
    fuel = min(max(fuel, 0.0), 1.0)
    run = (fuel * firing[0], fuel * firing[1])
    torque = 2.0 * motored_nm + sum(run) * gain
    return Fuelling(fuel=fuel, firing=run, engine_torque_nm=torque, deficit_nm=demand_nm - torque)


def cylinder_difference(firing: tuple[float, float]) -> float:
    """Combustion difference of cylinder 1 minus 2 relative to their mean, ``2 (f1 - f2) / (f1 + f2)``.

    0 when neither cylinder burns (no fuel: the load drives the engine).

    >>> round(cylinder_difference((0.75 * 8 / 7, 8 / 7)), 4)
    -0.2857
    >>> cylinder_difference((0.0, 0.0))
    0.0
    """
    total = firing[0] + firing[1]
    return 0.0 if total <= 0.0 else 2.0 * (firing[0] - firing[1]) / total
