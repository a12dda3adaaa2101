"""Uploads: streaming size limit, bad input leaves DB and store as they were, dedup, atomicity.

Three tiers:

- bad input refused before any analysis (size, empty file, fields, unknown asset):
  real route, no library needed;
- the persistence path (hash store + one transaction) with the analysis replaced by a
  stand-in that returns a fixed result — it tests storage and transactions, not analysis;
- the real upload → extraction → diagnosis path, skipped (``importorskip``) until the
  diagnostics modules are on main.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import hashlib
import io
import json
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagnostics.errors import DiagnosticsError
from service.config import Settings
from service.intake.ingest import ingest
from service.pipeline import analysis
from service.pipeline.analysis import AnalysisResult
from service.schemas import RecordingForm
from tests.service.conftest import DRIVEN_ENCODER, Service

BOUNDARY = "iasmonTestBoundary7d1f"


def multipart_body(fields: dict[str, str], file: bytes | None, filename: str = "t.npy") -> bytes:
    out = io.BytesIO()
    for k, v in fields.items():
        out.write(f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode())
    if file is not None:
        out.write(
            f"--{BOUNDARY}\r\nContent-Disposition: form-data; "
            f'name="file"; filename="{filename}"\r\n'
            "Content-Type: application/octet-stream\r\n\r\n".encode()
        )
        out.write(file + b"\r\n")
    out.write(f"--{BOUNDARY}--\r\n".encode())
    return out.getvalue()


def asgi_post(app: Any, chunks: list[bytes], headers: list[tuple[bytes, bytes]]) -> tuple[int, int, bytes]:
    """POST /api/v1/recordings through raw ASGI; returns (status, chunks consumed, body)."""
    consumed = 0
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        nonlocal consumed
        if consumed < len(chunks):
            consumed += 1
            return {
                "type": "http.request",
                "body": chunks[consumed - 1],
                "more_body": consumed < len(chunks),
            }
        return {"type": "http.disconnect"}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/v1/recordings",
        "raw_path": b"/api/v1/recordings",
        "query_string": b"",
        "root_path": "",
        "headers": headers,
        "server": ("testserver", 80),
        "client": ("testclient", 5000),
    }
    asyncio.run(app(scope, receive, send))
    status = next(m["status"] for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return status, consumed, body


@pytest.fixture
def small_limit(service: Service) -> Iterator[int]:
    """Upload limit of 1 MiB for one test."""
    app = service.client.app
    original = app.state.settings  # type: ignore[attr-defined]
    limit = 1 << 20
    app.state.settings = original.model_copy(update={"max_upload_bytes": limit})  # type: ignore[attr-defined]
    try:
        yield limit
    finally:
        app.state.settings = original  # type: ignore[attr-defined]


def _post(service: Service, fields: dict[str, str], file: tuple[str, bytes] | None, role: str = "writer") -> Any:
    if file is None:  # httpx would not send multipart without a file
        return service.client.post(
            "/api/v1/recordings",
            content=multipart_body(fields, None),
            headers={
                **service.headers[role],
                "content-type": f"multipart/form-data; boundary={BOUNDARY}",
            },
        )
    return service.client.post("/api/v1/recordings", data=fields, files={"file": file}, headers=service.headers[role])


REF = {"asset": "beta14-tmc40p", "sensor": "driven-encoder"}


class TestSizeLimit:
    def test_declared_length_refused_before_reading(self, service: Service, small_limit: int) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"\0" * (2 * small_limit))
        chunks = [body[i : i + 65536] for i in range(0, len(body), 65536)]
        headers = [
            (b"content-type", f"multipart/form-data; boundary={BOUNDARY}".encode()),
            (b"content-length", str(len(body)).encode()),
            *[(k.lower().encode(), v.encode()) for k, v in service.headers["writer"].items()],
        ]
        status, consumed, resp = asgi_post(service.client.app, chunks, headers)
        assert status == 413, resp
        assert consumed == 0
        assert b"payload-too-large" in resp
        assert service.snapshot() == before

    def test_streamed_body_stopped_at_limit(self, service: Service, small_limit: int) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"\1" * (8 * small_limit))
        chunks = [body[i : i + 65536] for i in range(0, len(body), 65536)]
        headers = [
            (b"content-type", f"multipart/form-data; boundary={BOUNDARY}".encode()),
            *[(k.lower().encode(), v.encode()) for k, v in service.headers["writer"].items()],
        ]
        status, consumed, _ = asgi_post(service.client.app, chunks, headers)
        assert status == 413
        # stopped at the first chunk past 1 MiB: 17 of 129 chunks read
        assert consumed == small_limit // 65536 + 1 < len(chunks)
        assert service.snapshot() == before

    def test_limit_via_test_client(self, service: Service, small_limit: int) -> None:
        before = service.snapshot()
        r = _post(service, REF, ("big.npy", b"\2" * (small_limit + 1)))
        assert r.status_code == 413 and r.json()["code"] == "payload-too-large"
        assert service.snapshot() == before


class TestBadInput:
    @pytest.mark.parametrize(
        ("fields", "file", "status", "field"),
        [
            (REF, ("empty.npy", b""), 422, "file"),
            (REF, None, 422, "file"),
            ({"asset": "no-such-rig", "sensor": "driven-encoder"}, ("t.npy", b"abc"), 404, "asset"),
            ({"asset": "beta14-tmc40p", "sensor": "nope"}, ("t.npy", b"abc"), 404, "sensor"),
            ({"sensor": "driven-encoder"}, ("t.npy", b"abc"), 422, "asset"),
            ({**REF, "sample_rate_hz": "-5"}, ("t.npy", b"abc"), 422, "sample_rate_hz"),
            ({**REF, "sample_rate_hz": "nan"}, ("t.npy", b"abc"), 422, "sample_rate_hz"),
            ({**REF, "sample_rate_hz": "1e12"}, ("t.npy", b"abc"), 422, "sample_rate_hz"),
            ({**REF, "sample_rate_hz": "fast"}, ("t.npy", b"abc"), 422, "sample_rate_hz"),
            ({**REF, "recorded_at": "2026-01-01T10:00:00"}, ("t.npy", b"abc"), 422, "recorded_at"),
            ({**REF, "format": "xls"}, ("t.xls", b"abc"), 422, "format"),
            ({**REF, "colour": "red"}, ("t.npy", b"abc"), 422, "colour"),
            ({**REF, "note": "a\x00b"}, ("t.npy", b"abc"), 422, "note"),
        ],
    )
    def test_refused_and_nothing_kept(
        self, service: Service, fields: dict[str, str], file: Any, status: int, field: str
    ) -> None:
        before = service.snapshot()
        r = _post(service, fields, file)
        assert r.status_code == status, r.text
        assert r.headers["content-type"] == "application/problem+json"
        assert r.json()["field"] == field
        assert service.snapshot() == before

    def test_not_multipart_415(self, service: Service) -> None:
        before = service.snapshot()
        r = service.client.post("/api/v1/recordings", json=REF, headers=service.headers["writer"])
        assert r.status_code == 415
        assert service.snapshot() == before

    def test_malformed_multipart_400(self, service: Service) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"x" * 1000).replace(b'name="file"', b"")  # no name
        r = service.client.post(
            "/api/v1/recordings",
            content=body,
            headers={
                **service.headers["writer"],
                "content-type": f"multipart/form-data; boundary={BOUNDARY}",
            },
        )
        assert r.status_code == 400, r.text
        assert service.snapshot() == before

    def test_two_files_422(self, service: Service) -> None:
        before = service.snapshot()
        body = multipart_body(REF, b"one").replace(
            f"--{BOUNDARY}--".encode(),
            (
                f"--{BOUNDARY}\r\nContent-Disposition: form-data; "
                f'name="file"; filename="b"\r\n\r\ntwo\r\n--{BOUNDARY}--'
            ).encode(),
        )
        r = service.client.post(
            "/api/v1/recordings",
            content=body,
            headers={
                **service.headers["writer"],
                "content-type": f"multipart/form-data; boundary={BOUNDARY}",
            },
        )
        assert r.status_code == 422 and r.json()["field"] == "file"
        assert service.snapshot() == before


def _stand_in(verdict: str = "normal", pulses_per_rev: int = 60) -> Any:
    """Stand-in for the analysis libraries: a fixed result, to test persistence only."""

    def analyse(path: Any, *, spec: Any, baseline: Any, **opts: Any) -> AnalysisResult:
        assert path.is_file() and spec.pulses_per_rev == pulses_per_rev
        return AnalysisResult(
            format="npy",
            sample_rate_hz=102400.0,
            channel=None,
            extraction={
                "shaft_hz": 10.0,
                "crank_hz": 10.0 * 47 / 22,
                "quality": {},
                "components": {},
            },
            verdict=verdict,
            crank_hz=10.0 * 47 / 22,
            findings=[],
            diagnosis={"verdict": verdict},
        )

    return analyse


def _pending(service: Service, data: bytes) -> Any:
    p = service.client.app.state.store.new_upload()  # type: ignore[attr-defined]
    p.write([data])
    return p


class TestPersistence:
    """Storage and transactions of ingest() (analysis replaced by a fixed stand-in)."""

    def test_concurrent_identical_uploads_give_one_recording(self, service: Service) -> None:
        store = service.client.app.state.store  # type: ignore[attr-defined]
        data = np.random.default_rng(11).bytes(20_000)
        both_checked = threading.Barrier(2, timeout=10)
        fixed = _stand_in()

        def analyse(path: Any, **kw: Any) -> AnalysisResult:
            both_checked.wait()  # both requests have seen "not uploaded yet"
            return fixed(path, **kw)

        def one(name: str) -> Any:
            return ingest(
                sessions=service.sessions,
                store=store,
                pending=_pending(service, data),
                form=RecordingForm(**REF),
                filename=name,
                analyser=analyse,
            )

        recs0, diags0, _ = service.snapshot()
        with cf.ThreadPoolExecutor(2) as ex:
            a, b = ex.map(one, ["a.npy", "b.npy"])
        assert sorted([a.created, b.created]) == [False, True]
        assert a.recording.id == b.recording.id
        recs, diags, files = service.snapshot()
        assert (recs, diags) == (recs0 + 1, diags0 + 1)
        assert store.path_for(a.recording.sha256).read_bytes() == data
        assert not any(f.startswith("tmp/") for f in files)

    def test_store_dedup_and_atomic_failure(self, service: Service) -> None:
        store = service.client.app.state.store  # type: ignore[attr-defined]
        data = np.random.default_rng(1).bytes(50_000)
        digest = hashlib.sha256(data).hexdigest()
        form = RecordingForm(asset="beta14-tmc40p", sensor="driven-encoder")
        recs0, diags0, _ = service.snapshot()

        first = ingest(
            sessions=service.sessions,
            store=store,
            pending=_pending(service, data),
            form=form,
            filename="a.npy",
            analyser=_stand_in(),
        )
        assert first.created and first.recording.sha256 == digest
        assert store.path_for(digest).read_bytes() == data
        assert first.recording.diagnosis is not None and first.recording.diagnosis.verdict == "normal"
        after_first = service.snapshot()
        assert after_first[:2] == (recs0 + 1, diags0 + 1)
        assert not any(f.startswith("tmp/") for f in after_first[2])

        again = ingest(
            sessions=service.sessions,
            store=store,
            pending=_pending(service, data),
            form=form,
            filename="b.npy",
            analyser=_stand_in(),
        )
        assert not again.created and again.recording.id == first.recording.id
        assert service.snapshot() == after_first

        # the database refuses the row (verdict outside its CHECK): no row, no new file
        other = np.random.default_rng(2).bytes(40_000)
        with pytest.raises(Exception, match=r"(?i)check|constraint"):
            ingest(
                sessions=service.sessions,
                store=store,
                pending=_pending(service, other),
                form=form,
                filename="c.npy",
                analyser=_stand_in("bogus"),
            )
        assert service.snapshot() == after_first

        # same bytes for another sensor, refused: the existing identical file stays
        form2 = RecordingForm(asset="beta14-tmc40p", sensor="flywheel-pickup")
        with pytest.raises(Exception, match=r"(?i)check|constraint"):
            ingest(
                sessions=service.sessions,
                store=store,
                pending=_pending(service, data),
                form=form2,
                filename="d.npy",
                analyser=_stand_in("bogus", pulses_per_rev=86),
            )
        assert service.snapshot() == after_first
        assert store.path_for(digest).read_bytes() == data

    def test_library_error_leaves_nothing(self, service: Service) -> None:
        store = service.client.app.state.store  # type: ignore[attr-defined]
        before = service.snapshot()

        def fails(path: Any, **kw: Any) -> AnalysisResult:
            raise DiagnosticsError("no pulses found")

        with pytest.raises(DiagnosticsError):
            ingest(
                sessions=service.sessions,
                store=store,
                pending=_pending(service, b"xyz" * 100),
                form=RecordingForm(**REF),
                filename="e.npy",
                analyser=fails,
            )
        assert service.snapshot() == before

    def test_http_route_201_then_200(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setattr(analysis, "analyse_trace", _stand_in())
        data = np.random.default_rng(3).bytes(30_000)
        fields = {**REF, "recorded_at": "2026-05-01T08:00:00+02:00", "note": "stand-in"}
        r1 = _post(service, fields, ("x.npy", data))
        assert r1.status_code == 201, r1.text
        body = r1.json()
        assert body["sha256"] == hashlib.sha256(data).hexdigest()
        assert body["recorded_at"].startswith("2026-05-01T06:00:00")
        assert body["diagnosis"]["recording_id"] == body["id"]
        r2 = _post(service, fields, ("y.npy", data))
        assert r2.status_code == 200 and r2.json()["id"] == body["id"]
        got = service.client.get(f"/api/v1/recordings/{body['id']}", headers=service.headers["reader"])
        assert got.status_code == 200 and got.json()["note"] == "stand-in"


class TestAnsweredFromTheHash:
    """An upload's SHA-256 is computed while its body streams in; identical bytes sent again are
    answered from it: no analysis, no baseline read, nothing flushed to disk (analyses, baseline
    reads and fsyncs counted; the truth of the digest is hashlib over the file's bytes)."""

    def test_resent_upload_not_analysed_not_synced(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        from service.intake import ingest as ingest_module
        from service.store import traces

        analysed: list[Any] = []
        fixed = _stand_in()

        def counting(path: Any, **kw: Any) -> AnalysisResult:
            analysed.append(path)
            return fixed(path, **kw)

        baseline_reads: list[Any] = []
        real_baseline_data = ingest_module.baseline_data

        def counting_baseline(**kw: Any) -> Any:
            baseline_reads.append(kw["baseline_id"])
            return real_baseline_data(**kw)

        synced: list[int] = []
        real_fsync = traces.os.fsync

        def counting_fsync(fd: int) -> None:
            synced.append(fd)
            real_fsync(fd)

        monkeypatch.setattr(analysis, "analyse_trace", counting)
        monkeypatch.setattr(ingest_module, "baseline_data", counting_baseline)
        monkeypatch.setattr(traces.os, "fsync", counting_fsync)
        data = np.random.default_rng(21).bytes(200_000)
        fields = {**REF, "note": "first"}
        r1 = _post(service, fields, ("a.npy", data))
        assert r1.status_code == 201, r1.text
        assert (len(analysed), len(baseline_reads), len(synced)) == (1, 1, 1)
        after_first = service.snapshot()

        for name in ("b.npy", "c.npy"):
            r2 = _post(service, fields, (name, data))
            assert r2.status_code == 200, r2.text
            assert r2.json() == r1.json()  # the stored recording, as the first upload's answer gave it
            assert "location" not in r1.headers and "location" not in r2.headers
        assert (len(analysed), len(baseline_reads), len(synced)) == (1, 1, 1)
        assert service.snapshot() == after_first  # no file left in tmp/, no row

        r3 = _post(service, {**REF, "note": "another"}, ("d.npy", data))
        assert r3.status_code == 200 and r3.json()["id"] == r1.json()["id"]
        assert r3.json()["notice"] and "note was not kept" in r3.json()["notice"]
        assert len(analysed) == 1

    @pytest.mark.parametrize("sizes", [(7, 65536), (4093,), (1 << 20, 3)])
    def test_digest_while_streaming_is_hashlib_of_the_file(
        self, service: Service, monkeypatch: pytest.MonkeyPatch, sizes: tuple[int, ...]
    ) -> None:
        monkeypatch.setattr(analysis, "analyse_trace", _stand_in())
        data = np.random.default_rng(sum(sizes)).bytes(3 * (1 << 20) + 12_345)  # over the flush size, thrice
        body = multipart_body(REF, data, "streamed.npy")
        chunks, i, k = [], 0, 0
        while i < len(body):  # the body cut in the given chunk sizes, cycled: boundaries fall across chunks
            chunks.append(body[i : i + sizes[k % len(sizes)]])
            i += sizes[k % len(sizes)]
            k += 1
        headers = [
            (b"content-type", f"multipart/form-data; boundary={BOUNDARY}".encode()),
            *[(key.lower().encode(), v.encode()) for key, v in service.headers["writer"].items()],
        ]
        status, consumed, resp = asgi_post(service.client.app, chunks, headers)
        assert status == 201, resp
        assert consumed == len(chunks)
        digest = hashlib.sha256(data).hexdigest()
        assert json.loads(resp)["sha256"] == digest
        store = service.client.app.state.store  # type: ignore[attr-defined]
        assert store.path_for(digest).read_bytes() == data


EXTRACTION_MODULES = ("diagnostics.readers", "diagnostics.sensors", "diagnostics.extract", "diagnostics.spectrum")
RULE_MODULES = ("diagnostics.features", "diagnostics.baseline", "diagnostics.rules")


def _require(*modules: str) -> None:
    for name in modules:
        pytest.importorskip(name, reason=f"{name} is not on main yet (issues 4/5)")


def square_pulses(shaft_hz: float, pulses_per_rev: int, fs: float, duration_s: float) -> np.ndarray:
    """0/5 V pulse train, 50 % duty, of a shaft turning steadily at ``shaft_hz``."""
    t = np.arange(int(fs * duration_s)) / fs
    phase = (t * shaft_hz * pulses_per_rev) % 1.0
    return np.where(phase < 0.5, 5.0, 0.0).astype(np.float32)


def _npy(x: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, x)
    return buf.getvalue()


class TestRealAnalysis:
    """End to end through the diagnostics libraries (skipped until they land on main)."""

    def test_upload_extracts_known_speed(self, service: Service) -> None:
        _require(*EXTRACTION_MODULES)
        # 4.5 s: test_export_csv uploads the same shaft for 4 s to the session's database (200, not 201)
        x = square_pulses(10.0, 60, 102400.0, 4.5)
        r = _post(service, {**REF, "sample_rate_hz": "102400"}, ("steady.npy", _npy(x)))
        assert r.status_code == 201, r.text
        ext = r.json()["extraction"]
        assert_allclose(ext["shaft_hz"], 10.0, rtol=1e-4)
        assert_allclose(ext["crank_hz"], 10.0 * 47 / 22, rtol=1e-4)
        assert r.json()["diagnosis"]["verdict"] in {"no-baseline", "normal"}
        ias = service.client.get(f"/api/v1/recordings/{r.json()['id']}/ias", headers=service.headers["reader"])
        assert ias.status_code == 200
        series = np.array(ias.json()["ias_deg_s"], dtype=float)
        assert series.size > 100
        # steady 10 Hz shaft: 3600 deg/s. The ideal square edges put each crossing on the
        # sample grid: at most one sample of timing error per pulse period (170.7 samples),
        # so every point is within 1/170.7 (the min/max decimation keeps the extremes).
        assert_allclose(series, 3600.0, rtol=600 / 102400.0)
        assert_allclose(series.mean(), 3600.0, rtol=1e-4)

    def test_spectrum_reads_the_half_order_tone(self, service: Service) -> None:
        _require(*EXTRACTION_MODULES)
        # its own noise (seed): test_export_csv uploads seed 5's bytes to the same session database,
        # which would make this upload the stored recording's 200 instead of a new 201
        x = tone_pulses(20.0, 80.0, 102400.0, 4.0, seed=6)
        r = _post(service, {**REF, "sample_rate_hz": "102400"}, ("tone.npy", _npy(x)))
        assert r.status_code == 201, r.text
        assert_allclose(r.json()["extraction"]["components"]["0.5x"], 80.0, rtol=0.02)
        spec = service.client.get(
            f"/api/v1/recordings/{r.json()['id']}/spectrum",
            params={"max_hz": 60},
            headers=service.headers["reader"],
        )
        assert spec.status_code == 200
        f = np.array(spec.json()["freqs_hz"], dtype=float)
        a = np.array(spec.json()["amps_deg_s"], dtype=float)
        assert f.max() <= 60
        peak = np.argmax(np.where(f > 1, a, 0))
        assert_allclose(f[peak], 10.0, atol=spec.json()["resolution_hz"])
        assert_allclose(a[peak], 80.0, rtol=0.05)

    @pytest.mark.parametrize(
        ("name", "data", "fields"),
        [
            ("flat.npy", _npy(np.zeros(200_000, dtype=np.float32)), {"sample_rate_hz": "102400"}),
            (
                "nan.npy",
                _npy(np.full(200_000, np.nan, dtype=np.float32)),
                {"sample_rate_hz": "102400"},
            ),
            ("junk.xyz", b"\x93not a trace at all" * 100, {"sample_rate_hz": "102400"}),
            ("norate.npy", _npy(square_pulses(10.0, 60, 102400.0, 1.0)), {}),
        ],
    )
    def test_bad_traces_422_nothing_kept(
        self, service: Service, name: str, data: bytes, fields: dict[str, str]
    ) -> None:
        _require(*EXTRACTION_MODULES)
        before = service.snapshot()
        r = _post(service, {**REF, **fields}, (name, data))
        assert r.status_code == 422, r.text
        assert r.json()["code"] and r.json()["detail"]
        assert service.snapshot() == before


def tone_pulses(crank_hz: float, half_order_deg_s: float, fs: float, duration_s: float, seed: int) -> np.ndarray:
    """0/5 V pulses of the 60-hole driven-shaft encoder; the shaft speed carries a tone of
    ``half_order_deg_s`` (°/s amplitude) at 0.5 × the crank frequency, plus a little noise."""
    rng = np.random.default_rng(seed)
    shaft_hz = crank_hz * 22 / 47
    fm = 0.5 * crank_hz
    t = np.arange(int(fs * duration_s)) / fs
    amp_rad = np.deg2rad(half_order_deg_s) / (2 * np.pi * fm)  # angle amplitude, rad
    theta = 2 * np.pi * shaft_hz * t + amp_rad * np.sin(2 * np.pi * fm * t)
    v = np.where((theta * 60 / (2 * np.pi)) % 1.0 < 0.5, 5.0, 0.0)
    return (v + 0.05 * rng.standard_normal(t.size)).astype(np.float32)


class TestRealBaseline:
    """Normal recordings → baseline job → verdicts (skipped until the libraries land)."""

    def test_from_recordings_then_normal_and_misfire(self, service: Service) -> None:
        _require(*EXTRACTION_MODULES, *RULE_MODULES)
        from tests.service.jobs.test_jobs import wait_job

        name = service.create_asset(f"e2e-{hashlib.sha256(str(id(service)).encode()).hexdigest()[:8]}",
                                    {**DRIVEN_ENCODER, "threshold_v": 2.5})
        w = service.headers["writer"]
        fields = {"asset": name, "sensor": "enc", "sample_rate_hz": "102400"}
        ids = []
        for i, (f, a) in enumerate([(20.0, 100.0), (20.2, 104.0), (20.4, 98.0), (20.6, 102.0)]):
            x = tone_pulses(f, a, 102400.0, 4.0, seed=i)
            r = _post(service, fields, (f"n{i}.npy", _npy(x)))
            assert r.status_code == 201, r.text
            assert r.json()["diagnosis"]["verdict"] == "no-baseline"
            assert_allclose(r.json()["extraction"]["components"]["0.5x"], a, rtol=0.02)
            ids.append(r.json()["id"])
        r = service.client.post(
            "/api/v1/baselines/from-recordings", json={"recording_ids": ids, "activate": True}, headers=w
        )
        assert r.status_code == 202, r.text
        job = wait_job(service.client, w, r.json()["id"], {"succeeded", "failed"}, timeout_s=60)
        assert job["status"] == "succeeded", job
        asset = service.client.get(f"/api/v1/assets/{name}", headers=w).json()
        assert asset["sensors"][0]["active_baseline_id"] == job["baseline_id"]
        normal = _post(service, fields, ("ok.npy", _npy(tone_pulses(20.3, 101.0, 102400.0, 4.0, 9))))
        misfire = _post(service, fields, ("mf.npy", _npy(tone_pulses(20.3, 50.0, 102400.0, 4.0, 10))))
        assert normal.status_code == misfire.status_code == 201
        assert normal.json()["diagnosis"]["verdict"] == "normal", normal.json()["diagnosis"]
        assert misfire.json()["diagnosis"]["verdict"] == "misfire", misfire.json()["diagnosis"]
        assert misfire.json()["diagnosis"]["baseline_id"] == job["baseline_id"]
        # the same verdict and evidence as the library computes on its own (CLI path)
        lib = {
            m: pytest.importorskip(f"diagnostics.{m}")
            for m in ("baseline", "extract", "features", "readers", "rules", "sensors")
        }
        bl = service.client.get(f"/api/v1/baselines/{job['baseline_id']}", headers=w).json()["data"]
        x = tone_pulses(20.3, 50.0, 102400.0, 4.0, 10)
        trace = lib["readers"].read_trace(_npy(x), sample_rate_hz=102400.0, filename="mf.npy")
        baseline = lib["baseline"].Baseline.from_dict(bl)
        # a baseline built from recordings carries the hole spacing it estimated from them; every later
        # record of the sensor is read through it
        extraction = lib["extract"].extract(trace, lib["sensors"].sensor_config("driven-encoder", threshold_v=2.5),
                                            calibration=baseline.encoder_calibration)
        direct = lib["rules"].diagnose(
            lib["features"].features_from_extraction(extraction),
            baseline,
            rules=lib["rules"].rule_preset(Settings().rules),  # the service's rule set
        )
        got = misfire.json()["diagnosis"]
        assert got["verdict"] == direct.verdict
        assert [(f["feature"], f["exceeded"]) for f in got["findings"]] == [
            (f.feature, f.exceeded) for f in direct.findings
        ]
        assert_allclose([f["value"] for f in got["findings"]], [f.value for f in direct.findings], rtol=1e-12)
        spec = service.client.get(
            f"/api/v1/recordings/{misfire.json()['id']}/spectrum",
            params={"max_hz": 50},
            headers=w,
        ).json()
        freqs, amps = np.array(spec["freqs_hz"]), np.array(spec["amps_deg_s"])
        assert_allclose(freqs[np.argmax(amps * (freqs > 1))], 0.5 * 20.3, atol=0.3)


class TestLibraryGap:
    def test_plain_value_error_from_a_reader_is_422(self, service: Service, monkeypatch: pytest.MonkeyPatch) -> None:
        """A ValueError escaping the readers (a gap in the library) is refused, not a 500."""
        def broken(*args: Any, **kwargs: Any) -> Any:
            raise ValueError("cannot reshape array of size 7 into shape (2,)")

        monkeypatch.setattr(analysis, "read_trace", broken)  # the reader the pipeline calls
        before = service.snapshot()
        r = _post(service, {**REF, "sample_rate_hz": "102400"}, ("odd.npy", b"\x93NUMPY odd"))
        assert r.status_code == 422, r.text
        assert (r.json()["code"], r.json()["field"]) == ("unreadable-trace", "file")
        assert service.snapshot() == before
