"""Maintenance jobs: the trace-store audit."""

from __future__ import annotations

import hashlib
import os
from typing import Any

from service.jobs.context import JobContext
from service.store.recordings import stored_digests

__all__ = ["audit_store", "file_sha256"]

_CHUNK = 1 << 20


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def audit_store(ctx: JobContext) -> dict[str, Any]:
    """Re-hash every trace a recording refers to; list missing, corrupt and orphan files.

    Progress is the fraction of referenced files checked.

    Returns
    -------
    dict
        ``checked`` (files hashed), ``missing`` and ``corrupt`` (digests referenced
        by recordings whose file is absent or whose content no longer hashes to
        its name), ``orphans`` (files in the store no recording refers to).
    """
    with ctx.sessions() as session:
        digests = stored_digests(session=session)
    missing: list[str] = []
    corrupt: list[str] = []
    for i, digest in enumerate(digests):
        path = ctx.store.path_for(digest)
        if not path.is_file():
            missing.append(digest)
        elif file_sha256(path) != digest:
            corrupt.append(digest)
        ctx.progress((i + 1) / max(len(digests), 1))
    referenced = set(digests)
    orphans = sorted(d for d in ctx.store.iter_digests() if d not in referenced)
    return {
        "checked": len(digests) - len(missing),
        "missing": missing,
        "corrupt": corrupt,
        "orphans": orphans,
    }
