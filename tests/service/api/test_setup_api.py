"""Setup through the API as the pages use it: an asset from a sensor preset alone, edited later; the
alarm history filtered by state, asset, sensor and fault, with who acknowledged and when.

Truth: the presets' published sensor facts (DESIGN.md: a 60-hole encoder on the driven shaft, an
86-tooth flywheel pickup on the crankshaft; gear / pinion teeth for the driven shaft's crank ratio)
and the verdict sequence the test uploads (stand-in analysis, tests/service/api/_fake_analysis.py).
"""

from __future__ import annotations

import datetime as dt
import uuid
from typing import Any

import pytest
from numpy.testing import assert_allclose

from service.pipeline import analysis
from service.store.keys import create_key
from tests.service.api._fake_analysis import fake_analyse, trace_bytes
from tests.service.conftest import DRIVEN_ENCODER, Service


def _name(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


class TestAssetFromPreset:
    def test_preset_alone_fills_pulses_and_location(self, service: Service) -> None:
        body = {"name": _name("preset"), "pinion_teeth": 22, "gear_teeth": 47,
                "sensors": [{"name": "enc", "preset": "driven-encoder"}, {"name": "fly", "preset": "flywheel-pickup"}]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        s = {x["name"]: x for x in r.json()["sensors"]}
        assert (s["enc"]["pulses_per_rev"], s["enc"]["location"]) == (60, "driven-shaft")
        assert (s["fly"]["pulses_per_rev"], s["fly"]["location"]) == (86, "crankshaft")
        assert_allclose(s["enc"]["crank_ratio"], 47 / 22, rtol=1e-12)
        assert_allclose(s["fly"]["crank_ratio"], 1.0, rtol=0)

    def test_given_values_win_over_the_preset(self, service: Service) -> None:
        body = {"name": _name("own"), "pinion_teeth": 20, "gear_teeth": 50,
                "sensors": [{"name": "enc", "preset": "driven-encoder", "pulses_per_rev": 36,
                             "location": "crankshaft"}]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        (s,) = r.json()["sensors"]
        assert (s["pulses_per_rev"], s["location"], s["crank_ratio"]) == (36, "crankshaft", 1.0)

    def test_unknown_preset_is_a_problem(self, service: Service) -> None:
        body = {"name": _name("bad"), "pinion_teeth": 22, "gear_teeth": 47,
                "sensors": [{"name": "enc", "preset": "laser"}]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 422 and r.json()["field"] == "sensors.0.preset"
        r = service.client.get(f"/api/v1/assets/{body['name']}", headers=service.headers["reader"])
        assert r.status_code == 404


class TestAssetEdit:
    def test_edit_description_and_sensor(self, service: Service) -> None:
        name = service.create_asset(_name("edit"), DRIVEN_ENCODER)
        r = service.client.patch(f"/api/v1/assets/{name}", headers=service.headers["writer"],
                                 json={"description": "bench 2", "sensors": [{"name": "enc", "threshold_v": 2.5,
                                                                              "pulses_per_rev": 30}]})
        assert r.status_code == 200, r.text
        (s,) = r.json()["sensors"]
        assert r.json()["description"] == "bench 2"
        assert (s["pulses_per_rev"], s["threshold_v"], s["hysteresis_v"]) == (30, 2.5, None)
        # null: back to the preset's level; left out: unchanged
        r = service.client.patch(f"/api/v1/assets/{name}", headers=service.headers["writer"],
                                 json={"sensors": [{"name": "enc", "threshold_v": None}]})
        (s,) = r.json()["sensors"]
        assert (r.json()["description"], s["pulses_per_rev"], s["threshold_v"]) == ("bench 2", 30, None)

    def test_refusals_write_nothing(self, service: Service) -> None:
        name = service.create_asset(_name("edit"), DRIVEN_ENCODER)
        w = service.headers["writer"]
        r = service.client.patch(f"/api/v1/assets/{name}", headers=w,
                                 json={"description": "changed", "sensors": [{"name": "nope", "threshold_v": 1.0}]})
        assert r.status_code == 404 and r.json()["field"] == "sensors.0.name" and "enc" in r.json()["detail"]
        assert service.client.get(f"/api/v1/assets/{name}", headers=w).json()["description"] == ""
        r = service.client.patch(f"/api/v1/assets/{name}", headers=w, json={"sensors": [{"name": "enc",
                                                                                         "pulses_per_rev": 0}]})
        assert r.status_code == 422
        assert service.client.patch(f"/api/v1/assets/{name}", headers=w, json={"colour": "red"}).status_code == 422
        assert service.client.patch("/api/v1/assets/none-such", headers=w, json={}).status_code == 404
        r = service.client.patch(f"/api/v1/assets/{name}", headers=service.headers["reader"], json={})
        assert r.status_code == 403


@pytest.fixture
def history(service: Service, monkeypatch: pytest.MonkeyPatch) -> tuple[str, dict[str, Any]]:
    """Two sensors; enc: misfire opened, acknowledged by a named key, cleared by three normals; then
    misfire+crack open again. fly: one crack alarm. Recorded hourly from 2026-11-01 08:00 UTC."""
    monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
    fly = {**DRIVEN_ENCODER, "name": "fly"}
    name = service.create_asset(_name("hist"), DRIVEN_ENCODER, fly)
    t0 = dt.datetime(2026, 11, 1, 8, tzinfo=dt.UTC)
    n = 0

    def up(sensor: str, verdict: str) -> int:
        nonlocal n
        n += 1
        r = service.client.post(
            "/api/v1/recordings", headers=service.headers["writer"],
            data={"asset": name, "sensor": sensor, "recorded_at": (t0 + dt.timedelta(hours=n)).isoformat()},
            files={"file": ("t.npy", trace_bytes(verdict, 50.0, 10.0, n=n))})
        assert r.status_code == 201, r.text
        return int(r.json()["id"])

    with service.sessions.begin() as s:
        key = create_key(session=s, role="writer", name="j.smith")
    first = up("enc", "misfire")
    alarm = service.client.get("/api/v1/alarms", params={"asset": name},
                               headers=service.headers["reader"]).json()["data"][0]
    r = service.client.post(f"/api/v1/alarms/{alarm['id']}/acknowledge", json={"note": "injector swapped"},
                            headers={"X-API-Key": key.secret})
    assert r.status_code == 200, r.text
    cleared_by = [up("enc", "normal") for _ in range(3)][-1]
    up("enc", "misfire+crack")
    up("fly", "crack")
    return name, {"first": first, "cleared_by": cleared_by, "t0": t0}


class TestAlarmHistory:
    def get(self, service: Service, **params: Any) -> list[dict[str, Any]]:
        r = service.client.get("/api/v1/alarms", params=params, headers=service.headers["reader"])
        assert r.status_code == 200, r.text
        return list(r.json()["data"])

    def test_filters(self, service: Service, history: tuple[str, dict[str, Any]]) -> None:
        name, _ = history
        every = self.get(service, asset=name)
        assert sorted((a["sensor"], a["fault"], a["state"]) for a in every) == [
            ("enc", "crack", "active"), ("enc", "misfire", "active"), ("enc", "misfire", "cleared"),
            ("fly", "crack", "active")]
        cleared = self.get(service, asset=name, state="cleared")
        assert [(a["sensor"], a["fault"]) for a in cleared] == [("enc", "misfire")]
        assert {a["sensor"] for a in self.get(service, asset=name, fault="crack")} == {"enc", "fly"}
        assert [a["fault"] for a in self.get(service, asset=name, sensor="fly")] == ["crack"]
        assert self.get(service, asset=name, sensor="fly", fault="misfire") == []

    def test_who_acknowledged_and_recorded_times(self, service: Service, history: tuple[str, dict[str, Any]]) -> None:
        name, h = history
        (a,) = self.get(service, asset=name, state="cleared")
        assert a["acknowledged_by"] == "j.smith" and a["note"] == "injector swapped" and a["acknowledged_at"]
        assert a["opened_recording_id"] == h["first"] and a["cleared_recording_id"] == h["cleared_by"]
        assert dt.datetime.fromisoformat(a["opened_recorded_at"]) == h["t0"] + dt.timedelta(hours=1)
        assert dt.datetime.fromisoformat(a["cleared_recorded_at"]) == h["t0"] + dt.timedelta(hours=4)
        assert all(x["acknowledged_by"] is None for x in self.get(service, asset=name, state="active"))

    def test_refusals(self, service: Service, history: tuple[str, dict[str, Any]]) -> None:
        name, _ = history
        r = service.client.get("/api/v1/alarms", params={"asset": "none-such"}, headers=service.headers["reader"])
        assert r.status_code == 404 and r.headers["content-type"].startswith("application/problem+json")
        r = service.client.get("/api/v1/alarms", params={"asset": name, "sensor": "x"},
                               headers=service.headers["reader"])
        assert r.status_code == 404 and r.json()["field"] == "sensor"
        r = service.client.get("/api/v1/alarms", params={"sensor": "enc"}, headers=service.headers["reader"])
        assert r.status_code == 200 and {a["sensor"] for a in r.json()["data"]} <= {"enc"}
        assert any(a["asset"] == name for a in r.json()["data"])  # every asset's sensor of that name
        r = service.client.get("/api/v1/alarms", params={"fault": "rust"}, headers=service.headers["reader"])
        assert r.status_code == 422 and r.json()["field"] == "fault"
