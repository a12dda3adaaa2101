"""The SHA-256 a client declares for a raw trace upload: RFC 9530 ``Content-Digest`` / ``Repr-Digest``.

A raw upload (``Content-Type: application/octet-stream``) carries the trace's bytes as the
request content itself, so the RFC 9530 digest fields are digests of exactly those bytes —
the SHA-256 the store names the trace by. (In a ``multipart/form-data`` body they would be
digests of the whole multipart body, boundaries included, which name no trace: there they
are not read.) ``Content-Digest`` is the field for this: it is the digest of the content as
transferred, which is what the server hashes as it streams in. The server accepts no content
coding on a raw upload, so a ``Repr-Digest`` names the same bytes and is read too: the
``Content-Digest`` (else the ``Repr-Digest``) is looked up, and the bytes, once read, must match
every SHA-256 declared.

Each field is a structured-field Dictionary (RFC 9651) of algorithm → byte sequence, e.g.
``Content-Digest: sha-256=:X48E9qOokqqrvdts8nOJRJN3OWDUoyWxBf7kbu9DBPE=:``. Only ``sha-256``
is read; a field naming only other algorithms is ignored (RFC 9530 §2 lets a recipient
ignore algorithms it does not support) and the upload is hashed as it streams, as any other.
A field that does not parse, or a ``sha-256`` member that is not a 32-byte sequence, is
refused with 400 ``bad-digest``.
"""

from __future__ import annotations

from collections.abc import Mapping

import http_sf

from service.errors import BadRequest

__all__ = ["DIGEST_FIELDS", "declared_sha256s", "sha256_field"]

#: The request fields read for the declared digest, in order (RFC 9530 §2 and §3).
DIGEST_FIELDS = ("content-digest", "repr-digest")
_SHA256_BYTES = 32


def _member(name: str, value: str) -> bytes | None:
    """The ``sha-256`` member of the digest field ``name`` (bytes), or None when it names none."""
    try:
        parsed = http_sf.parse(value.encode("latin-1"), tltype="dictionary")
    except (ValueError, UnicodeEncodeError) as exc:
        raise BadRequest(f"the {name.title()} field is not a structured-field dictionary (RFC 9530): {exc}",
                         field=name, code="bad-digest") from exc
    member = parsed.get("sha-256") if isinstance(parsed, dict) else None
    if member is None:
        return None
    digest = member[0] if isinstance(member, tuple) else member
    if not isinstance(digest, bytes) or len(digest) != _SHA256_BYTES:
        raise BadRequest(f"the {name.title()} field's sha-256 must be a byte sequence of {_SHA256_BYTES} bytes "
                         "(:base64:)", field=name, code="bad-digest")
    return digest


def declared_sha256s(headers: Mapping[str, str]) -> tuple[str, ...]:
    """The SHA-256s (hex) the request declares for its content, ``Content-Digest``'s first; () for none.

    Raises
    ------
    BadRequest
        (400 ``bad-digest``) A digest field that does not parse, or a ``sha-256`` that is not 32 bytes.
    """
    found: list[str] = []
    for name in DIGEST_FIELDS:
        value = headers.get(name)
        if value is not None and (digest := _member(name, value)) is not None and digest.hex() not in found:
            found.append(digest.hex())
    return tuple(found)


def sha256_field(hex_digest: str) -> str:
    """The ``Content-Digest`` value of a SHA-256 given in hex (``sha-256=:<base64>:``).

    >>> sha256_field("00" * 32)
    'sha-256=:AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA=:'
    """
    return http_sf.ser({"sha-256": bytes.fromhex(hex_digest)})
