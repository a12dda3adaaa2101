"""The diagnostics' numba kernels compiled ahead of time: a command that never imports numba.

The adaptive-level trigger's pass (:mod:`diagnostics._trigger_kernel`, kernel ``trigger``) and
the fixed-level one with the range and the samples around each rise
(:mod:`diagnostics._fixed_kernel`, kernel ``fixed``) are each one compiled loop over the samples,
built for this machine's CPU (:attr:`aotkernels.Kernel.host_cpu`); the least-squares ramp fit of
short edges (:mod:`diagnostics._ramp_kernel`, kernel ``ramp``) is one loop over the edges, as are the
IAS interpolant's quintic spline's prefilter, pieces and evaluation (:mod:`diagnostics._spline_kernel`,
kernel ``spline``), the mains check's samples of the encoder and its sums over the harmonics
(:mod:`diagnostics._prefilter_kernel`, kernel ``prefilter``) and the per-hole spacing pattern
(:mod:`diagnostics._pattern_kernel`, kernel ``pattern``).
``iasmon extract`` and ``diagnose`` start a new process each time, and numba's JIT would cost
that process ~0.5 s before the first call. The build,
cache and call machinery is :mod:`aotkernels` (shared with :mod:`simulator._aot`): built by
``make install`` (or on first use, by a child process ``python -m diagnostics._aot NAME
PATH``), keyed by the kernel's source, this module and that package, numba's and numpy's
versions and the ABI; when there is no compiled module (no C compiler, ``$IASMON_AOT`` off,
a failed build: ``<name>_<key>.failed`` in the folder) the adaptive trigger runs numba's JIT
of the same source, and the fixed one, the ramp fit, the spline, the mains check and the hole pattern
the numpy passes of :mod:`diagnostics.hysteresis`, :mod:`diagnostics.step_instants`,
:mod:`diagnostics._bspline`, :mod:`diagnostics.ias`, :mod:`diagnostics.prefilter` and
:mod:`diagnostics.calibration`, with the same numbers (the edge duration's
levels, the FIR filters over the pulse index and the mains check's sums over the harmonics to rounding:
summed in another order)
(``tests/diagnostics/test_trigger_kernel.py``, ``test_fixed_kernel.py``, ``test_ramp_kernel.py``,
``test_spline_kernel.py``, ``test_prefilter_kernel.py``, ``test_pattern_kernel.py``).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import aotkernels
from aotkernels import F4, F8, F8_2D, I1, I4, I8, Export, Kernel

__all__ = ["KERNELS", "build", "build_all", "call", "compiled", "module_path"]

_PACKAGE_DIR = Path(__file__).resolve().parent


def _changes(name: str, x: tuple[int, type]) -> Export:
    # x; level, band, their differences, ramp (float32); silent spans (int8); c0, c_last, block;
    # out: run starts (int64), flags (int8), x[s - 1] and x[s] (float64) -> the count
    return Export(name, (x, F4, F4, F4, F4, F4, I1, int, int, int, I8, I1, F8, F8), int, source="adaptive_changes")


def _fixed(name: str, x: tuple[int, type], keyed: tuple[int, type]) -> Export:
    # x, x as integers, their key constants, levels (x's dtype); out: run starts (int64),
    # x[s - 1] and x[s] (float64), rise windows (float64, 2-D), extremes' keys -> the count
    return Export(name, (x, keyed, keyed, x, I8, F8, F8, F8_2D, keyed), int, source="fixed_changes")


#: The kernels compiled ahead of time, by name.
KERNELS: dict[str, Kernel] = {
    "trigger": Kernel(
        "trigger", "diagnostics._trigger_kernel", ("_trigger_kernel.py",),
        (_changes("adaptive_changes_f4", F4), _changes("adaptive_changes_f8", F8)),
        host_cpu=True,
    ),
    # for this CPU: its vector compares and integer min/max are most of the pass (1.5 against
    # 5.8 ms for the generic CPU's on the 40 s encoder trace; the adaptive pass 2.9 against 3.2)
    "fixed": Kernel(
        "fixed", "diagnostics._fixed_kernel", ("_fixed_kernel.py",),
        (_fixed("fixed_changes_f4", F4, I4), _fixed("fixed_changes_f8", F8, I8)),
        host_cpu=True,
    ),
    # the ramp fit of short edges (the 51.2 kHz encoder's), by the trace's dtype: the plateau sums
    # (x, window starts, plateau, width; out: the sums), then the fit and the misfit's sums (x, window
    # starts, levels, swings, plateau, offsets, tau, the pieces' ends, their plateau terms and ramp
    # samples (flattened rows and counts), the tie, the bins' origin and scale; out: the centres, the
    # plateau squares, the bins' counts and residual sums)
    "ramp": Kernel(
        "ramp", "diagnostics._ramp_kernel", ("_ramp_kernel.py",),
        tuple(Export(f"plateau_sums_{n}", (x, I8, int, int, F8, F8), source="plateau_sums")
              for n, x in (("f4", F4), ("f8", F8)))
        + tuple(Export(f"fit_edges_{n}", (x, I8, F8, F8, int, F8, float, F8, F8, I8, I8, I8, I8, float, float,
                                          float, F8, F8, F8, F8_2D), source="fit_edges")
                for n, x in (("f4", F4), ("f8", F8)))
        # the edge-duration count over the windows the fixed trigger kept (samples, rows, the first
        # column, plateau, width, edges smoothed, the band; work: the levels; out: the count and the edges)
        + (Export("window_count", (F8_2D, I8, int, int, int, int, float, float, F8, F8, I8)),
           # which rises' windows have room (rises, falls, the kept windows' first samples, reach, the
           # trace's length; out: the rows, their count and column) -> 0, or -1: not at one column
           Export("window_rows", (F8, F8, I8, int, int, I8, I8), int)),
        host_cpu=True,  # its loops over the edges vectorise with this CPU's instructions: 2.4x faster
    ),
    # the IAS interpolant's quintic spline: one pole of the prefilter (coefficients, the pole, work
    # space), the polynomial pieces (padded coefficients, weights; out: the pieces) and the values at
    # instants (instants, edge instants, the filter's delay, the pieces; out: the values); the FIR
    # filters over the pulse index (the series, the taps; out: the filtered series)
    "spline": Kernel(
        "spline", "diagnostics._spline_kernel", ("_spline_kernel.py",),
        (Export("pole_pass", (F8, float, F8)), Export("pieces", (F8, F8_2D, F8_2D)),
         Export("evaluate", (F8, F8, float, F8_2D, F8)), Export("fir_valid", (F8, F8, F8))),
        host_cpu=True,
    ),
    # the encoder's mains check: the samples mid-high and mid-low of each pulse (x, edge instants; out:
    # both), and the sums over a line's harmonics (the deviations, the line's cos and sin; out: the sums)
    "prefilter": Kernel(
        "prefilter", "diagnostics._prefilter_kernel", ("_prefilter_kernel.py",),
        (Export("square_samples_f4", (F4, F8, F8, F8), source="square_samples"),
         Export("square_samples_f8", (F8, F8, F8, F8), source="square_samples"),
         Export("line_sums", (F8, F8, F8, F8, F8))),
        host_cpu=True,
    ),
    # the per-hole spacing pattern with every hole present and no edge repaired (periods, holes, the
    # Hann weights; out: per hole the mean ratio, its standard error and the periods counted) -> 0, or
    # -1 where the numpy version must run
    "pattern": Kernel(
        "pattern", "diagnostics._pattern_kernel", ("_pattern_kernel.py",),
        (Export("hole_sums", (F8, int, F8, F8, F8, I8), int),),
        host_cpu=True,
    ),
}


def module_path(name: str) -> Path | None:
    """Where the compiled kernel ``name`` of this code lives (built or not); None when it is off."""
    return aotkernels.module_file(KERNELS[name], _PACKAGE_DIR,
                                  aotkernels.cache_folder(_PACKAGE_DIR, "iasmon-kernel", "kernel"))


@cache
def compiled(name: str) -> ModuleType | None:
    """The compiled module of kernel ``name``, built on first use; None when there is none."""
    return aotkernels.compiled(KERNELS[name], module_path(name), "diagnostics._aot", _PACKAGE_DIR.parent)


def call(name: str, function: str, args: Sequence[Any]) -> tuple[bool, Any]:
    """Call ``function`` of the compiled kernel ``name`` when there is one and the arguments fit it.

    Returns
    -------
    (bool, object)
        (True, the result) when the compiled function ran; (False, None), with nothing
        written, when there is no compiled kernel or an argument is not exactly of its
        compiled type: the caller then runs numba's JIT of the same source.
    """
    # the module is loaded (built, the first time) only once the arguments fit it
    return aotkernels.call(KERNELS[name].export(function), lambda: compiled(name), args)


def build(name: str, path: Path) -> None:
    """Compile the kernel ``name`` ahead of time into the module ``path``."""
    aotkernels.build(KERNELS[name], path)


def build_all() -> dict[str, bool]:
    """Build (or load) every kernel of :data:`KERNELS` now, as ``make install`` does."""
    return {name: compiled(name) is not None for name in KERNELS}


if __name__ == "__main__":
    build(sys.argv[1], Path(sys.argv[2]))
