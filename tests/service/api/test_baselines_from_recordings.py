"""``POST /api/v1/baselines/from-recordings``: the bands of a sensor's uploaded normal recordings are
built as commissioning builds them — tolerance intervals with their coverage stated, speeds with
too few recordings refused — and a new healthy upload of the same machine is not falsely alarmed.

Independent truth: the traces are synthesised here (``tests/diagnostics/signals.py``) from a
closed-form shaft angle with engine orders and the encoder's own hole errors; the tolerance
factors are the published ones (ISO 16269-6:2014 Annex F, the table of
``tests/diagnostics/test_tolerance.py``).
"""

from __future__ import annotations

import datetime as dt
import uuid
from typing import Any

import pytest
from sqlalchemy import func, select

from service.store.models import Job
from tests.diagnostics.test_tolerance import ISO_16269_6
from tests.service.api.test_commission import _upload
from tests.service.conftest import DRIVEN_ENCODER, FLYWHEEL_PICKUP, Service
from tests.service.jobs.test_jobs import wait_job

DAY0 = dt.datetime(2026, 11, 1, 8, 0, tzinfo=dt.UTC)
#: Four healthy records at one speed (the commissioning test's machine: same encoder, same orders).
SPEEDS = (26.0, 26.0, 26.0, 26.0)


@pytest.fixture(scope="module")
def machine(service: Service) -> tuple[str, list[int]]:
    asset = service.create_asset(f"frr-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
    ids = [_upload(service, asset, s, 300 + i, DAY0 + dt.timedelta(days=i))["id"] for i, s in enumerate(SPEEDS)]
    return asset, ids


def _post(service: Service, body: dict[str, Any]) -> Any:
    return service.client.post("/api/v1/baselines/from-recordings", json=body, headers=service.headers["writer"])


def _jobs(service: Service) -> int:
    with service.sessions() as s:
        return s.scalar(select(func.count()).select_from(Job)) or 0


def test_tolerance_bands_with_their_coverage_and_no_false_alarm(service: Service,
                                                                machine: tuple[str, list[int]]) -> None:
    asset, ids = machine
    # the ISO 16269-6 row for four records: n = 4, p = 0.99, γ = 0.90
    (n, p, g, k_table), = [row for row in ISO_16269_6 if row[0] == 4 and row[1] == 0.99 and row[2] == 0.90]
    r = _post(service, {"recording_ids": ids, "coverage": p, "confidence": g, "activate": True})
    assert r.status_code == 202, r.text
    job = wait_job(service.client, service.headers["writer"], r.json()["id"], {"succeeded", "failed"}, timeout_s=300)
    assert job["status"] == "succeeded" and job["kind"] == "baseline-from-recordings", job
    tol = job["result"]["tolerance"]
    assert tol["method"] == "normal-tolerance-interval" and (tol["coverage"], tol["confidence"]) == (p, g)
    (speed,) = tol["speeds"]
    assert speed["records"] == n
    assert k_table - 1e-4 <= speed["k_factor"] <= k_table  # the table rounds up at the fourth decimal
    b = service.client.get(f"/api/v1/baselines/{job['baseline_id']}", headers=service.headers["reader"]).json()
    assert b["active"] and b["source"] == "recordings" and b["provenance"]["recording_ids"] == sorted(ids)
    assert b["data"]["metadata"]["tolerance"] == tol and b["data"]["encoder_calibration"] is not None
    new = _upload(service, asset, 26.0, 399, DAY0 + dt.timedelta(days=30))
    assert new["diagnosis"]["verdict"] == "normal", new["diagnosis"]


def test_speeds_with_too_few_recordings_are_refused(service: Service, machine: tuple[str, list[int]]) -> None:
    _, ids = machine
    before = _jobs(service)
    r = _post(service, {"recording_ids": ids, "grid_hz": [26.0, 34.0]})
    assert r.status_code == 422 and r.json()["code"] == "too-few-recordings", r.text
    assert "34 Hz: 0" in r.json()["detail"]
    r = _post(service, {"recording_ids": ids, "min_per_speed": 5})
    assert r.status_code == 422 and r.json()["code"] == "too-few-recordings", r.text
    r = _post(service, {"recording_ids": ids, "coverage": 1.0})
    assert r.status_code == 422
    assert _jobs(service) == before
