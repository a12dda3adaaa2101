"""Diagnostics: voltage traces -> pulses -> IAS -> spectrum -> features -> verdicts.

Reading traces
    :func:`read_trace`, :class:`Trace`, :data:`TRACE_FORMATS`, :data:`TraceFormat`
Sensors
    :class:`SensorConfig`, :data:`SENSOR_PRESETS`, :func:`sensor_config`, :data:`SensorName`,
    :data:`SENSOR_NAMES`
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
    :data:`RIPPLE_FEATURE`, :func:`smooth_waveform`, :class:`SmoothWaveform`,
    :func:`default_cutoff_order`
Baselines
    :class:`Band`, :class:`GridPoint`, :class:`Provenance`, :class:`Baseline`,
    :func:`build_baseline`, :func:`baseline_from_features`, :data:`DEFAULT_GRID_HZ`
Commissioning
    :class:`CommissioningRecord`, :func:`commission_baseline`, :func:`commissioned_severity`,
    :func:`count_by_grid_speed`, :class:`ToleranceSpec`, :func:`tolerance_factor`,
    :data:`DEFAULT_COVERAGE`, :data:`DEFAULT_CONFIDENCE`
Severity
    :class:`SeverityCurve`, :class:`SeverityRelation`, :class:`DepthMap`,
    :class:`SeverityModel`, :class:`CrackBreathing`
Rules
    :class:`Margin`, :class:`RuleConfig`, :class:`Finding`, :class:`Diagnosis`,
    :func:`diagnose`, :data:`VERDICTS`, :data:`RULE_PRESETS`,
    :data:`DEFAULT_RULE_PRESET`, :func:`rule_preset`
Verdicts and the baseline fit check
    :data:`Verdict`, :data:`VERDICTS`, :data:`FAULT_VERDICTS`, :data:`UNJUDGED_VERDICTS`,
    :func:`is_fault`, :func:`faults_of`, :func:`check_fit`, :class:`FitCheck`
Minimum detectable faults
    :class:`Detectability`, :func:`minimum_detectable`, :func:`baseline_detectability`,
    :func:`detectability_fields`, :func:`crack_detection_at`, :func:`crack_detection_probability`,
    :class:`CrackRiseSpread`, :data:`CRACK_RISE_SPREAD`, :data:`DETECTION_PROBABILITY`
Feature names
    :data:`CYCLE_PHASOR_FEATURES`, :data:`ORDER_PHASOR_FEATURES`, :data:`SIDEBAND_FEATURE`,
    :func:`feature_unit`
Errors and warnings
    :class:`DiagnosticsError` (each subclass with a ``code``; the service meets
    :class:`RecordTooShortError` and :class:`SeverityModelError` by name),
    :class:`DiagnosticsWarning` and :class:`ShortRecordWarning`; every class in
    :mod:`diagnostics.errors`

The names are loaded on first use (``lazy_loader``, SPEC 1 of the Scientific
Python project): the stub ``__init__.pyi`` beside this file lists each public
name with its module once, and is both the loader's index and the type checkers'
interface. ``import diagnostics`` costs nothing beyond the package itself, and
``from diagnostics import read_components`` imports only the modules that name
needs (the simulate command reads components without the readers). The function
:func:`extract` stays the package attribute after ``import diagnostics.extract``
(the loader guards a name its own module would shadow).
"""

import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)
