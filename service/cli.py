"""The ``iasmon`` command line: one entry point for simulator, diagnostics and service.

Each command group lives in its own module under :mod:`service.commands` and
registers itself on :data:`app`.
"""

from __future__ import annotations

import typer

from service.commands import baseline, diagnose, evaluate, extract, keys, model, serve, simulate

app = typer.Typer(
    name="iasmon",
    help="IAS condition monitoring of engine crankshaft-gearbox drivetrains.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

model.register(app)
extract.register(app)
simulate.register(app)
diagnose.register(app)
baseline.register(app)
evaluate.register(app)
serve.register(app)
keys.register(app)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
