"""Diagnostics: voltage traces -> pulses -> IAS -> spectrum -> features -> verdicts.

Reading traces
    :func:`read_trace`, :class:`Trace`, :data:`TRACE_FORMATS`
Sensors
    :class:`SensorConfig`, :data:`SENSOR_PRESETS`, :func:`sensor_config`
Pulses and speed
    :func:`detect_pulses`, :class:`PulseTrain`, :func:`extract`,
    :class:`Extraction`, :class:`ExtractionQuality`
Encoder geometry
    :class:`HoleCalibration`, :func:`estimate_hole_calibration`
Spectra and components
    :func:`amplitude_spectrum`, :func:`tone_amplitudes`,
    :data:`CRANK_ORDERS`, :data:`DRIVEN_HARMONICS`, :data:`COMPONENT_LABELS`,
    :func:`component_frequencies`, :func:`read_components`
Errors
    :class:`DiagnosticsError` and its subclasses in :mod:`diagnostics.errors`
"""

from diagnostics.calibration import HoleCalibration, estimate_hole_calibration
from diagnostics.components import (
    COMPONENT_LABELS,
    CRANK_ORDERS,
    DRIVEN_HARMONICS,
    GEAR_RATIO,
    component_frequencies,
    read_components,
)
from diagnostics.errors import DiagnosticsError
from diagnostics.extract import Extraction, ExtractionQuality, extract
from diagnostics.pulses import PulseTrain, detect_pulses
from diagnostics.readers import TRACE_FORMATS, Trace, read_trace
from diagnostics.sensors import SENSOR_PRESETS, SensorConfig, sensor_config
from diagnostics.spectrum import amplitude_spectrum, tone_amplitudes

__all__ = [
    "COMPONENT_LABELS",
    "CRANK_ORDERS",
    "DRIVEN_HARMONICS",
    "GEAR_RATIO",
    "SENSOR_PRESETS",
    "TRACE_FORMATS",
    "DiagnosticsError",
    "Extraction",
    "ExtractionQuality",
    "HoleCalibration",
    "PulseTrain",
    "SensorConfig",
    "Trace",
    "amplitude_spectrum",
    "component_frequencies",
    "detect_pulses",
    "estimate_hole_calibration",
    "extract",
    "read_components",
    "read_trace",
    "sensor_config",
    "tone_amplitudes",
]
