"""Migrations are frozen files: no revision imports the live code of the service.

Truth: the import statements of every revision file, read from its syntax tree. A revision
may import the standard library, SQLAlchemy and alembic, and the frozen helpers kept beside
the revisions (``service.store.migrations.*``) — nothing else of ``service``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

VERSIONS = Path(__file__).resolve().parents[3] / "service" / "store" / "migrations" / "versions"
REVISIONS = sorted(p for p in VERSIONS.glob("*.py") if p.name != "__init__.py")


def imported_modules(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth of its code (inside functions too)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_there_are_revisions() -> None:
    assert len(REVISIONS) >= 8


@pytest.mark.parametrize("path", REVISIONS, ids=lambda p: p.name)
def test_revision_imports_no_live_code(path: Path) -> None:
    live = {m for m in imported_modules(path)
            if m.split(".")[0] in {"service", "diagnostics", "simulator"}
            and not m.startswith("service.store.migrations.")}
    assert live == set(), f"{path.name} imports live code: {sorted(live)}"
