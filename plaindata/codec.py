"""Plain data (JSON-ready) from the libraries' frozen dataclasses and back, driven by their fields.

:func:`to_plain` writes every field of a dataclass in field order: tuples and
lists as lists, mappings as dicts, a nested dataclass by its own ``to_dict``
(else field by field), anything else as it is. :func:`from_plain` reads that
form back: each field converted to the type its annotation names (``float``,
``int``, ``str``, ``bool``, ``X | None``, ``tuple[X, ...]``, ``list[X]``, ``dict[str, X]``, a dataclass
by its ``from_dict``),
a missing field with a default keeps it, a missing one without a default, a
value of the wrong type or a refusal of the class's own checks is raised as
the caller's domain error with the field's name. Keys the class does not have
are left alone (files written by a newer version still read) unless the caller
refuses them (``unknown="refuse"``).

:class:`PlainData` gives a dataclass ``to_dict`` and ``from_dict`` from these two,
configured by class attributes: what the object is called in messages, its
domain error, the keys it requires, constant keys written ahead of the fields
(a file's ``format``), and whether unknown keys are refused.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Band:
...     name: str
...     edges_hz: tuple[float, ...]
...     note: str | None = None
>>> to_plain(Band("1x", (19.5, 20.5)))
{'name': '1x', 'edges_hz': [19.5, 20.5], 'note': None}
>>> from_plain(Band, {"name": "1x", "edges_hz": [19.5, 20]}, ValueError, what="a band")
Band(name='1x', edges_hz=(19.5, 20.0), note=None)

>>> @dataclass(frozen=True)
... class Gain(PlainData):
...     PLAIN_WHAT = "gain"
...     PLAIN_HEADER = {"format": "gain-v1"}
...     db: float
>>> Gain(3.0).to_dict()
{'format': 'gain-v1', 'db': 3.0}
>>> Gain.from_dict({"db": 2})
Gain(db=2.0)
>>> Gain.from_dict({})
Traceback (most recent call last):
...
ValueError: gain lacks db
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import Any, ClassVar, Literal, Self, TypeVar, Union, get_args, get_origin, get_type_hints

__all__ = ["PlainData", "from_plain", "to_plain"]

T = TypeVar("T")


def to_plain(obj: Any) -> dict[str, Any]:
    """Every field of the dataclass instance ``obj`` as plain data (see the module docstring)."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"not a dataclass instance: {obj!r}")
    return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_dict = getattr(value, "to_dict", None)
        return to_dict() if callable(to_dict) else to_plain(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def from_plain(cls: type[T], data: Any, error: type[Exception], *, what: str,
               required: tuple[str, ...] | None = None, unknown: Literal["ignore", "refuse"] = "ignore") -> T:
    """Build ``cls`` from the :func:`to_plain` form; ``error`` (with the field named) when malformed.

    Parameters
    ----------
    cls : type
        A dataclass.
    data : Any
        The plain form, e.g. parsed JSON.
    error : type
        The domain error to raise, e.g. :class:`~diagnostics.errors.FeatureError`.
    what : str
        What ``data`` is, for the messages (``"features"``).
    required : tuple of str, optional
        Fields the plain form must hold even where the class has a default
        (default: those without one).
    unknown : {"ignore", "refuse"}
        Keys that are no field: left alone (default), or refused, named.

    Notes
    -----
    A missing key reads "``what`` lacks ``key``" ("lack" after a plural ``what``
    ending in s: "features lack ...").
    """
    if not isinstance(data, Mapping):
        raise error(f"{what} must be a JSON object, got {type(data).__name__}")
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    if required is None:
        required = tuple(f.name for f in fields
                         if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)
    if unknown == "refuse":
        extra = sorted(set(data) - {f.name for f in fields})
        if extra:
            raise error(f"unknown {what} field(s) {extra}")
    missing = [name for name in required if name not in data]
    if missing:
        raise error(f"{what} {'lack' if what.endswith('s') else 'lacks'} {', '.join(missing)}")
    hints = _hints(cls)
    values: dict[str, Any] = {}
    for f in fields:
        if f.name in data:
            try:
                values[f.name] = _convert(hints[f.name], data[f.name])
            except (TypeError, ValueError) as exc:
                raise error(f"{what}: {f.name} {exc}") from None
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, error):
            raise
        raise error(f"malformed {what}: {exc}") from None


#: The field types of each class read so far (:func:`_hints`).
_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The field types of ``cls``, resolved once per class: ``get_type_hints`` evaluates every annotation
    string anew on each call (the shipped reference baseline's ``from_dict``: 45 ms, 4 ms with them kept)."""
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = get_type_hints(cls)
    return hints


def _convert(hint: Any, value: Any) -> Any:
    """``value`` as the type ``hint`` names; TypeError or ValueError saying what was expected."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        kinds = [a for a in args if a is not type(None)]
        if len(kinds) == 1:
            return _convert(kinds[0], value)
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise TypeError(f"must be a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        return tuple(value)
    if origin is list:
        if not isinstance(value, list | tuple):
            raise TypeError(f"must be a list, got {type(value).__name__}")
        return [_convert(args[0], v) for v in value] if args else list(value)
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            raise TypeError(f"must be an object, got {type(value).__name__}")
        return {k: _convert(args[1], v) for k, v in value.items()} if len(args) == 2 else dict(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise TypeError(f"must be a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int | float) or (
                isinstance(value, float) and not value.is_integer()):
            raise TypeError(f"must be an integer, got {value!r}")
        return int(value)
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"must be true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"must be a string, got {value!r}")
        return value
    if dataclasses.is_dataclass(hint) and isinstance(hint, type) and isinstance(value, Mapping):
        from_dict = getattr(hint, "from_dict", None)
        return from_dict(value) if callable(from_dict) else value
    return value


class PlainData:
    """Mixin: a dataclass's ``to_dict`` and ``from_dict`` from its fields (:func:`to_plain`, :func:`from_plain`).

    Class attributes configure it (none is a dataclass field):

    ``PLAIN_WHAT``
        What an object is called in messages (``"band"``).
    ``PLAIN_ERROR``
        The domain error a malformed plain form raises (default :class:`ValueError`).
    ``PLAIN_REQUIRED``
        Keys the plain form must hold (default: the fields without a default).
    ``PLAIN_HEADER``
        Constant keys written ahead of the fields (``{"format": ...}``); read back, they are left alone.
    ``PLAIN_UNKNOWN``
        ``"ignore"`` (default) or ``"refuse"`` keys that are no field.
    """

    PLAIN_WHAT: ClassVar[str] = "object"
    PLAIN_ERROR: ClassVar[type[Exception]] = ValueError
    PLAIN_REQUIRED: ClassVar[tuple[str, ...] | None] = None
    PLAIN_HEADER: ClassVar[Mapping[str, Any]] = {}
    PLAIN_UNKNOWN: ClassVar[Literal["ignore", "refuse"]] = "ignore"

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the header's keys, then every field in field order."""
        return {**self.PLAIN_HEADER, **to_plain(self)}

    @classmethod
    def from_dict(cls, data: Any) -> Self:
        """Inverse of :meth:`to_dict`: ``PLAIN_ERROR`` naming what is wrong."""
        if cls.PLAIN_HEADER and isinstance(data, Mapping):
            data = {k: v for k, v in data.items() if k not in cls.PLAIN_HEADER}
        return from_plain(cls, data, cls.PLAIN_ERROR, what=cls.PLAIN_WHAT, required=cls.PLAIN_REQUIRED,
                          unknown=cls.PLAIN_UNKNOWN)
