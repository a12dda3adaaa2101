"""``POST /api/v1/assets/{asset}/commission``: a baseline from an asset's own stored recordings.

On SQLite and PostgreSQL (the ``service`` fixture), through real uploads. Independent truth:
the traces are synthesised from a closed-form shaft angle by the simulator's encoder model
with hole errors and an eccentricity drawn here (``tests/diagnostics/signals.py``) and engine
orders only: a commissioned baseline must hold the encoder's spacing, and a new healthy
upload judged against it must be extracted through it and be normal.
"""

from __future__ import annotations

import datetime as dt
import uuid
from typing import Any

import numpy as np
import pytest
from sqlalchemy import func, select

from service.store.models import Baseline, Job
from tests.diagnostics.signals import FS, component_trace
from tests.service.api.test_upload import _npy, _post
from tests.service.conftest import DRIVEN_ENCODER, FLYWHEEL_PICKUP, Service
from tests.service.jobs.test_jobs import wait_job

N = 60
HOLES = (np.random.default_rng(41).normal(0.0, np.deg2rad(0.15), N)
         + np.deg2rad(0.25) * np.sin(2 * np.pi * np.arange(N) / N + 0.4))
ENGINE = (("0.5x", 60.0, 0.3), ("1x", 30.0, 1.0), ("1.5x", 20.0, 0.2))
DAY0 = dt.datetime(2026, 10, 1, 8, 0, tzinfo=dt.UTC)
SPEEDS = (22.0, 22.0, 22.0, 30.0, 30.0, 30.0)


def _upload(service: Service, asset: str, speed_hz: float, seed: int, at: dt.datetime) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    tones = [(lab, a * (1.0 + 0.03 * rng.normal()), p) for lab, a, p in ENGINE]
    trace, _ = component_trace("driven-encoder", speed_hz + rng.uniform(-0.3, 0.3), tones, duration_s=6.0,
                               geometric_error_rad=HOLES, noise_v=0.02, seed=seed,
                               start_angle_rad=float(rng.uniform(0, 2 * np.pi)))
    fields = {"asset": asset, "sensor": "enc", "sample_rate_hz": str(FS), "recorded_at": at.isoformat()}
    r = _post(service, fields, (f"c{seed}.npy", _npy(trace.voltage.astype(np.float32))))
    assert r.status_code == 201, r.text
    return r.json()  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def machine(service: Service) -> tuple[str, list[int]]:
    asset = service.create_asset(f"com-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
    ids = [_upload(service, asset, s, 100 + i, DAY0 + dt.timedelta(days=i))["id"] for i, s in enumerate(SPEEDS)]
    return asset, ids


def _commission(service: Service, asset: str, body: dict[str, Any]) -> Any:
    return service.client.post(f"/api/v1/assets/{asset}/commission", json=body, headers=service.headers["writer"])


def _done(service: Service, r: Any) -> dict[str, Any]:
    assert r.status_code == 202, r.text
    assert r.headers["Location"] == f"/api/v1/jobs/{r.json()['id']}"
    job = wait_job(service.client, service.headers["writer"], r.json()["id"], {"succeeded", "failed"}, timeout_s=300)
    assert job["status"] == "succeeded", job
    return job


class TestCommissionJob:
    def test_by_ids_stores_a_candidate_with_its_coverage(self, service: Service,
                                                         machine: tuple[str, list[int]]) -> None:
        asset, ids = machine
        job = _done(service, _commission(service, asset, {"sensor": "enc", "recording_ids": ids,
                                                          "crack_gate": "reference"}))
        assert job["kind"] == "baseline-commission" and job["result"]["activated"] is False
        tol = job["result"]["tolerance"]
        assert (tol["coverage"], tol["confidence"]) == (0.99, 0.95)
        assert [s["records"] for s in tol["speeds"]] == [3, 3]
        b = service.client.get(f"/api/v1/baselines/{job['baseline_id']}", headers=service.headers["reader"]).json()
        assert not b["active"] and b["source"] == "recordings"
        assert b["provenance"]["recording_ids"] == sorted(ids)
        assert b["data"]["encoder_calibration"]["pulses_per_rev"] == N
        assert b["data"]["metadata"]["commissioning"]["self_calibrated"] is True
        # the crack gate: the reference model's tables re-based on this machine
        assert b["data"]["severity"]["metadata"]["crack_signatures_basis"].startswith("commissioned")

    def test_by_window_and_activated_judges_new_uploads_through_it(self, service: Service,
                                                                   machine: tuple[str, list[int]]) -> None:
        asset, ids = machine
        body = {"sensor": "enc", "recorded_from": DAY0.isoformat(),
                "recorded_until": (DAY0 + dt.timedelta(days=len(SPEEDS))).isoformat(), "activate": True}
        job = _done(service, _commission(service, asset, body))
        assert job["result"]["activated"] is True
        b = service.client.get(f"/api/v1/baselines/{job['baseline_id']}", headers=service.headers["reader"]).json()
        assert b["active"] and b["provenance"]["recording_ids"] == sorted(ids)
        assert b["data"]["severity"] is None  # ungated by default
        assert b["data"]["metadata"]["commissioning"]["crack_gate"].startswith("no crack signatures")
        new = _upload(service, asset, 26.0, 999, DAY0 + dt.timedelta(days=30))
        quality = new["extraction"]["quality"]
        assert quality["calibration_applied"] is True and quality["calibration_match"] > 0.9
        assert new["diagnosis"]["verdict"] == "normal", new["diagnosis"]
        assert new["extraction"]["components"]["1fd"] < 0.2  # the eccentricity is calibrated out


class TestCommissionRefusals:
    def _jobs(self, service: Service) -> tuple[int, int]:
        with service.sessions() as s:
            return (s.scalar(select(func.count()).select_from(Job)) or 0,
                    s.scalar(select(func.count()).select_from(Baseline)) or 0)

    @pytest.mark.parametrize(("body", "status", "code"), [
        ({"sensor": "nope", "recording_ids": [1, 2]}, 404, "not-found"),
        ({"sensor": "enc", "recording_ids": [2147483600, 2147483601]}, 404, "unknown-recording"),
        ({"sensor": "enc", "recorded_from": "2020-01-01T00:00:00Z", "recorded_until": "2020-02-01T00:00:00Z"},
         404, "no-recordings"),
        ({"sensor": "enc", "recorded_from": "2020-02-01T00:00:00Z", "recorded_until": "2020-01-01T00:00:00Z"},
         404, "no-recordings"),  # an empty window
        ({"sensor": "enc", "recording_ids": [1, 2], "tolerance_hz": "1"}, 422, None),  # no coercion
        ({"sensor": "enc"}, 422, None),
        ({"sensor": "enc", "recording_ids": [1, 2], "recorded_from": "2020-01-01T00:00:00Z"}, 422, None),
        ({"sensor": "enc", "recording_ids": [1, 2], "coverage": 1.0}, 422, None),
    ])
    def test_bad_bodies(self, service: Service, machine: tuple[str, list[int]], body: dict[str, Any], status: int,
                        code: str | None) -> None:
        asset, _ = machine
        before = self._jobs(service)
        r = _commission(service, asset, body)
        assert r.status_code == status, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        if code is not None:
            assert r.json()["code"] == code, r.json()
        assert self._jobs(service) == before

    def test_too_few_per_speed(self, service: Service, machine: tuple[str, list[int]]) -> None:
        asset, ids = machine
        before = self._jobs(service)
        r = _commission(service, asset, {"sensor": "enc", "recording_ids": ids, "grid_hz": [22.0, 30.0, 38.0]})
        assert r.status_code == 422 and r.json()["code"] == "too-few-recordings"
        assert "38 Hz: 0" in r.json()["detail"]
        r = _commission(service, asset, {"sensor": "enc", "recording_ids": ids[:2]})
        assert r.status_code == 422 and r.json()["code"] == "too-few-recordings"
        assert self._jobs(service) == before

    def test_unknown_asset_and_foreign_recordings(self, service: Service, machine: tuple[str, list[int]]) -> None:
        asset, ids = machine
        r = _commission(service, "no-such-asset", {"sensor": "enc", "recording_ids": ids})
        assert r.status_code == 404
        r = _commission(service, asset, {"sensor": "fly", "recording_ids": ids})
        assert r.status_code == 422 and r.json()["code"] == "foreign-recording"

    def test_readers_may_not(self, service: Service, machine: tuple[str, list[int]]) -> None:
        asset, ids = machine
        r = service.client.post(f"/api/v1/assets/{asset}/commission", json={"sensor": "enc", "recording_ids": ids},
                                headers=service.headers["reader"])
        assert r.status_code == 403


class TestCommissionFromThePage:
    """The asset page's commissioning form starts the same job; the baseline page states its coverage."""

    def test_form_job_and_baseline_page(self, service: Service, machine: tuple[str, list[int]]) -> None:
        from tests.service.ui.test_auth import sign_in

        asset, ids = machine
        c = service.client
        try:
            csrf = sign_in(service, "reader")
            assert f"/ui/assets/{asset}/commission" not in c.get(f"/ui/assets/{asset}").text  # no form for a reader
            form = {"csrf_token": csrf, "sensor": "enc", "since": DAY0.date().isoformat(),
                    "until": (DAY0 + dt.timedelta(days=len(SPEEDS) - 1)).date().isoformat()}
            assert c.post(f"/ui/assets/{asset}/commission", data=form, follow_redirects=False).status_code == 403
            csrf = sign_in(service, "writer")
            form["csrf_token"] = csrf
            assert f"/ui/assets/{asset}/commission" in c.get(f"/ui/assets/{asset}").text
            bad = {**form, "csrf_token": "forged"}
            assert c.post(f"/ui/assets/{asset}/commission", data=bad, follow_redirects=False).status_code == 403
            empty = {**form, "since": "2020-01-01", "until": "2020-01-31"}
            r = c.post(f"/ui/assets/{asset}/commission", data=empty, follow_redirects=False)
            assert r.status_code == 404 and "no recordings in the window" in r.text
            r = c.post(f"/ui/assets/{asset}/commission", data=form, follow_redirects=False)
            assert r.status_code == 303, r.text
            job_id = int(r.headers["location"].rsplit("job=", 1)[1])
            job = wait_job(c, service.headers["writer"], job_id, {"succeeded", "failed"}, timeout_s=300)
            assert job["status"] == "succeeded", job
            assert job["params"]["recording_ids"] == sorted(ids)
            page = c.get(r.headers["location"]).text
            assert f"Commissioning job #{job_id}" in page and f"baseline #{job['baseline_id']}" in page
            assert "stored as a candidate" in page
            page = c.get(f"/ui/baselines/{job['baseline_id']}").text
            assert "tolerance intervals covering 99 % of all healthy records with 95 % confidence" in page
            assert "1x: spread relative to 0.5x's level at each speed, its band covering 99.99 % of healthy" in page
            assert "self-calibrated from 6 records" in page
        finally:
            c.cookies.clear()
