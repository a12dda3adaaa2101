"""Domain exceptions of the diagnostics package.

Every class carries a short machine-readable :attr:`code` (a class attribute)
that the service and the CLI may put in a problem response beside the message.
The input-error classes also derive from :class:`ValueError`.
"""


class DiagnosticsError(Exception):
    """Base class of every error the diagnostics raise on bad input."""

    code: str = "diagnostics-error"


class FeatureError(DiagnosticsError, ValueError):
    """A feature vector, or the IAS a feature is computed from, is unusable."""

    code = "bad-features"


class BaselineError(DiagnosticsError, ValueError):
    """A baseline is malformed (bad JSON, missing field, inconsistent band)."""

    code = "bad-baseline"


class NoBaselineError(DiagnosticsError, ValueError):
    """The baseline has no bands for the requested crankshaft speed."""

    code = "no-baseline"


class InsufficientDataError(DiagnosticsError, ValueError):
    """Too few normal recordings to build a band where one was asked for."""

    code = "insufficient-data"


class SeverityModelError(DiagnosticsError, ValueError):
    """A severity model (feature-to-severity tables) is malformed."""

    code = "bad-severity-model"


class RuleConfigError(DiagnosticsError, ValueError):
    """A rule configuration is invalid (negative margin, unknown feature, ...)."""

    code = "bad-rules"
