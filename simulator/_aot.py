"""Ahead-of-time compiled copy of the Newmark kernel: one run without numba's start-up.

Why
    ``iasmon simulate --duration-s 22`` spent ~0.5 s of its ~0.9 s on numba
    before the first step: ``import numba`` (~0.18 s), then the first dispatch
    of the cached kernel, which initialises numba's whole CPU target (~0.12 s)
    and with it ``scipy.linalg`` (~0.2 s; ``numba.np.arraymath`` probes scipy's
    BLAS when it is imported). The 22 simulated seconds themselves take ~0.07 s.
What
    :func:`simulator._kernel.integrate_kernel`, the same Python source as the
    JIT's, compiled by numba's ahead-of-time compiler (``numba.pycc``) into an
    extension module that needs only numpy at run time. The same LLVM code
    generation without fast-math, for the generic CPU of the platform: the
    same numbers as the JIT bit for bit (``tests/simulator/test_newmark.py``).
    Its Python wrapper holds the GIL, so :mod:`simulator.newmark` uses it only
    for a run in the calling thread (one run, no progress callback).
When
    Built on first use by a child process (``python -m simulator._aot``,
    ~5 s, about what the JIT's first compilation of the kernel costs), then
    loaded in well under a millisecond by every later process.
Where and key
    ``newmark_<key>`` extension modules in the ``iasmon-kernel`` folder beside
    the table cache (:func:`simulator._tables.cache_folder`). The key is the
    SHA-256 of the kernel's source files (:data:`SOURCES`, whose constants it
    freezes), of numba's and numpy's versions, of the interpreter's extension
    suffix (ABI and platform) and of the exported signature: edited code or an
    upgraded numba builds a new module, never reuses a stale one.
Fallback
    ``numba.pycc`` is pending deprecation (numba 0.57, still shipped in 0.68),
    and it needs setuptools and a C compiler. When the build fails (or
    ``$IASMON_AOT`` is ``0``/``off``, or no cache folder is writable)
    :func:`kernel` returns None and the caller runs numba's JIT kernel: a
    slower start, the same numbers. A failed build leaves ``newmark_<key>.failed``
    (the builder's last output lines) so that later processes do not retry it;
    delete that file to retry. After a build only the :data:`KEEP` newest
    files of the folder stay (the modules of edited code are removed).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from simulator._tables import cache_folder

__all__ = ["SIGNATURE", "SOURCES", "build", "kernel", "module_path", "run_single"]

_ENV = "IASMON_AOT"
_OFF = frozenset({"0", "off", "false", "no"})
_PACKAGE_DIR = Path(__file__).resolve().parent
#: The kernel's source, the modules whose constants numba freezes into it, and this builder.
SOURCES = ("_kernel.py", "_kernel_layout.py", "assembly.py", "_aot.py")
#: numba signature of :func:`simulator._kernel.integrate_kernel` for one run: ``s``, the
#: two torque tables, mesh, load orders and amplitudes, breathing (float64, C order); dt;
#: n_steps, n_skip; x0, v0; out_x, out_v (2-D); out_open, out_mesh (int8); progress (int64).
SIGNATURE = ("void(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8, i8, i8, f8[::1], f8[::1],"
             " f8[:, ::1], f8[:, ::1], i1[::1], i1[::1], i8[::1])")
#: (ndim, dtype) of each array argument of :data:`SIGNATURE` for one run, None for the scalars.
_ARGUMENTS: tuple[tuple[int, type[np.generic]] | None, ...] = (
    *((1, np.float64),) * 7, None, None, None, (1, np.float64), (1, np.float64),
    (2, np.float64), (2, np.float64), (1, np.int8), (1, np.int8), (1, np.int64),
)
#: Compiled modules kept in the folder (those of older code are removed after a build).
KEEP = 4
#: Longest wall time of a build, s (it takes ~5 s on a quiet core).
BUILD_TIMEOUT_S = 600.0


def _key() -> str:
    h = hashlib.sha256(SIGNATURE.encode())
    for name in SOURCES:
        h.update((_PACKAGE_DIR / name).read_bytes())
    spec = importlib.util.find_spec("numba")  # without importing it
    if spec is None or spec.origin is None:
        raise ImportError("numba is not installed")
    h.update((Path(spec.origin).parent / "_version.py").read_bytes())
    h.update(np.__version__.encode())
    h.update(importlib.machinery.EXTENSION_SUFFIXES[0].encode())
    return h.hexdigest()[:24]


def module_path() -> Path | None:
    """Where the compiled kernel of this code lives (built or not); None when it is off.

    Returns
    -------
    pathlib.Path or None
        ``<folder>/newmark_<key><extension suffix>``; None with ``$IASMON_AOT``
        off, without a writable cache folder or without numba.
    """
    if os.environ.get(_ENV, "").strip().lower() in _OFF:
        return None
    folder = cache_folder("iasmon-kernel", "kernel")
    if folder is None:
        return None
    try:
        key = _key()
    except (ImportError, OSError):
        return None
    return folder / f"newmark_{key}{importlib.machinery.EXTENSION_SUFFIXES[0]}"


def _load(path: Path) -> Callable[..., None] | None:
    name = path.name.split(".")[0]
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError:
        return None
    fn: Callable[..., None] = module.integrate_kernel
    return fn


@cache
def kernel() -> Callable[..., None] | None:
    """The compiled :func:`simulator._kernel.integrate_kernel` for one run, built on first use.

    Returns
    -------
    callable or None
        Takes the arguments of :data:`SIGNATURE` (exactly those types; see
        :func:`run_single`); None when no compiled kernel can be had (see the
        module's "Fallback").
    """
    path = module_path()
    if path is None:
        return None
    failed = path.parent / f"{path.name.split('.')[0]}.failed"
    if not path.is_file():
        if failed.is_file():
            return None
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(_PACKAGE_DIR.parent),
                                                             *filter(None, [os.environ.get("PYTHONPATH")])])}
        command = [sys.executable, "-m", "simulator._aot", str(path)]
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
        _prune(path.parent)
    return _load(path)


def _prune(folder: Path) -> None:
    """Remove all but the :data:`KEEP` most recently written modules (and failure markers)."""
    try:
        files = sorted((f for f in folder.glob("newmark_*") if f.is_file()), key=lambda f: f.stat().st_mtime_ns,
                       reverse=True)
        for old in files[KEEP:]:
            old.unlink()
    except OSError:
        pass


def run_single(args: Sequence[Any]) -> bool:
    """Integrate run 0 of the kernel's stacked arguments with the compiled kernel.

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
    call: list[Any] = []
    for value, expected in zip(args, _ARGUMENTS, strict=True):
        if expected is None:
            call.append(value)
            continue
        row = value[0] if isinstance(value, np.ndarray) and value.ndim == expected[0] + 1 else None
        if row is None or row.dtype != expected[1] or not row.flags.c_contiguous or not row.flags.writeable:
            return False
        call.append(row)
    dt, n_steps, n_skip = call[7:10]
    if not isinstance(dt, float | np.floating) or not all(isinstance(n, int | np.integer) for n in (n_steps, n_skip)):
        return False
    compiled = kernel()
    if compiled is None:
        return False
    call[7:10] = float(dt), int(n_steps), int(n_skip)
    compiled(*call)
    return True


def build(path: Path) -> None:
    """Compile :func:`simulator._kernel.integrate_kernel` ahead of time into the module ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The extension module to write (:func:`module_path`); written under a
        temporary name and renamed into place, so that a process racing this
        one loads either no module or a whole one.
    """
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    from simulator import _kernel

    name = path.name.split(".")[0]
    work = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=path.parent))
    try:
        cc = CC(name)  # type: ignore[no-untyped-call]  # numba.pycc is untyped
        cc.output_dir = str(work)
        cc.export("integrate_kernel", SIGNATURE)(_kernel.integrate_kernel.py_func)  # type: ignore[no-untyped-call]
        cc.compile()
        (built,) = work.glob(f"{name}.*")
        os.replace(built, path)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    build(Path(sys.argv[1]))
