"""The diagnostics' ahead-of-time compiled kernels in tests: the module, or a skip saying why there is none."""

from __future__ import annotations

import pytest

from diagnostics import _aot


def compiled_or_skip(name: str, what: str) -> object:
    """The compiled module of kernel ``name`` (``trigger``, ``fixed``); skip the test, with the build's own
    reason (its ``.failed`` marker) where there is one, when it is not built here. ``what``: the kernel in
    words, for the skip message."""
    module = _aot.compiled(name)
    if module is None:
        path = _aot.module_path(name)
        failed = None if path is None else path.parent / f"{path.name.split('.')[0]}.failed"
        reason = failed.read_text() if failed is not None and failed.is_file() else "IASMON_AOT off or no cache folder"
        pytest.skip(f"no ahead-of-time compiled {what} here: {reason}")
    return module
