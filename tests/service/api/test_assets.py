"""Assets API: the reference asset, creation, look-up, bad input."""

from __future__ import annotations

import uuid

from numpy.testing import assert_allclose

from tests.service.conftest import Service


def _new_asset(name: str) -> dict:  # type: ignore[type-arg]
    return {
        "name": name,
        "pinion_teeth": 20,
        "gear_teeth": 50,
        "sensors": [
            {
                "name": "enc",
                "preset": "driven-encoder",
                "location": "driven-shaft",
                "pulses_per_rev": 120,
                "threshold_v": 2.5,
            },
            {
                "name": "fly",
                "preset": "flywheel-pickup",
                "location": "crankshaft",
                "pulses_per_rev": 90,
            },
        ],
    }


class TestAssets:
    def test_reference_asset(self, service: Service) -> None:
        r = service.client.get("/api/v1/assets/beta14-tmc40p", headers=service.headers["reader"])
        assert r.status_code == 200
        a = r.json()
        assert (a["pinion_teeth"], a["gear_teeth"]) == (22, 47)
        s = {x["name"]: x for x in a["sensors"]}
        assert s["driven-encoder"]["pulses_per_rev"] == 60
        assert_allclose(s["driven-encoder"]["threshold_v"], 3.5, rtol=0)
        assert_allclose(s["driven-encoder"]["crank_ratio"], 47 / 22, rtol=1e-12)
        assert s["flywheel-pickup"]["pulses_per_rev"] == 86
        assert s["flywheel-pickup"]["threshold_v"] is None

    def test_create_and_list(self, service: Service) -> None:
        name = f"rig-{uuid.uuid4().hex[:8]}"
        r = service.client.post("/api/v1/assets", json=_new_asset(name), headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        sensors = {x["name"]: x for x in r.json()["sensors"]}
        assert_allclose(sensors["enc"]["crank_ratio"], 50 / 20, rtol=1e-12)  # gear / pinion
        assert_allclose(sensors["fly"]["crank_ratio"], 1.0, rtol=0)
        names = [
            a["name"] for a in service.client.get("/api/v1/assets", headers=service.headers["reader"]).json()["data"]
        ]
        assert name in names and "beta14-tmc40p" in names

    def test_nul_in_free_form_params_422_nothing_stored(self, service: Service) -> None:
        """PostgreSQL's jsonb cannot hold a NUL: one nested anywhere in ``params`` is named and refused."""
        name = f"rig-{uuid.uuid4().hex[:8]}"
        body = {**_new_asset(name), "params": {"notes": [{"k\x00ey": "v"}]}}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 422 and r.json()["field"] == "params", r.text
        assert service.client.get(f"/api/v1/assets/{name}", headers=service.headers["reader"]).status_code == 404

    def test_duplicate_name_409(self, service: Service) -> None:
        name = f"rig-{uuid.uuid4().hex[:8]}"
        h = service.headers["writer"]
        assert service.client.post("/api/v1/assets", json=_new_asset(name), headers=h).status_code == 201
        r = service.client.post("/api/v1/assets", json=_new_asset(name), headers=h)
        assert r.status_code == 409 and r.json()["field"] == "name"

    def test_bad_input_422_and_nothing_stored(self, service: Service) -> None:
        h = service.headers["writer"]
        name = f"rig-{uuid.uuid4().hex[:8]}"
        bad = _new_asset(name)
        bad["sensors"][0]["pulses_per_rev"] = 0
        r = service.client.post("/api/v1/assets", json=bad, headers=h)
        assert r.status_code == 422 and r.json()["field"] == "sensors.0.pulses_per_rev"
        dup = _new_asset(name)
        dup["sensors"][1]["name"] = "enc"
        r = service.client.post("/api/v1/assets", json=dup, headers=h)
        assert r.status_code == 422 and r.json()["field"] == "sensors"
        nan = _new_asset(name)
        nan["params"] = {"x": float("nan")}
        r = service.client.post(
            "/api/v1/assets",
            content=__import__("json").dumps(nan),
            headers={**h, "content-type": "application/json"},
        )
        assert r.status_code == 422
        assert service.client.get(f"/api/v1/assets/{name}", headers=h).status_code == 404

    def test_unknown_asset_404(self, service: Service) -> None:
        r = service.client.get("/api/v1/assets/no-such-rig", headers=service.headers["reader"])
        assert r.status_code == 404 and r.json()["code"] == "not-found"
