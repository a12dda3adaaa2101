"""Trends: one feature of one sensor over time, with the band each value was judged against.

A point is one row of ``diagnosis_features``, written with each diagnosis made at
upload (:func:`feature_rows`; a re-analysis against another baseline adds none, so a
trend has one point per recording): the value is the rule finding's (when a rule checked the
feature) or the recording's component amplitude / index; the band and threshold
are the finding's (null when no rule judged the feature). Reading these narrow,
indexed rows instead of the diagnoses' JSON documents keeps a 1000-point page
fast. Oldest first, keyset-paged on (``recorded_at``, diagnosis id) with the
cursor of the history listing.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from typing import Any

from sqlalchemy import and_, insert, or_, select
from sqlalchemy.orm import Session

from diagnostics import feature_unit as library_feature_unit
from service.errors import InvalidInput
from service.schemas import TrendBand, TrendList, TrendPoint
from service.store.assets import find_asset, find_sensor
from service.store.history import decode_cursor, encode_cursor
from service.store.models import Diagnosis, DiagnosisFeature

__all__ = ["FEATURE_PATTERN", "MAX_TREND_LIMIT", "add_feature_rows", "feature_rows", "feature_unit", "has_trend",
           "list_trend", "to_threshold"]

MAX_TREND_LIMIT = 5000
#: A component label (``0.5x``, ``5fd``) or a named index (``ripple_index``, ``sideband_index``).
_COMPONENT = re.compile(r"^\d+(\.\d+)?(x|fd)$")
_INDEX = re.compile(r"^[a-z][a-z0-9_]{0,49}_index$")
#: What a feature name looks like (a component label or an index), for the request schema.
FEATURE_PATTERN = r"^(\d+(\.\d+)?(x|fd)|[a-z][a-z0-9_]{0,49}_index)$"


def has_trend(feature: str) -> bool:
    """Whether ``feature`` is kept as a trend: a component label or an index, not a rule's change against its
    baseline (such as ``0.5x+1fd_change``, a finding only).

    >>> has_trend("0.5x"), has_trend("sideband_index"), has_trend("0.5x+1fd_change")
    (True, True, False)
    """
    return bool(_COMPONENT.match(feature) or _INDEX.match(feature))


def feature_unit(feature: str) -> str:
    """Unit of a feature as every JSON spells it: ``deg/s`` for a spectral component or a phasor's
    part, ``deg`` for an angle, ``1`` for an index (:func:`diagnostics.features.feature_unit`, the one
    spelling, :data:`diagnostics.DEG_PER_S`).

    Examples
    --------
    >>> feature_unit("0.5x"), feature_unit("ripple_index"), feature_unit("0.5x_1.5x_turn_deg")
    ('deg/s', '1', 'deg')
    """
    return library_feature_unit(feature)


def _num(v: Any) -> float | None:
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def to_threshold(value: float | None, threshold: float | None) -> float | None:
    """A value as a fraction of its alarm threshold (dimensionless): the margin a trend shows.

    Comparable across speeds, where the band and threshold themselves change: a feature that
    alarms above its threshold (1x, the crack features) alarms when this exceeds 1, the 0.5x
    component (misfire: below) when it falls under 1. None without a positive threshold.

    Examples
    --------
    >>> to_threshold(50.0, 100.0), to_threshold(3.0, None), to_threshold(1.0, 0.0)
    (0.5, None, None)
    """
    if value is None or threshold is None or not threshold > 0:
        return None
    return value / threshold


def feature_rows(*, diagnosis_id: int, sensor_id: int, recording_id: int, verdict: str, recorded_at: dt.datetime,
                 findings: list[Any] | None, detail: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The ``diagnosis_features`` rows of one diagnosis: every judged feature and every component/index.

    ``detail`` holds ``components`` (°/s by label; the upload path falls back on the extraction's,
    so a recording without a verdict still has its amplitudes in the trends) and the indices.

    Examples
    --------
    >>> t = dt.datetime(2026, 12, 1, tzinfo=dt.UTC)
    >>> rows = feature_rows(diagnosis_id=1, sensor_id=2, recording_id=3, verdict="normal", recorded_at=t,
    ...     findings=[{"feature": "0.5x", "value": 100.0, "band": {"min": 95.0, "max": 105.0}, "threshold": 92.5}],
    ...     detail={"components": {"0.5x": 100.0, "1x": 2.0}, "ripple_index": 0.01})
    >>> [(r["feature"], r["value"], r["band_min"], r["threshold"]) for r in rows]
    [('0.5x', 100.0, 95.0, 92.5), ('1x', 2.0, None, None), ('ripple_index', 0.01, None, None)]
    """
    base = {"diagnosis_id": diagnosis_id, "sensor_id": sensor_id, "recording_id": recording_id,
            "verdict": verdict, "recorded_at": recorded_at}
    out: dict[str, dict[str, Any]] = {}
    for f in findings or []:
        name = f.get("feature") if isinstance(f, dict) else None
        if not isinstance(name, str) or not (_COMPONENT.match(name) or _INDEX.match(name)) or name in out:
            continue
        band = f.get("band") if isinstance(f.get("band"), dict) else {}
        lo, hi = _num(band.get("min")), _num(band.get("max"))
        both = lo is not None and hi is not None
        out[name] = {**base, "feature": name, "value": _num(f.get("value")), "band_min": lo if both else None,
                     "band_max": hi if both else None, "threshold": _num(f.get("threshold"))}
    detail = detail or {}
    raw = detail.get("components")
    comps: dict[str, Any] = raw if isinstance(raw, dict) else {}
    values = {**{k: v for k, v in comps.items() if isinstance(k, str) and _COMPONENT.match(k)},
              **{k: v for k, v in detail.items() if isinstance(k, str) and _INDEX.match(k)}}
    for name, v in values.items():
        if name not in out:
            out[name] = {**base, "feature": name, "value": _num(v), "band_min": None, "band_max": None,
                         "threshold": None}
    return list(out.values())


def add_feature_rows(*, session: Session, diagnosis: Diagnosis, components: dict[str, Any]) -> int:
    """Write the trend rows of an upload's diagnosis (:func:`feature_rows`); how many.

    ``components`` are the extraction's amplitudes, used where the diagnosis has none of its own.
    """
    rows = feature_rows(diagnosis_id=diagnosis.id, sensor_id=diagnosis.sensor_id, recording_id=diagnosis.recording_id,
                        verdict=diagnosis.verdict, recorded_at=diagnosis.recorded_at, findings=diagnosis.findings,
                        detail={"components": components, **diagnosis.detail})
    if rows:
        session.execute(insert(DiagnosisFeature), rows)
    return len(rows)


def list_trend(
    *,
    session: Session,
    asset: str,
    sensor: str,
    feature: str,
    since: dt.datetime | None = None,
    until: dt.datetime | None = None,
    limit: int = 1000,
    cursor: str | None = None,
) -> TrendList:
    """A page of one feature's trend, oldest first.

    Parameters
    ----------
    session : Session
    asset, sensor : str
        Whose diagnoses (404 for an unknown asset, 422 for an unknown sensor).
    feature : str
        Component label (``0.5x``, ``1x``, ``5fd``) or index (``ripple_index``, ``sideband_index``).
    since, until : datetime, optional
        Window of ``recorded_at``; ``since`` inclusive, ``until`` exclusive.
    limit : int
        Page size, 1 to :data:`MAX_TREND_LIMIT`.
    cursor : str, optional
        ``next_cursor`` of the previous page.
    """
    if not 1 <= limit <= MAX_TREND_LIMIT:
        raise InvalidInput(f"limit must be between 1 and {MAX_TREND_LIMIT}", field="limit")
    if not has_trend(feature):
        raise InvalidInput(
            f"unknown feature {feature!r}: a component label (0.5x, 1x, 5fd…) or an index (ripple_index…)",
            field="feature",
        )
    # since not before until: an empty window, an empty page
    a = find_asset(session=session, name=asset, field=None)
    s = find_sensor(session=session, asset=a, name=sensor)
    stmt = select(DiagnosisFeature).where(DiagnosisFeature.sensor_id == s.id, DiagnosisFeature.feature == feature)
    if since is not None:
        stmt = stmt.where(DiagnosisFeature.recorded_at >= since)
    if until is not None:
        stmt = stmt.where(DiagnosisFeature.recorded_at < until)
    if cursor is not None:
        t, i = decode_cursor(cursor)
        stmt = stmt.where(or_(DiagnosisFeature.recorded_at > t,
                              and_(DiagnosisFeature.recorded_at == t, DiagnosisFeature.diagnosis_id > i)))
    stmt = stmt.order_by(DiagnosisFeature.recorded_at.asc(), DiagnosisFeature.diagnosis_id.asc()).limit(limit + 1)
    rows = session.execute(stmt.join(Diagnosis, Diagnosis.id == DiagnosisFeature.diagnosis_id).with_only_columns(
        DiagnosisFeature.diagnosis_id, DiagnosisFeature.recording_id, DiagnosisFeature.verdict,
        DiagnosisFeature.recorded_at, DiagnosisFeature.value, DiagnosisFeature.band_min,
        DiagnosisFeature.band_max, DiagnosisFeature.threshold, Diagnosis.crank_hz,
        Diagnosis.created_at)).all()
    page = rows[:limit]
    points = [TrendPoint(recorded_at=r.recorded_at, uploaded_at=r.created_at, crank_hz=r.crank_hz, value=r.value,
                         band=None if r.band_min is None or r.band_max is None else
                         TrendBand(min=r.band_min, max=r.band_max),
                         threshold=r.threshold, to_threshold=to_threshold(r.value, r.threshold),
                         verdict=r.verdict, recording_id=r.recording_id) for r in page]
    next_cursor = (encode_cursor(page[-1].recorded_at, page[-1].diagnosis_id)
                   if len(rows) > limit and page else None)
    return TrendList(asset=asset, sensor=sensor, feature=feature, unit=feature_unit(feature), points=points,
                     count=len(points), next_cursor=next_cursor)
