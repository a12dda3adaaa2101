"""Ahead-of-time compiled copies of the numba kernels: a run without numba's start-up.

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
    constants numba freezes, and this builder), of numba's and numpy's versions,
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

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from simulator._tables import cache_folder

__all__ = ["KEEP", "KERNELS", "Export", "Kernel", "build", "build_all", "call", "compiled", "module_path",
           "run_single"]

_ENV = "IASMON_AOT"
_OFF = frozenset({"0", "off", "false", "no"})
_PACKAGE_DIR = Path(__file__).resolve().parent

#: An argument of an exported function: ``(ndim, dtype)`` of a C-contiguous, writeable array,
#: or ``float`` / ``int`` / ``bool`` for a scalar (float64, int64, boolean).
Argument = tuple[int, type[np.generic]] | type[float] | type[int] | type[bool]
_SCALARS: dict[type, str] = {float: "f8", int: "i8", bool: "b1"}
_DTYPES: dict[type[np.generic], str] = {np.float64: "f8", np.int64: "i8", np.int8: "i1"}
F8 = (1, np.float64)
F8_2D = (2, np.float64)


def _numba_type(arg: Argument | None) -> str:
    if arg is None:
        return "void"
    if isinstance(arg, tuple):
        ndim, dtype = arg
        return f"{_DTYPES[dtype]}[{', '.join([':'] * (ndim - 1) + ['::1'])}]"
    return _SCALARS[arg]


@dataclass(frozen=True)
class Export:
    """One function of a kernel's module: its name in the source and its exact argument types.

    Parameters
    ----------
    name : str
        The ``@numba.njit`` function of the kernel's source module, exported under the same name.
    arguments : tuple
        :data:`Argument` of each parameter, in order.
    returns : Argument or None
        The result (None: nothing, the function writes into its arguments).
    """

    name: str
    arguments: tuple[Argument, ...]
    returns: Argument | None = None

    @property
    def signature(self) -> str:
        """numba's signature string, e.g. ``"void(f8[::1], f8)"``."""
        return f"{_numba_type(self.returns)}({', '.join(_numba_type(a) for a in self.arguments)})"


@dataclass(frozen=True)
class Kernel:
    """A numba kernel compiled ahead of time into one extension module.

    Parameters
    ----------
    name : str
        The module's prefix in the cache folder (``newmark``, ``encoder``).
    module : str
        The source module (imported by the builder only).
    sources : tuple of str
        Files of this package that key the module: the source and the modules whose
        constants numba freezes into it (this builder is added).
    exports : tuple of Export
        The functions compiled.
    """

    name: str
    module: str
    sources: tuple[str, ...]
    exports: tuple[Export, ...]

    def export(self, name: str) -> Export:
        """The export called ``name`` (KeyError when there is none)."""
        for e in self.exports:
            if e.name == name:
                return e
        raise KeyError(f"kernel {self.name!r} exports no {name!r}")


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
#: Files of one kernel kept in the folder (those of older code are removed after a build).
KEEP = 4
#: Longest wall time of a build, s (the integrator's takes ~5 s on a quiet core).
BUILD_TIMEOUT_S = 600.0


def _key(kernel: Kernel) -> str:
    h = hashlib.sha256(kernel.module.encode())
    for e in kernel.exports:
        h.update(f"{e.name}:{e.signature};".encode())
    for name in (*kernel.sources, "_aot.py"):
        h.update((_PACKAGE_DIR / name).read_bytes())
    spec = importlib.util.find_spec("numba")  # without importing it
    if spec is None or spec.origin is None:
        raise ImportError("numba is not installed")
    h.update((Path(spec.origin).parent / "_version.py").read_bytes())
    h.update(np.__version__.encode())
    h.update(importlib.machinery.EXTENSION_SUFFIXES[0].encode())
    return h.hexdigest()[:24]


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
    kernel = KERNELS[name]
    if os.environ.get(_ENV, "").strip().lower() in _OFF:
        return None
    folder = cache_folder("iasmon-kernel", "kernel")
    if folder is None:
        return None
    try:
        key = _key(kernel)
    except (ImportError, OSError):
        return None
    return folder / f"{kernel.name}_{key}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


def _stem(path: Path) -> str:
    return path.name.split(".")[0]


def _load(path: Path) -> ModuleType | None:
    name = _stem(path)
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError:
        return None
    return module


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
    path = module_path(name)
    if path is None:
        return None
    failed = path.parent / f"{_stem(path)}.failed"
    if not path.is_file():
        if failed.is_file():
            return None
        import subprocess  # here, not at the top: a process that loads a built module never needs it

        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(_PACKAGE_DIR.parent),
                                                             *filter(None, [os.environ.get("PYTHONPATH")])])}
        command = [sys.executable, "-m", "simulator._aot", name, str(path)]
        try:
            done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
            message = "" if done.returncode == 0 else (
                f"{' '.join(command)} exited with status {done.returncode}\n{done.stderr}")
        except (OSError, subprocess.SubprocessError) as exc:
            message = f"{' '.join(command)}: {type(exc).__name__}: {exc}"
        if message or not path.is_file():
            message = message or f"{' '.join(command)} wrote no module"
            try:
                lines = message.splitlines()
                failed.write_text("\n".join(lines[:1] + lines[1:][-39:]) + "\n")  # the command, the error
            except OSError:
                pass
            return None
        _prune(path.parent, name)
    return _load(path)


def _prune(folder: Path, name: str) -> None:
    """Remove all but the :data:`KEEP` most recently written modules (and failure markers) of kernel ``name``."""
    try:
        files = sorted((f for f in folder.glob(f"{name}_*") if f.is_file()), key=lambda f: f.stat().st_mtime_ns,
                       reverse=True)
        for old in files[KEEP:]:
            old.unlink()
    except OSError:
        pass


def _converted(value: Any, expected: Argument) -> tuple[bool, Any]:
    """``value`` as the compiled function takes it, or (False, None) when it is not exactly of that type."""
    if isinstance(expected, tuple):
        ok = (isinstance(value, np.ndarray) and value.ndim == expected[0] and value.dtype == expected[1]
              and value.flags.c_contiguous and value.flags.writeable)
        return ok, value
    if expected is bool:
        return (True, bool(value)) if isinstance(value, bool | np.bool_) else (False, None)
    if isinstance(value, bool | np.bool_):  # never an int or a float
        return False, None
    if expected is int:
        return (True, int(value)) if isinstance(value, int | np.integer) else (False, None)
    return (True, float(value)) if isinstance(value, float | np.floating) else (False, None)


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
    export = KERNELS[name].export(function)
    if len(args) != len(export.arguments):
        return False, None
    call_args = []
    for value, expected in zip(args, export.arguments, strict=True):
        ok, converted = _converted(value, expected)
        if not ok:
            return False, None
        call_args.append(converted)
    module = compiled(name)
    if module is None:
        return False, None
    return True, getattr(module, function)(*call_args)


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
    import importlib
    import shutil
    import tempfile
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    kernel = KERNELS[name]
    source = importlib.import_module(kernel.module)
    stem = _stem(path)
    work = Path(tempfile.mkdtemp(prefix=f"{stem}-", dir=path.parent))
    try:
        cc = CC(stem)  # type: ignore[no-untyped-call]  # numba.pycc is untyped
        cc.output_dir = str(work)
        for e in kernel.exports:
            cc.export(e.name, e.signature)(getattr(source, e.name).py_func)  # type: ignore[no-untyped-call]
        cc.compile()
        (built,) = work.glob(f"{stem}.*")
        os.replace(built, path)
    finally:
        shutil.rmtree(work, ignore_errors=True)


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
