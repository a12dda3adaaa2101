"""Plain data (JSON-ready) from and to frozen dataclasses, driven by their fields.

The one serialisation mechanism of :mod:`simulator` and :mod:`diagnostics` (which
may not import each other) and of the service's reports: a small field-driven codec
that all use, importing nothing but the standard library.

Codec
    :func:`to_plain`, :func:`from_plain`
A dataclass's ``to_dict`` / ``from_dict`` / ``to_json`` / ``from_json`` from its fields
    :class:`PlainData` (a mixin configured by class attributes)
"""

from plaindata.codec import PlainData, from_plain, to_plain

__all__ = ["PlainData", "from_plain", "to_plain"]
