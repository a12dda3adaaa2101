"""The body limit of the web page's upload: the upload limit with a session cookie, the smallest without."""

from __future__ import annotations

from service.api.limits import BodyLimit
from service.config import SESSION_COOKIE, Settings

SETTINGS = Settings(max_upload_bytes=64 << 20, max_json_bytes=1 << 20, max_anonymous_bytes=8 << 10)
LIMIT = BodyLimit(app=None, settings=SETTINGS)  # type: ignore[arg-type]


def _scope(method: str, path: str, headers: list[tuple[bytes, bytes]]) -> dict[str, object]:
    return {"type": "http", "method": method, "path": path, "headers": headers}


def test_page_upload_with_a_session_gets_the_upload_limit() -> None:
    cookie = [(b"cookie", f"other=1; {SESSION_COOKIE}=abc.def".encode())]
    assert LIMIT.limit_for(_scope("POST", "/ui/assets/beta14-tmc40p/recordings", cookie)) == 64 << 20
    assert LIMIT.limit_for(_scope("POST", "/ui/alarms/3/acknowledge", cookie)) == 1 << 20


def test_page_upload_without_a_session_gets_the_smallest() -> None:
    assert LIMIT.limit_for(_scope("POST", "/ui/assets/beta14-tmc40p/recordings", [])) == 8 << 10
    assert LIMIT.limit_for(_scope("POST", "/ui/assets/a/b/recordings", [(b"x-api-key", b"k")])) == 1 << 20


def test_api_upload_unchanged() -> None:
    assert LIMIT.limit_for(_scope("POST", "/api/v1/recordings", [(b"x-api-key", b"k")])) == 64 << 20
    assert LIMIT.limit_for(_scope("POST", "/api/v1/recordings", [])) == 8 << 10


def test_every_operation_with_a_body_documents_413(service) -> None:  # type: ignore[no-untyped-def]
    schema = service.client.app.openapi()
    with_body = [(path, m) for path, item in schema["paths"].items() for m, op in item.items()
                 if isinstance(op, dict) and "requestBody" in op]
    assert len(with_body) >= 5
    for path, method in with_body:
        assert "413" in schema["paths"][path][method]["responses"], (method, path)
