"""iasmon diagnostics: voltage traces → IAS → features → verdicts (numpy/scipy only).

Features
    Features, features_from_ias, features_from_extraction, ripple_index,
    ripple_measures, RippleMeasures, RIPPLE_FEATURE
Baselines
    Band, GridPoint, Provenance, Baseline, build_baseline, baseline_from_features,
    DEFAULT_GRID_HZ
Severity
    SeverityCurve, SeverityRelation, DepthMap, SeverityModel
Rules
    Margin, RuleConfig, Finding, Diagnosis, diagnose, VERDICTS
Errors
    DiagnosticsError, FeatureError, BaselineError, NoBaselineError,
    InsufficientDataError, SeverityModelError, RuleConfigError
"""

from diagnostics.baseline import (
    DEFAULT_GRID_HZ,
    Band,
    Baseline,
    GridPoint,
    Provenance,
    baseline_from_features,
    build_baseline,
)
from diagnostics.errors import (
    BaselineError,
    DiagnosticsError,
    FeatureError,
    InsufficientDataError,
    NoBaselineError,
    RuleConfigError,
    SeverityModelError,
)
from diagnostics.features import (
    RIPPLE_FEATURE,
    Features,
    features_from_extraction,
    features_from_ias,
)
from diagnostics.ripple import RippleMeasures, ripple_index, ripple_measures
from diagnostics.rules import VERDICTS, Diagnosis, Finding, Margin, RuleConfig, diagnose
from diagnostics.severity import DepthMap, SeverityCurve, SeverityModel, SeverityRelation

__all__ = [
    "DEFAULT_GRID_HZ",
    "RIPPLE_FEATURE",
    "VERDICTS",
    "Band",
    "Baseline",
    "BaselineError",
    "DepthMap",
    "Diagnosis",
    "DiagnosticsError",
    "FeatureError",
    "Features",
    "Finding",
    "GridPoint",
    "InsufficientDataError",
    "Margin",
    "NoBaselineError",
    "Provenance",
    "RippleMeasures",
    "RuleConfig",
    "RuleConfigError",
    "SeverityCurve",
    "SeverityModel",
    "SeverityModelError",
    "SeverityRelation",
    "baseline_from_features",
    "build_baseline",
    "diagnose",
    "features_from_extraction",
    "features_from_ias",
    "ripple_index",
    "ripple_measures",
]
