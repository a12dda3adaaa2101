"""Diagnosis history: newest first, filters, cursor paging — against rows inserted directly.

The expected pages are computed in Python from the inserted rows (independent of SQL).
"""

from __future__ import annotations

import datetime as dt
import uuid
from typing import Any

import pytest
from sqlalchemy import select

from diagnostics import VERDICTS
from service.store.baselines import store_baseline
from service.store.models import Asset, Diagnosis, Recording, Sensor
from tests.service.conftest import DRIVEN_ENCODER, FLYWHEEL_PICKUP, Service

T0 = dt.datetime(2026, 6, 1, tzinfo=dt.UTC)


def _make_asset(service: Service) -> str:
    return service.create_asset(f"hist-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)


@pytest.fixture(scope="module")
def history(service: Service) -> dict[str, Any]:
    """Two fresh assets with 30 diagnoses (ties in time included) inserted directly."""
    names = [_make_asset(service), _make_asset(service)]
    rows: list[dict[str, Any]] = []
    with service.sessions.begin() as s:
        assets = {a.name: a for a in s.scalars(select(Asset).where(Asset.name.in_(names)))}
        sensors = {
            (a.name, x.name): x
            for a in assets.values()
            for x in s.scalars(select(Sensor).where(Sensor.asset_id == a.id))
        }
        base = store_baseline(
            session=s,
            sensor=sensors[(names[0], "enc")],
            source="simulation",
            data={"bands": []},
            provenance={"seed": 1},
        )
        for i in range(30):
            asset = names[i % 2]
            sensor = "enc" if i % 3 else "fly"
            sen = sensors[(asset, sensor)]
            t = T0 + dt.timedelta(hours=(i * 7) % 19)  # repeats -> ties in recorded_at
            rec = Recording(
                asset_id=sen.asset_id,
                sensor_id=sen.id,
                sha256=f"{i:064x}",
                size_bytes=1,
                format="npy",
                sample_rate_hz=1e5,
                recorded_at=t,
                extraction={},
            )
            s.add(rec)
            s.flush()
            d = Diagnosis(
                recording_id=rec.id,
                asset_id=sen.asset_id,
                sensor_id=sen.id,
                baseline_id=base.id if sen.id == base.sensor_id else None,
                verdict=VERDICTS[i % len(VERDICTS)],
                crank_hz=20.0 + i,
                findings=[{"feature": "0.5x", "value": 1.0 + i, "band": [2.0, 3.0]}],
                detail={"i": i},
                recorded_at=t,
            )
            s.add(d)
            s.flush()
            rows.append(
                {
                    "id": d.id,
                    "asset": asset,
                    "sensor": sensor,
                    "verdict": d.verdict,
                    "t": t,
                    "baseline_id": d.baseline_id,
                }
            )
    return {"assets": names, "rows": rows}


def _expected(rows: list[dict[str, Any]], **f: Any) -> list[int]:
    sel = [
        r
        for r in rows
        if (f.get("asset") is None or r["asset"] == f["asset"])
        and (f.get("sensor") is None or r["sensor"] == f["sensor"])
        and (f.get("verdict") is None or r["verdict"] == f["verdict"])
        and (f.get("since") is None or r["t"] >= f["since"])
        and (f.get("until") is None or r["t"] < f["until"])
    ]
    return [r["id"] for r in sorted(sel, key=lambda r: (r["t"], r["id"]), reverse=True)]


def _all_pages(service: Service, params: dict[str, Any], limit: int, total: int) -> list[int]:
    """Every page's ids in order; each page's ``count`` must be ``total`` (all pages, issue 13)."""
    ids: list[int] = []
    cursor = None
    for _ in range(100):
        q = {**params, "limit": limit, **({"cursor": cursor} if cursor else {})}
        r = service.client.get("/api/v1/diagnoses", params=q, headers=service.headers["reader"])
        assert r.status_code == 200, r.text
        page = r.json()
        assert page["count"] == total and len(page["data"]) <= limit
        ids += [d["id"] for d in page["data"]]
        cursor = page["next_cursor"]
        if cursor is None:
            return ids
    raise AssertionError("paging did not end")


class TestListing:
    def test_newest_first_all_pages(self, service: Service, history: dict[str, Any]) -> None:
        a = history["assets"][0]
        for limit in (1, 4, 7, 500):
            want = _expected(history["rows"], asset=a)
            assert _all_pages(service, {"asset": a}, limit, len(want)) == want

    @pytest.mark.parametrize(
        "filters",
        [
            {"sensor": "fly"},
            {"verdict": "misfire"},
            {"sensor": "enc", "verdict": "crack"},
            {"verdict": "baseline-mismatch"},
            {"since": T0 + dt.timedelta(hours=5)},
            {"until": T0 + dt.timedelta(hours=9)},
            {
                "since": T0 + dt.timedelta(hours=3),
                "until": T0 + dt.timedelta(hours=14),
                "sensor": "enc",
            },
        ],
    )
    def test_filters(self, service: Service, history: dict[str, Any], filters: dict[str, Any]) -> None:
        for a in history["assets"]:
            f = {"asset": a, **filters}
            # send the times in another zone: the same instants
            zone = dt.timezone(dt.timedelta(hours=-3, minutes=-30))
            params = {k: (v.astimezone(zone).isoformat() if isinstance(v, dt.datetime) else v) for k, v in f.items()}
            want = _expected(history["rows"], **f)
            assert _all_pages(service, params, 5, len(want)) == want

    def test_item_fields(self, service: Service, history: dict[str, Any]) -> None:
        a = history["assets"][0]
        r = service.client.get("/api/v1/diagnoses", params={"asset": a, "limit": 1}, headers=service.headers["reader"])
        item = r.json()["data"][0]
        first = next(x for x in history["rows"] if x["id"] == item["id"])
        assert (item["asset"], item["sensor"], item["verdict"]) == (
            a,
            first["sensor"],
            first["verdict"],
        )
        assert item["baseline_id"] == first["baseline_id"]
        assert dt.datetime.fromisoformat(item["recorded_at"]) == first["t"]

    def test_detail_with_findings(self, service: Service, history: dict[str, Any]) -> None:
        row = history["rows"][3]
        r = service.client.get(f"/api/v1/diagnoses/{row['id']}", headers=service.headers["reader"])
        assert r.status_code == 200
        assert r.json()["findings"] == [{"feature": "0.5x", "value": 4.0, "band": [2.0, 3.0]}]
        assert r.json()["detail"] == {"i": 3}
        r = service.client.get("/api/v1/diagnoses/2147483647", headers=service.headers["reader"])
        assert r.status_code == 404

    @pytest.mark.parametrize(
        ("params", "field"),
        [
            ({"since": "2026-06-01T00:00:00"}, "since"),  # naive
            ({"until": "yesterday"}, "until"),
            ({"limit": 501}, "limit"),
            ({"limit": 0}, "limit"),
            ({"until": "0"}, "until"),  # a number is no date-time (it read as 1970 before)
            ({"verdict": "ok"}, "verdict"),
            ({"bogus": "1"}, "bogus"),  # a query parameter the operation does not take
        ],
    )
    def test_bad_queries_422(self, service: Service, params: dict[str, Any], field: str) -> None:
        r = service.client.get("/api/v1/diagnoses", params=params, headers=service.headers["reader"])
        assert r.status_code == 422, r.text
        assert r.json()["field"] == field

    @pytest.mark.parametrize(
        ("params", "field"), [({"cursor": "not-a-cursor"}, "cursor"), ({"asset": "no-such-asset"}, "asset")]
    )
    def test_names_of_nothing_404(self, service: Service, params: dict[str, Any], field: str) -> None:
        r = service.client.get("/api/v1/diagnoses", params=params, headers=service.headers["reader"])
        assert r.status_code == 404 and r.json()["field"] == field, r.text

    def test_empty_window_is_an_empty_page(self, service: Service) -> None:
        r = service.client.get("/api/v1/diagnoses", params={"since": "2026-06-02T00:00:00Z",
                                                             "until": "2026-06-01T00:00:00Z"},
                               headers=service.headers["reader"])
        assert r.status_code == 200 and (r.json()["data"], r.json()["count"]) == ([], 0), r.text
