"""The diagnostics package's face: names load on first use, and stay the objects they were.

Before the names were lazy, ``diagnostics.extract`` was the function
:func:`diagnostics.extract.extract` (the eager import overwrote the submodule
attribute); it must remain so after the submodule has been imported.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

import diagnostics
from tests.faces import stub_names


def test_import_is_cheap() -> None:
    code = ("import json, sys; import diagnostics; "
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy'))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert json.loads(out) == []


def test_every_public_name_is_its_modules_object() -> None:
    names = stub_names('diagnostics')
    assert sorted(diagnostics.__all__) == sorted(names)
    for name in diagnostics.__all__:
        module = importlib.import_module(names[name])
        assert getattr(diagnostics, name) is getattr(module, name), name
    assert set(diagnostics.__all__) <= set(dir(diagnostics))


def test_function_wins_over_its_submodule() -> None:
    import diagnostics.extract  # noqa: F401  # the submodule of the same name
    from diagnostics import extract

    assert callable(extract) and extract is sys.modules["diagnostics.extract"].extract


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        diagnostics.no_such_name  # type: ignore[attr-defined]  # noqa: B018
