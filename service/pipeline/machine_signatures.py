"""Fault signatures of a machine's calibrated model laid onto its baseline, and what they make detectable.

A baseline from the machine's own recordings holds its bands but no idea of what a fault
would look like on it. :func:`with_machine_signatures` simulates the misfire and crack
signatures (:func:`service.pipeline.simulated.severity_model`: the severity tables and
the raw crack signatures the crack gate reads) on a parameter set — the model calibrated
to the machine (:mod:`service.pipeline.calibration`) — at the baseline's grid speeds and
attaches them, with the minimum detectable misfire and crack at every grid speed
(:func:`diagnostics.detectability.baseline_detectability`, judged by the service's rule
set) in ``metadata["minimum_detectable"]``. :func:`state_detectability` adds the latter to
any baseline that already carries its signatures (a simulated one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from diagnostics import (
    DEFAULT_RULE_PRESET,
    Baseline,
    Detectability,
    baseline_detectability,
    commissioned_severity,
    rule_preset,
)
from simulator import DrivetrainParameters

if TYPE_CHECKING:
    from service.pipeline.simulated import OperatingPoint

__all__ = ["state_detectability", "stated_sentences", "with_machine_signatures"]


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


def state_detectability(baseline: Baseline, *, rules: str = DEFAULT_RULE_PRESET) -> Baseline:
    """``baseline`` with ``metadata["minimum_detectable"]`` (per grid speed; empty without signatures)."""
    rows = baseline_detectability(baseline, rule_preset(rules))
    return dataclasses.replace(baseline, metadata={**baseline.metadata, "minimum_detectable": rows,
                                                    "minimum_detectable_rules": rules})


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
    from service.pipeline.simulated import CRACK_MODEL, OperatingPoint, severity_model

    model = severity_model(params, sensor or baseline.sensor, list(baseline.grid_hz), duration_s=duration_s,
                           progress=progress, operating=operating or OperatingPoint(),
                           crack_model=crack_model or CRACK_MODEL)
    if baseline.provenance.source == "recordings":
        model = commissioned_severity(model, baseline)
    meta = {**baseline.metadata, "signatures_from": {"parameters": params.name,
                                                     "pressure.scale": params.source("pressure.scale")}}
    return state_detectability(dataclasses.replace(baseline, severity=model, metadata=meta), rules=rules)
