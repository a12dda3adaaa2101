"""Helpers shared by the CLI commands: JSON output, clean failures and the options of the commands that simulate.

A command never shows a traceback for bad input: domain errors are turned
into one line on stderr and exit status 2. Nothing here imports the simulator
(``extract`` and ``diagnose`` do not load it): its error class is caught once it
is loaded, and the simulating commands' options read its defaults when they are declared.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import click

from diagnostics import DEG, DEG_PER_S, DiagnosticsError
from service.errors import ServiceError
from service.pipeline.plain import plain

if TYPE_CHECKING:
    from pathlib import Path

    from tqdm import tqdm

    from simulator import OperatingPoint

F = TypeVar("F", bound=Callable[..., Any])

#: Exceptions that are the user's input being wrong, not a bug; with them, the simulator's
#: ``SimulatorError`` once the simulator is loaded (:func:`user_errors`).
USER_ERRORS: tuple[type[BaseException], ...] = (
    ServiceError,
    DiagnosticsError,
    ValueError,
    FileNotFoundError,
    IsADirectoryError,
    PermissionError,
)


def __getattr__(name: str) -> Any:
    """``DEFAULT_OPERATING_POINT``: the operating point of the commands that simulate, unless
    ``--mean-load`` / ``--backlash-um`` say otherwise (the paper's machine), made on first use."""
    if name == "DEFAULT_OPERATING_POINT":
        return _default_operating_point()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _default_operating_point() -> OperatingPoint:
    from simulator import OperatingPoint

    return OperatingPoint()


def mean_load_option(f: F) -> F:
    """``--mean-load`` of the commands that simulate (simulate, baseline simulate, evaluate)."""
    return click.option(
        "--mean-load", default=_default_operating_point().mean_load,
        help="'none' (paper) or 'propeller' (T = c n^2 from the rated point, the fuel set to it).")(f)


def backlash_option(f: F) -> F:
    """``--backlash-um`` of the commands that simulate many runs (baseline simulate, evaluate)."""
    return click.option(
        "--backlash-um", type=click.FloatRange(min=0.0), default=_default_operating_point().backlash_um,
        help="Gear backlash of every run, um (0: the paper's mesh; ISO/TR 10064-2: 103).")(f)


def aligned(headers: Sequence[str], rows: Sequence[Sequence[str]], *, right: Sequence[int] = ()) -> list[str]:
    """A table as lines whose every column starts at the same character, sized to its widest cell.

    ``right``: the indices of the columns aligned right (numbers); the others are aligned left.

    >>> print("\\n".join(aligned(["rule", "value"], [["imbalance", "3.1"], ["crack", "10.25"]], right=[1])))
    rule       value
    imbalance    3.1
    crack      10.25
    """
    widths = [max(len(str(c)) for c in col) for col in zip(headers, *rows, strict=True)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(str(c).rjust(w) if i in right else str(c).ljust(w)
                         for i, (c, w) in enumerate(zip(cells, widths, strict=True))).rstrip()

    return [line(headers), *(line(r) for r in rows)]


#: Units of the ``--json`` keys whose name carries none (the others end in it: ``_hz``, ``_s``, …).
_NAMED_UNITS: dict[str, str] = {
    "components": DEG_PER_S, "amplitude": DEG_PER_S, "ripple_index": "1", "sideband_index": "1",
    "drift": "1 (relative to the mean speed)", "range": "1 (relative to the mean speed)",
    "wander_rms": "1 (relative to the mean speed)", "period_jitter": "1 (relative)",
    "revolutions": "revolutions of the sensor shaft", "harmonic_limit": "orders of the sensor shaft",
    "pulses_per_rev": "pulses per revolution",
    "value": "the finding's unit", "threshold": "the finding's unit", "margin": "the finding's unit",
    "band": "the finding's unit",
}
#: Units told by a key's ending, longest first.
_SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_deg_s", DEG_PER_S), ("_hz", "Hz"), ("_rpm", "rpm"), ("_mm", "mm"), ("_um", "um"), ("_v", "V"),
    ("_s", "s"), ("_deg", DEG), ("_n_m", "N m"), ("_bytes", "bytes"), ("_ratio", "1"), ("_fraction", "1"),
)
_COMPONENT_KEY = re.compile(r"^(\w+:)?\d+(\.\d+)?(x|fd)$")


def _unit_of(key: str) -> str | None:
    if key in _NAMED_UNITS:
        return _NAMED_UNITS[key]
    if _COMPONENT_KEY.match(key):
        return DEG_PER_S
    return next((unit for suffix, unit in _SUFFIX_UNITS if key.endswith(suffix)), None)


def units_of(obj: Any) -> dict[str, str]:
    """The unit of every key of ``obj`` (walked through nested objects and lists) that holds a number.

    Component labels (``0.5x``, ``5fd``) map to :data:`diagnostics.DEG_PER_S`, the one spelling of
    degrees per second; keys whose unit is unknown or that hold no number are left out.

    >>> units_of({"crank_hz": 20.0, "components": {"0.5x": 1.0}, "speed": {"drift": 0.01, "trend": "steady"}})
    {'crank_hz': 'Hz', 'components': 'deg/s', '0.5x': 'deg/s', 'drift': '1 (relative to the mean speed)'}
    """
    out: dict[str, str] = {}

    def numeric(v: Any) -> bool:
        if isinstance(v, bool):
            return False
        if isinstance(v, int | float):
            return True
        if isinstance(v, dict):
            return any(numeric(x) for x in v.values())
        if isinstance(v, list):
            return any(numeric(x) for x in v[:8])
        return False

    def walk(o: Any) -> None:
        if isinstance(o, dict):
            for k, v in o.items():
                unit = _unit_of(str(k))
                if unit is not None and str(k) not in out and numeric(v):
                    out[str(k)] = unit
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)

    walk(obj)
    return out


def echo_json(obj: Any, *, units: bool = True) -> None:
    """Print ``obj`` as JSON on stdout (numpy scalars and arrays allowed).

    An object gets a ``units`` map (:func:`units_of`) unless ``units`` is false or it has one.
    """
    data = plain(obj)
    if units and isinstance(data, dict) and "units" not in data:
        data = {**data, "units": units_of(data)}
    click.echo(json.dumps(data, indent=2))


def fail(message: str) -> NoReturn:
    """Print one line ``iasmon: error: ...`` on stderr and exit with status 2."""
    click.echo(f"iasmon: error: {message}", err=True)
    raise click.exceptions.Exit(2)


def _user_error_types() -> tuple[type[BaseException], ...]:
    """:data:`USER_ERRORS`, and ``SimulatorError`` if the simulator is loaded (else none can be raised)."""
    errors = sys.modules.get("simulator.errors")
    return USER_ERRORS if errors is None else (*USER_ERRORS, errors.SimulatorError)


@contextmanager
def writing(path: Path) -> Iterator[None]:
    """A file the block writes: an ``OSError`` inside it is :func:`fail` naming ``path``."""
    try:
        yield
    except OSError as exc:
        fail(f"cannot write {path}: {exc.strerror or exc}")


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn the user's-input errors raised inside the block into :func:`fail`."""
    try:
        yield
    except Exception as exc:
        if not isinstance(exc, _user_error_types()):
            raise
        fail(str(exc) or exc.__class__.__name__)


def progress_disable(quiet: bool) -> bool | None:
    """tqdm's ``disable``: True with ``--quiet``, else None (tqdm then draws only on a terminal)."""
    return True if quiet else None


@contextmanager
def progress_bar(disable: bool | None, **kwargs: Any) -> Iterator[tqdm | None]:
    """A tqdm bar (``disable`` and ``kwargs`` as tqdm's), or None when it would draw nothing.

    Without a bar, tqdm is not imported (about 35 ms of CPU): ``disable`` True, or None when
    stderr is no terminal (tqdm's own rule for None).
    """
    if disable is True or (disable is None and hasattr(sys.stderr, "isatty") and not sys.stderr.isatty()):
        yield None
        return
    from tqdm import tqdm

    with tqdm(disable=disable, **kwargs) as bar:
        yield None if bar.disable else bar

