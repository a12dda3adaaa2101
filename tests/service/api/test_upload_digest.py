"""Raw uploads that declare their SHA-256 (RFC 9530 ``Content-Digest``) with ``Expect: 100-continue``.

A file the service holds already (same sensor, read the same way) is answered from the declared
digest before the body is read; any other is read, hashed as it streams and checked against the
declared digest. The truth of every digest is hashlib over the test's own bytes; "not read" is
shown at two levels: the ASGI app's ``receive()`` never called before its answer, and a real
uvicorn server (httptools and h11) that answers a request whose body is never sent, without
``100 Continue``.
"""

from __future__ import annotations

import base64
import hashlib
import json
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlencode

import numpy as np
import pytest

from service.pipeline import analysis
from tests.service.api.test_upload import REF, _stand_in
from tests.service.conftest import Service
from tests.service.live import free_port

UPLOAD = "/api/v1/recordings"


def content_digest(data: bytes) -> str:
    """RFC 9530 ``Content-Digest`` of ``data``, written out by hand (base64 of hashlib's SHA-256)."""
    return "sha-256=:" + base64.b64encode(hashlib.sha256(data).digest()).decode() + ":"


def raw_post(service: Service, data: bytes, fields: dict[str, str], headers: dict[str, str] | None = None) -> Any:
    return service.client.post(
        f"{UPLOAD}?{urlencode({'filename': 'r.npy', **fields})}",
        content=data,
        headers={**service.headers["writer"], "content-type": "application/octet-stream", **(headers or {})},
    )


def asgi_raw(app: Any, body: bytes, query: dict[str, str], headers: dict[str, str]) -> tuple[int, list[str], bytes]:
    """POST a raw upload through ASGI; (status, the order of events, body). Events: ``receive`` for each
    call of the app's ``receive()``, ``start`` for its ``http.response.start``."""
    import asyncio

    events: list[str] = []
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        events.append("receive")
        if events.count("receive") == 1:
            return {"type": "http.request", "body": body, "more_body": False}
        await asyncio.sleep(3600)  # a client that sends nothing more and stays connected
        return {"type": "http.disconnect"}

    async def send(message: dict[str, Any]) -> None:
        if message["type"] == "http.response.start":
            events.append("start")
        sent.append(message)

    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
        "path": UPLOAD, "raw_path": UPLOAD.encode(), "query_string": urlencode(query).encode(), "root_path": "",
        "headers": [(k.lower().encode(), v.encode()) for k, v in headers.items()],
        "server": ("testserver", 80), "client": ("testclient", 5000),
    }
    asyncio.run(app(scope, receive, send))
    start = next(m for m in sent if m["type"] == "http.response.start")
    return start["status"], events, b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")


@pytest.fixture
def stand_in(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The analysis replaced by a fixed result; the list of paths it was called on."""
    analysed: list[Any] = []
    fixed = _stand_in()

    def counting(path: Any, **kw: Any) -> Any:
        analysed.append(path)
        return fixed(path, **kw)

    monkeypatch.setattr(analysis, "analyse_trace", counting)
    return analysed


class TestDeclaredDigest:
    def test_new_then_resent_answered_without_reading(self, service: Service, stand_in: list[Any]) -> None:
        data = np.random.default_rng(101).bytes(300_000)
        sha = hashlib.sha256(data).hexdigest()
        first = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert first.status_code == 201, first.text
        assert first.json()["sha256"] == sha and first.json()["filename"] == "r.npy"
        store = service.client.app.state.store  # type: ignore[attr-defined]
        assert store.path_for(sha).read_bytes() == data
        after = service.snapshot()

        headers = {**service.headers["writer"], "content-type": "application/octet-stream",
                   "content-digest": content_digest(data), "expect": "100-continue",
                   "content-length": str(len(data))}
        status, events, body = asgi_raw(service.client.app, data, {**REF, "note": "again"}, headers)
        assert status == 200, body
        assert events == ["start"]  # answered before the body was asked for: receive() never called
        answer = __import__("json").loads(body)
        assert answer["id"] == first.json()["id"] and answer["sha256"] == sha
        assert "note was not kept" in answer["notice"]  # the same notice a re-sent body gets
        assert len(stand_in) == 1 and service.snapshot() == after

    def test_same_answer_as_the_body_would_give(self, service: Service, stand_in: list[Any]) -> None:
        """Declared or not, multipart or raw: the same bytes read the same way answer one recording;
        read another way (another sample rate) they are another recording, as without a digest."""
        data = np.random.default_rng(102).bytes(50_000)
        first = service.client.post(UPLOAD, data=REF, files={"file": ("m.npy", data)},
                                    headers=service.headers["writer"])
        assert first.status_code == 201, first.text
        declared = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert declared.status_code == 200 and declared.json()["id"] == first.json()["id"]
        assert declared.headers["connection"] == "close"  # the body unread: the connection cannot go on
        plain = raw_post(service, data, REF)
        assert plain.status_code == 200 and plain.json()["id"] == first.json()["id"]
        assert "connection" not in first.headers and "connection" not in plain.headers  # bodies read whole
        other = raw_post(service, data, {**REF, "sample_rate_hz": "51200"}, {"content-digest": content_digest(data)})
        assert other.status_code == 201 and other.json()["id"] != first.json()["id"]
        assert len(stand_in) == 2

    def test_repr_digest_and_unknown_algorithms(self, service: Service, stand_in: list[Any]) -> None:
        data = np.random.default_rng(103).bytes(40_000)
        repr_only = content_digest(data)
        r1 = raw_post(service, data, REF, {"repr-digest": repr_only})
        assert r1.status_code == 201, r1.text
        r2 = raw_post(service, data, REF, {"content-digest": repr_only, "repr-digest": repr_only})
        assert r2.status_code == 200 and r2.json()["id"] == r1.json()["id"]
        # only an algorithm the service does not read: ignored (RFC 9530), the body is hashed instead
        sha512 = "sha-512=:" + base64.b64encode(hashlib.sha512(data).digest()).decode() + ":"
        r3 = raw_post(service, data, REF, {"content-digest": sha512})
        assert r3.status_code == 200 and r3.json()["id"] == r1.json()["id"]
        assert len(stand_in) == 1


class TestBadDigest:
    def test_wrong_digest_400_nothing_stored(self, service: Service, stand_in: list[Any]) -> None:
        data = np.random.default_rng(104).bytes(120_000)
        cut = data[:-1]  # the bytes the server gets are not the ones the digest names
        before = service.snapshot()
        r = raw_post(service, cut, REF, {"content-digest": content_digest(data), "expect": "100-continue"})
        assert r.status_code == 400, r.text
        problem = r.json()
        assert problem["code"] == "digest-mismatch" and problem["field"] == "content-digest"
        assert hashlib.sha256(cut).hexdigest() in problem["detail"]
        assert hashlib.sha256(data).hexdigest() in problem["detail"]
        assert service.snapshot() == before and not stand_in

    @pytest.mark.parametrize("value", ["sha-256=abc", "sha-256=:AAAA:", "@@", "sha-256=:" + "A" * 44 + ":;x=("])
    def test_garbled_digest_400_unread(self, service: Service, stand_in: list[Any], value: str) -> None:
        data = np.random.default_rng(105).bytes(10_000)
        before = service.snapshot()
        headers = {**service.headers["writer"], "content-type": "application/octet-stream", "content-digest": value}
        status, events, body = asgi_raw(service.client.app, data, REF, headers)
        assert status == 400, body
        assert b'"bad-digest"' in body and events == ["start"]
        assert service.snapshot() == before

    def test_digests_that_disagree_400_nothing_stored(self, service: Service, stand_in: list[Any]) -> None:
        """Content-Digest names the bytes, Repr-Digest other ones: the body is checked against both."""
        data = np.random.default_rng(106).bytes(10_000)
        before = service.snapshot()
        r = raw_post(service, data, REF, {"content-digest": content_digest(data),
                                          "repr-digest": content_digest(data + b"x")})
        assert r.status_code == 400 and r.json()["code"] == "digest-mismatch"
        assert hashlib.sha256(data + b"x").hexdigest() in r.json()["detail"]
        assert service.snapshot() == before and not stand_in

    def test_bad_fields_refused_before_reading(self, service: Service, stand_in: list[Any]) -> None:
        data = np.random.default_rng(107).bytes(10_000)
        headers = {**service.headers["writer"], "content-type": "application/octet-stream",
                   "content-digest": content_digest(data)}
        for query in ({"asset": REF["asset"]}, {**REF, "sample_rate_hz": "-1"}, {**REF, "bogus": "1"}):
            status, events, body = asgi_raw(service.client.app, data, query, headers)
            assert status == 422 and events == ["start"], body
        status, events, body = asgi_raw(service.client.app, data, {**REF, "asset": "no-such-asset"}, headers)
        assert status == 404 and events == ["start"], body

    def test_content_coding_refused(self, service: Service, stand_in: list[Any]) -> None:
        r = raw_post(service, b"\x1f\x8b rest", REF, {"content-encoding": "gzip"})
        assert r.status_code == 415, r.text

    def test_without_a_digest_the_body_is_hashed(self, service: Service, stand_in: list[Any]) -> None:
        data = np.random.default_rng(108).bytes(2 * (1 << 20) + 77)  # over the 1 MiB flush size
        r = raw_post(service, data, REF)
        assert r.status_code == 201 and r.json()["sha256"] == hashlib.sha256(data).hexdigest()
        store = service.client.app.state.store  # type: ignore[attr-defined]
        assert store.path_for(hashlib.sha256(data).hexdigest()).read_bytes() == data


class TestTheAnswerFromTheDigest:
    """What answering a file held already from its declared digest costs the server: the key checked
    first, then one trip to a worker thread for everything but the response, two SQL statements."""

    @staticmethod
    def _resend_head(service: Service, data: bytes, key: str | None) -> dict[str, str]:
        return {**({"X-API-Key": key} if key else {}), "content-type": "application/octet-stream",
                "content-digest": content_digest(data), "expect": "100-continue", "content-length": str(len(data))}

    def test_one_thread_trip_two_statements(self, service: Service, stand_in: list[Any],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
        import anyio.to_thread
        from sqlalchemy import event

        data = np.random.default_rng(140).bytes(70_000)
        first = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert first.status_code == 201, first.text
        trips: list[Any] = []
        run_sync = anyio.to_thread.run_sync

        async def counted(fn: Any, *args: Any, **kw: Any) -> Any:
            trips.append(fn)
            return await run_sync(fn, *args, **kw)

        monkeypatch.setattr(anyio.to_thread, "run_sync", counted)  # what every thread pool hand-off calls
        statements: list[str] = []

        def record(conn: Any, cursor: Any, statement: str, *rest: Any) -> None:
            statements.append(" ".join(statement.split()))

        engine = service.sessions.kw["bind"]
        event.listen(engine, "before_cursor_execute", record)
        try:
            status, events, body = asgi_raw(service.client.app, data, REF,
                                            self._resend_head(service, data, service.headers["writer"]["X-API-Key"]))
        finally:
            event.remove(engine, "before_cursor_execute", record)
        assert status == 200 and events == ["start"], body  # answered, the body never asked for
        assert f'"id":{first.json()["id"]}'.encode() in body
        assert len(trips) == 1, trips
        assert len(statements) == 2, statements
        key, found = statements  # the recording with its upload judgement in one
        assert "FROM api_keys" in key
        assert "FROM recordings JOIN sensors" in found and "JOIN assets" in found
        assert "LEFT OUTER JOIN diagnoses" in found

    def test_the_one_query_finds_what_the_three_find(self, service: Service, stand_in: list[Any]) -> None:
        from service.store.assets import find_asset, find_sensor
        from service.store.diagnoses import latest_upload_diagnosis
        from service.store.recordings import find_by_hash, find_by_names

        data = np.random.default_rng(142).bytes(30_000)
        sha = hashlib.sha256(data).hexdigest()
        first = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert first.status_code == 201, first.text
        with service.sessions() as session:
            asset = find_asset(session=session, name=REF["asset"])
            sensor = find_sensor(session=session, asset=asset, name=REF["sensor"])
            rec = find_by_hash(session=session, sensor_id=sensor.id, sha256=sha)
            assert rec is not None and rec.id == first.json()["id"]
            found = find_by_names(session=session, asset_name=REF["asset"], sensor_name=REF["sensor"], sha256=sha,
                                  read_key=rec.read_key)
            diagnosis = latest_upload_diagnosis(session, recording_id=rec.id)
            assert diagnosis is not None
            assert found is not None and [r.id for r in found if r is not None] == [asset.id, sensor.id, rec.id,
                                                                                    diagnosis.id]
            for miss in ({"asset_name": "no-such-asset"}, {"sensor_name": "no-such-sensor"},
                         {"sha256": hashlib.sha256(data + b"x").hexdigest()}, {"read_key": "0" * 64}):
                kw = {"asset_name": REF["asset"], "sensor_name": REF["sensor"], "sha256": sha,
                      "read_key": rec.read_key, **miss}
                assert find_by_names(session=session, **kw) is None, miss

    def test_the_judgement_read_with_it_is_the_uploads(self, service: Service, stand_in: list[Any]) -> None:
        """The judgement the one query joins is the upload's, as latest_upload_diagnosis reads it: not a later
        re-analysis's; none for a recording without one (and the recording is still found)."""
        import datetime as dt

        from service.store.diagnoses import latest_upload_diagnosis
        from service.store.models import Diagnosis, Job, Recording
        from service.store.recordings import find_by_names

        data = np.random.default_rng(143).bytes(20_000)
        first = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert first.status_code == 201, first.text
        rec_id = first.json()["id"]
        now = dt.datetime.now(dt.UTC)
        with service.sessions.begin() as session:
            rec = session.get(Recording, rec_id)
            assert rec is not None
            upload = latest_upload_diagnosis(session, recording_id=rec_id)
            assert upload is not None
            job = Job(kind="reanalyse-chunk", status="succeeded")
            session.add(job)
            session.flush()
            later = Diagnosis(recording_id=rec_id, asset_id=rec.asset_id, sensor_id=rec.sensor_id, verdict="normal",
                              findings=[], detail={}, recorded_at=rec.recorded_at, created_at=now, job_id=job.id)
            bare = Recording(asset_id=rec.asset_id, sensor_id=rec.sensor_id, sha256="0" * 64, read_key=rec.read_key,
                             size_bytes=1, filename="", format="npy", sample_rate_hz=rec.sample_rate_hz,
                             recorded_at=now, uploaded_at=now, note="", extraction={})
            session.add_all([later, bare])
            session.flush()
            assert later.id > upload.id
            upload_id, key, bare_id = upload.id, rec.read_key, bare.id
        names = {"asset_name": REF["asset"], "sensor_name": REF["sensor"], "read_key": key}
        with service.sessions() as session:
            found = find_by_names(session=session, sha256=rec.sha256, **names)
            assert found is not None and found[2].id == rec_id and found[3] is not None
            assert found[3].id == upload_id and found[3].job_id is None
            found = find_by_names(session=session, sha256="0" * 64, **names)
            assert found is not None and found[2].id == bare_id and found[3] is None
            assert latest_upload_diagnosis(session, recording_id=bare_id) is None

    @pytest.mark.parametrize(("role", "status"), [(None, 401), ("reader", 403), ("bogus", 401)])
    def test_key_checked_before_fields_and_digest(self, service: Service, stand_in: list[Any],
                                                  role: str | None, status: int) -> None:
        """A caller without a writer key learns nothing: not whether the file is held, not that a field is
        bad, not that an asset is unknown; and the body is not read."""
        data = np.random.default_rng(141).bytes(6_000)  # under the 8 KiB an anonymous request may declare
        held = raw_post(service, data, REF, {"content-digest": content_digest(data)})
        assert held.status_code in (200, 201), held.text  # 200: held since the test's other parameters
        key = {None: None, "bogus": "iasmon-not-a-key", "reader": service.headers["reader"]["X-API-Key"]}[role]
        for query in (REF, {**REF, "sample_rate_hz": "-1"}, {**REF, "asset": "no-such-asset"}):
            got, events, body = asgi_raw(service.client.app, data, query, self._resend_head(service, data, key))
            assert got == status and events == ["start"], body
            assert b'"id"' not in body


# -- a real server: what goes over the socket ------------------------------------------------------


@pytest.fixture(params=["httptools", "h11"])
def uvicorn_url(request: pytest.FixtureRequest, service: Service) -> Iterator[str]:
    """The service's app served by uvicorn with the HTTP implementation of the param (lifespan already
    run by the test client), on a free port."""
    import uvicorn

    from service.cli.serve import buffer_bodies

    buffer_bodies()
    port = free_port()
    config = uvicorn.Config(service.client.app, host="127.0.0.1", port=port, http=request.param, lifespan="off",
                            log_level="warning", loop="asyncio")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(10)


def _seed(request: pytest.FixtureRequest, base: int) -> int:
    """A seed of its own for each HTTP implementation: the service (and its store) is the session's."""
    return base + ["httptools", "h11"].index(request.node.callspec.params["uvicorn_url"])


def _request_head(hostport: str, data: bytes, key: str, digest: str | None, *, close: bool) -> bytes:
    query = urlencode({**REF, "filename": "sock.npy"})
    lines = [f"POST {UPLOAD}?{query} HTTP/1.1", f"Host: {hostport}", f"X-API-Key: {key}",
             "Content-Type: application/octet-stream", f"Content-Length: {len(data)}", "Expect: 100-continue",
             *(["Connection: close"] if close else [])]
    if digest is not None:
        lines.append(f"Content-Digest: {digest}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


def _read_until_closed(sock: socket.socket) -> bytes:
    out = b""
    while chunk := sock.recv(65536):
        out += chunk
    return out


class TestOverTheSocket:
    def test_resent_answered_without_the_body_ever_sent(self, service: Service, stand_in: list[Any],
                                                         uvicorn_url: str) -> None:
        data = np.random.default_rng(109).bytes(1 << 20)
        first = raw_post(service, data, REF)
        assert first.status_code in (200, 201), first.text
        host, port = uvicorn_url.split(":")
        with socket.create_connection((host, int(port)), timeout=10) as sock:
            sock.sendall(_request_head(uvicorn_url, data, service.headers["writer"]["X-API-Key"],
                                       content_digest(data), close=False))
            # the body is never sent: the answer must come anyway, and be the final one (no 100 first)
            answer = _read_until_closed(sock)  # the server closes: the connection cannot go on
        assert answer.startswith(b"HTTP/1.1 200 "), answer[:200]
        assert b"100 Continue" not in answer
        assert b"\r\nconnection: close\r\n" in answer.lower().partition(b"\r\n\r\n")[0] + b"\r\n"
        assert f'"id":{first.json()["id"]}'.encode() in answer
        assert len(stand_in) <= 1

    def test_new_file_gets_100_continue_then_201(self, service: Service, stand_in: list[Any],
                                                 uvicorn_url: str, request: pytest.FixtureRequest) -> None:
        data = np.random.default_rng(_seed(request, 120)).bytes(300_000)
        host, port = uvicorn_url.split(":")
        with socket.create_connection((host, int(port)), timeout=10) as sock:
            # the client asks the server to close after its answer, so that the test reads to the end
            sock.sendall(_request_head(uvicorn_url, data, service.headers["writer"]["X-API-Key"],
                                       content_digest(data), close=True))
            interim = sock.recv(64)
            assert interim.startswith(b"HTTP/1.1 100 Continue\r\n"), interim
            sock.sendall(data)
            answer = _read_until_closed(sock)
        assert answer.startswith(b"HTTP/1.1 201 "), answer[:300]
        assert hashlib.sha256(data).hexdigest().encode() in answer


class TestUploadCommand:
    """``iasmon upload`` against the real server: its aiohttp client holds the body until ``100 Continue``."""

    def test_new_then_resent(self, service: Service, stand_in: list[Any], uvicorn_url: str,
                             tmp_path: Any, request: pytest.FixtureRequest) -> None:
        from click.testing import CliRunner

        from service.cli import build_app
        from service.cli.upload import send_trace

        data = np.random.default_rng(_seed(request, 130)).bytes(400_000)
        path = tmp_path / "cli.npy"
        path.write_bytes(data)
        key = service.headers["writer"]["X-API-Key"]
        url = f"http://{uvicorn_url}"
        args = ["upload", str(path), "--url", url, "--api-key", key, "--asset", REF["asset"],
                "--sensor", REF["sensor"], "--json"]
        r1 = CliRunner().invoke(build_app("upload"), args)
        assert r1.exit_code == 0, r1.output
        assert f'"sha256": "{hashlib.sha256(data).hexdigest()}"' in r1.output
        sent = send_trace(url, key, path, dict(REF))
        assert sent.status == 200 and sent.body["sha256"] == hashlib.sha256(data).hexdigest()
        plain = send_trace(url, key, path, dict(REF), declare_digest=False)
        assert plain.status == 200 and plain.body["id"] == sent.body["id"]
        assert len(stand_in) == 1
        bad = CliRunner().invoke(build_app("upload"), [*args[:7], "no-such-asset", *args[8:]])
        assert bad.exit_code == 2 and "404" in bad.output

    def test_a_kept_digest_spares_the_hash_and_a_stale_one_is_forgotten(
            self, service: Service, stand_in: list[Any], uvicorn_url: str, tmp_path: Any,
            request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
        import os

        from click.testing import CliRunner

        from service.cli import build_app, digest_cache
        from service.cli.digest_cache import DigestCache

        monkeypatch.setattr(digest_cache, "RACY_MARGIN_S", 0.0)  # files written just now are kept
        folder = tmp_path / "digests"
        monkeypatch.setenv(digest_cache.ENV, str(folder))
        hashed: list[str] = []
        real_digest = digest_cache.hashlib.file_digest

        def counted(f: Any, name: str) -> Any:
            hashed.append(os.path.basename(f.name))
            return real_digest(f, name)

        monkeypatch.setattr(digest_cache.hashlib, "file_digest", counted)
        rng = np.random.default_rng(_seed(request, 140))
        data, other = rng.bytes(300_000), rng.bytes(300_000)
        (tmp_path / "kept.npy").write_bytes(data)
        (tmp_path / "stale.npy").write_bytes(other)
        key = service.headers["writer"]["X-API-Key"]
        base = ["--url", f"http://{uvicorn_url}", "--api-key", key, "--asset", REF["asset"],
                "--sensor", REF["sensor"], "--json"]

        def upload(name: str, *extra: str) -> Any:
            r = CliRunner().invoke(build_app("upload"), ["upload", str(tmp_path / name), *base, *extra])
            assert r.exit_code == 0, r.output
            return r.output

        assert hashlib.sha256(data).hexdigest() in upload("kept.npy")
        assert hashlib.sha256(data).hexdigest() in upload("kept.npy")  # answered from the kept digest
        assert hashed == ["kept.npy"]
        assert hashlib.sha256(data).hexdigest() in upload("kept.npy", "--rehash")
        assert hashed == ["kept.npy", "kept.npy"]
        # a kept digest that is not the file's bytes (the bytes changed, the times did not): the
        # service refuses the body it does not match, the client forgets it, hashes and sends again
        cache = DigestCache(folder)
        real = os.path.realpath(tmp_path / "stale.npy")
        entry = cache._entry(real)
        entry.write_text(json.dumps({"path": real, "identity": digest_cache._identity(os.stat(real)),
                                     "sha256": hashlib.sha256(b"other bytes").hexdigest()}))
        assert hashlib.sha256(other).hexdigest() in upload("stale.npy")
        assert hashed[-1] == "stale.npy"
        assert cache.sha256(tmp_path / "stale.npy") == (hashlib.sha256(other).hexdigest(), True)
        assert len(stand_in) == 2



def _answer(status: bytes, payload: bytes) -> bytes:
    """An HTTP/1.1 response of ``status`` with the JSON ``payload``, closing the connection."""
    return (b"HTTP/1.1 " + status + b"\r\ncontent-type: application/json\r\ncontent-length: "
            + str(len(payload)).encode() + b"\r\nconnection: close\r\n\r\n" + payload)

class TestClientHoldsTheBody:
    """The upload client's side, against a bare socket that answers at once: aiohttp's ``expect100``
    sends no body byte when the final answer comes instead of ``100 Continue``, and sends it after one."""

    @staticmethod
    def _serve_once(answer_first: bytes, *, then: bytes | None) -> tuple[int, list[bytes], threading.Thread]:
        """A one-connection server: reads the request head, writes ``answer_first``; with ``then``, reads the
        body and writes ``then``. Returns its port, [head, body bytes received] (filled once it ran) and its
        thread."""
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        got: list[bytes] = []

        def run() -> None:
            conn, _ = listener.accept()
            with conn:
                head = b""
                while b"\r\n\r\n" not in head:
                    head += conn.recv(65536)
                head, _, rest = head.partition(b"\r\n\r\n")
                got.append(head)
                conn.sendall(answer_first)
                body = rest
                if then is not None:
                    length = int(next(line.split(b":")[1] for line in head.split(b"\r\n")
                                      if line.lower().startswith(b"content-length")))
                    while len(body) < length:
                        body += conn.recv(65536)
                    conn.sendall(then)
                else:
                    conn.settimeout(0.5)  # whatever the client sends in the next half second
                    try:
                        while chunk := conn.recv(65536):
                            body += chunk
                    except TimeoutError:
                        pass
                got.append(body)
            listener.close()

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        return int(listener.getsockname()[1]), got, thread

    def test_final_answer_no_body_sent(self, tmp_path: Any) -> None:
        from service.cli.upload import send_trace

        data = np.random.default_rng(110).bytes(1 << 20)
        (path := tmp_path / "held.npy").write_bytes(data)
        payload = b'{"id":7}'
        port, got, thread = self._serve_once(_answer(b"200 OK", payload), then=None)
        sent = send_trace(f"http://127.0.0.1:{port}", "k", path, dict(REF))
        thread.join(10)
        assert sent.status == 200 and sent.body == {"id": 7}
        head = got[0].decode().lower()
        assert "expect: 100-continue" in head and content_digest(data).lower() in head
        assert got[1] == b""  # not one byte of the file

    def test_body_sent_after_100_continue(self, tmp_path: Any) -> None:
        from service.cli.upload import send_trace

        data = np.random.default_rng(111).bytes(300_000)
        (path := tmp_path / "sent.npy").write_bytes(data)
        payload = b'{"id":8}'
        port, got, thread = self._serve_once(b"HTTP/1.1 100 Continue\r\n\r\n", then=(
            _answer(b"201 Created", payload)))
        sent = send_trace(f"http://127.0.0.1:{port}", "k", path, dict(REF))
        thread.join(10)
        assert sent.status == 201 and got[1] == data

    def test_final_answer_without_a_thread(self, tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
        """A re-send answered at once hands nothing to an executor thread (aiohttp's file payload read and
        closed the file through one, a thread that ``asyncio.run`` then started and joined)."""
        import asyncio.base_events

        from service.cli.upload import send_trace

        handed: list[Any] = []
        hand = asyncio.base_events.BaseEventLoop.run_in_executor

        def recorded(self: Any, executor: Any, fn: Any, *args: Any) -> Any:
            handed.append(fn)
            return hand(self, executor, fn, *args)

        monkeypatch.setattr(asyncio.base_events.BaseEventLoop, "run_in_executor", recorded)
        (path := tmp_path / "quick.npy").write_bytes(np.random.default_rng(112).bytes(200_000))
        payload = b'{"id":9}'
        port, got, thread = self._serve_once(_answer(b"200 OK", payload), then=None)
        sent = send_trace(f"http://127.0.0.1:{port}", "k", path, dict(REF))
        thread.join(10)
        assert sent.status == 200 and sent.body == {"id": 9} and got[1] == b""
        assert handed == []


class TestClientChunks:
    """The client reads the file it sends as it goes: exactly its declared length, or an error."""

    @staticmethod
    def _read(path: Any, size: int) -> bytes:
        import asyncio

        from service.cli.upload import _chunks

        async def read() -> bytes:
            with open(path, "rb") as f:
                return b"".join([chunk async for chunk in _chunks(f, size)])

        return asyncio.run(read())

    def test_the_whole_file_in_pieces(self, tmp_path: Any) -> None:
        from service.cli.upload import CHUNK_BYTES

        data = np.random.default_rng(113).bytes(2 * CHUNK_BYTES + 12_345)
        (path := tmp_path / "big.npy").write_bytes(data)
        assert self._read(path, len(data)) == data

    def test_a_file_shorter_than_declared(self, tmp_path: Any) -> None:
        data = np.random.default_rng(114).bytes(5_000)
        (path := tmp_path / "short.npy").write_bytes(data)
        with pytest.raises(OSError, match="ended 7 bytes before its declared length of 5007 bytes"):
            self._read(path, len(data) + 7)
