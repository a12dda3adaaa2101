"""On-disk cache of the simulator's precomputed tables (mesh stiffness, cylinder pressure).

The tables cost more to build (adaptive quadrature, an ODE solve: 70-130 ms
each, plus the import of :mod:`scipy.integrate`) than a short simulation
costs to integrate, and every new process used to rebuild them. They are
stored as NPZ files beside numba's compiled-kernel cache and read back
bit for bit (float64 round-trips NPZ exactly).

Where
    ``$IASMON_TABLE_CACHE`` if set (``0``, ``off`` or an empty value turn
    the cache off); else ``$NUMBA_CACHE_DIR/iasmon-tables``; else the
    ``__pycache__/iasmon-tables`` folder of this package, where numba keeps
    the kernel; else (read-only install) ``$XDG_CACHE_HOME/iasmon/tables``
    (``~/.cache``). No writable folder means no cache, never an error.
Key
    The SHA-256 of the table's kind, the ``repr`` of its inputs (floats
    print exactly) and the bytes of every source file of this package, so
    that changed parameters *or* changed code never read a stale table (a
    table depends on more modules than the one that builds it; a change
    anywhere in the package costs one rebuild, ~0.2 s).
Safety
    Files are written to a temporary name and renamed into place (parallel
    processes may race; the last rename wins with identical content). A file
    that cannot be read, or lacks an array, is rebuilt and rewritten. Each
    write keeps the :data:`KEEP_PER_KIND` newest files of its kind and removes
    the rest (tables of edited code or of old parameter sets).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import aotkernels

__all__ = ["cache_dir", "cache_folder", "cached_tables", "package_sources", "table_key"]

_ENV = "IASMON_TABLE_CACHE"
_OFF = frozenset({"", "0", "off", "false", "no"})
_PACKAGE_DIR = Path(__file__).resolve().parent
#: Files kept per kind of table; older ones are removed when a new one is written.
KEEP_PER_KIND = 32
#: Source hashes per file, read once per process.
_SOURCE_DIGESTS: dict[Path, bytes] = {}


def cache_dir() -> Path | None:
    """The folder the tables are cached in, or None when caching is off or impossible.

    Returns
    -------
    pathlib.Path or None
        See the module docstring for the order of the candidates.
    """
    env = os.environ.get(_ENV)
    if env is not None:
        if env.strip().lower() in _OFF:
            return None
        folder = Path(env).expanduser()
        return folder if aotkernels.writable_folder(folder) else None
    return cache_folder("iasmon-tables", "tables")


def cache_folder(name: str, xdg_name: str) -> Path | None:
    """:func:`aotkernels.cache_folder` for this package: folder ``name`` beside numba's cache or in
    this package's ``__pycache__``, else ``xdg_name`` in the user's cache; None when none is writable."""
    return aotkernels.cache_folder(_PACKAGE_DIR, name, xdg_name)


def _source_digest(path: Path) -> bytes:
    digest = _SOURCE_DIGESTS.get(path)
    if digest is None:
        digest = _SOURCE_DIGESTS[path] = hashlib.sha256(path.read_bytes()).digest()
    return digest


def package_sources() -> list[Path]:
    """Every Python source file of the simulator package, sorted: the code a table may depend on."""
    return sorted(_PACKAGE_DIR.glob("*.py"))


def table_key(kind: str, inputs: object, sources: Iterable[str | os.PathLike[str]] | None = None) -> str:
    """Hex key of a table: its kind, its inputs and the code that computes it.

    Parameters
    ----------
    kind : str
        Name of the table (``"mesh"``, ``"pressure"``), also the file's prefix.
    inputs : object
        Everything the table depends on, as plain Python values whose ``repr``
        is deterministic (tuples of floats, ints, strings, None).
    sources : iterable of path, optional
        Source files of the code that builds the table; default
        :func:`package_sources`.

    Returns
    -------
    str
        40 hex digits.
    """
    h = hashlib.sha256()
    h.update(kind.encode())
    h.update(repr(inputs).encode())
    for src in package_sources() if sources is None else sources:
        h.update(_source_digest(Path(src).resolve()))
    return h.hexdigest()[:40]


def _load(path: Path) -> dict[str, NDArray[np.generic]] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {str(name): data[str(name)] for name in data["__names__"]}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None


def _store(path: Path, arrays: Mapping[str, NDArray[np.generic]]) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".tmp", dir=path.parent)
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass


def cached_tables(
    kind: str,
    inputs: object,
    build: Callable[[], Mapping[str, NDArray[np.generic]]],
    *,
    sources: Iterable[str | os.PathLike[str]] | None = None,
) -> dict[str, NDArray[np.generic]]:
    """The arrays ``build()`` returns, read from the cache when they were built before.

    Parameters
    ----------
    kind, inputs
        The table's key (see :func:`table_key`).
    build : callable
        Computes the arrays (a mapping of name to ndarray) on a cache miss.
    sources : iterable of path, optional
        The code the key covers; default every module of this package.

    Returns
    -------
    dict of str to ndarray
        Bit-identical to what ``build()`` returned when the file was written.
    """
    folder = cache_dir()
    if folder is None:
        return dict(build())
    path = folder / f"{kind}-{table_key(kind, inputs, sources)}.npz"
    if path.is_file():
        found = _load(path)
        if found is not None:
            return found
    arrays = {name: np.asarray(value) for name, value in build().items()}
    _store(path, {**arrays, "__names__": np.array(sorted(arrays))})
    _prune(folder, kind)
    return arrays


def _prune(folder: Path, kind: str) -> None:
    """Remove all but the :data:`KEEP_PER_KIND` most recently written tables of ``kind``."""
    try:
        files = sorted(folder.glob(f"{kind}-*.npz"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
        for old in files[KEEP_PER_KIND:]:
            old.unlink()
    except OSError:
        pass
