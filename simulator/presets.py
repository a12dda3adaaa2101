"""Named parameter sets of the reference drivetrain and loading of parameter files."""

from __future__ import annotations

from pathlib import Path

from simulator.errors import ParameterError
from simulator.parameters import DrivetrainParameters

__all__ = ["PARAMETER_SETS", "load_parameter_set"]

#: Named sets: the reference drivetrain "beta14-tmc40p" with its identified values.
PARAMETER_SETS = ("reference",)


def load_parameter_set(spec: str | None) -> DrivetrainParameters:
    """The parameter set named ``spec`` or read from the JSON file at path ``spec``.

    ``None`` gives the default set.
    """
    if spec is None or spec == "reference":
        return DrivetrainParameters()
    path = Path(spec)
    if not path.is_file():
        raise ParameterError(
            f"unknown parameter set {spec!r}: not one of {', '.join(PARAMETER_SETS)} and no such file"
        )
    return DrivetrainParameters.from_file(path)
