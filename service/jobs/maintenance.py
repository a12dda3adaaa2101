"""Maintenance: the trace-store audit job, and the sweep of store files no recording refers to."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from service.jobs.context import JobContext
from service.store.recordings import referenced_digests, stored_digests
from service.store.traces import TraceStorage, file_sha256

__all__ = ["audit_store", "sweep_orphans"]


def sweep_orphans(*, store: TraceStorage, sessions: sessionmaker[Session], grace_s: float) -> list[str]:
    """Remove the store's files that no recording refers to and are older than ``grace_s``, s.

    Such a file is left when a process died between placing an upload and its commit, or
    when an upload's outcome was unknown (:class:`~service.errors.OutcomeUnknown`). Run at
    start and by every worker's periodic sweep (:class:`~service.jobs.worker.Sweeper`).
    """

    def referenced(digests: list[str]) -> set[str]:
        with sessions() as session:
            return referenced_digests(session=session, digests=digests)

    return store.sweep_orphans(referenced, grace_s=grace_s)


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
