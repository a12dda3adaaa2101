"""Commissioning a baseline from a machine's stored healthy recordings: the service's seam to
:func:`diagnostics.commission.commission_baseline`.

The crack gate of a commissioned baseline needs simulated crack signatures; unless the caller
gives a severity model, the shipped reference baseline's of the same sensor preset is re-based
on the machine (:func:`reference_severity`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from diagnostics import (
    Baseline,
    CommissioningRecord,
    Provenance,
    SeverityModel,
    ToleranceSpec,
    Trace,
    commission_baseline,
)
from service.pipeline.analysis import ProgressFn, SensorSpec, TraceFile, read_options_trace, trace_read_options
from service.pipeline.plain import plain
from service.pipeline.reference import REFERENCE_SENSORS, load_shipped

__all__ = ["commission_from_recordings", "reference_severity"]


def reference_severity(preset: str) -> SeverityModel | None:
    """The severity model of the shipped reference baseline of ``preset``, if one is shipped."""
    if preset not in REFERENCE_SENSORS:
        return None
    shipped = load_shipped(preset)
    return None if shipped is None else Baseline.from_dict(shipped.data).severity


def commission_from_recordings(
    traces: Sequence[TraceFile],
    *,
    spec: SensorSpec,
    asset: str,
    sensor: str,
    progress: ProgressFn,
    tolerance: ToleranceSpec | None = None,
    grid_hz: Sequence[float] | None = None,
    tolerance_hz: float = 1.0,
    min_count: int = 3,
    self_calibration: bool = True,
    severity: SeverityModel | None = None,
    provenance: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A commissioned baseline (:func:`diagnostics.commission.commission_baseline`) as plain data.

    Parameters
    ----------
    traces : sequence of TraceFile
        The machine's healthy recordings (files and read options).
    spec : SensorSpec
        The sensor they were recorded with.
    asset, sensor : str
        Owner of the baseline.
    progress : callable
        Called with the fraction done (0-1).
    tolerance, grid_hz, tolerance_hz, min_count, self_calibration, severity
        As :func:`~diagnostics.commission.commission_baseline`.
    provenance : dict, optional
        Plain-JSON parameters for the baseline's provenance.
    """
    def loader(t: TraceFile) -> Callable[[], Trace]:
        return lambda: read_options_trace(Path(t["path"]), trace_read_options(t))

    records = [CommissioningRecord(trace=loader(t), cycle_reference_s=t.get("cycle_reference_s"),
                                   label=str(t.get("recording_id", t.get("filename", ""))))
               for t in traces]
    baseline = commission_baseline(
        records, spec.config(), asset=asset, sensor_name=sensor, gear_ratio=spec.driven_ratio, tolerance=tolerance,
        grid_hz=grid_hz, tolerance_hz=tolerance_hz, min_count=min_count, self_calibration=self_calibration,
        severity=severity, provenance=Provenance(source="recordings", parameters=dict(provenance or {})),
        progress=progress)
    return dict(plain(baseline.to_dict()))
