"""Simulated builds on worker processes: the serial build's numbers, progress per run, errors, no orphans.

The truth of every comparison is the serial path (``workers=1``: the runs in this process,
batches through the integrator on numba threads), which the goldens hold.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from service.pipeline.pool import MIN_TASKS_PER_WORKER, pool_size
from service.pipeline.simulated import (
    CRACK_RATIOS,
    MISFIRE_FRACTIONS,
    normal_variants,
    simulate_baseline,
    simulate_features,
)
from simulator import ConditionError, load_parameter_set

ROOT = Path(__file__).resolve().parents[3]
SENSOR = "driven-encoder"


def _children() -> set[int]:
    """Pids of this process's live children but multiprocessing's resource tracker (Linux: every
    thread's ``children`` list; zombies left out). The tracker is the standard library's one helper
    per process (started with the first pool's locks, it ends with the process: see the killed build)."""
    pids: set[int] = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        try:
            pids |= {int(p) for p in (task / "children").read_text().split()}
        except FileNotFoundError:  # a thread that ended meanwhile
            continue
    return {p for p in pids if _alive(p) and b"resource_tracker" not in _cmdline(p)}


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except FileNotFoundError:
        return b""


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _plain(baseline: Any) -> dict[str, Any]:
    data: dict[str, Any] = baseline.to_dict()
    data["provenance"].pop("created_at")  # the build's own clock
    return data


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
def test_two_worker_processes_build_the_serial_baseline_and_leave_no_process() -> None:
    before = _children()
    seen: dict[int, list[float]] = {}
    alive: list[int] = []

    def build(workers: int) -> dict[str, Any]:
        fractions = seen.setdefault(workers, [])

        def progress(f: float) -> None:
            fractions.append(f)
            alive.append(len(multiprocessing.active_children()))

        return _plain(simulate_baseline(None, SENSOR, (20.0, 40.0), 3, 5, progress, duration_s=1.0,
                                        workers=workers))

    serial = build(1)
    assert max(alive) == 0  # the serial path starts no process
    alive.clear()
    assert build(2) == serial  # bands, severity tables, detectability: every number
    assert max(alive) == 2  # the runs went to two worker processes
    runs = 2 * 3 + 2 * (len(MISFIRE_FRACTIONS) + len(CRACK_RATIOS))
    for fractions in seen.values():  # one advance per run, ending at 1
        assert len(fractions) == runs and fractions == sorted(set(fractions)) and fractions[-1] == 1.0
    assert multiprocessing.active_children() == [] and _children() <= before


def test_a_failing_run_in_a_worker_raises_the_serial_error() -> None:
    specs = normal_variants(load_parameter_set("paper"), SENSOR, [20.0], 3, 0)
    errors = []
    for workers in (1, 2):
        with pytest.raises(ConditionError) as info:
            list(simulate_features(specs, SENSOR, duration_s=601.0, workers=workers))
        errors.append((type(info.value), str(info.value)))
    assert errors[0] == errors[1] == (ConditionError, "duration must be in (0, 600] s, got 601.0")
    assert multiprocessing.active_children() == []


def test_the_worker_count_is_bounded_by_the_cores_and_the_runs() -> None:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    assert pool_size(None, 1000) == cores
    assert pool_size(None, 1) == 1
    # by default each worker gets at least MIN_TASKS_PER_WORKER runs; asked for, one run is enough
    assert pool_size(None, 2 * MIN_TASKS_PER_WORKER - 1) == 1
    assert pool_size(None, 2 * MIN_TASKS_PER_WORKER) == min(cores, 2)
    assert pool_size(8, 3) == 3 and pool_size(3, 100) == 3 and pool_size(1, 100) == 1


_KILLED_BUILD = """
import multiprocessing, os, signal, sys, threading
from pathlib import Path
from service.pipeline.simulated import normal_variants, simulate_features
from simulator import load_parameter_set

how, pidfile = sys.argv[1], Path(sys.argv[2])

def progress(fraction):
    from multiprocessing import resource_tracker
    tracker = [resource_tracker._resource_tracker._pid]
    pidfile.write_text(" ".join(str(p) for p in [p.pid for p in multiprocessing.active_children()] + tracker))
    if how == "terminate":  # how the job worker cancels a running job
        os.kill(os.getpid(), signal.SIGTERM)
    else:  # how a job process that lost its lease stops (its watchdog thread)
        t = threading.Thread(target=os._exit, args=(75,)); t.start(); t.join()

specs = normal_variants(load_parameter_set("paper"), "driven-encoder", [20.0], 12, 0)
list(simulate_features(specs, "driven-encoder", duration_s=1.0, progress=progress, workers=2))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
@pytest.mark.parametrize("how", ["terminate", "exit"])
def test_a_build_stopped_mid_way_takes_its_worker_processes_with_it(tmp_path: Path, how: str) -> None:
    pidfile = tmp_path / "pids"
    done = subprocess.run([sys.executable, "-c", _KILLED_BUILD, how, str(pidfile)], cwd=ROOT, timeout=300,
                          capture_output=True, text=True)
    assert done.returncode == (-15 if how == "terminate" else 75), done.stderr
    workers = [int(p) for p in pidfile.read_text().split()]
    assert len(workers) == 3  # two workers and multiprocessing's resource tracker
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in workers if _alive(p)]
