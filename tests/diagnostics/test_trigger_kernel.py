"""The adaptive trigger's compiled pass (diagnostics._trigger_kernel) and its ahead-of-time copy.

The kernel's oracle is the sample-by-sample state machine of ``test_hysteresis.py`` (which
also runs through it); here: the copy compiled ahead of time (``diagnostics._aot``, what a
command uses) gives numba's JIT numbers bit for bit, float32 and float64 traces, silent
blocks and a trace whose changes overflow the first output buffer; and a command that
extracts a pickup's trace loads no numba.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from diagnostics import _aot, _trigger_kernel, hysteresis
from tests.aot_modules import compiled_or_skip


def _compiled() -> object:
    return compiled_or_skip(_aot, "trigger", "trigger kernel")


def _pickup(seed: int, n: int = 200_000, dtype: type = np.float32) -> np.ndarray:
    """A tooth wave of growing amplitude on a drifting offset, with noise, V."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 102400.0
    amp = np.linspace(0.3, 3.0, n)
    v = amp * (np.sin(2 * np.pi * 1075.0 * t) + 0.15 * np.sin(4 * np.pi * 1075.0 * t)) + 0.2 * np.sin(t)
    return (v + 0.03 * rng.standard_normal(n)).astype(dtype)


def _kernel_args(x: np.ndarray, block: int, silent_blocks: tuple[int, ...] = ()) -> list[object]:
    nk = -(-x.size // block)
    lev = (0.2 * np.sin(np.arange(nk) / 7.0)).astype(np.float32)
    band = np.full(nk, 0.1, dtype=np.float32)
    span = np.zeros(nk + 1, dtype=np.int8)
    for b in silent_blocks:
        band[b] = 0.0
        span[b] = span[b + 1] = 1
    c0 = min(x.size, block // 2)
    c_last = min(x.size, block // 2 + block * (nk - 1))
    return [x, lev, band, np.diff(lev), np.diff(band), (np.arange(block) / block).astype(np.float32), span,
            c0, c_last, block]


def _outputs(cap: int) -> list[np.ndarray]:
    return [np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int8), np.empty(cap), np.empty(cap)]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("silent_blocks", [(), (0, 40, 41, 90)])
def test_compiled_kernel_gives_the_jit_numbers(dtype, silent_blocks):
    module = _compiled()
    x = _pickup(3, dtype=dtype)
    args = _kernel_args(x, 1024, silent_blocks)
    name = "adaptive_changes_f4" if dtype == np.float32 else "adaptive_changes_f8"
    jit_out, aot_out = _outputs(x.size), _outputs(x.size)
    count = _trigger_kernel.adaptive_changes(*args, *jit_out)
    assert count > 100
    assert getattr(module, name)(*args, *aot_out) == count
    for a, b in zip(jit_out, aot_out, strict=True):
        assert np.array_equal(a[:count], b[:count])
    done, again = _aot.call("trigger", name, [*args, *_outputs(x.size)])
    assert done and again == count


def test_kernel_reports_a_full_buffer_and_the_caller_retries():
    x = _pickup(4)
    args = _kernel_args(x, 512)
    assert _trigger_kernel.adaptive_changes(*args, *_outputs(10)) == -1
    # edges_adaptive starts with n / 16 changes: white noise across a narrow band holds more
    noise = np.random.default_rng(5).standard_normal(50_000).astype(np.float32)
    nk = noise.size // 100 + 1
    rises, falls = hysteresis.edges_adaptive(noise, np.zeros(nk), np.full(nk, 0.01), 100)
    assert rises.size > noise.size // 32  # more changes than the first buffer held
    assert np.all(np.diff(rises) > 0) and np.all(falls[:-1] > rises[:-1])


def test_arguments_of_another_type_decline_to_the_jit():
    _compiled()
    x = _pickup(6)
    args = _kernel_args(x, 1024)
    assert _aot.call("trigger", "adaptive_changes_f4", [x.astype(np.float64), *args[1:], *_outputs(10)]) == (
        False, None)
    assert _aot.call("trigger", "adaptive_changes_f4", args) == (False, None)  # outputs missing


def test_extracting_a_pickup_trace_loads_no_numba(tmp_path):
    _compiled()
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from diagnostics import Trace, extract, sensor_config
        t = np.arange(int(2 * 102400)) / 102400.0
        u = 86 * 20.0 * t
        v = (1.5 * (np.sin(2 * np.pi * u) + 0.15 * np.sin(4 * np.pi * u))).astype(np.float32)
        r = extract(Trace(v, 102400.0), sensor_config("flywheel-pickup"))
        assert abs(r.crank_hz - 20.0) < 0.01, r.crank_hz
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
