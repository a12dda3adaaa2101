"""Schema nits the attack run found, each as a case: the ``Allow`` header, coercion, unknown parameters.

Independent truth: the OpenAPI document the app publishes (which methods each path has) and
the JSON types of the request (a string is not a number, ``0`` is not a date-time).
"""

from __future__ import annotations

import pytest

from tests.service.conftest import Service

HTTP_METHODS = {"get", "put", "post", "delete", "patch"}


class TestAllowHeader:
    def test_405_lists_every_method_of_the_path(self, service: Service) -> None:
        spec = service.client.app.openapi()  # type: ignore[attr-defined]
        checked = 0
        for path, item in spec["paths"].items():
            methods = {m for m in item if m in HTTP_METHODS}
            assert "put" not in methods  # no operation takes PUT: it is refused on every path
            url = path.replace("{recording_id}", "1").replace("{baseline_id}", "1").replace("{name}", "x") \
                .replace("{key_id}", "1").replace("{job_id}", "1").replace("{alarm_id}", "1") \
                .replace("{diagnosis_id}", "1")
            r = service.client.request("PUT", url, headers=service.headers["admin"])
            assert r.status_code == 405, (path, r.status_code)
            allow = {m.strip().lower() for m in r.headers["allow"].split(",")}
            assert methods <= allow, (path, methods, allow)
            assert r.json()["code"] == "method-not-allowed"
            checked += 1
        assert checked >= 20
        # the path that was reported: GET and DELETE of one recording
        r = service.client.put("/api/v1/recordings/1", headers=service.headers["admin"])
        assert {"GET", "DELETE"} <= {m.strip() for m in r.headers["allow"].split(",")}


class TestNoCoercion:
    @pytest.mark.parametrize("value", ["0", "1700000000", "-1.5e3"])
    def test_a_number_is_no_date_time(self, service: Service, value: str) -> None:
        for path in ("/api/v1/diagnoses", "/api/v1/recordings"):
            r = service.client.get(path, params={"until": value}, headers=service.headers["reader"])
            assert r.status_code == 422 and r.json()["field"] == "until", r.text

    @pytest.mark.parametrize(("sensor", "field"), [({"hysteresis_v": "0.2"}, "sensors.0.hysteresis_v"),
                                                   ({"pulses_per_rev": "60"}, "sensors.0.pulses_per_rev"),
                                                   ({"threshold_v": True}, "sensors.0.threshold_v")])
    def test_json_types_are_kept(self, service: Service, sensor: dict[str, object], field: str) -> None:
        body = {"name": "strict-x", "pinion_teeth": 22, "gear_teeth": 47,
                "sensors": [{"name": "e", "preset": "driven-encoder", "location": "driven-shaft",
                             "pulses_per_rev": 60, **sensor}]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 422 and r.json()["field"] == field, r.text

    def test_integral_numbers_are_integers(self, service: Service) -> None:
        import uuid

        body = {"name": f"int-{uuid.uuid4().hex[:6]}", "pinion_teeth": 22.0, "gear_teeth": 47,
                "sensors": [{"name": "e", "preset": "driven-encoder", "location": "driven-shaft",
                             "pulses_per_rev": 60.0, "hysteresis_v": 1}]}
        r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
        assert r.status_code == 201, r.text
        assert r.json()["pinion_teeth"] == 22 and r.json()["sensors"][0]["pulses_per_rev"] == 60


class TestUnknownQueryParameters:
    @pytest.mark.parametrize("path", ["/api/v1/recordings", "/api/v1/alarms", "/api/v1/baselines", "/api/v1/jobs"])
    def test_refused_by_name(self, service: Service, path: str) -> None:
        r = service.client.get(path, params={"assett": "x"}, headers=service.headers["admin"])
        assert r.status_code == 422 and r.json()["field"] == "assett", r.text
        assert "unknown query parameter" in r.json()["detail"]
