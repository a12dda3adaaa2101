"""``iasmon serve`` refuses a taken port before it touches the database (issue 13)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path


def test_taken_port_exits_2_and_changes_nothing(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        db = tmp_path / "second.db"
        env = {**os.environ, "IASMON_DATABASE_URL": f"sqlite:///{db}", "IASMON_TRACE_DIR": str(tmp_path / "t")}
        done = subprocess.run(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(port)],
            capture_output=True, text=True, timeout=120, env=env,
        )
    assert done.returncode == 2, done.stderr
    assert f"127.0.0.1:{port} is not free" in done.stderr and "another iasmon serve" in done.stderr
    assert not db.exists()  # no database created, migrated or written


def test_bodies_reach_the_app_in_large_pieces() -> None:
    """After ``buffer_bodies`` uvicorn (httptools, as ``serve`` runs it) hands a body on in pieces of
    about :data:`BODY_BUFFER_BYTES` when the application is busy between reads, not its own 64 KiB."""
    import asyncio
    import threading
    import time

    import httpx
    import uvicorn

    from service.cli.serve import BODY_BUFFER_BYTES, buffer_bodies

    buffer_bodies()
    pieces: list[int] = []

    async def app(scope: dict, receive, send) -> None:  # type: ignore[no-untyped-def, type-arg]
        if scope["type"] != "http":
            return
        more = True
        while more:
            message = await receive()
            pieces.append(len(message.get("body", b"")))
            more = message.get("more_body", False)
            await asyncio.sleep(0.004)  # the application's work on each piece: the socket fills meanwhile
        await send({"type": "http.response.start", "status": 200, "headers": [(b"content-type", b"text/plain")]})
        await send({"type": "http.response.body", "body": str(sum(pieces)).encode()})

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, http="httptools", loop="asyncio",
                                           log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started and time.monotonic() < deadline:
            time.sleep(0.02)
        body = os.urandom(16 * BODY_BUFFER_BYTES)
        r = httpx.post(f"http://127.0.0.1:{port}/", content=body, timeout=60)
    finally:
        server.should_exit = True
        thread.join(20)
    assert r.status_code == 200 and int(r.text) == len(body)
    nonempty = [n for n in pieces if n]
    # uvicorn's own 64 KiB bound gives pieces of at most 64 KiB + one read (256 KiB)
    assert sum(nonempty) / len(nonempty) >= BODY_BUFFER_BYTES / 2, pieces
