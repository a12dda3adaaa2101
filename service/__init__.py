"""iasmon service: the ``iasmon`` CLI and the REST service over the analysis libraries.

Application
    create_app      -- the FastAPI application (``service.app``)
    Settings        -- configuration from ``IASMON_*`` variables (``service.config``)
    get_settings    -- the process-wide settings

Sub-packages, top to bottom (an import runs only downwards; ``lint-imports`` checks it):
``cli`` (the commands), ``api`` (HTTP), ``jobs`` (worker processes), then the siblings
``pipeline`` (the typed seam to :mod:`diagnostics` and :mod:`simulator`) and ``store``
(persistence); below them the shared ``schemas``, ``config`` and ``errors``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Settings", "create_app", "get_settings"]


def __getattr__(name: str) -> Any:
    # Lazy: the CLI imports this package and should not pay for FastAPI and SQLAlchemy.
    if name == "create_app":
        from service.app import create_app

        return create_app
    if name in ("Settings", "get_settings"):
        from service import config

        return getattr(config, name)
    raise AttributeError(f"module 'service' has no attribute {name!r}")
