"""The ``iasmon`` command line: one entry point for simulator, diagnostics and service.

Each command group lives in its own module of this package and registers itself
with ``register(app)``; :data:`COMMANDS` maps each command to the loader of its
module. The console script imports only the module of the command it runs, so
``iasmon diagnose`` does not pay for the simulator, FastAPI or SQLAlchemy at
start-up; ``iasmon --help`` and :data:`app` have every command. ``_common`` holds
the ``--json`` output and the clean exit 2 on bad input. It is the top layer: it
may import any other part of the service (``serve`` starts ``service.api``) and
the libraries; nothing in the service imports it.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable
from functools import cache
from typing import Any

import typer

__all__ = ["COMMANDS", "Register", "build_app", "main"]

#: What a command module offers: ``register(app)`` adds its commands to ``app``.
Register = Callable[[typer.Typer], None]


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
    "keys": _keys,
    "worker": _worker,
    "db": _db,
}

_HELP = "IAS condition monitoring of engine crankshaft-gearbox drivetrains."


def build_app(command: str | None = None) -> typer.Typer:
    """The CLI with every command, or only the module that defines ``command``."""
    # Plain (click) help, not rich's boxes: rich squeezes the option column at 80 columns and cuts
    # long names ("--crack-stiffness-ra…"); click's wraps the help text and never the names.
    app = typer.Typer(name="iasmon", help=_HELP, no_args_is_help=True, add_completion=False,
                      pretty_exceptions_enable=False, rich_markup_mode=None,
                      context_settings={"max_content_width": 100})

    @app.callback()
    def _root() -> None:
        """IAS condition monitoring of engine crankshaft-gearbox drivetrains."""

    loaders = [COMMANDS[command]] if command in COMMANDS else list(dict.fromkeys(COMMANDS.values()))
    for load in loaders:
        load()(app)
    return app


@cache
def _full_app() -> typer.Typer:
    return build_app()


def __getattr__(name: str) -> Any:
    """``service.cli.app``: the CLI with every command (built on first use)."""
    if name == "app":
        return _full_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main() -> None:
    """Console-script entry point."""
    try:
        build_app(sys.argv[1] if len(sys.argv) > 1 else None)()
    finally:
        # The process ends here: exclude everything alive from the collections of interpreter
        # shutdown, which otherwise walk numba's and scipy's objects for 0.1-0.2 s.
        gc.freeze()
