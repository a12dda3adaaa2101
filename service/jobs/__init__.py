"""Long-running work in worker processes, kept as job rows so that it survives restarts.

``runner`` holds the job table's life cycle (submit, claim, leases, the job process,
progress) and the registry of job kinds, ``queue`` the Huey queue that carries job ids
(SQLite embedded, Redis for a fleet), ``worker`` the consumer that runs them and the
sweep that fails stalled jobs and re-enqueues lost messages, ``context`` what a job
function is given, ``baselines``, ``maintenance`` and ``reanalyse`` (stored recordings
judged again, in chunk jobs) the job functions themselves. It may import
``service.pipeline`` and ``service.store`` (a job joins the two: read rows, analyse,
write the result) and the shared modules below them; never ``service.api`` or
``service.cli``, which submit jobs.
"""

# Job kinds registered by their modules (``register_kind``) are known wherever jobs are.
from service.jobs import reanalyse as _reanalyse  # noqa: F401
