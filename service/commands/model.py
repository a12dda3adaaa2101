"""Model commands: natural frequencies, mesh stiffness, crack stiffness, identification."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the model commands to ``app``."""
