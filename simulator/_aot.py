"""Ahead-of-time compiled copies of the simulator's numba kernels: a run without numba's start-up.

The build, cache and call machinery is :mod:`aotkernels` (shared with :mod:`diagnostics._aot`);
this module names the simulator's kernels and keys them by its own files.

Why
    ``iasmon simulate --duration-s 22`` spent ~0.5 s of its ~0.9 s on numba
    before the first step: ``import numba`` (~0.18 s), then the first dispatch
    of the cached kernel, which initialises numba's whole CPU target (~0.12 s)
    and with it ``scipy.linalg`` (~0.2 s; ``numba.np.arraymath`` probes scipy's
    BLAS when it is imported). The 22 simulated seconds themselves take ~0.07 s.
    A sensor trace paid the same again for the encoder's kernel.
What
    Each kernel of :data:`KERNELS` - the Newmark integrator
    (:func:`simulator._kernel.integrate_kernel`) and the sensor synthesis
    (:func:`simulator._encoder_kernel.sensor_volts` and the spline's
    tridiagonal solve :func:`simulator._encoder_kernel.solve_tridiagonal`) -
    the same Python source as the JIT's, compiled by numba's ahead-of-time
    compiler (``numba.pycc``) into an extension module that needs only numpy
    at run time. The same LLVM code generation without fast-math, for the
    generic CPU of the platform: the same numbers as the JIT bit for bit
    (``tests/simulator/test_aot.py``). Its Python wrapper holds the GIL, so the
    callers use it only in the calling thread: :mod:`simulator.newmark` for one
    run without a progress callback, :mod:`simulator.encoder` in the main
    thread (threads synthesising several traces keep the JIT, which releases it).
When
    Built on first use by a child process (``python -m simulator._aot NAME PATH``,
    ~5 s for the integrator, ~3 s for the encoder, about what the JIT's first
    compilation costs), then loaded in well under a millisecond by every later
    process. ``make install`` builds both (:func:`build_all`).
Where and key
    ``<name>_<key>`` extension modules in the ``iasmon-kernel`` folder beside
    the table cache (:func:`simulator._tables.cache_folder`). The key is the
    SHA-256 of the kernel's source files (:attr:`Kernel.sources`, whose
    constants numba freezes, this module and :mod:`aotkernels`), of numba's and numpy's versions,
    of the interpreter's extension suffix (ABI and platform) and of the exported
    signatures: edited code or an upgraded numba builds a new module, never
    reuses a stale one.
Fallback
    ``numba.pycc`` is pending deprecation (numba 0.57, still shipped in 0.68),
    and it needs setuptools and a C compiler. When the build fails (or
    ``$IASMON_AOT`` is ``0``/``off``, or no cache folder is writable)
    :func:`compiled` returns None, :func:`call` declines and the caller runs
    numba's JIT kernel: a slower start, the same numbers. A failed build leaves
    ``<name>_<key>.failed`` (the builder's last output lines) so that later
    processes do not retry it; delete that file to retry. After a build only
    the :data:`KEEP` newest files of that kernel stay in the folder (the modules
    of edited code are removed).
"""

from __future__ import annotations

import importlib.machinery  # noqa: F401  # the extension suffix, for the tests' module names
import sys
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

import aotkernels
from aotkernels import BUILD_TIMEOUT_S, F8, F8_2D, KEEP, Export, Kernel
from simulator._tables import cache_folder

__all__ = ["BUILD_TIMEOUT_S", "KEEP", "KERNELS", "Export", "Kernel", "build", "build_all", "call", "compiled",
           "module_path", "run_single"]

_PACKAGE_DIR = Path(__file__).resolve().parent
_load = aotkernels.load
_prune = aotkernels.prune

#: The kernels compiled ahead of time, by name.
KERNELS: dict[str, Kernel] = {
    "newmark": Kernel(
        "newmark", "simulator._kernel", ("_kernel.py", "_kernel_layout.py", "assembly.py"),
        # One run: ``s``, the two torque tables, mesh, load orders and amplitudes, breathing; dt;
        # n_steps, n_skip; x0, v0; out_x, out_v (2-D); out_open, out_mesh (int8); progress (int64).
        (Export("integrate_kernel", (F8, F8, F8, F8, F8, F8, F8, float, int, int, F8, F8, F8_2D, F8_2D,
                                     (1, np.int8), (1, np.int8), (1, np.int64))),),
    ),
    "encoder": Kernel(
        "encoder", "simulator._encoder_kernel", ("_encoder_kernel.py", "_encoder_layout.py"),
        (
            # t0, fs, count, breaks, coefs (4, m), per_rad, n, errors, has_errors, kind, duty, rise_s,
            # low_v, high_v, amp_v_per_hz, max_amp_v, harmonic, dropped -> volts.
            Export("sensor_volts", (float, float, int, F8, F8_2D, float, int, F8, bool, int, float, float, float,
                                    float, float, float, float, F8), F8),
            # dl, d, du, b (overwritten with the solution) -> LAPACK's info.
            Export("solve_tridiagonal", (F8, F8, F8, F8), int),
        ),
    ),
}


def module_path(name: str) -> Path | None:
    """Where the compiled kernel ``name`` of this code lives (built or not); None when it is off.

    Parameters
    ----------
    name : str
        A key of :data:`KERNELS`.

    Returns
    -------
    pathlib.Path or None
        ``<folder>/<name>_<key><extension suffix>``; None with ``$IASMON_AOT``
        off, without a writable cache folder or without numba.
    """
    return aotkernels.module_file(KERNELS[name], _PACKAGE_DIR, cache_folder("iasmon-kernel", "kernel"))


@cache
def compiled(name: str) -> ModuleType | None:
    """The compiled module of kernel ``name``, built on first use; None when there is none.

    Parameters
    ----------
    name : str
        A key of :data:`KERNELS`.

    Returns
    -------
    module or None
        Its attributes are the kernel's exports, taking exactly the types of
        :attr:`Export.arguments` (see :func:`call`); None when no compiled
        kernel can be had (see the module's "Fallback").
    """
    return aotkernels.compiled(KERNELS[name], module_path(name), "simulator._aot", _PACKAGE_DIR.parent)


def call(name: str, function: str, args: Sequence[Any]) -> tuple[bool, Any]:
    """Call ``function`` of the compiled kernel ``name`` when there is one and the arguments fit it.

    Parameters
    ----------
    name, function : str
        A key of :data:`KERNELS` and the name of one of its exports.
    args : sequence
        The arguments, as the JIT's function takes them.

    Returns
    -------
    (bool, object)
        (True, the result) when the compiled function ran; (False, None), with
        nothing written, when there is no compiled kernel or an argument is not
        exactly of the type it was compiled for (an array of another dtype,
        rank or layout, read-only; an int for a float): the caller then runs
        the JIT, which gives the same numbers.
    """
    # the module is loaded (built, the first time) only once the arguments fit it
    return aotkernels.call(KERNELS[name].export(function), lambda: compiled(name), args)


def run_single(args: Sequence[Any]) -> bool:
    """Integrate run 0 of the Newmark kernel's stacked arguments with the compiled kernel.

    Parameters
    ----------
    args : sequence
        The arguments of :func:`simulator._kernel.single` (arrays with a
        leading run axis, as :func:`simulator.newmark.integrate_batch_states`
        stacks them).

    Returns
    -------
    bool
        True when the run was integrated (outputs written); False, with
        nothing written, when there is no compiled kernel or the arguments are
        not exactly the types it was compiled for (the caller then runs the JIT).
    """
    rows: list[Any] = []
    for value, expected in zip(args, KERNELS["newmark"].export("integrate_kernel").arguments, strict=True):
        if isinstance(expected, tuple):
            if not (isinstance(value, np.ndarray) and value.ndim == expected[0] + 1):
                return False
            value = value[0]
        rows.append(value)
    done, _ = call("newmark", "integrate_kernel", rows)
    return done


def build(name: str, path: Path) -> None:
    """Compile the kernel ``name`` ahead of time into the module ``path``.

    Parameters
    ----------
    name : str
        A key of :data:`KERNELS`.
    path : pathlib.Path
        The extension module to write (:func:`module_path`); written under a
        temporary name and renamed into place, so that a process racing this
        one loads either no module or a whole one.
    """
    aotkernels.build(KERNELS[name], path)


def build_all() -> dict[str, bool]:
    """Build (or load) every kernel of :data:`KERNELS` now, as ``make install`` does.

    Returns
    -------
    dict
        Kernel name -> True when its compiled module is there.
    """
    return {name: compiled(name) is not None for name in KERNELS}


if __name__ == "__main__":
    build(sys.argv[1], Path(sys.argv[2]))
