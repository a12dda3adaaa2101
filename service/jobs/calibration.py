"""Job function that calibrates an asset's drivetrain model to its stored healthy recordings."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from service.errors import InvalidInput
from service.jobs.baselines import _trace_file
from service.jobs.context import JobContext
from service.pipeline import analysis
from service.pipeline.plain import plain
from service.schemas import CalibrationJobParams
from service.store.assets import find_asset, store_asset_calibration
from service.store.recordings import asset_recordings, read_options

__all__ = ["calibrate_job"]

#: Share of the job's progress spent reading the recordings (the fit takes the rest).
READ_SHARE = 0.3


def calibrate_job(ctx: JobContext) -> dict[str, Any]:
    """Fit the asset's model to stored healthy recordings and make it the asset's parameters.

    ``ctx.params``: ``asset``, ``recording_ids`` (of any of its sensors), optionally
    ``parameters`` (a set name to start from; default the asset's own, else ``paper``)
    and ``rounds``. The fitted parameter file replaces ``asset.params["parameters"]`` (so
    the asset's simulated baselines and severity tables are then of the calibrated model)
    and ``asset.params["calibration"]`` says how it was fitted (values, uncertainties, provenance,
    the residuals per speed, sensor and feature): the asset's page and report show it
    (:func:`service.pipeline.figures.calibration_view`); the job's result holds the same summary.
    """
    # Imported here: the simulator (and scipy) load in the worker that runs this job.
    from service.pipeline.calibration import CalibrationRecord, calibrate_machine
    from simulator import PARAMETER_SETS, SENSOR_NODE, DrivetrainParameters, load_parameter_set

    p = ctx.parsed(CalibrationJobParams)
    with ctx.sessions() as session:
        asset = find_asset(session=session, name=p.asset)
        pairs = asset_recordings(session=session, asset=asset, recording_ids=list(p.recording_ids))
        items = [(rec.id, rec.sha256, sensor.preset, analysis.sensor_spec(sensor, asset),
                  _trace_file(rec.id, rec.sha256, read_options(rec), ctx)) for rec, sensor in pairs]
        asset_id, own = asset.id, (asset.params or {}).get("parameters")
    for rid, _, preset, _, _ in items:
        if preset not in SENSOR_NODE:
            raise InvalidInput(f"recording {rid} is of a {preset!r} sensor, which the model has no node for "
                               f"(one of {', '.join(SENSOR_NODE)})", field="recording_ids")
    if p.parameters:
        base = load_parameter_set(p.parameters)
    elif isinstance(own, dict):
        base = DrivetrainParameters.from_dict(own)
    else:
        base = load_parameter_set(own if isinstance(own, str) and own in PARAMETER_SETS else None)
    records = []
    for i, (rid, sha, preset, spec, tf) in enumerate(items):
        options: analysis.ReadOptions = {"filename": tf.get("filename"), "sample_rate_hz": tf.get("sample_rate_hz"),
                                         "channel": tf.get("channel"), "format": tf.get("format"),
                                         "scale_v": tf.get("scale_v")}
        feats = analysis.trace_features(Path(tf["path"]), spec=spec, options=options)
        records.append(CalibrationRecord(sensor=preset, features=feats, name=f"recording {rid}", sha256=sha))
        ctx.progress(READ_SHARE * (i + 1) / len(items))
    result = calibrate_machine(records, base, rounds=p.rounds,
                               progress=lambda f: ctx.progress(READ_SHARE + (0.99 - READ_SHARE) * f))
    summary: dict[str, Any] = plain({
        "values": result.values, "start": result.start, "sigma_log": result.sigma_log,
        "determined_by": result.determined_by, "rms_log_residual": result.rms_log_residual,
        "chi2_reduced": result.chi2_reduced, "notes": result.notes, "identifiability": result.identifiability(),
        "prior_sigma_log": result.prior_sigma_log, "residuals": result.residuals,
        "provenance": {k: result.parameters.source(k) for k in result.values},
        "started_from": base.name,
        "recording_ids": sorted(rid for rid, *_ in items), "job_id": ctx.job_id,
        "created_at": dt.datetime.now(dt.UTC).isoformat(),
    })
    with ctx.fenced() as session:
        store_asset_calibration(session=session, asset_id=asset_id, parameters=plain(result.parameters.to_dict()),
                                calibration=summary)
        out = {"asset": p.asset, "calibration": summary}
        ctx.complete(out)
    return out
