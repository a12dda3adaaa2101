"""Named parameter sets of the reference drivetrain and loading of parameter files.

- ``paper`` (default): identified against Table 5 and calibrated against the
  normal rows of Table 7 with an *effective* gas-torque scale (fitted), so
  that shipped figures reproduce the paper;
- ``physical``: the same drivetrain and damping with the plausible pressure
  curve of the engine (scale 1);
- ``identified``: the identified drivetrain before calibration (code defaults).

``paper`` and ``physical`` are files in ``simulator/data`` written by
``scripts/derive_parameters.py``.
"""

from __future__ import annotations

from pathlib import Path

from simulator.errors import ParameterError
from simulator.parameters import DrivetrainParameters

__all__ = ["DEFAULT_SET", "PARAMETER_SETS", "load_parameter_set", "parameter_set_path"]

DATA = Path(__file__).resolve().parent / "data"
PARAMETER_SETS = ("paper", "physical", "identified")
DEFAULT_SET = "paper"


def parameter_set_path(name: str) -> Path:
    """Path of the shipped file of set ``name`` (``paper`` or ``physical``)."""
    return DATA / f"beta14-tmc40p-{name}.json"


def load_parameter_set(spec: str | None = None) -> DrivetrainParameters:
    """The parameter set named ``spec`` or read from the JSON file at path ``spec``.

    ``None`` gives :data:`DEFAULT_SET`.
    """
    spec = DEFAULT_SET if spec is None else spec
    if spec == "identified":
        return DrivetrainParameters()
    if spec in PARAMETER_SETS:
        path = parameter_set_path(spec)
        if not path.is_file():
            raise ParameterError(f"parameter set {spec!r} is missing ({path}); run scripts/derive_parameters.py")
        return DrivetrainParameters.from_file(path)
    path = Path(spec)
    if not path.is_file():
        raise ParameterError(
            f"unknown parameter set {spec!r}: not one of {', '.join(PARAMETER_SETS)} and no such file"
        )
    return DrivetrainParameters.from_file(path)
