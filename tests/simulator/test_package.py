"""The simulator's public face: a topic index whose names load on first use.

``import simulator`` must stay cheap (no numpy, scipy or numba, measured in a
fresh interpreter), and every name of ``__all__`` must be the very object its
module defines.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

import simulator
from tests.faces import stub_names


def test_import_is_cheap() -> None:
    code = ("import json, sys; import simulator; "
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy', 'numba'))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert json.loads(out) == []


def test_every_public_name_is_its_modules_object() -> None:
    names = stub_names('simulator')
    assert sorted(simulator.__all__) == sorted(names)
    assert sorted(simulator.__all__) == sorted(set(simulator.__all__))
    for name in simulator.__all__:
        module = importlib.import_module(names[name])
        assert getattr(simulator, name) is getattr(module, name), name
        assert name in getattr(module, "__all__", [name]), name
    assert set(simulator.__all__) <= set(dir(simulator))


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        simulator.no_such_name  # type: ignore[attr-defined]  # noqa: B018


def test_function_wins_over_its_submodule() -> None:
    import simulator.identify  # noqa: F401  # the submodule of the same name
    from simulator import identify

    assert callable(identify) and identify is sys.modules["simulator.identify"].identify
