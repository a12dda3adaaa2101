"""The SHA-256 of each file ``iasmon upload`` has hashed, kept by the file's identity: a re-sent file is not read.

A file the service holds already is answered from its digest alone (``Content-Digest`` with
``Expect: 100-continue``, :mod:`service.cli.upload`), so what a re-send costs the client is the
file's hash: 11-16 ms for a 40 s, 102.4 kHz trace (16 MB) on the machines here, a whole read of
the file from disk when it is not in the page cache. This cache makes that a ``stat``, as the
files caches of backup and sync tools do (borg's, git's index): a digest is taken from it only
when the file's device, inode, size, modification and status-change times (ns) are those it had
while it was hashed.

Why these hold. Any write to a file moves its status-change time (``st_ctime``), which no
program can set (``touch``, ``cp -p`` and ``rsync -t`` set the modification time only). A time
is only as fine as its file system's clock, though (ext4 ticks every few ms, FAT every 2 s), and
a write in the same tick as the hash would leave both times as they were: a digest is kept only
when its hash began :data:`RACY_MARGIN_S` after the file's last change (git's "racy" rule),
and only when the file's identity did not change while it was read. The service checks the
bytes of a new upload against the declared digest (``digest-mismatch``): a stale digest of bytes
it does not hold is refused, and the client then forgets it and hashes the file (see
:func:`service.cli.upload.send_trace`).

One small JSON file per hashed path, in :func:`default_folder`, written whole and renamed into
place (processes uploading at once never read half an entry); the oldest beyond
:data:`MAX_ENTRIES` are removed. The cache is an aid, never a cause of failure: an entry that
cannot be read or written is a miss, and the file is hashed.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ENV", "MAX_ENTRIES", "RACY_MARGIN_S", "DigestCache", "default_folder"]

#: The variable that names the cache folder (``off`` for none).
ENV = "IASMON_DIGEST_CACHE"
#: A digest is kept only when its hash began this long after the file's last change, s: the
#: coarsest file-system clock in use (FAT's 2 s), so that no write since can have kept the times.
RACY_MARGIN_S = 2.0
#: Entries kept; beyond them the oldest are removed when one is added.
MAX_ENTRIES = 10_000
_OFF = frozenset({"0", "off", "false", "no"})


def default_folder() -> Path | None:
    """``$IASMON_DIGEST_CACHE``, else ``$XDG_CACHE_HOME/iasmon/upload-digests`` (``~/.cache``); None when
    the variable says ``off``."""
    named = os.environ.get(ENV)
    if named is not None:
        return None if named.strip().lower() in _OFF else Path(named)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(xdg) / "iasmon" / "upload-digests"


def _identity(st: os.stat_result) -> list[int]:
    """What must not have changed for a digest to still be the file's."""
    return [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns]


@dataclass(frozen=True)
class DigestCache:
    """The digests of files hashed by this user's uploads, in ``folder`` (created on first write)."""

    folder: Path

    def _entry(self, real: str) -> Path:
        return self.folder / (hashlib.sha256(os.fsencode(real)).hexdigest()[:40] + ".json")

    def sha256(self, path: Path, *, rehash: bool = False) -> tuple[str, bool]:
        """The SHA-256 (hex) of the file ``path`` and whether it came from the cache (else it was hashed now,
        as it always is with ``rehash``; the digest is then kept where it may be).

        Raises
        ------
        OSError
            The file cannot be read.
        """
        real = os.path.realpath(path)
        entry = self._entry(real)
        with open(real, "rb") as f:
            seen = _identity(os.fstat(f.fileno()))
            try:
                kept = {} if rehash else json.loads(entry.read_bytes())
                if kept and kept["path"] == real and kept["identity"] == seen:
                    return str(kept["sha256"]), True
            except (OSError, ValueError, KeyError, TypeError):
                pass
            started_ns = time.time_ns()
            digest = hashlib.file_digest(f, "sha256").hexdigest()
            after = _identity(os.fstat(f.fileno()))
        last_change_ns = max(seen[3], seen[4])
        if after == seen and started_ns - last_change_ns >= RACY_MARGIN_S * 1e9:
            self._write(entry, {"path": real, "identity": seen, "sha256": digest})
        return digest, False

    def forget(self, path: Path) -> None:
        """Remove the digest kept for ``path`` (the service found it is not the file's bytes)."""
        try:
            self._entry(os.path.realpath(path)).unlink(missing_ok=True)
        except OSError:
            pass

    def _write(self, entry: Path, record: dict[str, object]) -> None:
        import tempfile  # here: the command line's start-up does not load it

        try:
            self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
            fd, temp = tempfile.mkstemp(dir=self.folder, prefix=".", suffix=".part")
            try:
                with os.fdopen(fd, "w") as f:
                    json.dump(record, f)
                os.replace(temp, entry)
            except BaseException:
                os.unlink(temp)
                raise
            self._prune()
        except OSError:
            pass

    def _prune(self) -> None:
        """Remove the oldest entries beyond :data:`MAX_ENTRIES`."""
        entries = [e for e in os.scandir(self.folder) if e.name.endswith(".json")]
        if len(entries) <= MAX_ENTRIES:
            return
        entries.sort(key=lambda e: e.stat().st_mtime_ns)
        for old in entries[: len(entries) - MAX_ENTRIES]:
            try:
                os.unlink(old.path)
            except OSError:
                pass
