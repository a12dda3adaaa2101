"""The service imports the libraries' faces only: ``from diagnostics import X``, never a submodule.

Read from the import statements of every service module (function-level ones
included), so that ``from diagnostics import extract`` (the function) passes and
``from diagnostics.extract import extract`` does not, which the import contract
cannot tell apart. Every name taken must be in the face's ``__all__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import diagnostics
import simulator

SERVICE = Path(__file__).parents[2] / "service"
LIBRARIES = {"diagnostics": diagnostics, "simulator": simulator}


def _library_imports() -> list[tuple[str, int, str, list[str]]]:
    found = []
    for path in sorted(SERVICE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                if node.module.split(".")[0] in LIBRARIES:
                    found.append((str(path.relative_to(SERVICE)), node.lineno, node.module,
                                  [a.name for a in node.names]))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] in LIBRARIES:
                        found.append((str(path.relative_to(SERVICE)), node.lineno, alias.name, []))
    return found


def test_the_service_uses_the_libraries():
    """The scan sees imports at all (a broken scan would pass the checks below vacuously)."""
    modules = {module for _, _, module, _ in _library_imports()}
    assert modules == {"diagnostics", "simulator"}


@pytest.mark.parametrize("library", sorted(LIBRARIES))
def test_only_the_face_is_imported(library: str) -> None:
    wrong = [f"{path}:{line}: {module}" for path, line, module, _ in _library_imports()
             if module.split(".")[0] == library and module != library]
    assert wrong == []


@pytest.mark.parametrize("library", sorted(LIBRARIES))
def test_every_name_taken_is_public(library: str) -> None:
    public = set(LIBRARIES[library].__all__)
    wrong = [f"{path}:{line}: {name}" for path, line, module, names in _library_imports()
             if module == library for name in names if name not in public]
    assert wrong == []
