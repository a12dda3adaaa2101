"""``POST /api/v1/assets/{asset}/calibrate``: the job fits the asset's model to its stored healthy
recordings (SQLite and PostgreSQL), and bad input gets a problem body with the store unchanged.

Truth: the parameters of the machine this test draws (tests/service/pipeline/machines.py), whose
traces are uploaded as any recording is.
"""

from __future__ import annotations

import io
import uuid
import warnings
from typing import Any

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
from tests.service.ui.test_auth import sign_in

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


@pytest.fixture(scope="module")
def calibrated(service: Service, machine_traces: tuple[list[tuple[str, bytes]], dict[str, float]]
               ) -> tuple[str, list[int], dict[str, Any]]:
    """An asset of the drawn machine calibrated through the API: its name, the recordings, the job."""
    traces, _ = machine_traces
    name = service.create_asset(f"cal-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
    ids = _upload(service, name, traces)
    w = service.headers["writer"]
    r = service.client.post(f"/api/v1/assets/{name}/calibrate", json={"recording_ids": ids}, headers=w)
    assert r.status_code == 202, r.text
    assert r.json()["kind"] == "asset-calibrate" and r.headers["Location"] == f"/api/v1/jobs/{r.json()['id']}"
    job = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=240)
    assert job["status"] == "succeeded", job
    return name, ids, job


def test_calibration_job_stores_the_fitted_model_with_the_asset(
        service: Service, machine_traces: tuple[list[tuple[str, bytes]], dict[str, float]],
        calibrated: tuple[str, list[int], dict[str, Any]]) -> None:
    _, truth = machine_traces
    name, ids, job = calibrated
    w = service.headers["writer"]
    fitted = job["result"]["calibration"]["values"]
    assert abs(fitted["pressure.scale"] / truth["pressure.scale"] - 1.0) < 0.10
    asset = service.client.get(f"/api/v1/assets/{name}", headers=w).json()
    params = DrivetrainParameters.from_dict(asset["params"]["parameters"])
    assert params.pressure.scale == pytest.approx(fitted["pressure.scale"])
    assert params.source("pressure.scale").startswith("fitted to recordings: 4 healthy recording(s)")
    assert asset["params"]["calibration"]["recording_ids"] == sorted(ids)


def _encoder_npy(responses: list[Any], seed: int) -> list[bytes]:
    out = []
    for i, r in enumerate(responses):
        volts = synthesize_trace(r.time_s, r.absolute_angle(SENSOR_NODE["driven-encoder"]), "driven-encoder",
                                 sample_rate_hz=FS, noise_v=0.01, seed=seed + i)
        buf = io.BytesIO()
        np.save(buf, volts.astype(np.float32))
        out.append(buf.getvalue())
    return out


def test_commissioning_a_calibrated_asset_states_its_minimum_detectable_faults(
        service: Service, calibrated: tuple[str, list[int], dict[str, Any]]) -> None:
    """The commissioned baseline of a calibrated asset carries the calibrated model's misfire and crack
    signatures, and a diagnosis against it states the machine's minimum detectable misfire and crack.

    Truth from outside the code under test: the drawn machine's healthy records (three per speed, each
    with its own combustion imbalance) define the bands; the stated misfire fraction must be one a
    misfire of the drawn machine itself (simulated here, through the same upload) is found at."""
    name, _, job = calibrated
    machine, _ = draw_machine(load_parameter_set("paper"), 21)
    w = service.headers["writer"]
    conditions = [Condition(s, combustion_imbalance=d) for s in (22.0, 34.0) for d in (-0.01, 0.0, 0.01)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsteadyResponseWarning)
        healthy = simulate_many(machine, conditions, duration_s=3.0, warmup_s=2.0)
        probes = simulate_many(machine, [Condition(22.0), Condition(22.0, misfire_cylinder=1, misfire_fraction=1.0)],
                               duration_s=3.0, warmup_s=2.0)
    ids = _upload(service, name, [("enc", b) for b in _encoder_npy(healthy, 50)])
    r = service.client.post(f"/api/v1/assets/{name}/commission",
                            json={"sensor": "enc", "recording_ids": ids, "activate": True}, headers=w)
    assert r.status_code == 202, r.text
    done = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=300)
    assert done["status"] == "succeeded", done
    assert done["result"]["activated"] is True
    signatures = done["result"]["signatures"]
    assert signatures["calibration_job_id"] == job["id"]
    assert signatures["pressure.scale"].startswith("fitted to recordings")
    b = service.client.get(f"/api/v1/baselines/{done['result']['baseline_id']}", headers=w).json()
    data = b["data"]
    assert data["severity"]["metadata"]["crack_signatures_basis"].startswith("commissioned")
    assert "misfire_signatures" in data["severity"]["metadata"]
    stated = {round(row["crank_hz"]): row for row in data["metadata"]["minimum_detectable"]}
    assert sorted(stated) == [22, 34]
    assert data["metadata"]["commissioning"]["crack_gate"].startswith("the crack signatures of the machine's "
                                                                      "calibrated model")
    diagnoses = []
    for i, probe in enumerate(_encoder_npy(probes, 90)):
        r = service.client.post("/api/v1/recordings", data={"asset": name, "sensor": "enc", "sample_rate_hz": "102400"},
                                files={"file": (f"probe{i}.npy", probe)}, headers=w)
        assert r.status_code == 201, r.text
        diagnoses.append(r.json()["diagnosis"])
    for d in diagnoses:
        md = d["detail"]["minimum_detectable"]
        assert md is not None, d
        assert md["misfire_fraction"] is not None and 0.0 < md["misfire_fraction"] < 1.0, md
        assert md["crack_note"]
        assert "smallest detectable faults" in d["detail"]["detectability"]
    # a full misfire of the drawn machine, above the stated fraction, is found; its healthy record is normal
    healthy_diag, misfire_diag = diagnoses
    assert "misfire" in misfire_diag["verdict"], misfire_diag
    assert healthy_diag["verdict"] == "normal", healthy_diag
    # the baseline's page says it too
    sign_in(service, "reader")
    page = service.client.get(f"/ui/baselines/{done['result']['baseline_id']}")
    assert page.status_code == 200
    assert "Minimum detectable" in page.text and "smallest detectable faults" in page.text
    assert "fitted to recordings" in page.text
    service.client.cookies.clear()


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
