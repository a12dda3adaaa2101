"""Domain exceptions and warnings of the simulator package.

Every exception carries a short machine-readable :attr:`~SimulatorError.code`
that the REST service keeps as the ``code`` (and ``type``) of its 4xx problem
body, like :mod:`diagnostics.errors`; the message names what was wrong. The
input-error classes also derive from :class:`ValueError`, so that plain
library users can catch them as such.

Warnings a user acts on are :class:`SimulatorWarning` subclasses with a
``code`` of their own; the functions that issue them say so in their
``Warns`` sections.
"""

from __future__ import annotations

__all__ = [
    "BeyondModelledRangeWarning",
    "ConditionError",
    "ParameterError",
    "SimulatorError",
    "SimulatorWarning",
    "UnsteadyResponseWarning",
]


class SimulatorError(Exception):
    """Base class of every error the simulator raises on bad input."""

    #: Short machine-readable identifier of the error kind.
    code: str = "simulator-error"


class ParameterError(SimulatorError, ValueError):
    """A parameter file or value is missing, malformed or out of its physical range."""

    code = "invalid-parameter"


class ConditionError(SimulatorError, ValueError):
    """An operating condition (speed, misfire, crack, time step, duration) is not valid."""

    code = "invalid-condition"


class SimulatorWarning(UserWarning):
    """Base class of the warnings the simulator issues about a result it still returns."""

    #: Short machine-readable identifier of the warning kind.
    code: str = "simulator-warning"


class UnsteadyResponseWarning(SimulatorWarning):
    """The kept record is not in steady state: the start-up transient has not died out.

    The amplitudes of the main engine orders differ between the two halves of
    the record by more than :data:`simulator.response.STEADY_TOLERANCE`;
    a longer ``warmup_s`` (or a longer record) removes it.
    """

    code = "unsteady-response"


class BeyondModelledRangeWarning(SimulatorWarning):
    """An input lies beyond the ranges the model and the simulated baselines were built for.

    An imperfection larger than :data:`simulator.imperfections.MODELLED_RANGES`
    (the healthy ranges the simulated baselines draw), or a mean load the engine
    cannot meet at full fuel (the governor's trim then supplies the rest): the
    result is still returned, but it is an extrapolation, and a verdict on it
    against a simulated baseline is not covered by the baseline's spread.
    """

    code = "beyond-modelled-range"
