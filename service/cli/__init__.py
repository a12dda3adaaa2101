"""The ``iasmon`` command line: one entry point for simulator, diagnostics and service.

The commands are click commands (click, not typer: typer's pydantic adapters cost about 0.1 s
of start-up). Each command group lives in its own module of this package and registers itself
with ``register(app)``; :data:`COMMANDS` maps each command to the loader of its module. The
console script imports only the module of the command it runs, so ``iasmon diagnose`` does not
pay for the simulator, FastAPI or SQLAlchemy at start-up; ``iasmon --help`` and :data:`app` have
every command. ``_common`` holds the ``--json`` output and the clean exit 2 on bad input,
``_params`` the group class that lists the commands in order. It is the top layer: it
may import any other part of the service (``serve`` starts ``service.api``) and
the libraries; nothing in the service imports it.
"""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable
from functools import cache
from typing import Any

import click

from service.cli._params import Group

__all__ = ["COMMANDS", "Register", "build_app", "main"]

#: What a command module offers: ``register(app)`` adds its commands to ``app``.
Register = Callable[[click.Group], None]


# One loader per command module: a plain import, made only when the command runs.
def _model() -> Register:
    from service.cli import model

    return model.register


def _extract() -> Register:
    from service.cli import extract

    return extract.register


def _simulate() -> Register:
    from service.cli import simulate

    return simulate.register


def _diagnose() -> Register:
    from service.cli import diagnose

    return diagnose.register


def _baseline() -> Register:
    from service.cli import baseline

    return baseline.register


def _evaluate() -> Register:
    from service.cli import evaluate

    return evaluate.register


def _report() -> Register:
    from service.cli import report

    return report.register


def _serve() -> Register:
    from service.cli import serve

    return serve.register


def _upload() -> Register:
    from service.cli import upload

    return upload.register


def _keys() -> Register:
    from service.cli import keys

    return keys.register


def _worker() -> Register:
    from service.cli import worker

    return worker.register


def _db() -> Register:
    from service.cli import db

    return db.register


#: Command (or command group) name -> the loader of the module that registers it.
COMMANDS: dict[str, Callable[[], Register]] = {
    "modal": _model,
    "mesh-stiffness": _model,
    "crack-stiffness": _model,
    "identify": _model,
    "model": _model,
    "extract": _extract,
    "calibrate-encoder": _extract,
    "simulate": _simulate,
    "diagnose": _diagnose,
    "baseline": _baseline,
    "evaluate": _evaluate,
    "report": _report,
    "serve": _serve,
    "upload": _upload,
    "keys": _keys,
    "worker": _worker,
    "db": _db,
}

_HELP = "IAS condition monitoring of engine crankshaft-gearbox drivetrains."

#: What ``iasmon --help`` lists, in its order: each command's name and the first paragraph of its help
#: (a group's help), so that the root help is written without importing any command module (each
#: imports its libraries: ``report`` FastAPI, ``model`` scipy.optimize). tests/service/cli/test_help.py
#: checks that it says what the commands themselves say.
SUMMARIES: dict[str, str] = {
    "modal": "Natural frequencies (min/max over a period) of the crankshaft, gearbox and coupled systems.",
    "mesh-stiffness": "Contact ratio and time-varying mesh stiffness of the gear pair (potential-energy method).",
    "crack-stiffness": "Additional flexibility of a breathing slant crack and the open-crack stiffness ratio.",
    "identify": "Identify Ip, Ig, Ic, Id, Kc and the face width against the paper's Table 5.",
    "extract": "Instantaneous angular speed and its components from a recorded voltage trace.",
    "calibrate-encoder": "Estimate an encoder's per-hole spacing from reference recordings.",
    "simulate": "Simulate the drivetrain and report the IAS components at flywheel and driven shaft.",
    "diagnose": "Diagnose a recording against the normal bands of its speed: misfire, crack or normal.",
    "evaluate": "Diagnose a held-out simulated set and report detection and false-alarm rates.",
    "report": "Write the diagnosis report of a trace as one self-contained HTML file.",
    "serve": "Start the service: migrate the database, then serve /api/v1 and /docs.",
    "upload": "Upload a trace to a running service; a file it holds already is not sent again.",
    "worker": "Run job workers against the configured database and queue until stopped.",
    "model": "The drivetrain model of a machine.",
    "baseline": "Build normal-condition baselines.",
    "keys": "API keys of the service.",
    "db": "The service database.",
}


def _index(app: click.Group) -> None:
    """Add a stand-in of every command to ``app``: its name and :data:`SUMMARIES` help, nothing to run.

    Enough for the root help and for click's "No such command" (with its "Did you mean"); a stand-in
    never runs, since :func:`main` builds the real command whenever the first argument names one.
    """
    def stand_in() -> None:  # pragma: no cover - only ever listed
        raise RuntimeError("a listed command was run without its module")

    for name, summary in SUMMARIES.items():
        app.add_command(click.Command(name, help=summary, callback=stand_in))


def build_app(command: str | None = None, *, index: bool = False) -> click.Group:
    """The CLI with every command, or only the module that defines ``command``.

    ``index``: when ``command`` names none, list every command (:func:`_index`) instead of importing
    them all: what ``iasmon``, ``iasmon --help`` and a mistyped command need.
    """
    # click's plain help wraps the help text and never cuts an option's name; every option with a
    # default shows it (the sub-commands' contexts inherit ``show_default``).
    app = Group(name="iasmon", help=_HELP, no_args_is_help=True,
                context_settings={"max_content_width": 100, "show_default": True})
    if index and command not in COMMANDS:
        _index(app)
        return app
    loaders = [COMMANDS[command]] if command in COMMANDS else list(dict.fromkeys(COMMANDS.values()))
    for load in loaders:
        load()(app)
    return app


@cache
def _full_app() -> click.Group:
    return build_app()


def __getattr__(name: str) -> Any:
    """``service.cli.app``: the CLI with every command (built on first use)."""
    if name == "app":
        return _full_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The commands that analyse or synthesise one trace in this process: numpy's BLAS thread pool only costs
#: them its start (about 40 ms of CPU a process on 2 cores: benchmarks/bench_cli_startup.py), since their
#: arrays are one record's. The service's processes (serve, worker) and the batch commands keep the default.
SINGLE_TRACE = frozenset({"extract", "calibrate-encoder", "diagnose", "report", "simulate"})
#: The thread-count variables of the BLAS builds numpy and scipy ship (OpenBLAS; OpenMP and MKL builds).
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas(command: str | None) -> bool:
    """One BLAS thread for a :data:`SINGLE_TRACE` command, before numpy is imported; True if set.

    A variable the user set is kept (whatever its value), and nothing is changed once numpy is loaded
    (its BLAS has read them then): the variables only take effect when the library starts.
    """
    if command not in SINGLE_TRACE or "numpy" in sys.modules:
        return False
    if any(var in os.environ for var in BLAS_THREAD_VARS):
        return False
    for var in BLAS_THREAD_VARS:
        os.environ[var] = "1"
    return True


def main() -> None:
    """Console-script entry point."""
    command = sys.argv[1] if len(sys.argv) > 1 else None
    single_threaded_blas(command)
    # The cyclic collector is held off while the command's modules import (numpy, click, the
    # libraries: objects that live as long as the process, in which an import makes few cycles to
    # collect), and what they made is then left out of every later collection: its collections
    # during the imports cost about 2 % of a short command (benchmarks/bench_cli_startup.py).
    collecting = gc.isenabled()
    gc.disable()
    try:
        app = build_app(command, index=True)
        gc.freeze()
    finally:
        if collecting:
            gc.enable()
    try:
        app()
    finally:
        # The process ends here: exclude everything alive from the collections of interpreter
        # shutdown, which otherwise walk numba's and scipy's objects for 0.1-0.2 s.
        gc.freeze()
