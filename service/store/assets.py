"""Assets and their sensors: look-up, creation, public views."""

from __future__ import annotations

from typing import Any, TypeAlias

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.errors import Conflict, InvalidInput, NotFound
from service.schemas import AssetCreate, AssetPublic, AssetUpdate, SensorPublic
from service.store.models import Asset, Sensor

__all__ = [
    "REFERENCE_ASSET",
    "AssetRow",
    "SensorRow",
    "asset_public",
    "asset_sensor",
    "create_asset",
    "find_asset",
    "find_sensor",
    "list_assets",
    "sensor_with_asset",
    "sensors_of",
    "sensors_without_active_baseline",
    "sensors_without_baseline",
    "store_asset_calibration",
    "update_asset",
]

REFERENCE_ASSET = "beta14-tmc40p"

#: An asset and a sensor as these queries return them (the callers outside ``store`` name their types by
#: these, never by the ORM module).
AssetRow: TypeAlias = Asset
SensorRow: TypeAlias = Sensor


def find_asset(*, session: Session, name: str, field: str | None = "asset") -> Asset:
    """The asset called ``name``; 404 if unknown (naming ``field``, the request field that named it)."""
    asset = session.scalars(select(Asset).where(Asset.name == name)).one_or_none()
    if asset is None:
        if field is None:
            raise NotFound(f"no asset named {name!r}")
        raise NotFound(f"unknown asset {name!r}", field=field)
    return asset


def find_sensor(*, session: Session, asset: Asset, name: str, field: str = "sensor") -> Sensor:
    """The sensor ``name`` of ``asset``; 404 naming ``field`` (and the known ones) if unknown."""
    sensor = session.scalars(select(Sensor).where(Sensor.asset_id == asset.id, Sensor.name == name)).one_or_none()
    if sensor is None:
        known = ", ".join(session.scalars(select(Sensor.name).where(Sensor.asset_id == asset.id).order_by(Sensor.name)))
        raise NotFound(f"asset {asset.name!r} has no sensor {name!r} (it has: {known or 'none'})", field=field)
    return sensor


def asset_public(*, session: Session, asset: Asset) -> AssetPublic:
    """The public view of an asset with its sensors."""
    sensors = session.scalars(select(Sensor).where(Sensor.asset_id == asset.id).order_by(Sensor.id)).all()
    return AssetPublic(
        id=asset.id,
        name=asset.name,
        description=asset.description,
        pinion_teeth=asset.pinion_teeth,
        gear_teeth=asset.gear_teeth,
        params=asset.params,
        created_at=asset.created_at,
        sensors=[SensorPublic.model_validate(s) for s in sensors],
    )


def sensor_with_asset(*, session: Session, sensor_id: int) -> tuple[Sensor, Asset]:
    """A sensor row and its asset's; 404 if the sensor is gone."""
    sensor = session.get(Sensor, sensor_id)
    if sensor is None:
        raise NotFound(f"no sensor with id {sensor_id}")
    asset = session.get(Asset, sensor.asset_id)
    assert asset is not None  # foreign key
    return sensor, asset


def asset_sensor(*, session: Session, asset_name: str, sensor_name: str) -> tuple[Asset, Sensor, list[Sensor]]:
    """The asset ``asset_name``, its sensor ``sensor_name`` and all its sensors in the order they were added
    (:func:`sensors_of`), in one query; 404 as :func:`find_asset` and :func:`find_sensor` say when unknown."""
    rows = session.execute(
        select(Asset, Sensor).join(Sensor, Sensor.asset_id == Asset.id).where(Asset.name == asset_name)
        .order_by(Sensor.id)
    ).all()
    sensors = [row[1] for row in rows]
    named = [s for s in sensors if s.name == sensor_name]
    if not named:  # which is unknown, in the words of the one-row look-ups
        find_sensor(session=session, asset=find_asset(session=session, name=asset_name), name=sensor_name)
        raise AssertionError("unreachable: find_sensor raises")  # pragma: no cover
    return rows[0][0], named[0], sensors


def sensors_of(*, session: Session, asset_id: int) -> list[Sensor]:
    """The asset's sensors, in the order they were added."""
    return list(session.scalars(select(Sensor).where(Sensor.asset_id == asset_id).order_by(Sensor.id)))


def sensors_without_active_baseline(*, session: Session, asset: str) -> list[Sensor]:
    """The sensors of the asset named ``asset`` that have no active baseline, in the order they were added."""
    return list(session.scalars(
        select(Sensor)
        .join(Asset, Asset.id == Sensor.asset_id)
        .where(Asset.name == asset, Sensor.active_baseline_id.is_(None))
        .order_by(Sensor.id)
    ))


def sensors_without_baseline(*, session: Session) -> list[tuple[str, str]]:
    """(asset name, sensor name) of every sensor without an active baseline, in the order they were added."""
    rows = session.execute(
        select(Asset.name, Sensor.name)
        .join(Sensor, Sensor.asset_id == Asset.id)
        .where(Sensor.active_baseline_id.is_(None))
        .order_by(Sensor.id)
    ).all()
    return [(a, s) for a, s in rows]


def list_assets(*, session: Session) -> list[Asset]:
    """Every asset, by name."""
    return list(session.scalars(select(Asset).order_by(Asset.name)))


def create_asset(*, session: Session, data: AssetCreate) -> Asset:
    """Create an asset and its sensors (inside the caller's transaction)."""
    if session.scalars(select(Asset.id).where(Asset.name == data.name)).first() is not None:
        raise Conflict(f"an asset named {data.name!r} exists already", field="name")
    names = [s.name for s in data.sensors]
    if len(set(names)) != len(names):
        raise InvalidInput("sensor names must be unique within an asset", field="sensors")
    asset = Asset(
        name=data.name,
        description=data.description,
        pinion_teeth=data.pinion_teeth,
        gear_teeth=data.gear_teeth,
        params=data.params,
    )
    session.add(asset)
    session.flush()
    for s in data.sensors:
        assert s.pulses_per_rev is not None and s.location is not None  # filled from the preset (SensorCreate)
        ratio = data.gear_teeth / data.pinion_teeth if s.location == "driven-shaft" else 1.0
        session.add(
            Sensor(
                asset_id=asset.id,
                name=s.name,
                preset=s.preset,
                location=s.location,
                description=s.description,
                pulses_per_rev=s.pulses_per_rev,
                threshold_v=s.threshold_v,
                hysteresis_v=s.hysteresis_v,
                crank_ratio=ratio,
            )
        )
    session.flush()
    return asset


def store_asset_calibration(*, session: Session, asset_id: int, parameters: dict[str, Any],
                            calibration: dict[str, Any]) -> None:
    """Make ``parameters`` (a parameter file's JSON) the asset's drivetrain model, with the calibration
    that produced it (inside the caller's transaction): simulated baselines of the asset then use it."""
    asset = session.get(Asset, asset_id)
    if asset is None:
        raise NotFound(f"no asset with id {asset_id}")
    asset.params = {**(asset.params or {}), "parameters": parameters, "calibration": calibration}


def update_asset(*, session: Session, name: str, data: AssetUpdate) -> Asset:
    """Change an asset's description and its sensors' settings (inside the caller's transaction).

    Only the fields the request names change (``model_fields_set``): ``threshold_v``
    given as null makes a sensor's level the preset's again. 404 for an unknown asset,
    422 naming the sensor for one the asset does not have; nothing is written then.
    """
    asset = find_asset(session=session, name=name, field=None)
    names = [s.name for s in data.sensors]
    if len(set(names)) != len(names):
        raise InvalidInput("each sensor may be named once", field="sensors")
    rows = [(find_sensor(session=session, asset=asset, name=s.name, field=f"sensors.{i}.name"), s)
            for i, s in enumerate(data.sensors)]
    if "description" in data.model_fields_set and data.description is not None:
        asset.description = data.description
    for row, change in rows:
        given = change.model_fields_set
        if "description" in given and change.description is not None:
            row.description = change.description
        if "pulses_per_rev" in given:
            if change.pulses_per_rev is None:
                raise InvalidInput("pulses_per_rev must be a number", field="sensors.pulses_per_rev")
            row.pulses_per_rev = change.pulses_per_rev
        if "threshold_v" in given:
            row.threshold_v = change.threshold_v
        if "hysteresis_v" in given:
            row.hysteresis_v = change.hysteresis_v
    session.flush()
    return asset
