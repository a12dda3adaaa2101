"""Long-running work in worker processes, kept as job rows so that it survives restarts.

``runner`` holds the job table's life cycle (submit, dispatch to spawned worker
processes, progress, recovery after a crash) and the registry of job kinds,
``context`` what a job function is given, ``baselines``, ``maintenance`` and
``reanalyse`` (stored recordings judged again, in chunk jobs) the job functions
themselves. It may import ``service.pipeline`` and ``service.store`` (a job joins
the two: read rows, analyse, write the result) and the shared modules below them;
never ``service.api`` or ``service.cli``, which submit jobs.
"""

# Job kinds registered by their modules (``register_kind``) are known wherever jobs are.
from service.jobs import reanalyse as _reanalyse  # noqa: F401
