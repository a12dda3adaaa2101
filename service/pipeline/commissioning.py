"""Commissioning a baseline from a machine's stored healthy recordings: the service's seam to
:func:`diagnostics.commission.commission_baseline`.

The crack gate of a commissioned baseline needs simulated crack signatures; unless the caller
gives a severity model, the shipped reference baseline's of the same sensor preset is re-based
on the machine (:func:`reference_severity`). With a model calibrated to the machine,
:func:`with_calibrated_signatures` simulates the misfire and crack signatures on it instead.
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

__all__ = ["commission_from_recordings", "reference_severity", "with_calibrated_signatures"]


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


def with_calibrated_signatures(data: dict[str, Any], parameters: dict[str, Any], *, preset: str,
                               calibration: dict[str, Any], progress: ProgressFn
                               ) -> tuple[dict[str, Any], dict[str, Any]]:
    """A commissioned baseline's plain data with the fault signatures of the machine's calibrated model.

    ``parameters`` is the calibrated parameter file's JSON (an asset's ``params.parameters``),
    ``calibration`` the summary the calibration stored beside it, ``preset`` the sensor's preset
    (``driven-encoder`` or ``flywheel-pickup``). The signatures are simulated at
    the baseline's grid speeds and re-based on its bands
    (:func:`service.pipeline.machine_signatures.with_machine_signatures`); the baseline's metadata
    then holds ``minimum_detectable`` per grid speed. Returns the data and what the signatures came
    from (``parameters``, the calibration's ``job_id`` and ``created_at``, the gas-torque scale's provenance).
    """
    from service.pipeline.machine_signatures import with_machine_signatures
    from simulator import DrivetrainParameters

    params = DrivetrainParameters.from_dict(parameters)
    baseline = with_machine_signatures(Baseline.from_dict(data), params, progress=progress, sensor=preset)
    source = {"parameters": params.name, "calibration_job_id": calibration.get("job_id"),
              "calibrated_at": calibration.get("created_at"), "pressure.scale": params.source("pressure.scale")}
    baseline.metadata["commissioning"] = {**baseline.metadata.get("commissioning", {}),
                                          "crack_gate": "the crack signatures of the machine's calibrated model, "
                                                        "re-based on this machine"}
    return dict(plain(baseline.to_dict())), source
