"""GET /api/v1/recordings (filters, paging, total count) and DELETE /api/v1/recordings/{id}.

Rows are inserted directly and the expected pages computed in Python from them
(independent of the SQL); a deleted recording's trace file is written into the
store by the test itself.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import uuid
from typing import Any

import pytest
from sqlalchemy import select

from service.store.models import Asset, AuditEntry, Diagnosis, Recording, Sensor
from tests.service.conftest import DRIVEN_ENCODER, FLYWHEEL_PICKUP, Service

T0 = dt.datetime(2026, 7, 1, tzinfo=dt.UTC)


def _insert(service: Service, asset: str, sensor: str, t: dt.datetime, payload: bytes,
            verdicts: tuple[str, ...] = ("normal",)) -> dict[str, Any]:
    """A recording (with its trace file in the store) and its diagnoses, inserted directly."""
    sha = hashlib.sha256(payload).hexdigest()
    with service.sessions.begin() as s:
        a = s.scalars(select(Asset).where(Asset.name == asset)).one()
        sen = s.scalars(select(Sensor).where(Sensor.asset_id == a.id, Sensor.name == sensor)).one()
        rec = Recording(asset_id=a.id, sensor_id=sen.id, sha256=sha, size_bytes=len(payload), format="npy",
                        sample_rate_hz=1e5, recorded_at=t, extraction={"crank_hz": 21.5})
        s.add(rec)
        s.flush()
        diag_ids = []
        for v in verdicts:
            d = Diagnosis(recording_id=rec.id, asset_id=a.id, sensor_id=sen.id, verdict=v, crank_hz=21.5,
                          findings=[], detail={}, recorded_at=t)
            s.add(d)
            s.flush()
            diag_ids.append(d.id)
    path = service.settings.trace_dir / sha[:2] / sha[2:4] / sha
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(payload)
    return {"id": rec.id, "asset": asset, "sensor": sensor, "t": t, "sha": sha, "path": path,
            "diagnoses": diag_ids, "verdict": verdicts[-1] if verdicts else None}


@pytest.fixture(scope="module")
def catalogue(service: Service) -> dict[str, Any]:
    names = [service.create_asset(f"cat-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP) for _ in range(2)]
    rows = []
    for i in range(23):
        t = T0 + dt.timedelta(hours=(i * 5) % 13)  # ties in recorded_at
        rows.append(_insert(service, names[i % 2], "enc" if i % 3 else "fly", t, f"cat-{names[0]}-{i}".encode(),
                            ("no-baseline", "misfire") if i % 4 == 0 else ("normal",)))
    return {"assets": names, "rows": rows}


def _expected(rows: list[dict[str, Any]], **f: Any) -> list[int]:
    sel = [r for r in rows
           if (f.get("asset") is None or r["asset"] == f["asset"])
           and (f.get("sensor") is None or r["sensor"] == f["sensor"])
           and (f.get("since") is None or r["t"] >= f["since"])
           and (f.get("until") is None or r["t"] < f["until"])]
    return [r["id"] for r in sorted(sel, key=lambda r: (r["t"], r["id"]), reverse=True)]


def _pages(service: Service, params: dict[str, Any], limit: int, total: int) -> list[dict[str, Any]]:
    items: list[dict[str, Any]] = []
    cursor = None
    for _ in range(100):
        q = {**params, "limit": limit, **({"cursor": cursor} if cursor else {})}
        r = service.client.get("/api/v1/recordings", params=q, headers=service.headers["reader"])
        assert r.status_code == 200, r.text
        page = r.json()
        assert page["count"] == total and len(page["data"]) <= limit
        items += page["data"]
        cursor = page["next_cursor"]
        if cursor is None:
            return items
    raise AssertionError("paging did not end")


class TestListRecordings:
    @pytest.mark.parametrize("limit", [1, 4, 500])
    def test_newest_first_all_pages(self, service: Service, catalogue: dict[str, Any], limit: int) -> None:
        a = catalogue["assets"][0]
        want = _expected(catalogue["rows"], asset=a)
        assert [i["id"] for i in _pages(service, {"asset": a}, limit, len(want))] == want

    @pytest.mark.parametrize("filters", [
        {"sensor": "fly"},
        {"since": T0 + dt.timedelta(hours=4)},
        {"until": T0 + dt.timedelta(hours=7)},
        {"since": T0 + dt.timedelta(hours=2), "until": T0 + dt.timedelta(hours=11), "sensor": "enc"},
    ])
    def test_filters(self, service: Service, catalogue: dict[str, Any], filters: dict[str, Any]) -> None:
        for a in catalogue["assets"]:
            f = {"asset": a, **filters}
            zone = dt.timezone(dt.timedelta(hours=5, minutes=30))
            params = {k: (v.astimezone(zone).isoformat() if isinstance(v, dt.datetime) else v) for k, v in f.items()}
            want = _expected(catalogue["rows"], **f)
            assert [i["id"] for i in _pages(service, params, 3, len(want))] == want

    def test_items_carry_latest_verdict(self, service: Service, catalogue: dict[str, Any]) -> None:
        a = catalogue["assets"][0]
        by_id = {r["id"]: r for r in catalogue["rows"]}
        items = _pages(service, {"asset": a}, 500, len(_expected(catalogue["rows"], asset=a)))
        for item in items:
            row = by_id[item["id"]]
            assert item["sha256"] == row["sha"] and item["asset"] == a and item["sensor"] == row["sensor"]
            assert item["verdict"] == row["verdict"] and item["diagnosis_id"] == row["diagnoses"][-1]
            assert item["crank_hz"] == 21.5

    @pytest.mark.parametrize(("params", "field"), [
        ({"asset": "no-such-asset"}, "asset"),
        ({"until": "0"}, "until"),
        ({"cursor": "not-a-cursor"}, "cursor"),
        ({"limit": 0}, "limit"),
    ])
    def test_bad_queries(self, service: Service, params: dict[str, Any], field: str) -> None:
        r = service.client.get("/api/v1/recordings", params=params, headers=service.headers["reader"])
        assert 400 <= r.status_code < 500 and r.status_code != 401, r.text
        assert r.json().get("field") == field or field in r.text

    def test_needs_a_key(self, service: Service) -> None:
        assert service.client.get("/api/v1/recordings").status_code == 401

    def test_empty_window_is_an_empty_page(self, service: Service) -> None:
        r = service.client.get("/api/v1/recordings", params={"since": "2026-07-02T00:00:00Z",
                                                              "until": "2026-07-01T00:00:00Z"},
                               headers=service.headers["reader"])
        assert r.status_code == 200 and (r.json()["data"], r.json()["count"]) == ([], 0), r.text


class TestDeleteRecording:
    def test_admin_deletes_row_diagnoses_file_and_audits(self, service: Service) -> None:
        a = service.create_asset(f"del-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        row = _insert(service, a, "enc", T0, f"delete-me-{a}".encode(), ("normal", "misfire"))
        assert row["path"].is_file()
        r = service.client.delete(f"/api/v1/recordings/{row['id']}", headers=service.headers["admin"])
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["id"] == row["id"] and body["sha256"] == row["sha"]
        assert body["diagnoses_deleted"] == 2 and body["trace_deleted"] is True
        assert not row["path"].exists()
        with service.sessions() as s:
            assert s.get(Recording, row["id"]) is None
            assert s.scalars(select(Diagnosis).where(Diagnosis.id.in_(row["diagnoses"]))).all() == []
            entry = s.get(AuditEntry, body["audit_id"])
            assert entry is not None and entry.action == "recording.delete"
            assert entry.target == f"recording:{row['id']}" and entry.detail["sha256"] == row["sha"]
            assert entry.detail["asset"] == a and entry.detail["diagnoses_deleted"] == 2
            assert entry.key_prefix and service.headers["admin"]["X-API-Key"].startswith(entry.key_prefix)
        gone = service.client.get(f"/api/v1/recordings/{row['id']}", headers=service.headers["reader"])
        assert gone.status_code == 404
        again = service.client.delete(f"/api/v1/recordings/{row['id']}", headers=service.headers["admin"])
        assert again.status_code == 404

    def test_shared_bytes_keep_their_file(self, service: Service) -> None:
        a = service.create_asset(f"shr-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER, FLYWHEEL_PICKUP)
        payload = f"shared-{a}".encode()
        one = _insert(service, a, "enc", T0, payload)
        two = _insert(service, a, "fly", T0, payload)
        r = service.client.delete(f"/api/v1/recordings/{one['id']}", headers=service.headers["admin"])
        assert r.status_code == 200 and r.json()["trace_deleted"] is False
        assert two["path"].is_file()
        r = service.client.delete(f"/api/v1/recordings/{two['id']}", headers=service.headers["admin"])
        assert r.status_code == 200 and r.json()["trace_deleted"] is True
        assert not two["path"].exists()

    @pytest.mark.parametrize("role", ["reader", "writer"])
    def test_only_admin(self, service: Service, role: str) -> None:
        a = service.create_asset(f"rol-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
        row = _insert(service, a, "enc", T0, f"keep-{a}-{role}".encode())
        r = service.client.delete(f"/api/v1/recordings/{row['id']}", headers=service.headers[role])
        assert r.status_code == 403
        assert row["path"].is_file()
        with service.sessions() as s:
            assert s.get(Recording, row["id"]) is not None


def test_count_is_the_first_pages_total(service: Service) -> None:
    """Later pages carry the total counted for the first page (no recount per page)."""
    a = service.create_asset(f"cnt-{uuid.uuid4().hex[:8]}", DRIVEN_ENCODER)
    for i in range(5):
        _insert(service, a, "enc", T0 + dt.timedelta(minutes=i), f"cnt-{a}-{i}".encode())
    get = service.client.get
    first = get("/api/v1/recordings", params={"asset": a, "limit": 2}, headers=service.headers["reader"]).json()
    assert first["count"] == 5 and len(first["data"]) == 2
    _insert(service, a, "enc", T0 - dt.timedelta(days=1), f"cnt-{a}-late".encode())  # arrives meanwhile
    second = get("/api/v1/recordings", params={"asset": a, "limit": 2, "cursor": first["next_cursor"]},
                 headers=service.headers["reader"]).json()
    assert second["count"] == 5 and len(second["data"]) == 2
    fresh = get("/api/v1/recordings", params={"asset": a, "limit": 2}, headers=service.headers["reader"]).json()
    assert fresh["count"] == 6
