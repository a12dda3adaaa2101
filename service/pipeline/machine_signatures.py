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

from diagnostics import DEFAULT_RULE_PRESET, Baseline
from service.pipeline.simulated import severity_model, state_detectability
from simulator import DrivetrainParameters

__all__ = ["with_machine_signatures"]


def with_machine_signatures(
    baseline: Baseline,
    params: DrivetrainParameters,
    *,
    duration_s: float = 10.0,
    progress: Callable[[float], None] | None = None,
    rules: str = DEFAULT_RULE_PRESET,
) -> Baseline:
    """``baseline`` with the fault signatures of ``params`` at its grid speeds and what they make detectable.

    The provenance of the signatures (the parameter set's name and the provenance of its
    gas-torque scale, e.g. "fitted to recordings ...") is kept in ``metadata["signatures_from"]``.
    """
    model = severity_model(params, baseline.sensor, list(baseline.grid_hz), duration_s=duration_s,
                           progress=progress)
    meta = {**baseline.metadata, "signatures_from": {"parameters": params.name,
                                                     "pressure.scale": params.source("pressure.scale")}}
    return state_detectability(dataclasses.replace(baseline, severity=model, metadata=meta), rules=rules)
