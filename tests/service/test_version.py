"""The version has one source, pyproject.toml: the health endpoint and the OpenAPI document report it."""

from __future__ import annotations

import tomllib
from pathlib import Path

from service.api.routes import health

PYPROJECT = Path(__file__).parents[2] / "pyproject.toml"


def test_health_reports_the_pyproject_version() -> None:
    declared = tomllib.loads(PYPROJECT.read_text())["project"]["version"]
    assert health.VERSION == declared


def test_no_copy_of_the_version_in_the_code() -> None:
    declared = tomllib.loads(PYPROJECT.read_text())["project"]["version"]
    root = PYPROJECT.parent
    copies = [str(p.relative_to(root)) for pkg in ("service", "diagnostics", "simulator")
              for p in (root / pkg).rglob("*.py") if f'"{declared}"' in p.read_text()]
    assert copies == []
