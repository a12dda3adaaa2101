"""Which sensors carry the imperfections' encoder errors, and those errors for a synthesised trace.

Apart from :mod:`service.pipeline.simulated` (which re-exports both): ``iasmon simulate --trace-out``
needs them, not the baseline builder and its diagnostics and process pool (about 0.1 s of CPU to import).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from simulator import ENCODER_PRESETS, SENSOR_NODE, Imperfections, encoder_geometric_errors

__all__ = ["has_encoder_errors", "trace_hole_errors"]


def has_encoder_errors(sensor: str) -> bool:
    """True for the sensor whose geometry the imperfections' encoder eccentricity and hole
    errors describe: the encoder on the driven shaft (the flywheel pickup has none)."""
    return SENSOR_NODE[sensor] == "driven"


def trace_hole_errors(sensor: str, imperfections: Imperfections) -> NDArray[np.float64] | None:
    """Per-hole geometric errors (rad) of a trace of ``sensor`` synthesised under ``imperfections``,
    or None for a sensor without them (:func:`has_encoder_errors`)."""
    if not has_encoder_errors(sensor):
        return None
    return encoder_geometric_errors(imperfections, ENCODER_PRESETS[sensor].pulses_per_rev)
