"""Diagnostics: voltage traces -> pulses -> IAS -> spectrum -> features -> verdicts.

Reading traces
    :func:`read_trace`, :class:`Trace`, :data:`TRACE_FORMATS`
Sensors
    :class:`SensorConfig`, :data:`SENSOR_PRESETS`, :func:`sensor_config`
Pulses and speed
    :func:`detect_pulses`, :class:`PulseTrain`, :func:`extract`,
    :class:`Extraction`, :class:`ExtractionQuality`
Order tracking
    :func:`order_track`, :func:`order_map`, :class:`OrderMap`,
    :class:`SpeedStatistics`, :class:`AngleDomainIas`
Encoder geometry
    :class:`HoleCalibration`, :func:`estimate_hole_calibration`
Spectra and components
    :func:`amplitude_spectrum`, :func:`tone_amplitudes`,
    :data:`CRANK_ORDERS`, :data:`DRIVEN_HARMONICS`, :data:`COMPONENT_LABELS`,
    :func:`component_frequencies`, :func:`read_components`
Features
    :class:`Features`, :func:`features_from_extraction`, :func:`features_from_ias`,
    :func:`ripple_index`, :func:`ripple_measures`, :class:`RippleMeasures`,
    :data:`RIPPLE_FEATURE`
Baselines
    :class:`Band`, :class:`GridPoint`, :class:`Provenance`, :class:`Baseline`,
    :func:`build_baseline`, :func:`baseline_from_features`, :data:`DEFAULT_GRID_HZ`
Severity
    :class:`SeverityCurve`, :class:`SeverityRelation`, :class:`DepthMap`,
    :class:`SeverityModel`
Rules
    :class:`Margin`, :class:`RuleConfig`, :class:`Finding`, :class:`Diagnosis`,
    :func:`diagnose`
Verdicts and the baseline fit check
    :data:`Verdict`, :data:`VERDICTS`, :data:`FAULT_VERDICTS`, :data:`UNJUDGED_VERDICTS`,
    :func:`is_fault`, :func:`faults_of`, :func:`check_fit`, :class:`FitCheck`
Errors and warnings
    :class:`DiagnosticsError` and its subclasses (each with a ``code``),
    :class:`DiagnosticsWarning` and :class:`ShortRecordWarning`, in
    :mod:`diagnostics.errors`

The names are loaded on first use (PEP 562 module ``__getattr__``):
``import diagnostics`` costs nothing beyond the package itself, and
``from diagnostics import read_components`` imports only the modules that
name needs (the simulate command reads components without the readers).
"""

import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from diagnostics.baseline import (
        DEFAULT_GRID_HZ,
        Band,
        Baseline,
        GridPoint,
        Provenance,
        baseline_from_features,
        build_baseline,
    )
    from diagnostics.calibration import HoleCalibration, estimate_hole_calibration
    from diagnostics.components import (
        COMPONENT_LABELS,
        CRANK_ORDERS,
        DRIVEN_HARMONICS,
        GEAR_RATIO,
        component_frequencies,
        read_components,
    )
    from diagnostics.errors import DiagnosticsError, DiagnosticsWarning, ShortRecordWarning
    from diagnostics.extract import Extraction, ExtractionQuality, extract
    from diagnostics.features import (
        RIPPLE_FEATURE,
        Features,
        features_from_extraction,
        features_from_ias,
    )
    from diagnostics.findings import Finding, Margin
    from diagnostics.fit_check import FitCheck, check_fit
    from diagnostics.orders import AngleDomainIas, OrderMap, SpeedStatistics, order_map, order_track
    from diagnostics.pulses import PulseTrain, detect_pulses
    from diagnostics.readers import TRACE_FORMATS, Trace, read_trace
    from diagnostics.ripple import RippleMeasures, ripple_index, ripple_measures
    from diagnostics.rule_config import RuleConfig
    from diagnostics.rules import Diagnosis, diagnose
    from diagnostics.sensors import SENSOR_PRESETS, SensorConfig, sensor_config
    from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation
    from diagnostics.spectrum import amplitude_spectrum, tone_amplitudes
    from diagnostics.verdicts import FAULT_VERDICTS, UNJUDGED_VERDICTS, VERDICTS, Verdict, faults_of, is_fault

__all__ = [
    "COMPONENT_LABELS",
    "CRANK_ORDERS",
    "DEFAULT_GRID_HZ",
    "DRIVEN_HARMONICS",
    "FAULT_VERDICTS",
    "GEAR_RATIO",
    "RIPPLE_FEATURE",
    "SENSOR_PRESETS",
    "TRACE_FORMATS",
    "UNJUDGED_VERDICTS",
    "VERDICTS",
    "AngleDomainIas",
    "Band",
    "Baseline",
    "DepthMap",
    "Diagnosis",
    "DiagnosticsError",
    "DiagnosticsWarning",
    "Extraction",
    "ExtractionQuality",
    "Features",
    "Finding",
    "FitCheck",
    "GridPoint",
    "HoleCalibration",
    "Margin",
    "OrderMap",
    "Provenance",
    "PulseTrain",
    "RippleMeasures",
    "RuleConfig",
    "SensorConfig",
    "SeverityCurve",
    "SeverityModel",
    "SeverityRelation",
    "ShortRecordWarning",
    "SpeedStatistics",
    "Trace",
    "Verdict",
    "amplitude_spectrum",
    "baseline_from_features",
    "build_baseline",
    "check_fit",
    "component_frequencies",
    "detect_pulses",
    "diagnose",
    "estimate_hole_calibration",
    "extract",
    "faults_of",
    "features_from_extraction",
    "features_from_ias",
    "is_fault",
    "order_map",
    "order_track",
    "read_components",
    "read_trace",
    "ripple_index",
    "ripple_measures",
    "sensor_config",
    "tone_amplitudes",
]

#: Public name -> the module that defines it.
_LAZY: dict[str, str] = {
    "Band": "diagnostics.baseline",
    "Baseline": "diagnostics.baseline",
    "DEFAULT_GRID_HZ": "diagnostics.baseline",
    "GridPoint": "diagnostics.baseline",
    "Provenance": "diagnostics.baseline",
    "baseline_from_features": "diagnostics.baseline",
    "build_baseline": "diagnostics.baseline",
    "HoleCalibration": "diagnostics.calibration",
    "estimate_hole_calibration": "diagnostics.calibration",
    "COMPONENT_LABELS": "diagnostics.components",
    "CRANK_ORDERS": "diagnostics.components",
    "DRIVEN_HARMONICS": "diagnostics.components",
    "GEAR_RATIO": "diagnostics.components",
    "component_frequencies": "diagnostics.components",
    "read_components": "diagnostics.components",
    "DiagnosticsError": "diagnostics.errors",
    "DiagnosticsWarning": "diagnostics.errors",
    "ShortRecordWarning": "diagnostics.errors",
    "AngleDomainIas": "diagnostics.orders",
    "OrderMap": "diagnostics.orders",
    "SpeedStatistics": "diagnostics.orders",
    "order_map": "diagnostics.orders",
    "order_track": "diagnostics.orders",
    "Extraction": "diagnostics.extract",
    "ExtractionQuality": "diagnostics.extract",
    "extract": "diagnostics.extract",
    "Features": "diagnostics.features",
    "RIPPLE_FEATURE": "diagnostics.features",
    "features_from_extraction": "diagnostics.features",
    "features_from_ias": "diagnostics.features",
    "PulseTrain": "diagnostics.pulses",
    "detect_pulses": "diagnostics.pulses",
    "TRACE_FORMATS": "diagnostics.readers",
    "Trace": "diagnostics.readers",
    "read_trace": "diagnostics.readers",
    "RippleMeasures": "diagnostics.ripple",
    "ripple_index": "diagnostics.ripple",
    "ripple_measures": "diagnostics.ripple",
    "Diagnosis": "diagnostics.rules",
    "Finding": "diagnostics.findings",
    "Margin": "diagnostics.findings",
    "RuleConfig": "diagnostics.rule_config",
    "diagnose": "diagnostics.rules",
    "FAULT_VERDICTS": "diagnostics.verdicts",
    "UNJUDGED_VERDICTS": "diagnostics.verdicts",
    "VERDICTS": "diagnostics.verdicts",
    "Verdict": "diagnostics.verdicts",
    "is_fault": "diagnostics.verdicts",
    "FitCheck": "diagnostics.fit_check",
    "check_fit": "diagnostics.fit_check",
    "faults_of": "diagnostics.verdicts",
    "SENSOR_PRESETS": "diagnostics.sensors",
    "SensorConfig": "diagnostics.sensors",
    "sensor_config": "diagnostics.sensors",
    "DepthMap": "diagnostics.severity",
    "SeverityCurve": "diagnostics.severity",
    "SeverityModel": "diagnostics.severity",
    "SeverityRelation": "diagnostics.severity",
    "amplitude_spectrum": "diagnostics.spectrum",
    "tone_amplitudes": "diagnostics.spectrum",
}


class _Package(types.ModuleType):
    """The package's module type: a submodule never hides the public name it shares.

    ``diagnostics.extract`` is the function :func:`extract`, as it was when this
    package imported every name eagerly, even after ``import diagnostics.extract``
    (the import system sets a package attribute for each submodule it loads).
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _LAZY.get(name) == value.__name__:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    """Import the module of a public name on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
