"""Helpers shared by the CLI commands: JSON output and clean failures.

A command never shows a traceback for bad input: domain errors are turned
into one line on stderr and exit status 2.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated, Any, NoReturn

import typer

from diagnostics import DiagnosticsError
from service.errors import ServiceError
from service.pipeline.plain import plain
from simulator import OperatingPoint, SimulatorError

#: Exceptions that are the user's input being wrong, not a bug.
USER_ERRORS: tuple[type[BaseException], ...] = (
    ServiceError,
    DiagnosticsError,
    SimulatorError,
    ValueError,
    FileNotFoundError,
    IsADirectoryError,
    PermissionError,
)


#: The operating point of the commands that simulate, unless ``--mean-load`` / ``--backlash-um`` say
#: otherwise: the paper's machine.
DEFAULT_OPERATING_POINT = OperatingPoint()
#: ``--mean-load`` of the commands that simulate (simulate, baseline simulate, evaluate).
MeanLoadOpt = Annotated[str, typer.Option(
    "--mean-load", help="'none' (paper) or 'propeller' (T = c n^2 from the rated point, the fuel set to it).")]
#: ``--backlash-um`` of the commands that simulate many runs (baseline simulate, evaluate).
BacklashOpt = Annotated[float, typer.Option(
    "--backlash-um", min=0.0, help="Gear backlash of every run, um (0: the paper's mesh; ISO/TR 10064-2: 103).")]


def echo_json(obj: Any) -> None:
    """Print ``obj`` as JSON on stdout (numpy scalars and arrays allowed)."""
    typer.echo(json.dumps(plain(obj), indent=2))


def fail(message: str) -> NoReturn:
    """Print one line ``iasmon: error: ...`` on stderr and exit with status 2."""
    typer.echo(f"iasmon: error: {message}", err=True)
    raise typer.Exit(code=2)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn the user's-input errors raised inside the block into :func:`fail`."""
    try:
        yield
    except USER_ERRORS as exc:
        fail(str(exc) or exc.__class__.__name__)


def progress_disable(quiet: bool) -> bool | None:
    """tqdm's ``disable``: True with ``--quiet``, else None (tqdm then draws only on a terminal)."""
    return True if quiet else None

