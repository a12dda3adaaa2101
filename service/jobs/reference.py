"""The shipped reference baselines installed on start (no job: they are generated data).

See :mod:`service.pipeline.reference` for the recipe and the files. On start the
service installs a shipped baseline for each reference sensor that has no active
baseline yet, so the first upload is diagnosed at once instead of after the
minutes a simulated-baseline job takes.
"""

from __future__ import annotations

import logging

from sqlalchemy.orm import Session

from service.pipeline import reference
from service.store.assets import sensors_without_active_baseline
from service.store.baselines import store_baseline

__all__ = ["install_reference_baselines"]

log = logging.getLogger(__name__)


def install_reference_baselines(*, session: Session) -> list[int]:
    """Store and activate the shipped baseline of every reference sensor without an active one.

    A sensor is matched by the reference asset's name and the sensor's preset and name
    (both ``driven-encoder`` / ``flywheel-pickup`` as migration 0002 seeds them); a
    sensor that already has an active baseline is left alone.

    Returns
    -------
    list of int
        Ids of the baselines installed.
    """
    installed: list[int] = []
    for sensor in sensors_without_active_baseline(session=session, asset=reference.REFERENCE_ASSET):
        if sensor.name != sensor.preset or sensor.preset not in reference.REFERENCE_SENSORS:
            continue
        shipped = reference.load_shipped(sensor.preset)
        if shipped is None:
            continue
        row = store_baseline(session=session, sensor=sensor, source="simulation", data=shipped.data,
                             provenance=shipped.provenance, activate=True)
        log.info("installed the shipped reference baseline %d of %s/%s (%s)", row.id,
                 reference.REFERENCE_ASSET, sensor.name, shipped.provenance["shipped"])
        installed.append(row.id)
    return installed
