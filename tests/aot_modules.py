"""A library's ahead-of-time compiled kernels in tests: the module, or a skip saying why there is none."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType, SimpleNamespace
from typing import TypeVar

import pytest

T = TypeVar("T")


def compiled_or_skip(library_aot: ModuleType, name: str, what: str) -> object:
    """The compiled module of kernel ``name`` of a library's ``_aot`` module (``simulator._aot``,
    ``diagnostics._aot``); skip the test, with the build's own reason (its ``.failed`` marker) where there
    is one, when it is not built here. ``what``: the kernel in words, for the skip message."""
    module = library_aot.compiled(name)
    if module is None:
        path = library_aot.module_path(name)
        failed = None if path is None else path.parent / f"{path.name.split('.')[0]}.failed"
        reason = failed.read_text() if failed is not None and failed.is_file() else "IASMON_AOT off or no cache folder"
        pytest.skip(f"no ahead-of-time compiled {what} here: {reason}")
    return module


def without_compiled(library_aot: ModuleType, name: str, fn: Callable[[], T]) -> T:
    """``fn()`` with kernel ``name`` of a library's ``_aot`` module declined, so that its numpy version runs."""
    real = library_aot.compiled
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(library_aot, "compiled", lambda kernel: None if kernel == name else real(kernel))
        return fn()


def python_source(kernel_module: ModuleType) -> SimpleNamespace:
    """The kernels of a kernel module as the plain Python they are written in (each numba function's
    ``py_func``): run beside the compiled copy on the same inputs, they check that numba compiled what
    the source says, and they run the source's lines where the coverage can see them."""
    return SimpleNamespace(**{name: getattr(obj, "py_func", obj) for name, obj in vars(kernel_module).items()
                              if callable(obj) and not name.startswith("__")})
