"""The attack run of issue 13, bounded: each defect it found, as a case that failed before.

Independent truth: byte counts of what the ASGI app pulled from ``receive()``, rows and
files actually present, the problem bodies' fields, and the real readers' errors. The
analysis is replaced by a fixed stand-in where only the service's behaviour matters
(so an accepted upload would have been a 201 before the fixes).
"""

from __future__ import annotations

import asyncio
import errno
import io
import json
import os
import time
import wave
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from service.app import create_app
from service.pipeline import analysis
from service.store import traces
from service.store.history import encode_cursor
from service.store.models import Job, Recording, utcnow
from tests.service.api.test_upload import BOUNDARY, REF, _post, _stand_in, multipart_body
from tests.service.conftest import FreshDatabase, Service, make_settings


def asgi_call(
    app: Any, method: str, path: str, chunks: list[bytes], headers: dict[str, str]
) -> tuple[int, int, dict[str, Any]]:
    """One raw ASGI request; (status, chunks the app pulled, JSON body)."""
    consumed = 0
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        nonlocal consumed
        if consumed < len(chunks):
            consumed += 1
            return {"type": "http.request", "body": chunks[consumed - 1], "more_body": consumed < len(chunks)}
        return {"type": "http.disconnect"}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method,
        "scheme": "http", "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
        "headers": [(k.lower().encode(), v.encode()) for k, v in headers.items()],
        "server": ("testserver", 80), "client": ("testclient", 5000),
    }
    asyncio.run(app(scope, receive, send))
    status = next(m["status"] for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return status, consumed, json.loads(body) if body else {}


@pytest.fixture
def stand_in(monkeypatch: pytest.MonkeyPatch) -> None:
    """The upload route's analysis replaced by a fixed result."""
    monkeypatch.setattr(analysis, "analyse_trace", _stand_in())


class TestBodyLimits:
    """A 1 GiB JSON body with no key was read whole (+3 GB RSS) before the 401."""

    def test_anonymous_stream_cut_at_smallest_limit(self, service: Service) -> None:
        limit = service.settings.max_anonymous_bytes
        chunks = [b" " * 4096] * 256  # 1 MiB of JSON whitespace, no Content-Length
        status, consumed, body = asgi_call(
            service.client.app, "POST", "/api/v1/assets", chunks, {"content-type": "application/json"}
        )
        assert (status, body["code"]) == (413, "payload-too-large")
        assert consumed == limit // 4096 + 1 < len(chunks)

    def test_declared_length_refused_before_reading(self, service: Service) -> None:
        status, consumed, body = asgi_call(
            service.client.app, "POST", "/api/v1/keys", [b"{}"] * 4,
            {"content-type": "application/json", "content-length": str(1 << 30)},
        )
        assert (status, consumed, body["code"]) == (413, 0, "payload-too-large")

    def test_keyed_json_limit(self, service: Service) -> None:
        limit = service.settings.max_json_bytes
        chunks = [b" " * 65536] * (2 * limit // 65536)
        status, consumed, _ = asgi_call(
            service.client.app, "POST", "/api/v1/assets", chunks,
            {"content-type": "application/json", **service.headers["writer"]},
        )
        assert status == 413 and consumed == limit // 65536 + 1

    def test_small_bodies_pass(self, service: Service) -> None:
        r = service.client.post("/api/v1/keys", json={"role": "reader"})  # no key: 401, not 413
        assert r.status_code == 401


class TestUploadIntegrity:
    def test_no_closing_boundary_400_nothing_kept(self, service: Service, stand_in: None) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"\1" * 5000)
        cut = body[: body.rindex(f"--{BOUNDARY}--".encode())]
        r = service.client.post(
            "/api/v1/recordings", content=cut,
            headers={**service.headers["writer"], "content-type": f"multipart/form-data; boundary={BOUNDARY}"},
        )
        assert r.status_code == 400, r.text
        assert r.json()["code"] == "incomplete-upload"
        assert service.snapshot() == before

    def test_nul_in_filename_422(self, service: Service, stand_in: None) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"abc", filename="a\x00b.npy")  # raw: httpx would escape it
        r = service.client.post(
            "/api/v1/recordings", content=body,
            headers={**service.headers["writer"], "content-type": f"multipart/form-data; boundary={BOUNDARY}"},
        )
        assert r.status_code == 422 and r.json()["field"] == "file", r.text
        assert service.snapshot() == before

    def test_far_future_recorded_at_422(self, service: Service, stand_in: None) -> None:
        before = service.snapshot()
        r = _post(service, {**REF, "recorded_at": "9999-12-31T00:00:00Z"}, ("f.npy", b"future"))
        assert r.status_code == 422 and r.json()["field"] == "recorded_at", r.text
        assert service.snapshot() == before
        soon = (utcnow().replace(microsecond=0)).isoformat()  # now is fine
        assert _post(service, {**REF, "recorded_at": soon}, ("n.npy", os.urandom(64))).status_code == 201


def _stereo_wav() -> bytes:
    out = io.BytesIO()
    with wave.open(out, "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(48000)
        w.writeframes(np.arange(2000, dtype="<i2").tobytes())
    return out.getvalue()


class TestDedup:
    def test_read_options_are_part_of_the_key(self, service: Service, stand_in: None) -> None:
        data = _stereo_wav() + os.urandom(8)  # unique bytes for this run
        r0 = _post(service, {**REF, "channel": "0"}, ("s.wav", data))
        r1 = _post(service, {**REF, "channel": "1"}, ("s.wav", data))
        assert (r0.status_code, r1.status_code) == (201, 201), r1.text
        assert r0.json()["id"] != r1.json()["id"]
        again = _post(service, {**REF, "channel": "1"}, ("s.wav", data))
        assert again.status_code == 200 and again.json()["id"] == r1.json()["id"]
        rate = _post(service, {**REF, "channel": "1", "sample_rate_hz": "44100"}, ("s.wav", data))
        assert rate.status_code == 201 and rate.json()["id"] not in (r0.json()["id"], r1.json()["id"])
        with service.sessions() as s:
            rows = s.scalars(select(Recording).where(Recording.sha256 == r0.json()["sha256"])).all()
        assert len(rows) == 3 and len({r.read_key for r in rows}) == 3

    def test_reupload_other_recorded_at_gives_notice(self, service: Service, stand_in: None) -> None:
        data = os.urandom(256)
        first = _post(service, {**REF, "recorded_at": "2026-01-01T10:00:00Z"}, ("a.npy", data))
        assert first.status_code == 201 and first.json()["notice"] is None
        same = _post(service, {**REF, "recorded_at": "2026-01-01T10:00:00Z"}, ("a.npy", data))
        assert same.status_code == 200 and same.json()["notice"] is None
        other = _post(service, {**REF, "recorded_at": "2026-02-02T10:00:00Z"}, ("a.npy", data))
        assert other.status_code == 200 and other.json()["id"] == first.json()["id"]
        assert other.json()["recorded_at"].startswith("2026-01-01T10:00:00")
        assert "2026-02-02" in other.json()["notice"] and "2026-01-01" in other.json()["notice"]


class TestCursor:
    @pytest.mark.parametrize("row_id", [2**63, 2**31, -1])
    def test_out_of_range_id_404(self, service: Service, row_id: int) -> None:
        cursor = encode_cursor(utcnow(), row_id)  # a cursor this service never hands out names no page
        r = service.client.get("/api/v1/diagnoses", params={"cursor": cursor}, headers=service.headers["reader"])
        assert r.status_code == 404 and r.json()["field"] == "cursor", r.text


class TestNoServerPaths:
    def test_reader_errors_name_the_client_file(self, service: Service) -> None:
        r = _post(service, {**REF, "sample_rate_hz": "102400"}, ("plant-7.csv", b"t,v\n"))
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert "plant-7.csv" in detail and "upload-" not in detail and ".part" not in detail
        assert str(service.settings.trace_dir) not in detail

    def test_missing_rate_names_its_field(self, service: Service) -> None:
        x = io.BytesIO()
        np.save(x, np.zeros(1000, dtype=np.float32))
        r = _post(service, REF, ("norate.npy", x.getvalue()))
        assert r.status_code == 422
        assert (r.json()["code"], r.json()["field"]) == ("missing-sample-rate", "sample_rate_hz")
        assert "upload-" not in r.json()["detail"]


class TestStorage:
    def test_store_full_507_nothing_kept(self, service: Service, stand_in: None,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
        def full(fd: int) -> None:  # the filesystem refuses the data at the flush to disk
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(traces.os, "fsync", full)
        before = service.snapshot()
        r = _post(service, REF, ("big.npy", os.urandom(2048)))
        assert r.status_code == 507 and r.json()["code"] == "storage-full", r.text
        assert str(service.settings.trace_dir) not in r.json()["detail"]
        assert service.snapshot() == before

    def test_health_reports_the_store(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        assert service.client.get("/health").json()["store"] == "ok"
        import shutil

        real = shutil.disk_usage
        monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1024))
        r = service.client.get("/health")
        assert r.status_code == 503 and (r.json()["status"], r.json()["store"]) == ("degraded", "full")

    def test_orphan_sweep(self, service: Service) -> None:
        from service.app import sweep_orphans

        store = service.client.app.state.store  # type: ignore[attr-defined]
        blobs = {name: os.urandom(100) for name in ("old", "fresh")}
        import hashlib

        paths = {}
        for name, b in blobs.items():
            p = store.path_for(hashlib.sha256(b).hexdigest())
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(b)
            paths[name] = p
        week_ago = time.time() - 7 * 86400
        os.utime(paths["old"], (week_ago, week_ago))
        with service.sessions() as s:
            referenced = set(s.scalars(select(Recording.sha256)))
        removed = sweep_orphans(store=store, sessions=service.sessions, grace_s=3600)
        assert paths["old"].name in removed and not paths["old"].exists()
        assert paths["fresh"].exists()  # within the grace period: an upload may be committing
        assert not referenced & set(removed)


class TestJobRequests:
    @pytest.mark.parametrize(
        ("body", "field"),
        [
            ({"speeds_hz": [1.0]}, "speeds_hz.0"),
            ({"speeds_hz": [200.0]}, "speeds_hz.0"),
            ({"variants": 1}, "variants"),
        ],
    )
    def test_simulate_refused_at_request(self, service: Service, body: dict[str, Any], field: str) -> None:
        r = service.client.post(
            "/api/v1/baselines/simulate", json={"asset": "beta14-tmc40p", "sensor": "driven-encoder", **body},
            headers=service.headers["writer"],
        )
        assert r.status_code == 422 and r.json()["field"] == field, r.text

    def test_too_few_recordings_422(self, service: Service, stand_in: None) -> None:
        ids = [_post(service, REF, (f"r{i}.npy", os.urandom(99))).json()["id"] for i in range(2)]
        for body in ({"recording_ids": ids}, {"recording_ids": [ids[0]] * 3}):
            r = service.client.post("/api/v1/baselines/from-recordings", json=body, headers=service.headers["writer"])
            assert r.status_code == 422 and r.json()["field"] == "recording_ids", r.text

    def test_parameter_set_path_refused(self, service: Service) -> None:
        from simulator.presets import parameter_set_path

        path = str(parameter_set_path("paper"))  # a real, valid parameter file on the server
        for spec in (path, "/etc/passwd", "../paper"):
            body = {"name": "probe", "pinion_teeth": 22, "gear_teeth": 47, "params": {"parameter_set": spec},
                    "sensors": [{"name": "e", "preset": "driven-encoder", "location": "driven-shaft",
                                 "pulses_per_rev": 60}]}
            r = service.client.post("/api/v1/assets", json=body, headers=service.headers["writer"])
            assert r.status_code == 422 and r.json()["field"] == "params", r.text
        from service.pipeline import simulated

        with pytest.raises(ValueError, match="unknown parameter set"):
            simulated._resolve_parameters({"parameters": path})  # a row written before the check

    def test_parameter_set_names_match_the_simulator(self) -> None:
        from service.schemas import PARAMETER_SET_NAMES
        from simulator.presets import PARAMETER_SETS

        assert tuple(PARAMETER_SET_NAMES) == tuple(PARAMETER_SETS)


@pytest.fixture
def idle_service(fresh_db: FreshDatabase, tmp_path: Path) -> Iterator[tuple[TestClient, dict[str, str]]]:
    """An app without a job worker (jobs stay queued), with at most 2 queued jobs."""
    from service.store.keys import create_key

    app = create_app(make_settings(fresh_db.url, tmp_path / "t", workers=1, max_queued_jobs=2, max_queued_per_kind=2,
                                   embedded_worker=False))
    with TestClient(app) as client:
        with app.state.sessions.begin() as s:
            key = {"X-API-Key": create_key(session=s, role="admin").secret}
        yield client, key


class TestQueueBound:
    def test_503_with_retry_after(self, idle_service: tuple[TestClient, dict[str, str]]) -> None:
        client, key = idle_service
        assert [client.post("/api/v1/jobs/store-audit", headers=key).status_code for _ in range(2)] == [202, 202]
        r = client.post("/api/v1/jobs/store-audit", headers=key)
        assert r.status_code == 503 and r.json()["code"] == "job-queue-full"
        assert int(r.headers["retry-after"]) > 0
        sim = client.post("/api/v1/baselines/simulate", json={"asset": "beta14-tmc40p", "sensor": "driven-encoder"},
                          headers=key)
        assert sim.status_code == 503
        with client.app.state.sessions() as s:  # type: ignore[attr-defined]
            assert len(s.scalars(select(Job).where(Job.status == "queued")).all()) == 2
