"""A simulated baseline inside a job process: its worker processes, progress on the row, no orphans."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from service.jobs.runner import register_kind
from service.pipeline.simulated import CRACK_RATIOS, MISFIRE_FRACTIONS
from tests.service.conftest import Service
from tests.service.jobs import jobfns
from tests.service.jobs.test_jobs import _submit, wait_job

register_kind("test-simulate-small", jobfns.simulate_small)


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two usable cores")
def test_a_job_builds_on_worker_processes_and_reports_each_run(service: Service) -> None:
    job_id = _submit(service, "test-simulate-small", {})
    job = wait_job(service.client, service.headers["reader"], job_id, {"succeeded", "failed"}, timeout_s=240)
    assert job["status"] == "succeeded", job
    result = job["result"]
    runs = 2 + len(MISFIRE_FRACTIONS) + len(CRACK_RATIOS)
    # the job process (started daemonic by the worker) ran the build on its own worker processes
    assert len(result["workers"]) >= 2 and result["left"] == []
    # one advance per run, each one written to the row (every step is above the writer's 1 %)
    assert len(result["fractions"]) == runs and result["fractions"] == sorted(set(result["fractions"]))
    assert result["written"] == result["fractions"] and job["progress"] == 1.0
    assert all(_gone(pid) for pid in result["workers"])
