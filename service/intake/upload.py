"""Streaming ``multipart/form-data`` parsing for trace uploads.

The body is read chunk by chunk: the ``file`` part goes, 1 MiB at a time and without a
copy (views of the received chunks), to a worker thread that hashes it into a
:class:`~service.store.traces.PendingTrace` (meanwhile the event loop reads on), which holds
the bytes until the upload is known to be new or writes them to its file if the process holds
too much already (:data:`~service.store.traces.SPOOL_BYTES`); small text fields are collected,
and the byte count is checked against the limit as the body arrives, so an oversized upload
is refused with 413 before it has been read (a declared ``Content-Length`` above the limit
is refused before reading anything). A body that ends before its closing boundary (``--boundary--``: a cut
connection, a truncated client) is refused with 400 before anything is analysed or stored.

A raw upload (:data:`RAW_MEDIA_TYPE`: the request content is the trace's bytes, the text fields
are query parameters, :func:`query_fields`) is read the same way by :func:`read_raw_upload`,
without a multipart parser; its declared SHA-256 (:mod:`service.intake.digest`) is checked
against the one computed while it streamed in.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass, field

import anyio
from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.requests import ClientDisconnect, Request

from service.errors import BadRequest, InvalidInput, PayloadTooLarge, UnsupportedMediaType
from service.store.traces import PendingTrace, TraceStore

__all__ = ["RAW_MEDIA_TYPE", "UploadForm", "parse_upload", "query_fields", "read_raw_upload"]

#: The media type of a raw upload: the request content is the trace file itself.
RAW_MEDIA_TYPE = "application/octet-stream"

MAX_FIELD_BYTES = 64 * 1024
MAX_FIELDS = 32
_FLUSH_BYTES = 1 << 20


@dataclass
class UploadForm:
    """What a trace upload carried: text fields and the pending file."""

    fields: dict[str, str] = field(default_factory=dict)
    file: PendingTrace | None = None
    filename: str = ""


class _Collector:
    """python-multipart callbacks collecting one file part and text fields."""

    def __init__(self, store: TraceStore, file_field: str):
        self.store = store
        self.file_field = file_field
        self.form = UploadForm()
        self.pending_chunks: list[bytes | memoryview] = []
        self.pending_bytes = 0
        self._header_name = b""
        self._header_value = b""
        self._disposition = b""
        self._name = ""
        self._is_file = False
        self._data = bytearray()
        self.complete = False

    # -- callbacks -----------------------------------------------------------------
    def on_part_begin(self) -> None:
        self._disposition = b""
        self._name = ""
        self._is_file = False
        self._data = bytearray()

    def on_header_field(self, data: bytes, start: int, end: int) -> None:
        self._header_name += data[start:end]

    def on_header_value(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]

    def on_header_end(self) -> None:
        if self._header_name.lower() == b"content-disposition":
            self._disposition = self._header_value
        self._header_name = b""
        self._header_value = b""

    def on_headers_finished(self) -> None:
        _, options = parse_options_header(self._disposition)
        raw_name = options.get(b"name")
        if raw_name is None:
            raise BadRequest("a multipart part has no name in its Content-Disposition")
        self._name = raw_name.decode("utf-8", "replace")
        if self._name == self.file_field:
            if self.form.file is not None:
                raise InvalidInput("only one file may be uploaded", field=self.file_field)
            self._is_file = True
            filename = options.get(b"filename", b"").decode("utf-8", "replace")
            if "\x00" in filename:
                raise InvalidInput("the file name must not contain NUL characters", field="file")
            self.form.filename = filename[:255]
            self.form.file = self.store.new_upload()
        elif b"filename" in options:
            raise InvalidInput(
                f"unexpected file part {self._name!r}; the trace goes in {self.file_field!r}",
                field=self._name,
            )
        elif len(self.form.fields) >= MAX_FIELDS:
            raise InvalidInput("too many form fields")

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self._is_file:
            # a view, not a copy: ``data`` is the immutable chunk the parser was given
            self.pending_chunks.append(memoryview(data)[start:end])
            self.pending_bytes += end - start
        else:
            if len(self._data) + (end - start) > MAX_FIELD_BYTES:
                raise InvalidInput(f"form field {self._name!r} is too long", field=self._name)
            self._data.extend(data[start:end])

    def on_part_end(self) -> None:
        if not self._is_file:
            if self._name in self.form.fields:
                raise InvalidInput(f"form field {self._name!r} given twice", field=self._name)
            self.form.fields[self._name] = self._data.decode("utf-8", "replace")

    def on_end(self) -> None:
        self.complete = True

    def take_chunks(self) -> list[bytes | memoryview]:
        chunks, self.pending_chunks, self.pending_bytes = self.pending_chunks, [], 0
        return chunks


class _Body:
    """An upload's body as it arrives: a declared ``Content-Length`` above ``max_bytes`` refused before
    anything is read, then every chunk counted against the limit (:meth:`chunks`)."""

    def __init__(self, request: Request, max_bytes: int):
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > max_bytes:
            raise PayloadTooLarge(
                f"the upload declares {int(declared)} bytes; the limit is {max_bytes}", field="file"
            )
        self.request = request
        self.max_bytes = max_bytes
        self.received = 0

    async def chunks(self) -> AsyncIterator[bytes]:
        """The body's chunks; :class:`PayloadTooLarge` once they pass the limit."""
        async for chunk in self.request.stream():
            self.received += len(chunk)
            if self.received > self.max_bytes:
                raise PayloadTooLarge(f"the upload exceeds the limit of {self.max_bytes} bytes", field="file")
            yield chunk

    def disconnected(self) -> BadRequest:
        """The answer to a client that went away before the end of the body."""
        return BadRequest(f"the client disconnected after {self.received} bytes: the upload is incomplete",
                          code="incomplete-upload")


def query_fields(request: Request) -> tuple[dict[str, str], str]:
    """The text fields of a raw upload, from its query string, and its ``filename`` (a label and a
    format hint, at most 255 characters; ``""`` when absent).

    Raises
    ------
    InvalidInput
        A parameter given twice, too many of them, or a file name with a NUL character.
    """
    fields: dict[str, str] = {}
    for name, value in request.query_params.multi_items():
        if name in fields:
            raise InvalidInput(f"query parameter {name!r} given twice", field=name)
        if len(fields) >= MAX_FIELDS:
            raise InvalidInput("too many query parameters")
        if len(value) > MAX_FIELD_BYTES:
            raise InvalidInput(f"query parameter {name!r} is too long", field=name)
        fields[name] = value
    filename = fields.pop("filename", "")
    if "\x00" in filename:
        raise InvalidInput("the file name must not contain NUL characters", field="filename")
    return fields, filename[:255]


async def read_raw_upload(
    request: Request, *, store: TraceStore, max_bytes: int, declared_sha256s: tuple[str, ...] = ()
) -> PendingTrace:
    """Read a raw upload's content (the trace's bytes) from ``request``, at most ``max_bytes``.

    Returns
    -------
    PendingTrace
        The pending file, hashed (the caller owns it and must place or discard it).

    Raises
    ------
    PayloadTooLarge
        The body is, or declares to be, larger than ``max_bytes``.
    UnsupportedMediaType
        A content coding other than ``identity`` (the bytes would not be the trace's).
    BadRequest
        The client disconnected before the end of the content (``incomplete-upload``), or the
        bytes' SHA-256 is not every one of ``declared_sha256s`` (``digest-mismatch``): nothing is stored.
    """
    coding = request.headers.get("content-encoding", "identity").strip().lower()
    if coding not in ("", "identity"):
        raise UnsupportedMediaType(f"a raw upload takes no content coding (got {coding!r})")
    body = _Body(request, max_bytes)
    pending = store.new_upload()
    chunks: list[bytes] = []
    held = 0
    try:
        async for chunk in body.chunks():
            chunks.append(chunk)
            held += len(chunk)
            if held >= _FLUSH_BYTES:
                await anyio.to_thread.run_sync(pending.write, chunks)
                chunks, held = [], 0
        if chunks:
            await anyio.to_thread.run_sync(pending.write, chunks)
        digest = pending.finish()
        if wrong := [d for d in declared_sha256s if d != digest]:
            raise BadRequest(
                f"the upload's bytes have SHA-256 {digest}, not the {' or '.join(wrong)} its digest field "
                "declares: they were changed or cut on the way (nothing was stored)",
                field="content-digest", code="digest-mismatch",
            )
    except ClientDisconnect as exc:
        pending.discard()
        raise body.disconnected() from exc
    except BaseException:
        pending.discard()
        raise
    return pending


async def parse_upload(
    request: Request, *, store: TraceStore, max_bytes: int, file_field: str = "file"
) -> UploadForm:
    """Read a multipart upload from ``request`` with at most ``max_bytes`` of body.

    Returns
    -------
    UploadForm
        The fields and the pending file (not yet finished; the caller owns it and
        must place or discard it).

    Raises
    ------
    PayloadTooLarge
        The body is, or declares to be, larger than ``max_bytes``.
    UnsupportedMediaType, BadRequest, InvalidInput
        Not multipart, a malformed body, or misused fields.
    """
    content_type = request.headers.get("content-type", "")
    media_type, params = parse_options_header(content_type)
    if media_type != b"multipart/form-data":
        raise UnsupportedMediaType("the upload must be multipart/form-data")
    boundary = params.get(b"boundary")
    if not boundary:
        raise BadRequest("the multipart Content-Type has no boundary")
    body = _Body(request, max_bytes)

    collector = _Collector(store, file_field)
    callbacks = {
        "on_part_begin": collector.on_part_begin,
        "on_part_data": collector.on_part_data,
        "on_part_end": collector.on_part_end,
        "on_header_field": collector.on_header_field,
        "on_header_value": collector.on_header_value,
        "on_header_end": collector.on_header_end,
        "on_headers_finished": collector.on_headers_finished,
        "on_end": collector.on_end,
    }
    try:
        parser = MultipartParser(boundary, callbacks)  # type: ignore[arg-type]
        async for chunk in body.chunks():
            parser.write(chunk)
            if collector.form.file is not None and collector.pending_bytes >= _FLUSH_BYTES:
                await anyio.to_thread.run_sync(collector.form.file.write, collector.take_chunks())
        parser.finalize()
        if not collector.complete:
            raise BadRequest(
                f"the multipart body ended after {body.received} bytes without its closing boundary: "
                "the upload is incomplete (nothing was stored)",
                code="incomplete-upload",
            )
        if collector.form.file is not None and collector.pending_chunks:
            await anyio.to_thread.run_sync(collector.form.file.write, collector.take_chunks())
    except FormParserError as exc:
        if collector.form.file is not None:
            collector.form.file.discard()
        raise BadRequest(f"malformed multipart body: {exc}") from exc
    except ClientDisconnect as exc:
        if collector.form.file is not None:
            collector.form.file.discard()
        raise body.disconnected() from exc
    except BaseException:
        if collector.form.file is not None:
            collector.form.file.discard()
        raise
    return collector.form
