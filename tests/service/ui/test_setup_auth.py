"""The setup requests of the pages (TestClient, SQLite and PostgreSQL): CSRF header and writer role first,
then the API's RFC 9457 bodies for bad input; a refused request writes nothing.

Truth: the API's own answer to the same bad body (status, code and field compared), and the store read
back through the API after each refusal.
"""

from __future__ import annotations

import uuid
from typing import Any

from tests.service.conftest import Service
from tests.service.ui.test_auth import fresh_client, sign_in  # noqa: F401  (fixture)

PROBLEM = "application/problem+json"


def _asset(name: str) -> dict[str, Any]:
    return {"name": name, "pinion_teeth": 22, "gear_teeth": 47,
            "sensors": [{"name": "enc", "preset": "driven-encoder"}]}


class TestNewAsset:
    def test_csrf_role_and_problems(self, fresh_client: Service) -> None:  # noqa: F811
        c = fresh_client.client
        name = f"ui-{uuid.uuid4().hex[:8]}"
        csrf = sign_in(fresh_client, "reader")
        r = c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": csrf})
        assert r.status_code == 403 and r.headers["content-type"] == PROBLEM and "writer" in r.json()["detail"]
        csrf = sign_in(fresh_client, "writer")
        r = c.post("/ui/new-asset", json=_asset(name))
        assert r.status_code == 403 and r.headers["content-type"] == PROBLEM
        r = c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": "forged"})
        assert r.status_code == 403
        assert c.get(f"/api/v1/assets/{name}", headers=fresh_client.headers["reader"]).status_code == 404
        # bad input: the same problem as the API's
        bad = {**_asset(name), "pinion_teeth": 0}
        r = c.post("/ui/new-asset", json=bad, headers={"X-CSRF-Token": csrf})
        api = c.post("/api/v1/assets", json=bad, headers=fresh_client.headers["writer"])
        assert r.headers["content-type"] == api.headers["content-type"] == PROBLEM
        assert (r.status_code, r.json()["code"], r.json()["field"]) == (422, api.json()["code"], "pinion_teeth")
        assert api.json()["field"] == "pinion_teeth"
        r = c.post("/ui/new-asset", content=b"not json", headers={"X-CSRF-Token": csrf,
                                                                  "content-type": "application/json"})
        assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
        assert c.get(f"/api/v1/assets/{name}", headers=fresh_client.headers["reader"]).status_code == 404
        # accepted: a preset alone fills the sensor
        r = c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": csrf})
        assert (r.status_code, r.json()["url"]) == (201, f"/ui/assets/{name}")
        (s,) = c.get(f"/api/v1/assets/{name}", headers=fresh_client.headers["reader"]).json()["sensors"]
        assert (s["pulses_per_rev"], s["location"]) == (60, "driven-shaft")
        r = c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": csrf})
        assert r.status_code == 409 and r.json()["field"] == "name"
        c.cookies.clear()
        r = c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": csrf})
        assert r.status_code == 401 and r.headers["content-type"] == PROBLEM

    def test_edit_refusals_write_nothing(self, fresh_client: Service) -> None:  # noqa: F811
        c = fresh_client.client
        name = f"ui-{uuid.uuid4().hex[:8]}"
        csrf = sign_in(fresh_client, "writer")
        assert c.post("/ui/new-asset", json=_asset(name), headers={"X-CSRF-Token": csrf}).status_code == 201
        r = c.post(f"/ui/assets/{name}/edit", json={"description": "x", "sensors": [{"name": "nope"}]},
                   headers={"X-CSRF-Token": csrf})
        assert r.status_code == 404 and r.json()["field"] == "sensors.0.name"
        assert c.get(f"/api/v1/assets/{name}", headers=fresh_client.headers["reader"]).json()["description"] == ""
        r = c.post(f"/ui/assets/{name}/edit", json={"description": "bench"}, headers={"X-CSRF-Token": csrf})
        assert (r.status_code, r.json()["url"]) == (200, f"/ui/assets/{name}")
        assert c.get(f"/api/v1/assets/{name}", headers=fresh_client.headers["reader"]).json()["description"] == "bench"
        assert c.get("/ui/assets/none-such/edit").status_code == 404


class TestBaselineRequests:
    def test_simulate_and_activate_refusals(self, fresh_client: Service) -> None:  # noqa: F811
        c = fresh_client.client
        csrf = sign_in(fresh_client, "writer")
        h = {"X-CSRF-Token": csrf}
        r = c.post("/ui/baselines/simulate", json={"asset": "none-such", "sensor": "enc"}, headers=h)
        assert r.status_code == 404 and r.json()["field"] == "asset"
        r = c.post("/ui/baselines/simulate", json={"asset": "beta14-tmc40p", "sensor": "driven-encoder",
                                                    "speeds_hz": [5.0]}, headers=h)
        assert r.status_code == 422 and r.json()["field"].startswith("speeds_hz")
        r = c.post("/ui/baselines/999999/activate", json={}, headers=h)
        assert r.status_code == 404 and r.headers["content-type"] == PROBLEM
        r = c.post("/ui/baselines/1/activate", json={"force": "maybe"}, headers=h)
        assert r.status_code == 422 and r.json()["field"] == "force"
        assert c.get("/ui/jobs/999999").status_code == 404
        assert "Baselines" in c.get("/ui/baselines").text
        r = c.get("/ui/baselines", params={"asset": "none-such"})  # a page: the sentence in HTML
        assert r.status_code == 404 and "unknown asset" in r.text and r.headers["content-type"].startswith("text/html")
        assert c.get("/ui/alarms", params={"state": "bogus"}).status_code == 422
        assert c.get("/ui/alarms", params={"asset": "none-such"}).status_code == 404
