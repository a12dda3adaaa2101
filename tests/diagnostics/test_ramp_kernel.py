"""The ramp fit's compiled loops (diagnostics._ramp_kernel) and their ahead-of-time copy.

Oracle: the numpy version of the fit in :mod:`diagnostics.step_instants` (what runs where no
compiled copy is built), which the fit's own tests (``test_step_instants.py``) hold to known
edge instants. On short linear, RC and no-sample-on-the-ramp edges, float32 and float64, with
and without noise, rises and falls, the compiled loops must give its centres and its misfit
bit for bit; the copy compiled ahead of time must give numba's JIT numbers; an argument the
compiled copy does not take (a read-only trace) runs the numpy version.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics import _aot, _ramp_kernel, hysteresis, step_instants
from diagnostics.hysteresis import edges_fixed
from diagnostics.step_instants import edge_duration
from tests.aot_modules import compiled_or_skip, python_source


def _compiled() -> object:
    return compiled_or_skip(_aot, "ramp", "ramp-fit kernel")


def _pulses(tau: float, *, noise: float, dtype: type, seed: int, shape: str = "linear", count: int = 3000
            ) -> np.ndarray:
    """0.05 -> 5 V pulses 20 samples wide at spread phases, edges of ``tau`` samples (linear ramps, or
    RC: ``1 - exp(-3 u)`` from the edge's start), V."""
    centres = 30.0 + (45.0 + (math.sqrt(5.0) - 1.0) / 2.0) * np.arange(count)
    n = int(centres[-1]) + 60
    idx = np.floor(centres).astype(np.int64)[:, None] + np.arange(-6, 28)[None, :]
    k = idx.astype(np.float64)

    def edge(u: np.ndarray) -> np.ndarray:
        if shape == "rc":
            return np.where(u < -0.5, 0.0, 1.0 - np.exp(-3.0 * (u + 0.5)))
        return np.clip(0.5 + u / tau, 0.0, 1.0)

    v = np.zeros(n)
    v[idx] = np.minimum(edge(k - centres[:, None]), edge(centres[:, None] + 20.0 - k))
    x = 0.05 + 4.95 * v + noise * np.random.default_rng(seed).standard_normal(n)
    return x.astype(dtype)


CASES = [
    ("linear-1.024-f32", 1.024, 0.02, np.float32, "linear"),
    ("linear-1.024-f64-noisy", 1.024, 0.2, np.float64, "linear"),
    ("linear-0.6-f64", 0.6, 0.0, np.float64, "linear"),  # pieces with no sample on the ramp
    ("linear-1.3-f32-noisy", 1.3, 0.1, np.float32, "linear"),
    ("rc-f32", 1.0, 0.02, np.float32, "rc"),
]


def _both(x: np.ndarray, tau: float, rising: bool) -> tuple[tuple[np.ndarray, float], tuple[np.ndarray, float]]:
    """The fit of ``x``'s rises or falls by the compiled loops and by the numpy version."""
    rises, falls = edges_fixed(x, 3.5, 0.2)
    if rising:
        edges, before, after = rises, np.concatenate(([-np.inf], falls[:-1])), falls
    else:
        edges, before, after = falls, rises, np.concatenate((rises[1:], [np.nan]))
    first = np.floor(edges[1:-1]).astype(np.int64) - 4
    assert step_instants._fit_ramps_compiled(x, first, np.arange(first.size), tau, rising=rising,
                                             plateau=3) is not None  # the compiled loops run here
    compiled = step_instants._fit_ramps(x, edges, before, after, tau, rising=rising, plateau=3)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(step_instants, "_fit_ramps_compiled", lambda *args, **kwargs: None)
        plain = step_instants._fit_ramps(x, edges, before, after, tau, rising=rising, plateau=3)
    return compiled, plain


@pytest.mark.parametrize(("name", "tau", "noise", "dtype", "shape"), CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("rising", [True, False], ids=["rises", "falls"])
def test_compiled_loops_give_the_numpy_fit_bit_for_bit(name, tau, noise, dtype, shape, rising):
    _compiled()
    x = _pulses(tau, noise=noise, dtype=dtype, seed=len(name))
    (centres, misfit), (centres_np, misfit_np) = _both(x, tau, rising)
    assert np.isfinite(centres).sum() > 2500
    np.testing.assert_array_equal(centres, centres_np)
    assert misfit == misfit_np


def test_the_misfit_tells_rc_edges_from_linear_ones_alike():
    """The decision the misfit takes (at most MISFIT_MAX: the edges are linear ramps) is the numpy
    version's on both kinds of edge (values compared bit for bit above)."""
    _compiled()
    linear = _both(_pulses(1.024, noise=0.02, dtype=np.float32, seed=1), 1.024, True)[0][1]
    x = _pulses(1.0, noise=0.02, dtype=np.float32, seed=2, shape="rc")
    rc = _both(x, edge_duration(x, *edges_fixed(x, 3.5, 0.2)), True)[0][1]
    assert linear <= step_instants.MISFIT_MAX < rc


def _kernel_args(x: np.ndarray, tau: float) -> tuple[list[object], list[object]]:
    """The arguments the fit passes to the two compiled functions for ``x``'s rises (spied)."""
    calls: dict[str, list[object]] = {}
    call = _aot.call

    def spy(name, function, args):
        calls[function.rsplit("_", 1)[0]] = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        return call(name, function, args)

    rises, falls = edges_fixed(x, 3.5, 0.2)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_aot, "call", spy)
        step_instants._fit_ramps(x, rises, np.concatenate(([-np.inf], falls[:-1])), falls, tau, rising=True,
                                 plateau=3)
    return calls["plateau_sums"], calls["fit_edges"]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_copy_gives_the_jit_numbers(dtype):
    module = _compiled()
    suffix = "f4" if dtype == np.float32 else "f8"
    sums, fit = _kernel_args(_pulses(1.024, noise=0.1, dtype=dtype, seed=5), 1.024)
    outputs = {"plateau_sums": (sums, (4, 5)), "fit_edges": (fit, (16, 17, 18, 19))}
    for function, (args, out) in outputs.items():
        jit = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        aot = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        getattr(_ramp_kernel, function)(*jit)
        getattr(module, f"{function}_{suffix}")(*aot)
        for i in out:
            np.testing.assert_array_equal(jit[i], aot[i])


def test_a_read_only_trace_runs_the_numpy_version():
    _compiled()
    x = _pulses(1.024, noise=0.02, dtype=np.float32, seed=6)
    rises, falls = edges_fixed(x, 3.5, 0.2)
    before = np.concatenate(([-np.inf], falls[:-1]))
    fitted = step_instants._fit_ramps(x, rises, before, falls, 1.024, rising=True, plateau=3)
    frozen = x.copy()
    frozen.setflags(write=False)
    first = np.floor(rises[1:-1]).astype(np.int64) - 4
    assert step_instants._fit_ramps_compiled(frozen, first, np.arange(first.size), 1.024, rising=True,
                                             plateau=3) is None
    again = step_instants._fit_ramps(frozen, rises, before, falls, 1.024, rising=True, plateau=3)
    np.testing.assert_array_equal(fitted[0], again[0])
    assert fitted[1] == again[1]


def test_edges_within_one_sample_run_the_numpy_version():
    """A square wave reads tau = 0, which divides by zero: the numpy version carries it (inf, nan)."""
    _compiled()
    x = _pulses(1.024, noise=0.0, dtype=np.float32, seed=7)
    rises, _ = edges_fixed(x, 3.5, 0.2)
    first = np.floor(rises[1:-1]).astype(np.int64) - 4
    assert step_instants._fit_ramps_compiled(x, first, np.arange(first.size), 0.0, rising=True, plateau=3) is None


#: Edge durations the count is checked on: the 102.4 kHz encoder's 2.048-sample edges (the trigger's
#: instants kept), the 51.2 kHz one's 1.024, and noisier ones.
DURATION_CASES = [(2.048, 0.02, np.float32), (1.024, 0.02, np.float32), (1.5, 0.2, np.float64), (3.0, 0.1, np.float32)]


@pytest.mark.parametrize(("tau", "noise", "dtype"), DURATION_CASES, ids=[f"{c[0]}-{c[1]}" for c in DURATION_CASES])
def test_compiled_edge_count_gives_the_numpy_duration(tau, noise, dtype):
    """The edge duration from the trigger's kept windows by the compiled count is the numpy version's
    number (a count over a count), and that number is the edges' duration (60 % of a linear edge lies
    between 20 and 80 % of the step; the count is a whole number of samples per edge, its mean over
    edges at spread phases the duration to within 0.1 sample)."""
    _compiled()
    x = _pulses(tau, noise=noise, dtype=dtype, seed=11)
    rises, falls, _, _, windows = hysteresis.edges_fixed_with_range(x, 3.5, 0.1, windows=True)
    assert windows is not None
    assert step_instants._duration_compiled(x, rises, falls, windows) is not None  # the compiled count runs
    compiled = edge_duration(x, rises, falls, windows=windows)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(step_instants, "_duration_compiled", lambda *args, **kwargs: None)
        plain = edge_duration(x, rises, falls, windows=windows)
    assert compiled == plain
    assert compiled == pytest.approx(tau, abs=0.1)


def test_edge_count_without_kept_windows_runs_the_numpy_version():
    _compiled()
    x = _pulses(1.024, noise=0.02, dtype=np.float32, seed=12)
    rises, falls = edges_fixed(x, 3.5, 0.1)
    assert step_instants._duration_compiled(x, rises, falls, None) is None
    assert math.isfinite(edge_duration(x, rises, falls))


def test_compiled_edge_count_copy_gives_the_jit_numbers():
    module = _compiled()
    x = _pulses(1.024, noise=0.1, dtype=np.float32, seed=13)
    rises, _, _, _, windows = hysteresis.edges_fixed_with_range(x, 3.5, 0.1, windows=True)
    assert windows is not None
    rows = np.arange(1, rises.size - 1, dtype=np.int64)
    outs = []
    for function in (_ramp_kernel.window_count, module.window_count, python_source(_ramp_kernel).window_count):
        low, high, counts = np.empty(rows.size), np.empty(rows.size), np.zeros(2, dtype=np.int64)
        function(windows.samples, rows, 0, 3, 14, step_instants.EDGES_SMOOTHED, 0.2, 0.8, low, high, counts)
        outs.append((low, high, counts))
    for jit, *others in zip(*outs, strict=True):
        for other in others:
            np.testing.assert_array_equal(jit, other)


@pytest.mark.parametrize(("tau", "noise", "dtype"), DURATION_CASES, ids=[f"{c[0]}-{c[1]}" for c in DURATION_CASES])
def test_compiled_rows_are_the_edges_with_room(tau, noise, dtype):
    """The rises whose windows have room, and their column in the kept windows, found in the compiled
    loop: those of ``_with_room`` and ``_kept_column`` (an unknown last fall, edges at the ends)."""
    module = _compiled()
    x = _pulses(tau, noise=noise, dtype=dtype, seed=14)
    rises, falls, _, _, windows = hysteresis.edges_fixed_with_range(x, 3.5, 0.1, windows=True)
    assert windows is not None
    falls = falls.copy()
    falls[-1] = np.nan  # the last pulse's fall unknown (the trace ends high)
    j = np.floor(rises).astype(np.int64)
    first = j - 6
    want = step_instants._with_room(first, j + 7, np.concatenate(([-np.inf], falls[:-1])), falls, x.size)
    rows, found = np.empty(rises.size, dtype=np.int64), np.zeros(2, dtype=np.int64)
    assert module.window_rows(rises, falls, windows.first, 7, x.size, rows, found) == 0
    np.testing.assert_array_equal(rows[: found[0]], want)
    assert found[1] == step_instants._kept_column(windows, first, want, 14)
