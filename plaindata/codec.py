"""Plain data (JSON-ready) from the project's frozen dataclasses and back, driven by their fields.

:func:`to_plain` writes every field of a dataclass in field order: tuples and
lists as lists, mappings as dicts, arrays (anything with ``tolist``, e.g. numpy's)
as lists, a nested dataclass by its own ``to_dict`` (else field by field),
anything else as it is. :func:`from_plain` reads that form back: each field
converted to the type its annotation names (``float``, ``int``, ``str``, ``bool``,
``X | None``, ``tuple[X, ...]``, ``list[X]``, ``dict[str, X]``, a dataclass by its
``from_dict``), a missing field with a default keeps it, a missing one without a
default, a value of the wrong type or a refusal of the class's own checks is
raised as the caller's domain error with the field's name. Keys the class does not
have are left alone (files written by a newer version still read) unless the
caller refuses them (``unknown="refuse"``).

A published form that is not the fields one for one is said by class attributes
of the dataclass, which both functions read (see :class:`PlainData`): the order of
the keys (``PLAIN_ORDER``), fields left out (``PLAIN_SKIP``) or left out when None
(``PLAIN_OMIT_NONE``), and values computed from the fields written beside them
(``PLAIN_DERIVED``).

:class:`PlainData` gives a dataclass ``to_dict`` / ``from_dict`` and ``to_json`` /
``from_json`` from these two, configured by class attributes: what the object is
called in messages, its domain error, the keys it requires, constant keys written
ahead of the fields (a file's ``format``) and whether they are checked on reading,
whether unknown keys are refused, and how an older form is brought up to date.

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
...     PLAIN_HEADER_READ = "require"
...     PLAIN_DERIVED = ("ratio",)
...     db: float
...     @property
...     def ratio(self) -> float:
...         return round(10 ** (self.db / 20), 3)
>>> Gain(6.0).to_dict()
{'format': 'gain-v1', 'db': 6.0, 'ratio': 1.995}
>>> Gain.from_dict({"format": "gain-v1", "db": 2, "ratio": 1.259})
Gain(db=2.0)
>>> Gain.from_dict({"format": "gain-v1"})
Traceback (most recent call last):
...
ValueError: gain lacks db
>>> Gain.from_dict({"format": "loss-v1", "db": 2})
Traceback (most recent call last):
...
ValueError: not a gain (format 'loss-v1', expected 'gain-v1')
"""

# No ``from __future__ import annotations`` here: :class:`PlainData`'s class-variable annotations
# are then objects, not strings that ``get_type_hints`` would compile anew for every subclass it
# reads (12 a class, about 100 for a baseline with its severity tables).
import dataclasses
import json
import types
from collections.abc import Mapping
from typing import Any, ClassVar, Literal, Self, TypeVar, Union, get_args, get_origin, get_type_hints

__all__ = ["PlainData", "from_plain", "to_plain"]

T = TypeVar("T")


def to_plain(obj: Any) -> dict[str, Any]:
    """Every field of the dataclass instance ``obj`` as plain data (see the module docstring).

    The class attributes ``PLAIN_SKIP``, ``PLAIN_OMIT_NONE``, ``PLAIN_DERIVED`` and
    ``PLAIN_ORDER`` of ``obj``'s class, where it has them, shape the form
    (:class:`PlainData`).
    """
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"not a dataclass instance: {obj!r}")
    cls = type(obj)
    skip = set(getattr(cls, "PLAIN_SKIP", ()))
    omit_none = set(getattr(cls, "PLAIN_OMIT_NONE", ()))
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.name in skip or (value is None and f.name in omit_none):
            continue
        out[f.name] = _plain(value)
    for name in getattr(cls, "PLAIN_DERIVED", ()):
        value = getattr(obj, name)
        out[name] = _plain(value() if callable(value) else value)
    order = getattr(cls, "PLAIN_ORDER", None)
    if order is None:
        return out
    if not set(out) <= set(order) or len(set(order)) != len(order):
        raise TypeError(f"{cls.__name__}.PLAIN_ORDER {order} does not name each key once: {list(out)}")
    return {k: out[k] for k in order if k in out}


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_dict = getattr(value, "to_dict", None)
        return to_dict() if callable(to_dict) else to_plain(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if not isinstance(value, str | bytes | int | float | bool) and value is not None and callable(
            getattr(value, "tolist", None)):
        return value.tolist()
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
        Keys that are neither a field nor one of ``cls``'s ``PLAIN_DERIVED``:
        left alone (default), or refused, named.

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
        extra = sorted(set(data) - {f.name for f in fields} - set(getattr(cls, "PLAIN_DERIVED", ())))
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
    if dataclasses.is_dataclass(hint) and isinstance(hint, type) and not isinstance(value, hint):
        from_dict = getattr(hint, "from_dict", None)
        if callable(from_dict):
            return from_dict(value)  # it refuses a value that is no object in its own words
        if not isinstance(value, Mapping):
            raise TypeError(f"must be a JSON object, got {type(value).__name__}")
    return value


def _article(what: str) -> str:
    return f"an {what}" if what[:1] in "aeiou" else f"a {what}"


class PlainData:
    """Mixin: a dataclass's ``to_dict`` / ``from_dict`` and ``to_json`` / ``from_json`` from its fields.

    Class attributes configure it (none is a dataclass field):

    ``PLAIN_WHAT``
        What an object is called in messages (``"band"``).
    ``PLAIN_ERROR``
        The domain error a malformed plain form raises (default :class:`ValueError`).
    ``PLAIN_REQUIRED``
        Keys the plain form must hold (default: the fields without a default).
    ``PLAIN_HEADER``
        Constant keys written ahead of the fields (``{"format": ...}``).
    ``PLAIN_HEADER_READ``
        What reading does with them: ``"ignore"`` (default), ``"check"`` (a header key
        present must hold its value) or ``"require"`` (each must be present and hold it).
        The first key refused reads "not a ``what`` (format …, expected …)", the others
        "unsupported ``what`` version … (this build reads …)".
    ``PLAIN_UNKNOWN``
        ``"ignore"`` (default) or ``"refuse"`` keys that are no field.
    ``PLAIN_NONE_IS_DEFAULT``
        Whether ``from_dict(None)`` is the object with every default (default False:
        refused as no JSON object).
    ``PLAIN_ORDER``
        The keys in the order the form writes them, where that is not field order
        (fields, then derived values); header keys stay first.
    ``PLAIN_SKIP``
        Fields the form leaves out (arrays, parts written elsewhere); read back, they keep
        their defaults (a class whose skipped fields have none is written, never read).
    ``PLAIN_OMIT_NONE``
        Fields left out of the form when they are None.
    ``PLAIN_DERIVED``
        Attributes computed from the fields (properties, or methods taking no argument,
        called) written after them; reading leaves them alone.
    ``PLAIN_JSON``
        Keyword arguments of :func:`json.dumps` for :meth:`to_json` (``indent``,
        ``allow_nan``).

    :meth:`upgrade_plain` (a class method, by default the identity) brings the plain form
    of an older version up to date before its fields are read.
    """

    PLAIN_WHAT: ClassVar[str] = "object"
    PLAIN_ERROR: ClassVar[type[Exception]] = ValueError
    PLAIN_REQUIRED: ClassVar[tuple[str, ...] | None] = None
    PLAIN_HEADER: ClassVar[Mapping[str, Any]] = {}
    PLAIN_HEADER_READ: ClassVar[Literal["ignore", "check", "require"]] = "ignore"
    PLAIN_UNKNOWN: ClassVar[Literal["ignore", "refuse"]] = "ignore"
    PLAIN_NONE_IS_DEFAULT: ClassVar[bool] = False
    PLAIN_ORDER: ClassVar[tuple[str, ...] | None] = None
    PLAIN_SKIP: ClassVar[tuple[str, ...]] = ()
    PLAIN_OMIT_NONE: ClassVar[tuple[str, ...]] = ()
    PLAIN_DERIVED: ClassVar[tuple[str, ...]] = ()
    PLAIN_JSON: ClassVar[Mapping[str, Any]] = {}

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the header's keys, then the fields (in field order or ``PLAIN_ORDER``)."""
        return {**self.PLAIN_HEADER, **to_plain(self)}

    @classmethod
    def from_dict(cls, data: Any) -> Self:
        """Inverse of :meth:`to_dict`: ``PLAIN_ERROR`` naming what is wrong."""
        if data is None and cls.PLAIN_NONE_IS_DEFAULT:
            data = {}
        if cls.PLAIN_HEADER and isinstance(data, Mapping):
            cls._check_header(data)
            data = {k: v for k, v in data.items() if k not in cls.PLAIN_HEADER}
        if isinstance(data, Mapping):
            data = cls.upgrade_plain(data)
        return from_plain(cls, data, cls.PLAIN_ERROR, what=cls.PLAIN_WHAT, required=cls.PLAIN_REQUIRED,
                          unknown=cls.PLAIN_UNKNOWN)

    @classmethod
    def _check_header(cls, data: Mapping[str, Any]) -> None:
        if cls.PLAIN_HEADER_READ == "ignore":
            return
        for i, (key, want) in enumerate(cls.PLAIN_HEADER.items()):
            if key not in data and cls.PLAIN_HEADER_READ == "check":
                continue
            got = data.get(key)
            if got == want and isinstance(got, bool) == isinstance(want, bool):
                continue
            if i == 0:
                raise cls.PLAIN_ERROR(f"not {_article(cls.PLAIN_WHAT)} ({key} {got!r}, expected {want!r})")
            raise cls.PLAIN_ERROR(f"unsupported {cls.PLAIN_WHAT} {key} {got!r} (this build reads {want!r})")

    @classmethod
    def upgrade_plain(cls, data: Mapping[str, Any]) -> Mapping[str, Any]:
        """The plain form ``data`` of an older version brought up to date (here: as it is)."""
        return data

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict` (:func:`json.dumps` with ``PLAIN_JSON``)."""
        return json.dumps(self.to_dict(), **self.PLAIN_JSON)

    @classmethod
    def from_json(cls, text: str) -> Self:
        """Parse :meth:`to_json` output; ``PLAIN_ERROR`` when it is not JSON or not the form."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            verb = "are" if cls.PLAIN_WHAT.endswith("s") else "is"
            raise cls.PLAIN_ERROR(f"{cls.PLAIN_WHAT} {verb} not valid JSON: {exc}") from None
        return cls.from_dict(data)
