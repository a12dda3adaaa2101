"""Fault signatures of a machine's calibrated model laid onto its baseline, and what they make detectable.

A baseline from the machine's own recordings holds its bands but no idea of what a fault
would look like on it. :func:`with_machine_signatures` simulates the misfire and crack
signatures (:func:`service.pipeline.simulated.severity_model`: the severity tables and
the raw crack signatures the crack gate reads) on a parameter set — the model calibrated
to the machine (:mod:`service.pipeline.calibration`) — at the baseline's grid speeds and
attaches them, with the minimum detectable misfire and crack at every grid speed
(:func:`diagnostics.detectability.baseline_detectability`, judged by the service's rule
set) in ``metadata["minimum_detectable"]``, by
:func:`service.pipeline.simulated.state_detectability`, which a simulated baseline (one that
carries its own signatures) passes through too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from diagnostics import DEFAULT_RULE_PRESET, Baseline, Detectability, commissioned_severity
from service.pipeline.simulated import CRACK_MODEL, severity_model, state_detectability
from simulator import DrivetrainParameters, OperatingPoint

__all__ = ["stated_sentences", "with_machine_signatures"]


def stated_sentences(metadata: Any) -> list[str]:
    """The sentence of each grid speed's minimum detectable faults in a baseline's plain metadata
    (``metadata["minimum_detectable"]``, as :func:`state_detectability` writes it); rows it cannot read are left out."""
    rows = metadata.get("minimum_detectable") if isinstance(metadata, dict) else None
    out = []
    for row in rows if isinstance(rows, list) else []:
        try:
            out.append(Detectability(**row).sentence())
        except (TypeError, ValueError):
            continue
    return out


def with_machine_signatures(
    baseline: Baseline,
    params: DrivetrainParameters,
    *,
    duration_s: float = 10.0,
    progress: Callable[[float], None] | None = None,
    rules: str = DEFAULT_RULE_PRESET,
    operating: OperatingPoint | None = None,
    crack_model: str | None = None,
    sensor: str | None = None,
) -> Baseline:
    """``baseline`` with the fault signatures of ``params`` at its grid speeds and what they make detectable.

    ``duration_s``: kept length of each simulated run, s; ``operating``: the mean load and backlash
    of the runs (default none: the paper's machine); ``crack_model``: how the simulated crack
    breathes (default :data:`service.pipeline.simulated.CRACK_MODEL`). On a baseline from
    recordings the crack signatures are re-based on its own healthy level
    (:func:`diagnostics.commissioned_severity`: the simulated crack's rise added to the machine's
    own line), so the crack gate and the minimum detectable crack compare like with like.
    ``sensor``: the sensor preset simulated (default the baseline's sensor, when that names a preset).

    The provenance of the signatures (the parameter set's name and the provenance of its
    gas-torque scale, e.g. "fitted to recordings ...") is kept in ``metadata["signatures_from"]``.
    """
    model = severity_model(params, sensor or baseline.sensor, list(baseline.grid_hz), duration_s=duration_s,
                           progress=progress, operating=operating or OperatingPoint(),
                           crack_model=crack_model or CRACK_MODEL)
    if baseline.provenance.source == "recordings":
        model = commissioned_severity(model, baseline)
    meta = {**baseline.metadata, "signatures_from": {"parameters": params.name,
                                                     "pressure.scale": params.source("pressure.scale")}}
    return state_detectability(dataclasses.replace(baseline, severity=model, metadata=meta), rules=rules)
