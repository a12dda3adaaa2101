"""Baselines API: listing, detail, atomic activation, job submission and its refusals."""

from __future__ import annotations

import uuid
from typing import Any

import pytest
from sqlalchemy import select

from service.store.baselines import store_baseline
from service.store.models import Asset, Sensor
from tests.service.conftest import DRIVEN_ENCODER, Service


def _asset_with_baselines(service: Service) -> tuple[str, list[int]]:
    name = service.create_asset(f"bl-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    ids = []
    for seed in (1, 2):
        with service.sessions.begin() as s:
            asset = s.scalars(select(Asset).where(Asset.name == name)).one()
            sensor = s.scalars(select(Sensor).where(Sensor.asset_id == asset.id)).one()
            row = store_baseline(
                session=s,
                sensor=sensor,
                source="simulation",
                data={"speeds_hz": [20.0], "seed": seed},
                provenance={"seed": seed},
            )
            ids.append(row.id)
    return name, ids


class TestBaselines:
    def test_new_baseline_is_active_and_activation_switches(self, service: Service) -> None:
        name, (b1, b2) = _asset_with_baselines(service)
        h = service.headers["reader"]
        listing = service.client.get("/api/v1/baselines", params={"asset": name}, headers=h).json()
        assert [b["id"] for b in listing["data"]] == [b2, b1]  # newest first
        assert [b["active"] for b in listing["data"]] == [True, False]
        detail = service.client.get(f"/api/v1/baselines/{b1}", headers=h).json()
        assert detail["data"] == {"speeds_hz": [20.0], "seed": 1} and detail["sensor"] == "enc"
        r = service.client.post(f"/api/v1/baselines/{b1}/activate", headers=service.headers["writer"])
        assert r.status_code == 200 and r.json()["active"] is True
        asset = service.client.get(f"/api/v1/assets/{name}", headers=h).json()
        assert asset["sensors"][0]["active_baseline_id"] == b1

    def test_reader_cannot_activate(self, service: Service) -> None:
        _, (b1, _) = _asset_with_baselines(service)
        r = service.client.post(f"/api/v1/baselines/{b1}/activate", headers=service.headers["reader"])
        assert r.status_code == 403

    def test_unknown_404(self, service: Service) -> None:
        h = service.headers["writer"]
        assert service.client.get("/api/v1/baselines/2147483647", headers=h).status_code == 404
        assert service.client.post("/api/v1/baselines/2147483647/activate", headers=h).status_code == 404

    @pytest.mark.parametrize(
        ("body", "field"),
        [
            ({"asset": "beta14-tmc40p", "sensor": "driven-encoder", "speeds_hz": []}, "speeds_hz"),
            (
                {"asset": "beta14-tmc40p", "sensor": "driven-encoder", "speeds_hz": [0.5]},
                "speeds_hz.0",
            ),
            ({"asset": "beta14-tmc40p", "sensor": "driven-encoder", "variants": 0}, "variants"),
            ({"asset": "beta14-tmc40p", "sensor": "driven-encoder", "seed": -1}, "seed"),
            ({"asset": "beta14-tmc40p", "sensor": "driven-encoder", "mean_load": "heavy"}, "mean_load"),
            ({"asset": "beta14-tmc40p", "sensor": "driven-encoder", "backlash_um": -1.0}, "backlash_um"),
        ],
    )
    def test_simulate_bad_input(self, service: Service, body: dict[str, Any], field: str) -> None:
        r = service.client.post("/api/v1/baselines/simulate", json=body, headers=service.headers["writer"])
        assert r.status_code == 422 and r.json()["field"] == field

    @pytest.mark.parametrize(
        ("body", "field"),
        [
            ({"asset": "no-such", "sensor": "driven-encoder"}, "asset"),
            ({"asset": "beta14-tmc40p", "sensor": "nope"}, "sensor"),
        ],
    )
    def test_simulate_names_nothing_404(self, service: Service, body: dict[str, Any], field: str) -> None:
        r = service.client.post("/api/v1/baselines/simulate", json=body, headers=service.headers["writer"])
        assert r.status_code == 404 and r.json()["field"] == field

    @pytest.mark.parametrize(("field", "value"), [("variants", "20"), ("seed", 1.5), ("activate", 1),
                                                  ("backlash_um", "103")])
    def test_simulate_types_not_coerced(self, service: Service, field: str, value: Any) -> None:
        body = {"asset": "beta14-tmc40p", "sensor": "driven-encoder", field: value}
        r = service.client.post("/api/v1/baselines/simulate", json=body, headers=service.headers["writer"])
        assert r.status_code == 422 and r.json()["field"] == field, r.text

    def test_simulate_accepted(self, service: Service) -> None:
        body = {
            "asset": "beta14-tmc40p",
            "sensor": "driven-encoder",
            "speeds_hz": [20.0],
            "variants": 2,
        }
        r = service.client.post("/api/v1/baselines/simulate", json=body, headers=service.headers["writer"])
        assert r.status_code == 202 and r.json()["kind"] == "baseline-simulate"

    def test_from_recordings_unknown_ids(self, service: Service) -> None:
        r = service.client.post(
            "/api/v1/baselines/from-recordings",
            json={"recording_ids": [2147483600, 2147483601, 2147483602]},
            headers=service.headers["writer"],
        )
        assert r.status_code == 404 and r.json()["field"] == "recording_ids"


class TestSimulatedBaselineJob:
    """The simulation orchestration (the lead's service/baselines.py) run as a job.

    Skipped until that module is on main.
    """

    def test_small_simulation_job_activates_baseline(self, service: Service) -> None:
        pytest.importorskip("service.pipeline.simulated", reason="service/baselines.py is not on main yet")
        from tests.service.jobs.test_jobs import wait_job

        w = service.headers["writer"]
        # a fresh asset: no active baseline that the new one would have to cover
        name = service.create_asset(f"sim-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        body = {"asset": name, "sensor": "enc", "speeds_hz": [20.0], "variants": 2, "seed": 3, "activate": True,
                "mean_load": "propeller", "backlash_um": 103.0}
        r = service.client.post("/api/v1/baselines/simulate", json=body, headers=w)
        assert r.status_code == 202, r.text
        job = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=80)
        assert job["status"] == "succeeded", job
        assert job["progress"] == 1.0 and job["baseline_id"] is not None
        b = service.client.get(f"/api/v1/baselines/{job['baseline_id']}", headers=w).json()
        assert b["active"] and b["source"] == "simulation" and b["provenance"]["seed"] == 3
        loaded = {"mean_load": "propeller", "backlash_um": 103.0}
        assert b["provenance"]["operating_point"] == loaded  # the job's, and the library's own below
        assert b["provenance"]["library"]["parameters"]["operating_point"] == loaded


class TestBootstrapQueue:
    def test_one_job_per_sensor_without_baseline(self, fresh_db, tmp_path) -> None:  # type: ignore[no-untyped-def]
        from service.app import queue_missing_baselines
        from service.store.db import make_engine, make_session_factory, migrate
        from service.store.models import Job

        engine = make_engine(fresh_db.url)
        migrate(engine)
        sessions = make_session_factory(engine)
        with sessions.begin() as s:
            first = queue_missing_baselines(session=s)
        with sessions() as s:
            jobs = {j.id: j for j in s.scalars(select(Job))}
        assert sorted(jobs) == sorted(first) and len(first) == 2
        assert {(j.params["asset"], j.params["sensor"]) for j in jobs.values()} == {
            ("beta14-tmc40p", "driven-encoder"),
            ("beta14-tmc40p", "flywheel-pickup"),
        }
        assert all(j.params["speeds_hz"] == [20.0, 24.0, 28.0, 32.0, 36.0, 40.0] for j in jobs.values())
        with sessions.begin() as s:  # queued already: nothing new
            assert queue_missing_baselines(session=s) == []
        with sessions.begin() as s:  # an active baseline for one sensor, the other job failed
            sensor = s.scalars(select(Sensor).where(Sensor.name == "driven-encoder")).one()
            store_baseline(session=s, sensor=sensor, source="simulation", data={}, provenance={})
            for j in s.scalars(select(Job)):
                j.status = "failed"
        with sessions.begin() as s:
            again = queue_missing_baselines(session=s)
            assert [s.get(Job, i).params["sensor"] for i in again] == ["flywheel-pickup"]  # type: ignore[union-attr]
        engine.dispose()
