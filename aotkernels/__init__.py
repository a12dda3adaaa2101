"""Numba kernels compiled ahead of time: the build, cache and call machinery both libraries use.

Why
    A numba kernel's JIT costs a process ~0.5 s before its first call (``import numba``,
    numba's CPU target, ``scipy.linalg`` which numba probes); the commands start a new
    process each time. A kernel compiled ahead of time by ``numba.pycc`` into an extension
    module needs only numpy at run time and loads in well under a millisecond.
What
    A library names its kernels (:class:`Kernel`: the ``@numba.njit`` source module, the
    files that key it, the exported functions with their exact argument types) in a
    ``_aot`` module of its own and asks this package for the compiled module
    (:func:`compiled`), for a call that declines when there is none or the arguments do
    not fit (:func:`call`), and builds it (:func:`build`). The same Python source is
    compiled by the same LLVM code generation without fast-math, for the generic CPU of
    the platform (or, for a kernel that asks, :attr:`Kernel.host_cpu`, for the building
    machine's CPU, its vector instructions kept): the same numbers as numba's JIT bit for
    bit (each library's tests hold its compiled kernels to their JIT). The compiled
    function's wrapper holds the GIL.
When
    Built on first use by a child process (``python -m <library>._aot NAME PATH``, a few
    seconds, about what the JIT's first compilation costs), then loaded by every later
    process. ``make install`` builds every kernel of both libraries.
Where and key
    ``<name>_<key>`` extension modules in a cache folder (:func:`cache_folder`). The key is
    the SHA-256 of the kernel's source files (whose constants numba freezes), of the
    library's ``_aot.py`` and of this module, of numba's and numpy's versions, of the
    interpreter's extension suffix (ABI and platform) and of the exported signatures, and
    for a host-CPU kernel of the CPU's instruction-set extensions (:func:`cpu_identity`):
    edited code, an upgraded numba or another CPU builds a new module, never reuses a stale
    one.
Fallback
    ``numba.pycc`` is pending deprecation (numba 0.57, still shipped in 0.68), and it needs
    setuptools and a C compiler. When the build fails (or ``$IASMON_AOT`` is
    ``0``/``off``, or no cache folder is writable) :func:`compiled` returns None,
    :func:`call` declines and the caller runs numba's JIT of the same source: a slower
    start, the same numbers. A failed build leaves ``<name>_<key>.failed`` (the builder's
    last output lines) so that later processes do not retry it; delete that file to retry.
    After a build only the :data:`KEEP` newest files of that kernel stay in the folder.

This package imports none of the project's packages (numpy and the standard library only;
numba only inside :func:`build`).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "BUILD_TIMEOUT_S",
    "F4",
    "F8",
    "F8_2D",
    "I1",
    "I4",
    "I8",
    "KEEP",
    "Argument",
    "Export",
    "Kernel",
    "build",
    "cache_folder",
    "call",
    "compiled",
    "converted",
    "cpu_identity",
    "key",
    "load",
    "module_file",
    "prune",
    "writable_folder",
]

_ENV = "IASMON_AOT"
#: The asking process's :func:`cpu_identity`, passed to the builder of a host-CPU kernel.
_CPU_ENV = "IASMON_AOT_CPU"
_OFF = frozenset({"0", "off", "false", "no"})
_THIS = Path(__file__).resolve()

#: An argument of an exported function: ``(ndim, dtype)`` of a C-contiguous, writeable array,
#: or ``float`` / ``int`` / ``bool`` for a scalar (float64, int64, boolean).
Argument = tuple[int, type[np.generic]] | type[float] | type[int] | type[bool]
_SCALARS: dict[type, str] = {float: "f8", int: "i8", bool: "b1"}
_DTYPES: dict[type[np.generic], str] = {np.float64: "f8", np.float32: "f4", np.int64: "i8", np.int32: "i4",
                                        np.int8: "i1"}
#: The dtype of each array argument's scalar type (an array's dtype compares with a dtype in
#: half the time it takes with a scalar type, which numpy converts at every comparison).
_DTYPE_OF: dict[type[np.generic], np.dtype[Any]] = {t: np.dtype(t) for t in _DTYPES}
F8 = (1, np.float64)
F4 = (1, np.float32)
I8 = (1, np.int64)
I4 = (1, np.int32)
I1 = (1, np.int8)
F8_2D = (2, np.float64)
#: Files of one kernel kept in the folder (those of older code are removed after a build).
KEEP = 4
#: Longest wall time of a build, s (the integrator's takes ~5 s on a quiet core).
BUILD_TIMEOUT_S = 600.0


def _numba_type(arg: Argument | None) -> str:
    if arg is None:
        return "void"
    if isinstance(arg, tuple):
        ndim, dtype = arg
        return f"{_DTYPES[dtype]}[{', '.join([':'] * (ndim - 1) + ['::1'])}]"
    return _SCALARS[arg]


@dataclass(frozen=True)
class Export:
    """One function of a kernel's module: its name in the module and its exact argument types.

    Parameters
    ----------
    name : str
        The name it is exported under (and called by).
    arguments : tuple
        :data:`Argument` of each parameter, in order.
    returns : Argument or None
        The result (None: nothing, the function writes into its arguments).
    source : str
        The ``@numba.njit`` function of the kernel's source module compiled under ``name``
        (default: ``name``; one source function may be exported once per argument types).
    """

    name: str
    arguments: tuple[Argument, ...]
    returns: Argument | None = None
    source: str = ""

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
        The module's prefix in the cache folder (``newmark``, ``encoder``, ``trigger``).
    module : str
        The source module (imported by the builder only).
    sources : tuple of str
        Files of the library's package that key the module: the source and the modules
        whose constants numba freezes into it (the library's ``_aot.py`` is added).
    exports : tuple of Export
        The functions compiled.
    host_cpu : bool
        Compile for the CPU of the building machine (its vector instructions: AVX2,
        AVX-512), as numba's JIT does, instead of the platform's generic CPU; the key then
        holds this CPU's instruction-set extensions (:func:`cpu_identity`), so that a cache
        folder copied to another CPU builds its own module instead of loading one that may
        use instructions it lacks (and a builder that sees another CPU than the process that
        asked for it refuses, :func:`build`). Only for kernels whose numbers do not depend on the
        instructions (no fast-math: LLVM neither reorders nor fuses floating-point
        operations; each library's tests hold the compiled copy to its JIT).
    """

    name: str
    module: str
    sources: tuple[str, ...]
    exports: tuple[Export, ...]
    host_cpu: bool = False

    def export(self, name: str) -> Export:
        """The export called ``name`` (KeyError when there is none)."""
        for e in self.exports:
            if e.name == name:
                return e
        raise KeyError(f"kernel {self.name!r} exports no {name!r}")


def writable_folder(folder: Path) -> bool:
    """Whether ``folder`` exists (created if missing) and this process may write and enter it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


def cache_folder(package_dir: Path, name: str, xdg_name: str) -> Path | None:
    """The first writable of ``$NUMBA_CACHE_DIR/<name>``, ``<package_dir>/__pycache__/<name>``
    and ``$XDG_CACHE_HOME/iasmon/<xdg_name>`` (``~/.cache``); None when none is.

    Parameters
    ----------
    package_dir : pathlib.Path
        The library's package folder.
    name : str
        Folder beside numba's cache (``"iasmon-tables"``, ``"iasmon-kernel"``).
    xdg_name : str
        Folder in the user's cache (``"tables"``, ``"kernel"``).

    Returns
    -------
    pathlib.Path or None
        Created if missing.
    """
    candidates = []
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    if numba_dir:
        candidates.append(Path(numba_dir) / name)
    candidates.append(package_dir / "__pycache__" / name)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates.append(Path(xdg) / "iasmon" / xdg_name)
    for folder in candidates:
        if writable_folder(folder):
            return folder
    return None


def cpu_identity() -> str:
    """The instruction-set extensions of this CPU, as a string for a key.

    numpy's runtime detection (``numpy._core._multiarray_umath.__cpu_features__``: SSE to
    AVX-512 and their subsets, FMA, F16C, BMI, ...; read at numpy's import, so free here),
    and on Linux the ``flags`` line of the first processor in ``/proc/cpuinfo``, which also
    names the extensions numpy does not test. Reading it costs ~0.1 ms; ``llvmlite``'s own
    host CPU query would cost an import of ~0.1 s in every process.
    """
    from numpy._core._multiarray_umath import __cpu_features__

    parts = [platform.machine(), ",".join(sorted(name for name, on in __cpu_features__.items() if on))]
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as info:
            for line in info:
                if line.startswith(("flags", "Features")):  # x86, arm64
                    parts.append(" ".join(sorted(line.split(":", 1)[1].split())))
                    break
    except OSError:
        pass
    return ";".join(parts)


def key(kernel: Kernel, package_dir: Path) -> str:
    """The key of ``kernel``'s compiled module (see the module's "Where and key").

    Raises
    ------
    ImportError
        numba is not installed.
    OSError
        A source file cannot be read.
    """
    h = hashlib.sha256(kernel.module.encode())
    for e in kernel.exports:
        h.update(f"{e.name}:{e.source or e.name}:{e.signature};".encode())
    for name in (*kernel.sources, "_aot.py"):
        h.update((package_dir / name).read_bytes())
    h.update(_THIS.read_bytes())
    spec = importlib.util.find_spec("numba")  # without importing it
    if spec is None or spec.origin is None:
        raise ImportError("numba is not installed")
    h.update((Path(spec.origin).parent / "_version.py").read_bytes())
    h.update(np.__version__.encode())
    h.update(importlib.machinery.EXTENSION_SUFFIXES[0].encode())
    if kernel.host_cpu:
        h.update(f"host-cpu:{cpu_identity()}".encode())
    return h.hexdigest()[:24]


def module_file(kernel: Kernel, package_dir: Path, folder: Path | None) -> Path | None:
    """Where ``kernel``'s compiled module lives in ``folder`` (built or not); None when it is off.

    Returns
    -------
    pathlib.Path or None
        ``<folder>/<name>_<key><extension suffix>``; None with ``$IASMON_AOT`` off,
        without a folder or without numba.
    """
    if os.environ.get(_ENV, "").strip().lower() in _OFF or folder is None:
        return None
    try:
        k = key(kernel, package_dir)
    except (ImportError, OSError):
        return None
    return folder / f"{kernel.name}_{k}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


def _stem(path: Path) -> str:
    return path.name.split(".")[0]


def load(path: Path) -> ModuleType | None:
    """The extension module at ``path``, or None when it cannot be loaded."""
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


def compiled(kernel: Kernel, path: Path | None, builder: str, root: Path) -> ModuleType | None:
    """``kernel``'s compiled module at ``path``, built first when missing; None when there is none.

    Parameters
    ----------
    kernel : Kernel
    path : pathlib.Path or None
        :func:`module_file` (None: off).
    builder : str
        The library's ``_aot`` module, run as ``python -m <builder> NAME PATH`` to build.
    root : pathlib.Path
        The folder that holds the library's package (put on the builder's ``PYTHONPATH``).
    """
    if path is None:
        return None
    failed = path.parent / f"{_stem(path)}.failed"
    if not path.is_file():
        if failed.is_file():
            return None
        import subprocess  # here, not at the top: a process that loads a built module never needs it

        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(_THIS.parent.parent),
                                                             *filter(None, [os.environ.get("PYTHONPATH")])])}
        if kernel.host_cpu:
            env[_CPU_ENV] = cpu_identity()
        command = [sys.executable, "-m", builder, kernel.name, str(path)]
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
        prune(path.parent, kernel.name)
    return load(path)


def prune(folder: Path, name: str) -> None:
    """Remove all but the :data:`KEEP` most recently written modules (and failure markers) of kernel ``name``."""
    try:
        files = sorted((f for f in folder.glob(f"{name}_*") if f.is_file()), key=lambda f: f.stat().st_mtime_ns,
                       reverse=True)
        for old in files[KEEP:]:
            old.unlink()
    except OSError:
        pass


def converted(value: Any, expected: Argument) -> tuple[bool, Any]:
    """``value`` as the compiled function takes it, or (False, None) when it is not exactly of that type."""
    if isinstance(expected, tuple):
        if not (isinstance(value, np.ndarray) and value.ndim == expected[0]
                and value.dtype == _DTYPE_OF[expected[1]]):
            return False, None
        flags = value.flags  # a new flags object at each attribute access: one
        return (True, value) if flags.c_contiguous and flags.writeable else (False, None)
    if expected is bool:
        return (True, bool(value)) if isinstance(value, bool | np.bool_) else (False, None)
    if isinstance(value, bool | np.bool_):  # never an int or a float
        return False, None
    if expected is int:
        return (True, int(value)) if isinstance(value, int | np.integer) else (False, None)
    return (True, float(value)) if isinstance(value, float | np.floating) else (False, None)


def call(export: Export, load: Callable[[], ModuleType | None], args: Sequence[Any]) -> tuple[bool, Any]:
    """Call ``export`` of the compiled module ``load`` gives when there is one and the arguments fit it.

    ``load`` (a library's :func:`compiled`, which builds a missing module) is called only once the
    arguments fit, so that arguments the compiled function would decline never cost a build.

    Returns
    -------
    (bool, object)
        (True, the result) when the compiled function ran; (False, None), with nothing
        written, when there is no module or an argument is not exactly of the type it was
        compiled for (an array of another dtype, rank or layout, read-only; an int for a
        float): the caller then runs the JIT, which gives the same numbers.
    """
    if len(args) != len(export.arguments):
        return False, None
    call_args = []
    for value, expected in zip(args, export.arguments, strict=True):
        ok, value_as = converted(value, expected)
        if not ok:
            return False, None
        call_args.append(value_as)
    module = load()
    if module is None:
        return False, None
    return True, getattr(module, export.name)(*call_args)


def build(kernel: Kernel, path: Path) -> None:
    """Compile ``kernel`` ahead of time into the module ``path``.

    Written under a temporary name and renamed into place, so that a process racing this
    one loads either no module or a whole one.

    Raises
    ------
    RuntimeError
        A host-CPU kernel whose asking process (``$IASMON_AOT_CPU``) saw another CPU than
        this one: under an emulator that hides extensions from the process it runs (valgrind
        has no AVX-512) the builder, a child it does not trace, would compile for the real
        CPU, and the module keyed for the emulated one would use instructions it lacks. The
        failure is recorded (``.failed``) and the caller takes its fallback.
    """
    expected = os.environ.get(_CPU_ENV)
    if kernel.host_cpu and expected is not None and expected != cpu_identity():
        raise RuntimeError(f"kernel {kernel.name!r} is built for the CPU it runs on, and the process that "
                           "asked for it sees another (an emulator?): not built")
    import importlib
    import shutil
    import tempfile
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    source = importlib.import_module(kernel.module)
    stem = _stem(path)
    work = Path(tempfile.mkdtemp(prefix=f"{stem}-", dir=path.parent))
    try:
        cc = CC(stem)  # type: ignore[no-untyped-call]  # numba.pycc is untyped
        cc.output_dir = str(work)
        if kernel.host_cpu:
            cc.target_cpu = "host"  # LLVM's name of the building CPU (e.g. znver5), its extensions
        for e in kernel.exports:
            function = getattr(source, e.source or e.name).py_func
            cc.export(e.name, e.signature)(function)  # type: ignore[no-untyped-call]
        cc.compile()
        (built,) = work.glob(f"{stem}.*")
        os.replace(built, path)
    finally:
        shutil.rmtree(work, ignore_errors=True)
