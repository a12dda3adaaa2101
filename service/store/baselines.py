"""Baselines as rows: store (and activate atomically), list, fetch, activate.

A baseline a job builds is a *candidate*: it judges nothing until it is activated
(``POST /baselines/{id}/activate``, or ``"activate": true`` in the job request).
Activation refuses a baseline whose speed range does not cover the range of the
one it replaces (recordings judged before would become ``no-baseline``), unless
forced: :func:`activation_refusal` says why.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from service.errors import Conflict, NotFound
from service.schemas import BaselinePublic, BaselineSummary
from service.store.assets import find_asset, find_sensor
from service.store.models import Asset, Baseline, Sensor

__all__ = [
    "activate_baseline",
    "activation_refusal",
    "baseline_coverage",
    "baseline_data",
    "baseline_place",
    "baseline_public",
    "baseline_summary",
    "get_baseline",
    "list_baselines",
    "set_active_baseline",
    "speed_range_hz",
    "store_baseline",
]


def store_baseline(
    *,
    session: Session,
    sensor: Sensor,
    source: str,
    data: dict[str, Any],
    provenance: dict[str, Any],
    job_id: int | None = None,
    activate: bool = True,
) -> Baseline:
    """Insert a baseline and (by default) make it the sensor's active one, in one transaction."""
    row = Baseline(
        asset_id=sensor.asset_id,
        sensor_id=sensor.id,
        source=source,
        data=data,
        provenance=provenance,
        job_id=job_id,
    )
    session.add(row)
    session.flush()
    if activate:
        set_active_baseline(session=session, sensor_id=sensor.id, baseline_id=row.id)
    return row


def set_active_baseline(*, session: Session, sensor_id: int, baseline_id: int) -> None:
    """Make ``baseline_id`` the sensor's active baseline (one UPDATE: atomic)."""
    session.execute(update(Sensor).where(Sensor.id == sensor_id).values(active_baseline_id=baseline_id))


def _names(session: Session, row: Baseline) -> tuple[str, str, bool]:
    sensor = session.get(Sensor, row.sensor_id)
    asset = session.get(Asset, row.asset_id)
    assert sensor is not None and asset is not None
    return asset.name, sensor.name, sensor.active_baseline_id == row.id


def baseline_summary(*, session: Session, row: Baseline) -> BaselineSummary:
    """The summary view of a baseline."""
    asset, sensor, active = _names(session, row)
    return BaselineSummary(
        id=row.id,
        asset=asset,
        sensor=sensor,
        source=row.source,  # type: ignore[arg-type]
        active=active,
        job_id=row.job_id,
        provenance=row.provenance,
        created_at=row.created_at,
    )


def baseline_public(*, session: Session, row: Baseline) -> BaselinePublic:
    """The full view of a baseline with its bands."""
    return BaselinePublic(**baseline_summary(session=session, row=row).model_dump(), data=row.data)


def baseline_data(*, session: Session, baseline_id: int | None) -> dict[str, Any] | None:
    """The bands document of a baseline, None without one (or if it is gone)."""
    if baseline_id is None:
        return None
    row = session.get(Baseline, baseline_id)
    return None if row is None else row.data


def baseline_place(*, session: Session, baseline_id: int) -> tuple[Baseline, Sensor, Asset] | None:
    """A baseline row with its sensor and asset; None if there is no such baseline."""
    row = session.get(Baseline, baseline_id)
    if row is None:
        return None
    sensor = session.get(Sensor, row.sensor_id)
    asset = session.get(Asset, row.asset_id)
    assert sensor is not None and asset is not None  # foreign keys
    return row, sensor, asset


def get_baseline(*, session: Session, baseline_id: int) -> Baseline:
    """The baseline row; 404 if unknown."""
    row = session.get(Baseline, baseline_id)
    if row is None:
        raise NotFound(f"no baseline with id {baseline_id}")
    return row


def list_baselines(
    *, session: Session, asset: str | None = None, sensor: str | None = None, limit: int = 100
) -> list[Baseline]:
    """Baselines, newest first, optionally of one asset (and sensor)."""
    stmt = select(Baseline)
    if asset is not None:
        a = find_asset(session=session, name=asset)
        stmt = stmt.where(Baseline.asset_id == a.id)
        if sensor is not None:
            stmt = stmt.where(
                Baseline.sensor_id == find_sensor(session=session, asset=a, name=sensor).id
            )
    elif sensor is not None:
        stmt = stmt.join(Sensor, Sensor.id == Baseline.sensor_id).where(Sensor.name == sensor)
    return list(session.scalars(stmt.order_by(Baseline.id.desc()).limit(limit)))


def speed_range_hz(data: dict[str, Any]) -> tuple[float, float] | None:
    """Crank speeds a baseline's plain data covers, Hz; None if it does not say.

    As :attr:`diagnostics.baseline.Baseline.speed_range_hz`: the grid widened to
    the speeds measured at its ends (``speed_range_hz`` of the first/last point) and to the
    range a commissioned baseline states (``metadata.tolerance.covered_hz``).
    """
    grid = data.get("grid") if isinstance(data, dict) else None
    if not isinstance(grid, list) or not grid:
        return None
    try:
        speeds = [float(g["crank_hz"]) for g in grid]
        first = grid[speeds.index(min(speeds))].get("speed_range_hz") or [min(speeds)] * 2
        last = grid[speeds.index(max(speeds))].get("speed_range_hz") or [max(speeds)] * 2
        lo, hi = min(min(speeds), float(first[0])), max(max(speeds), float(last[1]))
        tol = (data.get("metadata") or {}).get("tolerance")
        stated = tol.get("covered_hz") if isinstance(tol, dict) else None
        if isinstance(stated, list) and len(stated) == 2:  # a commissioned baseline's stated range
            lo, hi = min(lo, float(stated[0])), max(hi, float(stated[1]))
    except (KeyError, TypeError, ValueError, IndexError, AttributeError):
        return None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    return lo, hi


def activation_refusal(*, session: Session, row: Baseline) -> str | None:
    """Why activating ``row`` would lose coverage, or None if it may replace the active one.

    Refused when the sensor's active baseline covers crank speeds the new one does not
    (both ranges known from their data).
    """
    sensor = session.get(Sensor, row.sensor_id)
    assert sensor is not None
    if sensor.active_baseline_id is None or sensor.active_baseline_id == row.id:
        return None
    current = session.get(Baseline, sensor.active_baseline_id)
    if current is None:
        return None
    old, new = speed_range_hz(current.data), speed_range_hz(row.data)
    if old is None or new is None:
        return None
    tol = 1e-9
    if new[0] <= old[0] + tol and new[1] >= old[1] - tol:
        return None
    return (
        f"baseline {row.id} covers crank speeds {new[0]:.3g}–{new[1]:.3g} Hz but the active "
        f"baseline {current.id} covers {old[0]:.3g}–{old[1]:.3g} Hz: recordings outside "
        f"the new range would get no verdict (pass force to activate it anyway)"
    )


def activate_baseline(*, session: Session, baseline_id: int, force: bool = False) -> Baseline:
    """Make a baseline its sensor's active one (one UPDATE: atomic).

    Parameters
    ----------
    force : bool
        Activate even if it covers less of the speed range than the active one;
        otherwise :class:`~service.errors.Conflict` (409) with the reason.
    """
    row = get_baseline(session=session, baseline_id=baseline_id)
    if not force and (reason := activation_refusal(session=session, row=row)) is not None:
        raise Conflict(reason, code="baseline-coverage")
    session.execute(
        update(Sensor).where(Sensor.id == row.sensor_id).values(active_baseline_id=row.id)
    )
    return row


def baseline_coverage(*, session: Session, row: Baseline) -> dict[str, Any]:
    """The crank speeds a baseline covers: ``grid_hz`` (its grid speeds, Hz, ascending), ``range_hz``
    (:func:`speed_range_hz`) and ``refusal`` (:func:`activation_refusal`: why activating it would lose
    coverage of its sensor's active baseline, or None)."""
    data = row.data if isinstance(row.data, dict) else {}
    grid = sorted(float(g["crank_hz"]) for g in data.get("grid") or [] if isinstance(g, dict) and "crank_hz" in g)
    return {"grid_hz": grid, "range_hz": speed_range_hz(data), "refusal": activation_refusal(session=session, row=row)}
