"""``iasmon upload FILE``: send a trace to a running service, as a raw upload that declares its digest.

The file goes as the request content (``Content-Type: application/octet-stream``) with the text
fields as query parameters, its SHA-256 in ``Content-Digest`` (RFC 9530) and ``Expect:
100-continue``: the service answers a file it already holds from the digest alone, before the
body is sent, so sending the same file again costs one round trip and, unless the user's digest
cache holds the unchanged file's digest (:mod:`service.cli.digest_cache`), its hash here. The client
is aiohttp's, which holds the body back until the server's ``100 Continue`` (``expect100``);
httpx and the standard library's ``http.client`` (before Python 3.16) send it at once.
"""

from __future__ import annotations

import json
import os
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import click

from service.cli._common import echo_json, fail

if TYPE_CHECKING:
    from service.cli.digest_cache import DigestCache

__all__ = ["Sent", "register", "send_trace"]

#: The upload endpoint under the service's base URL.
UPLOAD_PATH = "/api/v1/recordings"


@dataclass(frozen=True)
class Sent:
    """The service's answer to an upload: HTTP status and its JSON body (a recording or a problem)."""

    status: int
    body: dict[str, Any]


#: Bytes of the file read at a time as its body is sent, bytes.
CHUNK_BYTES = 1 << 20


async def _chunks(f: BinaryIO, size: int) -> AsyncIterator[bytes]:
    """The ``size`` bytes of the open file ``f`` from its start, :data:`CHUNK_BYTES` at a time.

    Read on the event loop: the client has nothing else to do meanwhile, and aiohttp's file payload
    would read each chunk, and close the file, through a thread of its executor (a thread started,
    handed the GIL and joined by ``asyncio.run`` even for an upload answered before its body was sent).

    Raises
    ------
    OSError
        The file ended before ``size`` bytes (it shrank since its length was sent).
    """
    left = size
    while left > 0:
        chunk = f.read(min(CHUNK_BYTES, left))
        if not chunk:
            raise OSError(f"the file ended {left} bytes before its declared length of {size} bytes")
        left -= len(chunk)
        yield chunk


async def _post(url: str, api_key: str, path: Path, params: dict[str, str], digest: str | None,
                timeout_s: float) -> tuple[int, str]:
    """The service's status and body text. (Plain values, not a :class:`Sent`: ``asyncio.run``
    formats the repr of its main task, result included, twice on Python 3.11 while it restores the
    SIGINT handler; ``reprlib`` cuts a string short, an instance's repr it builds whole.)"""
    import aiohttp

    from service.intake.digest import sha256_field

    headers = {"X-API-Key": api_key, "Content-Type": "application/octet-stream"}
    if digest is not None:
        headers["Content-Digest"] = sha256_field(digest)
    timeout = aiohttp.ClientTimeout(total=timeout_s)
    with path.open("rb") as f:
        size = os.fstat(f.fileno()).st_size
        headers["Content-Length"] = str(size)
        async with aiohttp.ClientSession(timeout=timeout) as session, session.post(
            url.rstrip("/") + UPLOAD_PATH, params=params, data=_chunks(f, size), headers=headers,
            expect100=digest is not None,
        ) as r:
            return r.status, await r.text()


def send_trace(url: str, api_key: str, path: Path, fields: dict[str, str], *, declare_digest: bool = True,
               digest_cache: DigestCache | None = None, rehash: bool = False, timeout_s: float = 300.0) -> Sent:
    """Upload the trace file ``path`` with the text ``fields`` (asset, sensor, ...) to the service at ``url``.

    With ``declare_digest`` the file's SHA-256 is sent first, in ``Content-Digest`` with ``Expect:
    100-continue``: a file the service holds already is answered (200) without being sent. The
    digest is the one ``digest_cache`` kept for the unchanged file, else (or with ``rehash``) the file
    is hashed here and the digest kept. Without ``declare_digest`` the file is sent at once and the
    service hashes it as it arrives.
    """
    import asyncio

    from service.store.traces import file_sha256

    digest, cached = None, False
    if declare_digest:
        digest, cached = (digest_cache.sha256(path, rehash=rehash) if digest_cache is not None
                          else (file_sha256(path), False))
    params = {"filename": path.name, **fields}
    status, text = asyncio.run(_post(url, api_key, path, params, digest, timeout_s))
    try:
        body = json.loads(text)
    except ValueError:
        body = {"detail": text[:500]}
    sent = Sent(status, body if isinstance(body, dict) else {"detail": body})
    if cached and digest_cache is not None and status == 400 and sent.body.get("code") == "digest-mismatch":
        # the kept digest is not the file's bytes (changed without its times moving): hash it and send again
        digest_cache.forget(path)
        return send_trace(url, api_key, path, fields, digest_cache=digest_cache, timeout_s=timeout_s)
    return sent


def register(app: click.Group) -> None:
    """Add the ``upload`` command to ``app``."""

    @app.command("upload")
    @click.argument("trace", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.option("--url", envvar="IASMON_URL", default="http://127.0.0.1:8000",
                  help="Base URL of the service (or IASMON_URL)")
    @click.option("--api-key", envvar="IASMON_API_KEY", required=True, show_default=False,
                  help="A writer key (or IASMON_API_KEY)")
    @click.option("--asset", required=True, help="Asset name")
    @click.option("--sensor", required=True, help="Sensor name")
    @click.option("--sample-rate-hz", type=float, help="Sample rate, Hz, when the file does not carry one")
    @click.option("--channel", help="Channel name or index")
    @click.option("--format", "fmt", help="Trace format, when the file name does not tell it")
    @click.option("--scale-v", type=float, help="Volts at full scale, for files of integer samples")
    @click.option("--recorded-at", help="When it was recorded (ISO 8601 with time zone)")
    @click.option("--note", help="A note kept with the recording")
    @click.option("--cycle-reference-s", type=float, help="Time of a TDC of cylinder 1 from the record's start, s")
    @click.option("--no-digest", is_flag=True,
                  help="Send the file at once, without its Content-Digest (the service hashes it)")
    @click.option("--rehash", is_flag=True,
                  help="Hash the file even when this user's digest cache holds its digest, and keep the new "
                       "one (IASMON_DIGEST_CACHE: the cache's folder, or off)")
    @click.option("--json", "as_json", is_flag=True, help="Print the service's answer as JSON")
    def upload(trace: Path, url: str, api_key: str, asset: str, sensor: str, sample_rate_hz: float | None,
               channel: str | None, fmt: str | None, scale_v: float | None, recorded_at: str | None,
               note: str | None, cycle_reference_s: float | None, no_digest: bool, rehash: bool,
               as_json: bool) -> None:
        """Upload a trace to a running service; a file it holds already is not sent again.

        A new recording is stored and diagnosed (201). A file the service holds already for this
        sensor, read the same way, answers its recording (200) without being sent: its SHA-256 goes
        first, in Content-Digest, with Expect: 100-continue. A file sent before and unchanged since
        (device, inode, size and times) is not hashed again: its digest is kept in the user's cache.
        """
        given = {"asset": asset, "sensor": sensor, "sample_rate_hz": sample_rate_hz, "channel": channel,
                 "format": fmt, "scale_v": scale_v, "recorded_at": recorded_at, "note": note,
                 "cycle_reference_s": cycle_reference_s}
        fields = {k: str(v) for k, v in given.items() if v is not None}
        import aiohttp

        from service.cli.digest_cache import DigestCache, default_folder

        try:
            folder = default_folder()
            sent = send_trace(url, api_key, trace, fields, declare_digest=not no_digest,
                              digest_cache=None if folder is None else DigestCache(folder), rehash=rehash)
        except (aiohttp.ClientError, OSError, TimeoutError) as exc:
            fail(f"cannot upload to {url}: {exc}")
        if sent.status >= 400:
            code = sent.body.get("code", "")
            fail(f"the service refused the upload ({sent.status}{' ' + code if code else ''}): "
                 f"{sent.body.get('detail', sent.body)}")
        if as_json:
            echo_json(sent.body, units=False)
            return
        state = "stored and diagnosed" if sent.status == 201 else "already stored"
        verdict = (sent.body.get("diagnosis") or {}).get("verdict", "-")
        click.echo(f"recording {sent.body.get('id')}: {state}; verdict {verdict}")
        if sent.body.get("notice"):
            click.echo(f"notice: {sent.body['notice']}")
