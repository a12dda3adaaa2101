"""The field-driven codec (plaindata) and the classes whose plain forms it writes and reads.

Truths: the standard library's :func:`dataclasses.asdict` (with tuples as
lists) for what :func:`to_plain` writes; round trips through JSON text for
what :func:`from_plain` reads; refusals that name the field.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from types import MappingProxyType
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diagnostics import SENSOR_PRESETS, Features
from diagnostics.errors import FeatureError
from diagnostics.orders import SpeedStatistics
from plaindata import PlainData, from_plain, to_plain


def _lists(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_lists(v) for v in value]
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    return value


@dataclasses.dataclass(frozen=True)
class _Inner:
    gain: float
    taps: tuple[int, ...] = ()


@dataclasses.dataclass(frozen=True)
class _Outer:
    name: str
    inner: _Inner
    weights: dict[str, float]
    limit: float | None = None
    on: bool = True


class TestCodec:
    def test_to_plain_is_asdict_with_lists(self) -> None:
        obj = _Outer("a", _Inner(2.0, (1, 2)), {"x": 1.5}, None, False)
        assert to_plain(obj) == _lists(dataclasses.asdict(obj))

    def test_round_trip_through_json(self) -> None:
        obj = _Outer("a", _Inner(2.0, (1, 2)), {"x": 1.5}, 3.0)
        plain = json.loads(json.dumps(to_plain(obj)))
        plain["inner"] = from_plain(_Inner, plain["inner"], ValueError, what="inner")
        assert from_plain(_Outer, plain, ValueError, what="outer") == obj

    def test_ints_read_as_floats_and_defaults_kept(self) -> None:
        got = from_plain(_Inner, {"gain": 2}, ValueError, what="inner")
        assert got == _Inner(2.0) and isinstance(got.gain, float)

    @pytest.mark.parametrize(("data", "match"), [
        ([1, 2], "inner must be a JSON object, got list"),
        ({}, "inner lacks gain"),
        ({"gain": "2"}, "inner: gain must be a number"),
        ({"gain": True}, "inner: gain must be a number"),
        ({"gain": 1.0, "taps": [1.5]}, "inner: taps must be an integer"),
        ({"gain": 1.0, "taps": 3}, "inner: taps must be a list"),
    ])
    def test_refusals_name_the_field(self, data: Any, match: str) -> None:
        with pytest.raises(ValueError, match=match):
            from_plain(_Inner, data, ValueError, what="inner")

    def test_not_a_dataclass(self) -> None:
        with pytest.raises(TypeError):
            to_plain({"a": 1})

    def test_annotations_resolved_once_per_class(self, monkeypatch: pytest.MonkeyPatch) -> None:
        from plaindata import codec

        @dataclasses.dataclass(frozen=True)
        class Fresh:  # a class no earlier test has read
            gain: float

        calls: list[type] = []

        def counting(cls: type) -> dict[str, Any]:
            calls.append(cls)
            return typing.get_type_hints(cls)

        monkeypatch.setattr(codec, "get_type_hints", counting)
        got = [from_plain(Fresh, {"gain": g}, ValueError, what="fresh") for g in (1, 2, 3)]
        assert got == [Fresh(1.0), Fresh(2.0), Fresh(3.0)]
        assert calls == [Fresh]


@dataclasses.dataclass(frozen=True)
class _Report(PlainData):
    """A form that is not the fields one for one: a header, another order, a skipped field,
    one left out when None, derived values (a property and a method)."""

    PLAIN_WHAT = "report"
    PLAIN_HEADER = MappingProxyType({"format": "report", "version": 2})
    PLAIN_HEADER_READ = "require"
    PLAIN_ORDER = ("total", "name", "counts", "note", "names")
    PLAIN_SKIP = ("cache",)
    PLAIN_OMIT_NONE = ("note",)
    PLAIN_DERIVED = ("total", "names")
    PLAIN_JSON = MappingProxyType({"indent": 1})

    name: str
    counts: dict[str, int]
    note: str | None = None
    cache: tuple[float, ...] = ()

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def names(self) -> list[str]:
        return sorted(self.counts)


@dataclasses.dataclass(frozen=True)
class _Versioned(PlainData):
    """An older form lacked ``limits``, whose default depends on ``n``; None reads as the defaults."""

    PLAIN_WHAT = "versioned"
    PLAIN_HEADER = MappingProxyType({"format": "versioned"})
    PLAIN_HEADER_READ = "check"
    PLAIN_UNKNOWN = "refuse"
    PLAIN_NONE_IS_DEFAULT = True

    n: int = 1
    limits: tuple[float, ...] = (0.0,)

    @classmethod
    def upgrade_plain(cls, data: Any) -> Any:
        return data if "limits" in data else {**data, "limits": [0.0] * int(data.get("n", 1))}


class TestFormHooks:
    REPORT = _Report("r", {"b": 2, "a": 1}, None, (1.0, 2.0))

    def test_order_skip_omit_none_and_derived(self) -> None:
        assert list(self.REPORT.to_dict().items()) == [
            ("format", "report"), ("version", 2), ("total", 3), ("name", "r"), ("counts", {"b": 2, "a": 1}),
            ("names", ["a", "b"])]
        assert self.REPORT.to_dict() == {**_Report("r", {"b": 2, "a": 1}).to_dict()}
        assert _Report("r", {}, "n").to_dict()["note"] == "n"

    def test_read_back_ignores_derived_and_skipped_take_defaults(self) -> None:
        back = _Report.from_json(self.REPORT.to_json())
        assert back == _Report("r", {"b": 2, "a": 1})
        assert self.REPORT.to_json() == json.dumps(self.REPORT.to_dict(), indent=1)

    @pytest.mark.parametrize(("change", "match"), [
        ({"format": "other"}, r"not a report \(format 'other', expected 'report'\)"),
        ({"version": 3}, r"unsupported report version 3 \(this build reads 2\)"),
        ({"version": "2"}, "unsupported report version '2'"),
    ])
    def test_header_checked(self, change: dict[str, Any], match: str) -> None:
        with pytest.raises(ValueError, match=match):
            _Report.from_dict({**self.REPORT.to_dict(), **change})

    def test_required_header_must_be_present(self) -> None:
        plain = self.REPORT.to_dict()
        del plain["format"]
        with pytest.raises(ValueError, match="not a report"):
            _Report.from_dict(plain)

    def test_checked_header_may_be_absent(self) -> None:
        assert _Versioned.from_dict({"n": 2, "limits": [1.0, 2.0]}) == _Versioned(2, (1.0, 2.0))
        with pytest.raises(ValueError, match="not a versioned"):
            _Versioned.from_dict({"format": "x"})

    def test_upgrade_and_none(self) -> None:
        assert _Versioned.from_dict({"format": "versioned", "n": 3}) == _Versioned(3, (0.0, 0.0, 0.0))
        assert _Versioned.from_dict(None) == _Versioned()
        with pytest.raises(ValueError, match="report must be a JSON object, got NoneType"):
            _Report.from_dict(None)

    def test_refused_unknown_keys_are_named(self) -> None:
        with pytest.raises(ValueError, match=r"unknown versioned field\(s\) \['m'\]"):
            _Versioned.from_dict({"m": 1})

    def test_not_json(self) -> None:
        with pytest.raises(ValueError, match="report is not valid JSON"):
            _Report.from_json("{")

    def test_order_must_name_every_key(self) -> None:
        @dataclasses.dataclass(frozen=True)
        class Bad(PlainData):
            PLAIN_ORDER = ("a",)
            a: int
            b: int

        with pytest.raises(TypeError, match="PLAIN_ORDER"):
            Bad(1, 2).to_dict()

    def test_arrays_are_written_as_lists(self) -> None:
        import numpy as np

        @dataclasses.dataclass(frozen=True)
        class Series:
            values: Any
            peak: Any

        assert to_plain(Series(np.array([[1.0, 2.0]]), np.float64(2.0))) == {"values": [[1.0, 2.0]], "peak": 2.0}
        assert type(to_plain(Series(np.arange(2), np.int64(3)))["peak"]) is int

    def test_nested_dataclass_that_is_no_object_is_refused_by_its_reader(self) -> None:
        @dataclasses.dataclass(frozen=True)
        class Holder:
            v: _Versioned

        with pytest.raises(ValueError, match="holder: v versioned must be a JSON object, got float"):
            from_plain(Holder, {"v": 0.5}, ValueError, what="holder")


finite = st.floats(min_value=0.0, max_value=1e4, allow_nan=False)


class TestLibraryForms:
    @settings(max_examples=50, deadline=None)
    @given(crank=st.floats(min_value=1.0, max_value=100.0), amp=finite, ripple=st.floats(-1.0, 1.0),
           index=st.floats(-10.0, 10.0), duration=st.none() | st.floats(min_value=0.1, max_value=100.0))
    def test_features_round_trip(self, crank: float, amp: float, ripple: float, index: float,
                                 duration: float | None) -> None:
        f = Features(crank, {"0.5x": amp, "5fd": amp / 2}, ripple, {"sideband_index": index}, duration)
        plain = f.to_dict()
        assert plain == _lists(dataclasses.asdict(f))
        assert Features.from_dict(json.loads(json.dumps(plain))) == f

    def test_features_need_their_three_keys(self) -> None:
        with pytest.raises(FeatureError, match="features lack ripple_index"):
            Features.from_dict({"crank_hz": 20.0, "components": {}})

    def test_features_checks_still_apply(self) -> None:
        with pytest.raises(FeatureError, match="component"):
            Features.from_dict({"crank_hz": 20.0, "components": {"1x": -1.0}, "ripple_index": 0.0})

    @pytest.mark.parametrize("preset", sorted(SENSOR_PRESETS))
    def test_sensor_presets_write_every_field(self, preset: str) -> None:
        sensor = SENSOR_PRESETS[preset]
        assert sensor.to_dict() == dataclasses.asdict(sensor)

    def test_speed_statistics_write_every_field(self) -> None:
        stats = SpeedStatistics(20.0, 19.9, 20.1, 0.001, 0.002, 0.01, True, "steady", 0.5, 9.5)
        assert stats.to_dict() == dataclasses.asdict(stats)
        assert list(stats.to_dict()) == [f.name for f in dataclasses.fields(stats)]
