"""The FastAPI application: ``create_app(settings)`` mounts the API and the web pages and starts the runtime.

On start (lifespan): limit numpy's and scipy's BLAS to one thread (:func:`one_blas_thread`),
let the C heap keep what an upload's analysis freed for the next one
(:func:`service.intake.admission.keep_freed_heap`), connect, migrate to the head of the alembic history (unless
``IASMON_MIGRATE_ON_START=false``), open the trace store, create and print an admin
key if the database has none, read the shared UI session key, open the job queue,
sweep it once (jobs whose lease expired are marked failed, queued ones without a
message enqueued again), start the embedded job worker if enabled
(:mod:`service.jobs.worker`) and, if enabled, install the shipped baselines of the
reference asset (:mod:`service.jobs.reference`) and queue a simulated baseline for
every other sensor without an active one.

Nothing another process needs is kept in this process's memory: jobs, their state
and the queue are in the database and the queue's storage, the session key in the
database, the trace store's placement lock is a file lock; so several API
processes (``iasmon serve --workers N``, hosts behind a load balancer) can serve
one database.

``/docs`` (Swagger UI) and ``/redoc`` load their scripts from the service itself
(:mod:`service.api.docs`), so they render on an air-gapped network.

It sits above its two HTTP faces, :mod:`service.api` and :mod:`service.ui`, which
never import each other (both take uploads through :mod:`service.intake`).
"""

from __future__ import annotations

import logging
import sys
import warnings
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING

from fastapi import FastAPI
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from diagnostics import DiagnosticsWarning
from service.api import api_router
from service.api.docs import install_docs
from service.api.limits import BodyLimit, document_body_limit
from service.api.problems import install_problem_handlers
from service.api.routes import health
from service.api.summaries import apply_summaries
from service.config import Settings, get_settings
from service.intake.admission import analysis_gate, keep_freed_heap
from service.jobs.maintenance import sweep_orphans
from service.jobs.queue import JobQueue
from service.jobs.reference import install_reference_baselines
from service.jobs.runner import submit_job
from service.jobs.webhooks import Notifier
from service.jobs.worker import Sweeper, Worker
from service.schemas import BaselineSimulate
from service.store.assets import sensors_without_baseline
from service.store.db import advisory_lock, make_engine, make_session_factory, migrate
from service.store.jobs import pending_params
from service.store.keys import ensure_admin_key
from service.store.secrets import shared_secret
from service.store.traces import TraceStore
from service.ui import install_ui

if TYPE_CHECKING:
    from threadpoolctl import threadpool_limits

__all__ = ["Runtime", "create_app", "queue_missing_baselines", "start_runtime", "sweep_orphans"]

log = logging.getLogger(__name__)

@dataclass
class Runtime:
    """What the running service holds: engine, sessions, store, job queue and worker."""

    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    store: TraceStore
    jobs: JobQueue
    worker: Worker | None = None

    def close(self) -> None:
        """Stop the embedded worker (its running jobs are cancelled) and release the database."""
        if self.worker is not None:
            self.worker.close()
        self.jobs.close()
        self.engine.dispose()


def queue_missing_baselines(*, session: Session) -> list[int]:
    """Queue a simulated-baseline job for each sensor lacking an active baseline.

    Sensors that already have a queued or running baseline job are skipped.
    Returns the new job ids.
    """
    pending = {(p.get("asset"), p.get("sensor")) for p in pending_params(session=session, kind="baseline-simulate")}
    created = []
    for asset_name, sensor_name in sensors_without_baseline(session=session):
        if (asset_name, sensor_name) in pending:
            continue
        recipe = BaselineSimulate(asset=asset_name, sensor=sensor_name)  # the request's defaults
        job = submit_job(
            session=session,
            kind="baseline-simulate",
            params={
                "asset": asset_name,
                "sensor": sensor_name,
                "speeds_hz": recipe.speeds_hz,
                "variants": recipe.variants,
                "seed": recipe.seed,
                # The sensor has no baseline: nothing to replace, so it becomes active.
                "activate": True,
            },
        )
        created.append(job.id)
    return created


def start_runtime(settings: Settings) -> Runtime:
    """Connect, migrate, bootstrap the admin key, start the jobs (blocking)."""
    log.info("database %s, trace store %s", settings.database_display, settings.trace_dir)
    engine = make_engine(settings.database_url)
    if settings.migrate_on_start:
        migrate(engine)
    sessions = make_session_factory(engine)
    store = TraceStore(settings.trace_dir)
    # Another process on the same store may be writing a younger upload right now.
    if stale := store.clean_tmp(min_age_s=settings.orphan_grace_s):
        log.warning("removed %d unfinished upload(s) left by a previous run", stale)
    if swept := sweep_orphans(store=store, sessions=sessions, grace_s=settings.orphan_grace_s):
        log.warning("removed %d store file(s) no recording refers to (left by a crash)", len(swept))
    with sessions.begin() as session:
        advisory_lock(session, "bootstrap-key")  # processes starting together: one key
        issued = ensure_admin_key(session=session)
        secret = issued.secret if issued else None
    if secret is not None and settings.print_bootstrap_key:
        print(
            f"iasmon: no API key existed; created an admin key (shown only this once):\n  {secret}",
            file=sys.stdout,
            flush=True,
        )
    if not settings.session_secret:  # one key for every process on this database
        with sessions.begin() as session:
            settings.session_secret = shared_secret(session=session, name="ui-session")
    jobs = JobQueue(settings, sessions)
    worker = None
    if settings.runs_embedded_worker:
        worker = Worker(settings, sessions, jobs)
        worker.start()
    else:
        Sweeper(sessions, jobs, settings.job_requeue_s).sweep()
    if settings.bootstrap_baselines:
        with sessions.begin() as session:
            advisory_lock(session, "bootstrap-baselines")  # one job per sensor, whoever starts
            install_reference_baselines(session=session)
            new = queue_missing_baselines(session=session)
        for job_id in new:
            jobs.enqueue(job_id, "baseline-simulate")
    return Runtime(settings=settings, engine=engine, sessions=sessions, store=store, jobs=jobs, worker=worker)


def one_blas_thread() -> threadpool_limits:
    """Limit numpy's and scipy's BLAS (OpenBLAS) to one thread in this process; returns the limiter to restore.

    An API process analyses each upload in a thread of its own, so concurrent uploads already
    use the cores. A BLAS call of one analysis that fans out to a second BLAS thread only
    oversubscribes them, and OpenBLAS's idle threads spin (busy-wait) after each call: measured
    with ``benchmarks/bench_upload_path.py``, 50–90 ms of CPU per 40 s upload on a second core that
    did nothing for the upload. Both libraries are loaded first (an upload's analysis loads them
    anyway), since only loaded libraries can be limited. Job workers are separate processes and
    keep their own setting.
    """
    import numpy  # noqa: F401  # loads numpy's OpenBLAS
    import scipy.linalg  # noqa: F401  # loads scipy's own OpenBLAS
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the application; the database work happens when it starts (lifespan)."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        blas = one_blas_thread()
        # the analyses' freed heap stays for the next upload; the gate gives it back once idle
        keep_freed_heap(analysis_gate(settings).budget_bytes)
        # A diagnosis keeps its warnings (``Diagnosis.warnings`` and their codes) in the stored
        # JSON the user reads; in the server process they are not also printed on stderr.
        warnings.filterwarnings("ignore", category=DiagnosticsWarning)
        runtime = await run_in_threadpool(start_runtime, settings)
        app.state.settings = settings
        app.state.runtime = runtime
        app.state.sessions = runtime.sessions
        app.state.store = runtime.store
        app.state.jobs = runtime.jobs
        app.state.notifier = Notifier(runtime.sessions, settings.webhook_secret, timeout_s=settings.webhook_timeout_s)
        try:
            yield
        finally:
            app.state.notifier.close()
            await run_in_threadpool(runtime.close)
            blas.restore_original_limits()

    app = FastAPI(
        title="iasmon",
        version=health.VERSION,
        summary="IAS condition monitoring: uploads, diagnosis history, baselines, jobs",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    install_problem_handlers(app)
    app.add_middleware(BodyLimit, settings=settings)
    install_docs(app)
    app.include_router(health.router)
    app.include_router(api_router)
    install_ui(app)
    apply_summaries(app)
    document_body_limit(app)
    return app
