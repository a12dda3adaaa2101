"""``POST /api/v1/assets/{asset}/calibrate``: the job fits the asset's model to its stored healthy
recordings (SQLite and PostgreSQL), and bad input gets a problem body with the store unchanged.

Truth: the parameters of the machine this test draws (tests/service/pipeline/machines.py), whose
traces are uploaded as any recording is.
"""

from __future__ import annotations

import io
import uuid
import warnings

import numpy as np
import pytest

from simulator.encoder import SENSOR_NODE, synthesize_trace
from simulator.errors import UnsteadyResponseWarning
from simulator.parameters import DrivetrainParameters
from simulator.presets import load_parameter_set
from simulator.response import Condition, simulate_many
from tests.service.conftest import DRIVEN_ENCODER, FLYWHEEL_PICKUP, Service
from tests.service.jobs.test_jobs import wait_job
from tests.service.pipeline.machines import draw_machine

FS = 102_400.0
SENSORS = {"enc": "driven-encoder", "fly": "flywheel-pickup"}


@pytest.fixture(scope="module")
def machine_traces() -> tuple[list[tuple[str, bytes]], dict[str, float]]:
    """(sensor name, NPY bytes) of a drawn machine's healthy recordings at 22 and 34 Hz, and its truth."""
    machine, truth = draw_machine(load_parameter_set("paper"), 21)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        responses = simulate_many(machine, [Condition(22.0), Condition(34.0)], duration_s=3.0, warmup_s=2.0)
    out = []
    for r in responses:
        for name, preset in SENSORS.items():
            volts = synthesize_trace(r.time_s, r.absolute_angle(SENSOR_NODE[preset]), preset, sample_rate_hz=FS,
                                     noise_v=0.01, seed=len(out))
            buf = io.BytesIO()
            np.save(buf, volts.astype(np.float32))
            out.append((name, buf.getvalue()))
    return out, truth


def _upload(service: Service, asset: str, traces: list[tuple[str, bytes]]) -> list[int]:
    ids = []
    for i, (sensor, data) in enumerate(traces):
        fields = {"asset": asset, "sensor": sensor, "sample_rate_hz": "102400"}
        r = service.client.post("/api/v1/recordings", data=fields, files={"file": (f"t{i}.npy", data)},
                                headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    return ids


def test_calibration_job_stores_the_fitted_model_with_the_asset(
        service: Service, machine_traces: tuple[list[tuple[str, bytes]], dict[str, float]]) -> None:
    traces, truth = machine_traces
    name = service.create_asset(f"cal-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
    ids = _upload(service, name, traces)
    w = service.headers["writer"]
    r = service.client.post(f"/api/v1/assets/{name}/calibrate", json={"recording_ids": ids}, headers=w)
    assert r.status_code == 202, r.text
    assert r.json()["kind"] == "asset-calibrate" and r.headers["Location"] == f"/api/v1/jobs/{r.json()['id']}"
    job = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=240)
    assert job["status"] == "succeeded", job
    fitted = job["result"]["calibration"]["values"]
    assert abs(fitted["pressure.scale"] / truth["pressure.scale"] - 1.0) < 0.10
    asset = service.client.get(f"/api/v1/assets/{name}", headers=w).json()
    params = DrivetrainParameters.from_dict(asset["params"]["parameters"])
    assert params.pressure.scale == pytest.approx(fitted["pressure.scale"])
    assert params.source("pressure.scale").startswith("fitted to recordings: 4 healthy recording(s)")
    assert asset["params"]["calibration"]["recording_ids"] == sorted(ids)


def test_bad_calibration_requests_are_problems(
        service: Service, machine_traces: tuple[list[tuple[str, bytes]], dict[str, float]]) -> None:
    traces, _ = machine_traces
    w = service.headers["writer"]
    mine = service.create_asset(f"cal-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
    other = service.create_asset(f"cal-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    (foreign,) = _upload(service, other, traces[:1])
    before = service.client.get(f"/api/v1/assets/{mine}", headers=w).json()
    cases = [
        (f"/api/v1/assets/{mine}/calibrate", {"recording_ids": [2147483600]}, 404, "recording_ids"),
        (f"/api/v1/assets/{mine}/calibrate", {"recording_ids": [foreign]}, 422, "recording_ids"),
        (f"/api/v1/assets/{mine}/calibrate", {"recording_ids": []}, 422, "recording_ids"),
        (f"/api/v1/assets/{mine}/calibrate", {"recording_ids": [foreign], "parameters": "/etc/passwd"}, 422,
         "parameters"),
        ("/api/v1/assets/no-such-asset/calibrate", {"recording_ids": [foreign]}, 404, None),
    ]
    for url, body, status, field in cases:
        r = service.client.post(url, json=body, headers=w)
        assert r.status_code == status, (body, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        problem = r.json()
        assert problem["code"] and problem["status"] == status
        if field is not None:
            assert problem["field"] == field, problem
    r = service.client.post(f"/api/v1/assets/{mine}/calibrate", json={"recording_ids": [foreign]},
                            headers=service.headers["reader"])
    assert r.status_code == 403
    assert service.client.get(f"/api/v1/assets/{mine}", headers=w).json() == before
