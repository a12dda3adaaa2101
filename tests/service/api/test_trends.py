"""GET /api/v1/assets/{asset}/trends: one feature over time with its bands, keyset-paged (SQLite and PostgreSQL).

Truth: the values, bands and thresholds the stand-in analysis was told to return for each upload
(tests/service/api/_fake_analysis.py), and the recorded_at the test gave each upload.
"""

from __future__ import annotations

import datetime as dt
import uuid

import pytest
from numpy.testing import assert_allclose

from service.pipeline import analysis
from tests.service.api._fake_analysis import MARGIN_FRACTION, fake_analyse, trace_bytes
from tests.service.conftest import DRIVEN_ENCODER, Service

T0 = dt.datetime(2026, 11, 1, 8, 0, tzinfo=dt.UTC)


def upload(service: Service, asset: str, data: bytes, recorded_at: dt.datetime) -> dict:
    r = service.client.post("/api/v1/recordings", data={"asset": asset, "sensor": "enc",
                                                        "recorded_at": recorded_at.isoformat()},
                            files={"file": ("t.npy", data)}, headers=service.headers["writer"])
    assert r.status_code == 201, r.text
    return r.json()


@pytest.fixture
def history(service: Service, monkeypatch: pytest.MonkeyPatch) -> tuple[str, list[dict]]:
    """An asset with 7 uploads a day apart, uploaded out of time order; their truth."""
    monkeypatch.setattr(analysis, "analyse_trace", fake_analyse)
    name = service.create_asset(f"tr-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    truth = []
    for k in (3, 0, 6, 1, 5, 2, 4):
        half, one, lo, hi = 100.0 + k, 10.0 + 0.5 * k, 90.0 + k, 110.0 + k
        verdict = "normal" if k != 5 else "misfire"
        rec = upload(service, name, trace_bytes(verdict, half, one, lo, hi, n=k), T0 + dt.timedelta(days=k))
        truth.append({"k": k, "half": half, "one": one, "lo": lo, "hi": hi, "verdict": verdict, "id": rec["id"]})
    return name, sorted(truth, key=lambda t: t["k"])


def get(service: Service, asset: str, role: str = "reader", **params: object):
    return service.client.get(f"/api/v1/assets/{asset}/trends", params=params, headers=service.headers[role])


class TestTrends:
    def test_points_oldest_first_with_band_and_threshold(self, service: Service, history) -> None:
        name, truth = history
        r = get(service, name, sensor="enc", feature="0.5x")
        assert r.status_code == 200, r.text
        body = r.json()
        assert (body["unit"], body["count"], body["next_cursor"]) == ("deg/s", 7, None)
        pts = body["points"]
        assert [p["recording_id"] for p in pts] == [t["id"] for t in truth]
        assert [dt.datetime.fromisoformat(p["recorded_at"]) for p in pts] == [
            T0 + dt.timedelta(days=t["k"]) for t in truth]
        assert_allclose([p["value"] for p in pts], [t["half"] for t in truth], rtol=0, atol=0)
        assert_allclose([p["band"]["min"] for p in pts], [t["lo"] for t in truth], rtol=0, atol=0)
        assert_allclose([p["band"]["max"] for p in pts], [t["hi"] for t in truth], rtol=0, atol=0)
        assert_allclose([p["threshold"] for p in pts],
                        [t["lo"] - MARGIN_FRACTION * (t["hi"] - t["lo"]) for t in truth], rtol=1e-12)
        assert [p["verdict"] for p in pts] == [t["verdict"] for t in truth]
        assert set(pts[0]) == {"recorded_at", "uploaded_at", "crank_hz", "value", "band", "threshold",
                               "to_threshold", "verdict", "recording_id"}
        assert [p["crank_hz"] for p in pts] == [20.0] * 7  # the stand-in's speed
        assert_allclose([p["to_threshold"] for p in pts],
                        [t["half"] / (t["lo"] - MARGIN_FRACTION * (t["hi"] - t["lo"])) for t in truth], rtol=1e-12)

    def test_a_component_no_rule_judged_has_no_band(self, service: Service, history) -> None:
        name, truth = history
        pts = get(service, name, sensor="enc", feature="1x").json()["points"]
        assert [p["value"] for p in pts] == [t["one"] for t in truth]
        assert all(p["band"] is None and p["threshold"] is None for p in pts)
        ripple = get(service, name, sensor="enc", feature="ripple_index").json()
        assert ripple["unit"] == "1" and [p["value"] for p in ripple["points"]] == [0.01] * 7

    def test_keyset_pages_cover_everything_once(self, service: Service, history) -> None:
        name, truth = history
        seen, cursor = [], None
        for _ in range(10):
            params = {"sensor": "enc", "feature": "0.5x", "limit": 3}
            if cursor:
                params["cursor"] = cursor
            body = get(service, name, **params).json()
            seen += [p["recording_id"] for p in body["points"]]
            cursor = body["next_cursor"]
            if cursor is None:
                break
        assert seen == [t["id"] for t in truth]

    def test_since_inclusive_until_exclusive(self, service: Service, history) -> None:
        name, truth = history
        since, until = T0 + dt.timedelta(days=2), T0 + dt.timedelta(days=5)
        pts = get(service, name, sensor="enc", feature="0.5x", since=since.isoformat(),
                  until=until.isoformat()).json()["points"]
        assert [p["recording_id"] for p in pts] == [t["id"] for t in truth if 2 <= t["k"] < 5]

    @pytest.mark.parametrize(
        ("params", "status", "field"),
        [
            ({"sensor": "enc", "feature": "bogus"}, 422, "feature"),
            ({"sensor": "nope", "feature": "0.5x"}, 404, "sensor"),
            ({"sensor": "enc", "feature": "0.5x", "cursor": "not-a-cursor"}, 404, "cursor"),
            ({"sensor": "enc", "feature": "0.5x", "since": "2026-11-05T00:00:00"}, 422, None),
            ({"feature": "0.5x"}, 422, None),
        ],
    )
    def test_bad_queries_are_refused_by_name(self, service: Service, history, params, status, field) -> None:
        name, _ = history
        r = get(service, name, **params)
        assert r.status_code == status, r.text
        if field is not None:
            assert r.json()["field"] == field

    def test_unknown_asset_404_and_key_required(self, service: Service) -> None:
        assert get(service, "no-such-asset", sensor="enc", feature="0.5x").status_code == 404
        r = service.client.get("/api/v1/assets/x/trends", params={"sensor": "enc", "feature": "0.5x"})
        assert r.status_code == 401
