"""Job functions that build baselines (run in worker processes; see :mod:`service.jobs.runner`)."""

from __future__ import annotations

import datetime as dt
from typing import Any

from service.errors import InvalidInput
from service.jobs.context import JobContext
from service.pipeline import analysis
from service.pipeline.plain import plain
from service.schemas import BaselineFromRecordings, BaselineSimulate, CommissionJobParams, JobActivation
from service.store.assets import find_asset, find_sensor, sensor_with_asset
from service.store.baselines import activation_refusal, set_active_baseline, store_baseline
from service.store.recordings import read_options, recordings_by_id

__all__ = ["SIGNATURE_SHARE", "commission_job", "from_recordings_job", "simulate_job", "store_job_baseline"]

#: Share of a commissioning job's progress spent simulating a calibrated model's fault signatures.
SIGNATURE_SHARE = 0.6


def simulate_job(ctx: JobContext) -> dict[str, Any]:
    """Simulate normal variants of an asset's sensor and store the baseline (a candidate).

    ``ctx.params``: ``asset``, ``sensor``, ``speeds_hz``, ``variants``, ``seed``, and
    optionally ``activate`` / ``force`` (see :func:`store_job_baseline`).
    """
    # Imported here: the simulator (and scipy) load in the worker process that runs
    # this job, not in the API process that only registers it.
    from service.pipeline import simulated

    # Validated by the request's schema: its defaults fill what a job queued before a field existed lacks
    # (jobs queued before the operating point existed carry neither key: the paper's machine).
    p = ctx.parsed(BaselineSimulate)
    with ctx.sessions() as session:
        asset = find_asset(session=session, name=p.asset)
        sensor = find_sensor(session=session, asset=asset, name=p.sensor)
        asset_params, preset, sensor_id = dict(asset.params), sensor.preset, sensor.id
        asset_params.update(pinion_teeth=asset.pinion_teeth, gear_teeth=asset.gear_teeth)
    # The simulation reads the drivetrain parameters (a set name or a parameter dict) and
    # synthesises the sensor's preset; the asset's own teeth and sensor settings are kept in
    # the provenance below.
    parameters = asset_params.get("parameters", asset_params.get("parameter_set", "paper"))
    operating = p.operating_point
    baseline = simulated.simulate_baseline(
        {"asset": p.asset, "parameters": parameters},
        preset,
        list(p.speeds_hz),
        p.variants,
        p.seed,
        ctx.progress,
        operating=operating,
        workers=ctx.settings.simulation_processes,
    )
    data: dict[str, Any] = plain(baseline.to_dict())
    provenance = {
        "source": "simulation",
        "asset": p.asset,
        "sensor": p.sensor,
        "speeds_hz": p.speeds_hz,
        "variants": p.variants,
        "seed": p.seed,
        "operating_point": operating.to_dict(),
        "asset_params": asset_params,
        "job_id": ctx.job_id,
        "created_at": dt.datetime.now(dt.UTC).isoformat(),
        "library": data.get("provenance"),
    }
    return store_job_baseline(ctx, sensor_id, "simulation", data, provenance)


def from_recordings_job(ctx: JobContext) -> dict[str, Any]:
    """A baseline from uploaded normal recordings of one sensor, stored as a candidate.

    The bands are built as commissioning builds them (:func:`service.pipeline.commissioning.commission_from_recordings`:
    tolerance intervals at ``coverage`` and ``confidence``, grid speeds with ``min_per_speed`` records,
    the encoder self-calibrated), ungated by crack signatures. ``ctx.params``: ``recording_ids`` (all
    of one sensor), the band options of :class:`service.schemas.ToleranceBandRequest` (jobs queued
    before they existed take their defaults) and optionally ``activate`` / ``force`` (see
    :func:`store_job_baseline`). The result adds the coverage (``tolerance``: p, γ, per speed the
    records and k; ``commissioning``: the self-calibration's note), as a commissioning job's does.
    """
    from diagnostics import ToleranceSpec
    from service.pipeline import commissioning

    p = ctx.parsed(BaselineFromRecordings)
    ids = list(p.recording_ids)
    with ctx.sessions() as session:
        recs = recordings_by_id(session=session, recording_ids=ids)
        if len(recs) != len(set(ids)):
            raise InvalidInput("some recordings do not exist", field="recording_ids")
        sensor_ids = {r.sensor_id for r in recs}
        if len(sensor_ids) != 1:
            raise InvalidInput("the recordings must all be of one sensor", field="recording_ids")
        recs.sort(key=lambda r: (r.recorded_at, r.id))
        sensor, asset = sensor_with_asset(session=session, sensor_id=sensor_ids.pop())
        spec, sensor_id, asset_name, sensor_name = (
            analysis.sensor_spec(sensor, asset),
            sensor.id,
            asset.name,
            sensor.name,
        )
        traces = [_trace_file(r.id, r.sha256, read_options(r), ctx) for r in recs]
    provenance = {
        "source": "recordings",
        "asset": asset_name,
        "sensor": sensor_name,
        "recording_ids": sorted(ids),
        "job_id": ctx.job_id,
        "created_at": dt.datetime.now(dt.UTC).isoformat(),
    }
    data = commissioning.commission_from_recordings(
        traces, spec=spec, asset=asset_name, sensor=sensor_name, progress=ctx.progress,
        tolerance=ToleranceSpec(coverage=p.coverage, confidence=p.confidence), grid_hz=p.grid_hz,
        tolerance_hz=p.tolerance_hz, min_count=p.min_per_speed, self_calibration=p.self_calibration,
        provenance=provenance)
    meta = data.get("metadata", {})
    coverage = {"tolerance": meta.get("tolerance"), "commissioning": meta.get("commissioning")}
    return store_job_baseline(ctx, sensor_id, "recordings", data, provenance, extra=coverage)


def commission_job(ctx: JobContext) -> dict[str, Any]:
    """Commission a baseline of one sensor from the asset's own healthy recordings; store it.

    ``ctx.params`` (validated by :class:`service.schemas.AssetCommission` and resolved by the
    route): ``asset``, ``sensor``, ``recording_ids``, ``coverage``, ``confidence``, ``grid_hz``,
    ``tolerance_hz``, ``min_per_speed``, ``self_calibration``, ``crack_gate``, ``signatures`` and
    ``activate`` / ``force`` (see :func:`store_job_baseline`). With ``crack_gate`` ``"reference"`` the
    crack rule is gated by the shipped reference baseline's severity tables of the sensor's preset,
    re-based on the machine; with ``"none"`` (the default, also for jobs queued without it) it runs
    ungated. When the asset has a calibrated model (the ``asset-calibrate`` job's
    ``params.calibration`` beside its fitted ``params.parameters``) and ``signatures`` is
    ``"calibrated"`` (the default, also for jobs queued without it), the misfire and crack
    signatures simulated on that model at the grid speeds replace the crack gate's
    (:func:`service.pipeline.machine_signatures.with_machine_signatures`): the baseline then states
    the machine's minimum detectable misfire and crack at every grid speed. The result adds the
    coverage (``tolerance``: p, γ, per speed the records and k; ``commissioning``: the
    self-calibration's note and the crack gate; ``signatures``: the calibrated model's or None).
    """
    from diagnostics import ToleranceSpec
    from service.pipeline import commissioning

    p = ctx.parsed(CommissionJobParams)
    ids = list(p.recording_ids)
    with ctx.sessions() as session:
        asset = find_asset(session=session, name=p.asset)
        sensor = find_sensor(session=session, asset=asset, name=p.sensor)
        recs = [r for r in recordings_by_id(session=session, recording_ids=ids) if r.sensor_id == sensor.id]
        if len(recs) != len(set(ids)):
            raise InvalidInput("some of the recordings were deleted or are not of this sensor", field="recording_ids")
        recs.sort(key=lambda r: (r.recorded_at, r.id))
        spec, sensor_id, preset = analysis.sensor_spec(sensor, asset), sensor.id, sensor.preset
        traces = [_trace_file(r.id, r.sha256, read_options(r), ctx) for r in recs]
        own = dict(asset.params or {})
    from simulator import SENSOR_NODE

    # a calibrated model's signatures need a sensor the model has a node for
    calibrated = (p.signatures == "calibrated" and isinstance(own.get("parameters"), dict)
                  and isinstance(own.get("calibration"), dict) and preset in SENSOR_NODE)
    share = SIGNATURE_SHARE if calibrated else 0.0
    provenance = {"source": "recordings", "commissioning": True, "asset": p.asset, "sensor": p.sensor,
                  "recording_ids": sorted(ids), "recorded_from": _iso(p.recorded_from),
                  "recorded_until": _iso(p.recorded_until), "job_id": ctx.job_id,
                  "created_at": dt.datetime.now(dt.UTC).isoformat()}
    data = commissioning.commission_from_recordings(
        traces, spec=spec, asset=p.asset, sensor=p.sensor, progress=lambda f: ctx.progress((1 - share) * f),
        tolerance=ToleranceSpec(coverage=p.coverage, confidence=p.confidence), grid_hz=p.grid_hz,
        tolerance_hz=p.tolerance_hz, min_count=p.min_per_speed, self_calibration=p.self_calibration,
        severity=(commissioning.reference_severity(preset) if p.crack_gate == "reference" and not calibrated
                  else None),
        provenance=provenance)
    signatures = None
    if calibrated:
        data, signatures = commissioning.with_calibrated_signatures(
            data, own["parameters"], preset=preset, calibration=own["calibration"],
            progress=lambda f: ctx.progress(1 - share + share * f))
    meta = data.get("metadata", {})
    coverage = {"tolerance": meta.get("tolerance"), "commissioning": meta.get("commissioning"),
                "signatures": signatures}
    return store_job_baseline(ctx, sensor_id, "recordings", data, provenance, extra=coverage)


def _iso(when: dt.datetime | None) -> str | None:
    """``when`` as the ISO 8601 text the request stored (None stays None)."""
    return None if when is None else when.isoformat()


def _trace_file(recording_id: int, sha256: str, opts: dict[str, Any], ctx: JobContext) -> analysis.TraceFile:
    """Where a recording's trace is and how it was read at upload (``opts``: its read options)."""
    return analysis.TraceFile(path=str(ctx.store.path_for(sha256)), recording_id=recording_id,
                              filename=opts.get("filename"), sample_rate_hz=opts.get("sample_rate_hz"),
                              channel=opts.get("channel"), format=opts.get("format"), scale_v=opts.get("scale_v"),
                              cycle_reference_s=opts.get("cycle_reference_s"))


def store_job_baseline(ctx: JobContext, sensor_id: int, source: str, data: dict[str, Any],
                       provenance: dict[str, Any], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Store a job's baseline and complete the job, fenced by its lease, in one transaction.

    The baseline is a candidate unless ``ctx.params["activate"]`` is true; then it
    becomes the sensor's active baseline if it covers the speed range of the one it
    replaces (or ``ctx.params["force"]`` is true) — otherwise it stays a candidate and
    the result says why (``activation_refused``).

    Returns
    -------
    dict
        ``baseline_id``, ``activated`` and, when refused, ``activation_refused``; and ``extra``.

    Raises
    ------
    service.jobs.context.LeaseLost
        The worker no longer holds the job: nothing is stored.
    """
    with ctx.fenced() as session:
        sensor_row, _ = sensor_with_asset(session=session, sensor_id=sensor_id)
        row = store_baseline(session=session, sensor=sensor_row, source=source, data=data,
                             provenance=provenance, job_id=ctx.job_id, activate=False)
        result: dict[str, Any] = {**(extra or {}), "baseline_id": row.id, "activated": False}
        activation = ctx.parsed(JobActivation)
        if activation.activate:
            reason = None if activation.force else activation_refusal(session=session, row=row)
            if reason is None:
                set_active_baseline(session=session, sensor_id=sensor_id, baseline_id=row.id)
                result["activated"] = True
            else:
                result["activation_refused"] = reason
        ctx.complete(result)
    return result
