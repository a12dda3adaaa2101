"""The public names a library's stub ``__init__.pyi`` declares, read with :mod:`ast` (not by the loader)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path


def stub_names(package: str) -> dict[str, str]:
    """Public name -> the module that defines it, from ``package/__init__.pyi``."""
    init = importlib.import_module(package).__file__
    assert init is not None
    tree = ast.parse(Path(init).with_suffix(".pyi").read_text())
    names: dict[str, str] = {}
    for node in tree.body:
        assert isinstance(node, ast.ImportFrom | ast.Expr), ast.dump(node)
        if isinstance(node, ast.ImportFrom):
            assert node.level == 1 and node.module, ast.dump(node)
            for alias in node.names:
                assert alias.asname == alias.name, f"{alias.name} is not re-exported as itself"
                assert alias.name not in names, f"{alias.name} listed twice"
                names[alias.name] = f"{package}.{node.module}"
    return names
