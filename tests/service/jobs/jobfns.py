"""Job functions used only by the tests of the job machinery (run in worker processes)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from service.jobs.context import JobContext


def crash(ctx: JobContext) -> dict[str, Any]:
    """Die without reporting (as a segfault or the OOM killer would)."""
    os._exit(3)


def refuse(ctx: JobContext) -> dict[str, Any]:
    """Fail with a domain-like error."""
    raise ValueError(f"cannot do {ctx.params.get('what')!r}")


def hold(ctx: JobContext) -> dict[str, Any]:
    """Report half done, then wait (≤ 30 s) until the file ``params['release']`` exists."""
    ctx.progress(0.5)
    release = Path(ctx.params["release"])
    deadline = time.monotonic() + 30
    while not release.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return {"released": release.exists()}


def hold_then_baseline(ctx: JobContext) -> dict[str, Any]:
    """Write the worker's pid, report half done, wait for ``params['release']``, then store
    a baseline (fenced by the job's lease) for sensor ``params['sensor_id']``."""
    from service.jobs.baselines import store_job_baseline

    Path(ctx.params["pidfile"]).write_text(str(os.getpid()))
    ctx.progress(0.5)
    release = Path(ctx.params["release"])
    deadline = time.monotonic() + 60
    while not release.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    data = {"grid": [{"crank_hz": 20.0, "bands": {}}]}
    return store_job_baseline(ctx, int(ctx.params["sensor_id"]), "simulation", data, {"test": True})


def simulate_small(ctx: JobContext) -> dict[str, Any]:
    """A small simulated baseline (1 speed, 2 variants and the severity tables, 1 s runs) on
    ``ctx.settings.simulation_processes`` (or 2) worker processes, as the baseline job builds one; returns
    each fraction reported, the fraction the row held after it, the worker processes seen alive
    during the build and those left after it."""
    import multiprocessing

    from service.pipeline.simulated import simulate_baseline

    fractions: list[float] = []
    written: list[float] = []
    workers: set[int] = set()

    def progress(fraction: float) -> None:
        ctx.progress(fraction)
        fractions.append(fraction)
        written.append(getattr(ctx.progress, "written", float("nan")))
        workers.update(p.pid for p in multiprocessing.active_children() if p.pid is not None)

    # 2 processes unless the settings say: by default a build this small runs in the job process
    simulate_baseline(None, "driven-encoder", (20.0,), 2, 3, progress, duration_s=1.0,
                      workers=ctx.settings.simulation_processes or 2)
    left = [p.pid for p in multiprocessing.active_children()]
    return {"fractions": fractions, "written": written, "workers": sorted(workers), "left": left}
