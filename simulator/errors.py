"""Domain exceptions of the simulator package."""


class SimulatorError(Exception):
    """Base class of every error the simulator raises on bad input."""


class ParameterError(SimulatorError, ValueError):
    """A parameter file or value is missing, malformed or out of its physical range."""


class ConditionError(SimulatorError, ValueError):
    """An operating condition (speed, misfire, crack) is not valid."""
