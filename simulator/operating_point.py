"""The operating point of a baseline or an evaluation: how the drivetrain runs, beyond its speed.

:class:`OperatingPoint` is the one definition of the mean load and the gear backlash
that every run of a simulated baseline, a held-out set or a drawn machine shares;
the service's request schemas and the command line take their defaults from it.

Examples
--------
>>> from simulator.response import Condition
>>> point = OperatingPoint(mean_load="propeller", backlash_um=103.0)
>>> point.apply(Condition(20.0)).mean_load, point.apply(Condition(20.0)).imperfections.backlash_um
('propeller', 103.0)
>>> OperatingPoint().to_dict()
{'mean_load': 'none', 'backlash_um': 0.0}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol, TypeVar, get_args

from plaindata import PlainData
from simulator.errors import ConditionError
from simulator.imperfections import Imperfections

__all__ = ["MEAN_LOADS", "SPEED_RANGE_HZ", "MeanLoad", "OperatingPoint", "check_mean_load"]

#: Crank speeds the model is meant for, Hz (the identified model's validated range, the paper's
#: 20-40 Hz with a margin); a run's speed must lie within (:class:`simulator.response.Condition`).
#: Here, not in the time response, so that the request schemas read it without loading that.
SPEED_RANGE_HZ = (10.0, 60.0)

#: What the driven shaft absorbs on average: nothing (the paper's model) or the propeller law.
MeanLoad = Literal["none", "propeller"]
MEAN_LOADS: tuple[MeanLoad, ...] = get_args(MeanLoad)


class _RunCondition(Protocol):
    """What :meth:`OperatingPoint.apply` changes: a frozen dataclass with a mean load and imperfections
    (:class:`simulator.response.Condition`, which this module does not import: the request schemas
    read it without loading the time response)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def mean_load(self) -> str: ...

    @property
    def imperfections(self) -> Imperfections: ...


C = TypeVar("C", bound=_RunCondition)


def check_mean_load(mean_load: object) -> MeanLoad:
    """``mean_load`` as one of :data:`MEAN_LOADS`; :class:`ConditionError` for any other value."""
    for known in MEAN_LOADS:
        if mean_load == known:
            return known
    raise ConditionError(f"mean load must be one of {', '.join(MEAN_LOADS)}, got {mean_load!r}")


@dataclass(frozen=True)
class OperatingPoint(PlainData):
    """How the drivetrain of a baseline (or an evaluation) runs, beyond its speed.

    Attributes
    ----------
    mean_load : {"none", "propeller"}
        No mean load (the paper's model; default), or the propeller law from the rated
        point with the part-load governor's fuel (:mod:`simulator.machine`).
    backlash_um : float
        Gear backlash, µm (0: the paper's linear, backlash-free mesh; the TMC40P stage's
        ISO/TR 10064-2 minimum is 103 µm, :func:`simulator.imperfections.recommended_backlash_um`).
        With backlash the teeth separate where the mesh force would reverse.

    Raises
    ------
    ConditionError
        An unknown mean load, or a backlash that :class:`Imperfections` refuses.
    """

    PLAIN_WHAT = "operating point"
    PLAIN_ERROR = ConditionError

    mean_load: MeanLoad = "none"
    backlash_um: float = 0.0

    def __post_init__(self) -> None:
        check_mean_load(self.mean_load)  # a plain string from JSON or a command line is checked too
        Imperfections(backlash_um=self.backlash_um)  # the imperfections' own checks of a backlash

    def apply(self, condition: C) -> C:
        """``condition`` run at this operating point (its own imperfections kept)."""
        if self == OperatingPoint():
            return condition
        imp = dataclasses.replace(condition.imperfections, backlash_um=self.backlash_um)
        return dataclasses.replace(condition, mean_load=self.mean_load, imperfections=imp)
