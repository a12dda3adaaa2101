"""The raw trace store: files named by their SHA-256, written atomically.

An upload's hash is computed while it streams in (:class:`PendingTrace`); its bytes stay in
memory — up to :data:`SPOOL_BYTES` for the in-flight uploads of the process together, beyond
which they go to a temporary file inside the store (same filesystem) as they arrive — and are
written to that file only once the upload is known to be new (:meth:`PendingTrace.to_file`),
and flushed to disk only when it is placed, its pages then released from the page cache: an
upload answered from its hash alone (the same bytes sent again) writes nothing.
:meth:`TraceStore.placed` moves it into place and undoes that if the enclosed database
transaction fails, so a failure leaves neither a recording row without its file nor a new
file that a row reports. A crash between the rename and the commit can leave an unreported
file; a re-upload reuses it, the ``store-audit`` job lists it, and
:meth:`TraceStore.sweep_orphans` (run at start) removes it once it is older than a
grace period. Write failures of the store (a full or read-only filesystem) raise
:class:`~service.errors.InsufficientStorage` (507) naming no path.

Layout: ``<root>/ab/cd/abcd…`` (the full hex digest), ``<root>/tmp/`` for uploads
in flight. Client file names never reach a path.

Several processes (``iasmon serve --workers N``, hosts on one shared directory) may use
one store: the placement lock is a ``flock`` of the store's directory as well as a
thread lock, and the start-up clean-up removes only in-flight files older than
the orphan grace period (another process may be writing a younger one).
:class:`TraceStorage` is the interface the service uses, so that another store (an
S3-compatible bucket, see ``docs/deployment.md``) could replace this one.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Literal, Protocol, runtime_checkable

from service.errors import InsufficientStorage, OutcomeUnknown

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["SPOOL_BYTES", "PendingTrace", "SpoolBudget", "TraceStorage", "TraceStore", "file_sha256",
           "storage_error"]

#: Bytes the in-flight uploads of one process may hold in memory together before their files are
#: written (a 40 s, 102.4 kHz float32 trace is 16 MB): beyond it an upload writes as it arrives.
SPOOL_BYTES = 128 * 2**20

_HEX = frozenset("0123456789abcdef")
_FULL = frozenset({errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)})


def file_sha256(path: str | os.PathLike[str]) -> str:
    """The SHA-256 (hex) of the file at ``path``, the name the store keeps such bytes under."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def storage_error(exc: OSError) -> InsufficientStorage:
    """The 507 problem for a failed write to the store (no path in the message)."""
    if exc.errno in _FULL:
        return InsufficientStorage(
            "the trace store is full; the upload was not kept", code="storage-full"
        )
    reason = os.strerror(exc.errno) if exc.errno else exc.__class__.__name__
    return InsufficientStorage(
        f"the trace store cannot be written ({reason}); the upload was not kept",
        code="storage-unavailable",
    )


@contextmanager
def _store_writes() -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        raise storage_error(exc) from exc


class SpoolBudget:
    """The memory the in-flight uploads of a process may hold before their files are written, bytes.

    Parameters
    ----------
    limit_bytes : int
        Bytes held at most, by all uploads together (0: every upload writes as it arrives).
    """

    def __init__(self, limit_bytes: int):
        self.limit_bytes = int(limit_bytes)
        self.held_bytes = 0
        self._lock = threading.Lock()

    def take(self, n: int) -> bool:
        """Hold ``n`` more bytes if the budget has room; False (and nothing held) if not."""
        with self._lock:
            if self.held_bytes + n > self.limit_bytes:
                return False
            self.held_bytes += n
            return True

    def give(self, n: int) -> None:
        """Return ``n`` bytes taken with :meth:`take`."""
        with self._lock:
            self.held_bytes -= n


class PendingTrace:
    """An upload being received: hashed as it goes, held in memory or written to a temporary file.

    Its bytes are held (the chunks themselves, no copy) while ``spool`` has room, else written to
    the file as they arrive; :meth:`to_file` writes what is held once the upload is known to be
    new. The temporary file exists from the start (a store that cannot create one refuses the
    upload before its body is read).

    Attributes
    ----------
    path : pathlib.Path
        The temporary file.
    size_bytes : int
        Bytes received so far.
    """

    def __init__(self, directory: Path, spool: SpoolBudget | None = None):
        with _store_writes():
            fd, name = tempfile.mkstemp(dir=directory, prefix="upload-", suffix=".part")
        self.path = Path(name)
        self._file = os.fdopen(fd, "wb")
        self._hash = hashlib.sha256()
        self.size_bytes = 0
        self._digest: str | None = None
        self._spool = spool
        self._held: list[bytes | memoryview] = []
        self._held_bytes = 0
        self._on_disk = False  # bytes went to the file: every later chunk follows them there

    def write(self, chunks: Iterable[bytes | memoryview]) -> None:
        """Add ``chunks`` (bytes-like that do not change after: views of the received body need no copy)
        to the hash, and hold them or append them to the file (507 if the store cannot take them)."""
        chunks = list(chunks)
        n = 0
        for chunk in chunks:
            self._hash.update(chunk)
            n += len(chunk)
        self.size_bytes += n
        if not self._on_disk and self._spool is not None and self._spool.take(n):
            self._held.extend(chunks)
            self._held_bytes += n
            return
        self._spill()
        with _store_writes():
            for chunk in chunks:
                self._file.write(chunk)

    def _spill(self) -> None:
        """Write the bytes held in memory to the file and return their room to the spool."""
        self._on_disk = True
        if not self._held:
            return
        try:
            with _store_writes():
                for chunk in self._held:
                    self._file.write(chunk)
        finally:
            self._release()

    def _release(self) -> None:
        if self._spool is not None and self._held_bytes:
            self._spool.give(self._held_bytes)
        self._held, self._held_bytes = [], 0

    def finish(self) -> str:
        """The SHA-256 hex digest of the bytes received (no more may be written after).

        Nothing is written here: an upload answered from its hash (the same bytes sent again)
        never writes its bytes or waits for the disk; :meth:`to_file` writes them.
        """
        if self._digest is None:
            self._digest = self._hash.hexdigest()
        return self._digest

    def to_file(self) -> Path:
        """Write the bytes held in memory to the temporary file and hand it to the operating system:
        from here on the file reads whole by its :attr:`path` (returned); 507 if the store cannot take it."""
        self.finish()
        if not self._file.closed:
            self._spill()
            with _store_writes():
                self._file.flush()
        return self.path

    def persist(self) -> None:
        """Write the file (:meth:`to_file`), flush it to disk (``fsync``), release its pages from the page
        cache and close it; 507 if the store cannot take it.

        An archived trace is written once and read rarely (a re-analysis): its clean pages go back to
        the kernel, as PostgreSQL does with a WAL segment it will not read again, rather than 16 MB per
        upload crowding the database's pages out of the cache. The next upload's bytes then reuse
        those pages: on a virtual machine that hands free memory back to its host, pages never
        touched before cost ~3.5 ms per MB to fault in (docs/deployment.md).
        """
        self.to_file()
        if not self._file.closed:
            with _store_writes():
                fd = self._file.fileno()
                os.fsync(fd)
                # advice only: not on macOS, and a filesystem that refuses it keeps the pages cached
                if hasattr(os, "posix_fadvise"):
                    with contextlib.suppress(OSError):
                        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
                self._file.close()

    @property
    def sha256(self) -> str:
        """The digest (after :meth:`finish`)."""
        if self._digest is None:
            raise RuntimeError("PendingTrace.finish() has not been called")
        return self._digest

    def discard(self) -> None:
        """Drop the bytes held, close and delete the temporary file if it is still there."""
        self._release()
        if not self._file.closed:
            try:
                self._file.close()
            except OSError:  # a full disk refuses the last flush: the file goes anyway
                pass
        self.path.unlink(missing_ok=True)


@runtime_checkable
class TraceStorage(Protocol):
    """What the service needs of a trace store (:class:`TraceStore` is the filesystem one).

    An object store would keep :meth:`new_upload` local (the upload is hashed as it
    streams), upload the finished file under its digest in :meth:`placed` (delete it
    again if the block raises and the object is new), and give readers a local copy
    in :meth:`path_for` (a cache directory); :meth:`exclusive` would become a lock
    the processes share (the database's advisory lock).
    """

    def clean_tmp(self, min_age_s: float = 0.0) -> int: ...
    def path_for(self, sha256: str) -> Path: ...
    def exists(self, sha256: str) -> bool: ...
    def new_upload(self) -> PendingTrace: ...
    def placed(self, pending: PendingTrace) -> contextlib.AbstractContextManager[Path]: ...
    def health(self, min_free_bytes: int = 0) -> Literal["ok", "full", "unavailable"]: ...
    def sweep_orphans(
        self, referenced: Callable[[list[str]], set[str]], *, grace_s: float, now: float | None = None
    ) -> list[str]: ...
    def exclusive(self) -> contextlib.AbstractContextManager[None]: ...
    def remove(self, sha256: str) -> bool: ...
    def iter_digests(self) -> Iterator[str]: ...


class _PlacementLock:
    """A thread lock plus an exclusive ``flock`` of the directory ``path``: one holder
    across the threads of this process and every process using the same store."""

    def __init__(self, path: Path):
        self.path = path
        self._thread_lock = threading.Lock()

    @contextmanager
    def held(self) -> Iterator[None]:
        with self._thread_lock:
            if fcntl is None:  # pragma: no cover - not POSIX: one process only
                yield
                return
            with _store_writes():
                fd = os.open(self.path, os.O_RDONLY)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
                yield
            finally:
                os.close(fd)  # closing releases the flock


class TraceStore:
    """Content-addressed store of raw trace files under ``root``.

    Parameters
    ----------
    root : pathlib.Path
        Directory of the store; created if missing.
    spool_bytes : int
        Bytes the in-flight uploads may hold in memory together (:class:`SpoolBudget`).
    """

    def __init__(self, root: Path, spool_bytes: int = SPOOL_BYTES):
        self.root = Path(root)
        self.spool = SpoolBudget(spool_bytes)
        self.tmp_dir = self.root / "tmp"
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        # Serialises "rename + commit" so that one request's undo can never remove a
        # file another request has just committed a row for, in this or another process.
        self._lock = _PlacementLock(self.root)

    def clean_tmp(self, min_age_s: float = 0.0) -> int:
        """Delete uploads left in flight by a dead process; returns how many.

        Parameters
        ----------
        min_age_s : float
            Only files not modified for this long, s, are removed: another process on
            the same store may be writing a younger one (0: every file, when no
            upload can be in progress).
        """
        n = 0
        now = time.time()
        for path in self.tmp_dir.glob("upload-*.part"):
            try:
                if now - path.stat().st_mtime < min_age_s:
                    continue
            except FileNotFoundError:
                continue
            path.unlink(missing_ok=True)
            n += 1
        return n

    def path_for(self, sha256: str) -> Path:
        """Where the file of digest ``sha256`` lives."""
        if len(sha256) != 64 or not set(sha256) <= _HEX:
            raise ValueError(f"not a SHA-256 hex digest: {sha256!r}")
        return self.root / sha256[:2] / sha256[2:4] / sha256

    def exists(self, sha256: str) -> bool:
        """True if the file of ``sha256`` is in the store."""
        return self.path_for(sha256).is_file()

    def new_upload(self) -> PendingTrace:
        """Start an incoming upload (its temporary file; its bytes held within the store's spool)."""
        return PendingTrace(self.tmp_dir, self.spool)

    @contextmanager
    def placed(self, pending: PendingTrace) -> Iterator[Path]:
        """Move ``pending`` into place for the duration of a transaction.

        Use as ``with store.placed(p) as path: with session.begin(): ...``: if the
        block raises, a file this call created is removed again; an identical file
        already in the store is left alone — and so is a new file when the block raises
        :class:`~service.errors.OutcomeUnknown` (the commit may have happened). The temporary
        file is always gone after.
        """
        digest = pending.finish()
        final = self.path_for(digest)
        try:
            if not final.is_file():  # on disk before the lock: the fsync holds up no other upload
                pending.persist()
        except BaseException:
            pending.discard()
            raise
        with self._lock.held():
            created = False
            try:
                if final.is_file():
                    pending.discard()
                    # A reused file is fresh again: the orphan sweep keeps its grace period.
                    with _store_writes():
                        os.utime(final)
                else:
                    pending.persist()  # a no-op unless the file went since the look before the lock
                    with _store_writes():
                        final.parent.mkdir(parents=True, exist_ok=True)
                        os.replace(pending.path, final)
                    created = True
                yield final
            except BaseException as exc:
                if created and not isinstance(exc, OutcomeUnknown):
                    final.unlink(missing_ok=True)
                raise
            finally:
                pending.discard()

    def health(self, min_free_bytes: int = 0) -> Literal["ok", "full", "unavailable"]:
        """``ok`` if the store is writable with ``min_free_bytes`` free, else ``full``/``unavailable``."""
        try:
            if not (self.tmp_dir.is_dir() and os.access(self.tmp_dir, os.W_OK | os.X_OK)):
                return "unavailable"
            free = shutil.disk_usage(self.tmp_dir).free
        except OSError:
            return "unavailable"
        return "full" if free < min_free_bytes else "ok"

    def sweep_orphans(
        self,
        referenced: Callable[[list[str]], set[str]],
        *,
        grace_s: float,
        now: float | None = None,
    ) -> list[str]:
        """Remove store files no recording refers to, once older than ``grace_s``.

        Such a file is left by a crash between the rename and the commit of an
        upload. Only files whose modification time is ``grace_s`` old are
        candidates (an upload in flight in another process renames its file
        moments before it commits, and a reuse refreshes the time); each is
        checked against the database (``referenced``: the subset of the given
        digests some recording refers to) and its age re-checked just before it
        is removed.

        Parameters
        ----------
        referenced : callable
            Digests → the subset that rows refer to.
        grace_s : float
            Minimum age of a removed file, s.
        now : float, optional
            Current time (``time.time()``), for tests.

        Returns
        -------
        list of str
            The digests removed.
        """
        t = time.time() if now is None else now

        def old(path: Path) -> bool:
            try:
                return t - path.stat().st_mtime >= grace_s
            except FileNotFoundError:
                return False

        candidates = [d for d in self.iter_digests() if old(self.path_for(d))]
        if not candidates:
            return []
        removed = []
        with self._lock.held():
            keep = referenced(candidates)
            for digest in candidates:
                path = self.path_for(digest)
                if digest in keep or not old(path):
                    continue
                path.unlink(missing_ok=True)
                removed.append(digest)
        return removed
    @contextmanager
    def exclusive(self) -> Iterator[None]:
        """Hold the store's placement lock: no upload places or undoes a file meanwhile.

        A deletion commits and removes a file inside it, so an upload of the same bytes
        either committed before (and the file stays) or places the file anew after.
        """
        with self._lock.held():
            yield

    def remove(self, sha256: str) -> bool:
        """Remove the file of ``sha256``; False if it was not there."""
        try:
            self.path_for(sha256).unlink()
        except FileNotFoundError:
            return False
        return True

    def iter_digests(self) -> Iterator[str]:
        """Every digest stored (temporary files excluded)."""
        for path in self.root.glob("??/??/*"):
            if path.is_file() and len(path.name) == 64 and set(path.name) <= _HEX:
                yield path.name
