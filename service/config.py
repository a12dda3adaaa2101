"""Settings of the service: one object, read from ``IASMON_*`` environment variables.

Nothing else in the service reads ``os.environ``; every component receives the
:class:`Settings` it needs (the app factory, the CLI commands, the job workers).

Variables
---------
IASMON_DATA_DIR
    Where the default database and trace store live: the user's data directory
    (``platformdirs.user_data_path("iasmon")``, ``~/.local/share/iasmon`` on Linux),
    the same whatever folder a command runs from.
IASMON_DATABASE_URL
    SQLAlchemy URL. Default the SQLite file ``<data dir>/iasmon.db`` (WAL mode).
    PostgreSQL: ``postgresql+psycopg://user@host:5432/dbname``.
IASMON_TRACE_DIR
    Directory of the raw trace store (files named by their SHA-256); default
    ``<data dir>/traces``.
IASMON_HOST, IASMON_PORT
    Interface and TCP port ``iasmon serve`` listens on (default 127.0.0.1:8000).
IASMON_MAX_UPLOAD_BYTES
    Largest accepted upload body in bytes (default 256 MiB).
IASMON_WORKERS
    Jobs one worker runs at once: the embedded worker of ``iasmon serve`` and the
    default ``--concurrency`` of ``iasmon worker`` (default 1; each job is a process).
IASMON_QUEUE_URL
    The job queue (Huey): empty (default) for the embedded one, a SQLite file beside
    a SQLite database (``<database>.queue``) or ``<data dir>/queue.db``;
    ``redis://host:6379/0`` for workers on several machines.
IASMON_EMBEDDED_WORKER
    ``iasmon serve`` also runs a job worker in its own process (default: on with the
    embedded queue, off with Redis, where ``iasmon worker`` processes run the jobs).
IASMON_MIGRATE_ON_START
    ``iasmon serve`` and ``iasmon worker`` migrate the database on start (default
    true; set false when a one-shot ``iasmon db upgrade`` does it).
IASMON_JOB_REQUEUE_S
    A job still ``queued`` this long, s, whose message is no longer in the queue is
    enqueued again by the workers' sweep (a message lost between commit and enqueue).
IASMON_ENVIRONMENT
    ``development`` (default), ``test`` or ``production``.
IASMON_BOOTSTRAP_BASELINES
    On start, install the shipped reference baselines (service/data/reference-baselines)
    for the reference asset's sensors without an active one, and queue a simulated
    baseline job for every other sensor without one.
IASMON_MAX_JSON_BYTES, IASMON_MAX_ANONYMOUS_BYTES
    Largest body of any other request with an API key (default 1 MiB), and of any
    request without one (default 8 KiB); counted while the body streams in.
IASMON_JOB_LEASE_S
    Lease time of a running job, s (default 30; renewed every third of it).
IASMON_MAX_QUEUED_JOBS
    Queued jobs beyond which new ones are refused with 503 and ``Retry-After`` (a
    re-analysis counts as one while its chunks wait; the store audit is exempt).
IASMON_MAX_QUEUED_PER_KIND
    Queued jobs of one kind beyond which more of that kind are refused (503), so one
    kind never takes the whole queue (default 10).
IASMON_RECORDED_AT_SKEW_S
    How far in the future an upload's ``recorded_at`` may lie, s (clock skew).
IASMON_ORPHAN_GRACE_S
    Age, s, beyond which a store file no recording refers to is removed, at start and by
    the workers' periodic sweep.
IASMON_ORPHAN_SWEEP_S
    Period, s, of every worker's sweep of store files no recording refers to (default 600).
IASMON_STORE_MIN_FREE_BYTES
    Free space of the trace store below which ``/health`` reports it full.
IASMON_MAX_DECODED_BYTES
    Most bytes a trace file may decode to (default 4 x the upload limit).
IASMON_ANALYSIS_MEMORY_BYTES
    Memory the upload analyses of one API process may take together, bytes (default a
    quarter of the machine's physical memory); an upload beyond it waits its turn (503).
IASMON_MAX_CONCURRENT_ANALYSES
    Upload analyses one API process runs at once (default 4); more answer 503.
IASMON_ALARM_CLEAR_AFTER
    Consecutive normal verdicts that clear an open alarm (default 3).
IASMON_WEBHOOK_URLS
    Comma-separated URLs that receive a signed JSON POST when an alarm opens, is
    acknowledged or clears (default none).
IASMON_WEBHOOK_SECRET
    Key of the webhooks' HMAC-SHA256 signature (header ``X-Iasmon-Signature``).
IASMON_SESSION_SECRET
    Key signing the web UI's session cookies; default a random key generated once and
    kept in the database (table ``instance_secrets``), so every API process and host
    on the database signs and checks with the same key.
IASMON_SESSION_MAX_AGE_S
    Lifetime of a web UI session, s (default 8 h); sign-out and revoking the key end it at once.
IASMON_LOGIN_MAX_FAILURES, IASMON_LOGIN_WINDOW_S
    The sign-in rate limit: this many refused sign-ins from one client address, or with one
    key prefix, within the window (s) refuse further sign-ins with 429 and ``Retry-After``
    (default 10 in 300 s).
IASMON_WEBHOOK_TIMEOUT_S
    Time a webhook receiver has to answer one delivery, s (default 5); each URL has its own
    sender, so a slow receiver delays only its own deliveries.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

from platformdirs import user_data_path
from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = [
    "LOGIN_CSRF_COOKIE",
    "MIN_WEBHOOK_SECRET_BYTES",
    "SESSION_COOKIE",
    "Settings",
    "default_data_dir",
    "get_settings",
]

MIB = 1024 * 1024
#: Shortest webhook secret production takes, bytes (an HMAC-SHA256 key as long as its output).
MIN_WEBHOOK_SECRET_BYTES = 32
#: The web pages' signed session cookie: set by the sign-in page, read by the pages and by the
#: body limit (a request carrying it may send an upload's size, as one with an API key may).
SESSION_COOKIE = "iasmon_session"
#: The sign-in form's double-submit CSRF cookie (the form has no session yet).
LOGIN_CSRF_COOKIE = "iasmon_login_csrf"


@dataclass(frozen=True)
class QueueBounds:
    """How many job requests may wait at once; None: no bound (:func:`service.jobs.runner.admit`).

    Attributes
    ----------
    total : int or None
        Requests of every kind (``IASMON_MAX_QUEUED_JOBS``); a maintenance job is not refused by it.
    per_kind : int or None
        Requests of one kind (``IASMON_MAX_QUEUED_PER_KIND``), so one kind never takes the whole bound.
    """

    total: int | None = None
    per_kind: int | None = None


#: No bound on waiting jobs (the start-up's own jobs, tests).
UNBOUNDED = QueueBounds()


def default_data_dir() -> Path:
    """The user's data directory of iasmon (``~/.local/share/iasmon`` on Linux)."""
    return user_data_path("iasmon", appauthor=False)


class Settings(BaseSettings):
    """Configuration of the iasmon service.

    Attributes
    ----------
    data_dir : pathlib.Path
        Home of the default database and trace store (see :func:`default_data_dir`).
    database_url : str
        SQLAlchemy database URL (default the SQLite file ``data_dir/iasmon.db``,
        PostgreSQL via psycopg 3).
    trace_dir : pathlib.Path
        Root of the content-addressed trace store (default ``data_dir/traces``).
    host : str
        Interface ``iasmon serve`` listens on.
    port : int
        TCP port ``iasmon serve`` listens on.
    max_upload_bytes : int
        Upload limit in bytes, enforced while the body streams in.
    workers : int
        Jobs one worker (embedded or ``iasmon worker``) runs at once, each in its own process.
    simulation_processes : int or None
        Worker processes one job's simulated build (a baseline, its severity tables, a
        calibrated model's signatures) runs on; None (default) means the usable cores. Each
        holds its own interpreter and one run's arrays (~0.2 GB for a 10 s run), so
        ``workers`` x this bounds a worker's simulation processes.
    queue_url : str
        Job queue: empty for the embedded SQLite queue (:attr:`queue_file`), or a
        ``redis://`` URL.
    embedded_worker : bool or None
        Run a job worker inside ``iasmon serve``; None (unset) means on exactly when the
        queue is the embedded one (:attr:`runs_embedded_worker`).
    migrate_on_start : bool
        Migrate the database when the service or a worker starts.
    job_requeue_s : float
        Age, s, of a ``queued`` job without a queue message before the sweep enqueues it again.
    environment : {"development", "test", "production"}
        Deployment environment; ``production`` refuses the unsafe defaults.
    bootstrap_baselines : bool
        On start, install the shipped reference baselines where the reference asset's
        sensors have no active one, and queue a simulated-baseline job for every other
        sensor without an active baseline.
    rules : {"paper", "sideband"}
        Rule set of the diagnoses (``IASMON_RULES``; see
        :data:`diagnostics.rules.RULE_PRESETS`): ``sideband`` detects the
        breathing crack by its sidebands, ``paper`` by 5 f_driven and the ripple
        index as the paper proposes.
    print_bootstrap_key : bool
        Print the admin key created on first start (once) on stdout.
    max_json_bytes : int
        Body limit of every request with an API key except uploads, bytes.
    max_anonymous_bytes : int
        Body limit of requests without an API key, bytes (the smallest).
    job_lease_s : float
        Lease time of a running job, s.
    max_queued_jobs : int
        Most jobs waiting at once; more are refused (503, ``Retry-After``). A re-analysis
        counts as one job however many chunk jobs it fans out into, while they wait; the
        admin's store audit (a maintenance job) is not refused for other kinds' jobs.
    max_queued_per_kind : int
        Most jobs of one kind waiting at once (a re-analysis counts as one); more of that
        kind are refused (503), so one kind never takes the whole queue bound.
    reanalyse_chunk : int
        Recordings per chunk job of a re-analysis (``IASMON_REANALYSE_CHUNK``): each chunk
        is one job, so the chunks spread over the workers.
    recorded_at_skew_s : float
        Largest lead of an upload's ``recorded_at`` over the server's clock, s.
    orphan_grace_s : float
        Store files without a recording older than this are swept at start and by the
        workers' periodic sweep, s.
    orphan_sweep_s : float
        Period of every worker's sweep of store files without a recording, s.
    store_min_free_bytes : int
        ``/health`` reports the store ``full`` below this free space, bytes.
    max_decoded_bytes : int or None
        Most bytes a trace file may decode to (its header's claim is checked before
        decoding: a compressed or fill-value dataset cannot inflate past it); default
        ``4 * max_upload_bytes`` (:attr:`decoded_limit_bytes`).
    analysis_memory_bytes : int or None
        Memory budget of one API process's upload analyses, bytes; None (default) means a
        quarter of the physical memory (:func:`service.intake.admission.analysis_gate`).
    max_concurrent_analyses : int
        Upload analyses one API process runs at once; more are refused (503, ``Retry-After``).
    alarm_clear_after : int
        Consecutive normal verdicts of a sensor that clear its open alarms.
    alarm_on_caveated : bool
        Whether a caveated verdict (a run-up, run-down or unsteady record, judged in the order
        domain: the diagnosis' ``caveats``) opens and clears alarms like any other; default
        false, it changes none.
    webhook_urls : str
        Comma-separated webhook URLs (empty: no webhooks); see :attr:`webhook_url_list`.
    webhook_secret : str
        HMAC-SHA256 key of the webhook signature.
    session_secret : str
        Key signing the web UI's session cookies (empty: the generated key kept in the
        database, set on start).
    session_max_age_s : int
        Lifetime of a web UI session, s.
    login_max_failures : int
        Refused sign-ins per client address, and per key prefix, within ``login_window_s``
        after which sign-in answers 429.
    login_window_s : float
        The sign-in rate limit's sliding window, s.
    webhook_timeout_s : float
        Time one webhook delivery attempt may take, s.
    """

    model_config = SettingsConfigDict(env_prefix="IASMON_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir)
    database_url: str = ""
    trace_dir: Path = Path()
    host: str = Field(default="127.0.0.1", min_length=1)
    port: int = Field(default=8000, ge=1, le=65535)
    max_upload_bytes: int = Field(default=256 * MIB, gt=0)
    workers: int = Field(default=1, ge=1, le=64)
    simulation_processes: int | None = Field(default=None, ge=1, le=256)
    queue_url: str = ""
    embedded_worker: bool | None = None
    migrate_on_start: bool = True
    job_requeue_s: float = Field(default=10.0, ge=0.0, le=86_400.0)
    environment: Literal["development", "test", "production"] = "development"
    bootstrap_baselines: bool = True
    print_bootstrap_key: bool = True
    rules: Literal["paper", "sideband"] = "sideband"
    max_json_bytes: int = Field(default=1 * MIB, gt=0)
    max_anonymous_bytes: int = Field(default=8 * 1024, gt=0)
    job_lease_s: float = Field(default=30.0, ge=0.5, le=3600.0)
    max_queued_jobs: int = Field(default=20, ge=1, le=100_000)
    max_queued_per_kind: int = Field(default=10, ge=1, le=100_000)
    reanalyse_chunk: int = Field(default=50, ge=1, le=10_000)
    recorded_at_skew_s: float = Field(default=300.0, ge=0.0, le=86_400.0)
    orphan_grace_s: float = Field(default=3600.0, ge=0.0)
    orphan_sweep_s: float = Field(default=600.0, ge=1.0, le=86_400.0)
    store_min_free_bytes: int = Field(default=16 * MIB, ge=0)
    max_decoded_bytes: int | None = Field(default=None, gt=0)
    analysis_memory_bytes: int | None = Field(default=None, gt=0)
    max_concurrent_analyses: int = Field(default=4, ge=1, le=256)
    alarm_clear_after: int = Field(default=3, ge=1, le=1000)
    alarm_on_caveated: bool = False
    webhook_urls: str = ""
    webhook_secret: str = Field(default="", repr=False)
    session_secret: str = Field(default="", repr=False)
    session_max_age_s: int = Field(default=8 * 3600, ge=60, le=30 * 24 * 3600)
    login_max_failures: int = Field(default=10, ge=1, le=100_000)
    login_window_s: float = Field(default=300.0, gt=0.0, le=86_400.0)
    webhook_timeout_s: float = Field(default=5.0, gt=0.0, le=300.0)

    @model_validator(mode="after")
    def _defaults_and_safety(self) -> Settings:
        explicit = set(self.model_fields_set)
        self.data_dir = self.data_dir.expanduser().absolute()
        if self.environment == "production" and ("database_url" not in explicit or not self.database_url):
            raise ValueError(
                "IASMON_DATABASE_URL must be set explicitly in production "
                "(the default is a local SQLite file)"
            )
        if "database_url" not in explicit or not self.database_url:
            self.database_url = f"sqlite:///{self.data_dir / 'iasmon.db'}"
        if "trace_dir" not in explicit:
            self.trace_dir = self.data_dir / "traces"
        if self.environment == "production" and not self.trace_dir.is_absolute():
            raise ValueError("IASMON_TRACE_DIR must be an absolute path in production")
        if (self.environment == "production" and self.webhook_url_list
                and len(self.webhook_secret.encode()) < MIN_WEBHOOK_SECRET_BYTES):
            raise ValueError(
                f"IASMON_WEBHOOK_SECRET must be at least {MIN_WEBHOOK_SECRET_BYTES} bytes in production when "
                f"IASMON_WEBHOOK_URLS is set (it has {len(self.webhook_secret.encode())}): receivers could not "
                "trust the signature; e.g. `python -c 'import secrets; print(secrets.token_urlsafe(32))'`"
            )
        if self.queue_url and not self.queue_url.startswith(("redis://", "rediss://", "unix://")):
            raise ValueError("IASMON_QUEUE_URL must be empty (the embedded queue) or a redis:// URL")
        return self

    @property
    def queue_bounds(self) -> QueueBounds:
        """The bounds on waiting jobs every submission is admitted against (``max_queued_jobs``,
        ``max_queued_per_kind``)."""
        return QueueBounds(total=self.max_queued_jobs, per_kind=self.max_queued_per_kind)

    @property
    def runs_embedded_worker(self) -> bool:
        """Whether ``iasmon serve`` runs a job worker in its process (see :attr:`embedded_worker`)."""
        return self.embedded_worker if self.embedded_worker is not None else not self.queue_url

    @property
    def queue_display(self) -> str:
        """The queue as shown to people: the Redis URL without its password, or the queue file.

        >>> Settings(queue_url="redis://:hunter2@cache:6379/0", data_dir="/tmp/x").queue_display
        'redis://:***@cache:6379/0'
        """
        if not self.queue_url:
            return str(self.queue_file)
        from urllib.parse import urlsplit, urlunsplit

        parts = urlsplit(self.queue_url)
        if parts.password is None:
            return self.queue_url
        netloc = f"{parts.username or ''}:***@{parts.hostname}" + (f":{parts.port}" if parts.port else "")
        return urlunsplit(parts._replace(netloc=netloc))

    @property
    def queue_file(self) -> Path:
        """The embedded queue's SQLite file: ``<database file>.queue`` beside a SQLite
        database, else ``<data dir>/queue.db``."""
        from sqlalchemy import make_url

        url = make_url(self.database_url)
        if url.get_backend_name() == "sqlite" and url.database and url.database != ":memory:":
            return Path(url.database).with_name(Path(url.database).name + ".queue")
        return self.data_dir / "queue.db"

    @property
    def decoded_limit_bytes(self) -> int:
        """The decoded-size bound of a trace file, bytes (:attr:`max_decoded_bytes` or 4 x the upload limit)."""
        return self.max_decoded_bytes if self.max_decoded_bytes is not None else 4 * self.max_upload_bytes

    @property
    def webhook_url_list(self) -> list[str]:
        """The webhook URLs, one per comma-separated entry."""
        return [u.strip() for u in self.webhook_urls.split(",") if u.strip()]

    @property
    def is_sqlite(self) -> bool:
        """True when the database is SQLite."""
        return self.database_url.startswith("sqlite")

    @property
    def database_display(self) -> str:
        """The database URL as shown to people (password hidden)."""
        from sqlalchemy import make_url

        return make_url(self.database_url).render_as_string(hide_password=True)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process-wide settings, read once from the environment."""
    return Settings()
