"""Domain exceptions of the diagnostics package.

Every exception carries a short machine-readable :attr:`~DiagnosticsError.code`
(the REST service maps it to the ``type`` of a 4xx problem body) and a message
that names what was wrong. The input-error classes also derive from
:class:`ValueError` so that plain library users can catch them as such.

Warnings a user acts on are :class:`DiagnosticsWarning` subclasses with a
``code`` of their own, issued with :func:`warnings.warn` and kept (message
and code) in the result they qualify, e.g. :attr:`diagnostics.rules.Diagnosis.warnings`.
"""

from __future__ import annotations


class DiagnosticsError(Exception):
    """Base class of every error the diagnostics raise on bad input."""

    #: Short machine-readable identifier of the error kind.
    code: str = "diagnostics-error"


class TraceFormatError(DiagnosticsError, ValueError):
    """The trace's format is unknown, or the file is not a valid file of its format."""

    code = "unknown-format"


class TraceNotFoundError(DiagnosticsError, FileNotFoundError):
    """The trace file does not exist or is not a regular file."""

    code = "trace-not-found"


class MissingSampleRateError(DiagnosticsError, ValueError):
    """Neither the file nor the caller gives the sample rate."""

    code = "missing-sample-rate"


class SampleRateConflictError(DiagnosticsError, ValueError):
    """The caller's sample rate disagrees with the one stored in the file."""

    code = "sample-rate-conflict"


class ChannelError(DiagnosticsError, ValueError):
    """The requested channel does not exist, or a multi-channel file needs a choice."""

    code = "unknown-channel"


class InvalidTraceError(DiagnosticsError, ValueError):
    """The trace is empty, too short, not 1-D, or holds NaN/inf samples."""

    code = "invalid-trace"


class SampleRateRangeError(InvalidTraceError):
    """A sample rate (from the file or the caller) outside what a recording can have."""

    code = "sample-rate-out-of-range"


class NoPulsesError(DiagnosticsError, ValueError):
    """Too few pulses were found in the trace to measure a speed."""

    code = "no-pulses"


class NotTurningError(NoPulsesError):
    """Pulses were found, but they are not those of a turning shaft (noise or mains hum)."""

    code = "not-turning"


class TraceTooLargeError(DiagnosticsError, ValueError):
    """A file claims (or would decompress to) far more data than the reader may allocate."""

    code = "trace-too-large"


class TruncatedTraceError(TraceFormatError):
    """A file holds fewer data than its own header says (a truncated file)."""

    code = "truncated-trace"


class SensorConfigError(DiagnosticsError, ValueError):
    """An unknown sensor preset or an invalid sensor parameter."""

    code = "invalid-sensor"


class CalibrationError(DiagnosticsError, ValueError):
    """A hole calibration is malformed or does not fit the sensor or recording."""

    code = "invalid-calibration"


class InvalidArgumentError(DiagnosticsError, ValueError):
    """A numerical argument (frequency, window, sample rate) is out of range."""

    code = "invalid-argument"


class RecordTooShortError(DiagnosticsError, ValueError):
    """The record is too short to resolve the requested spectral components."""

    code = "record-too-short"


class FeatureError(DiagnosticsError, ValueError):
    """A feature vector, or the IAS a feature is computed from, is unusable."""

    code = "bad-features"


class CycleReferenceError(FeatureError):
    """The cycle reference (a cylinder-1 TDC instant) lies outside the record's pulses."""

    code = "cycle-reference-outside-record"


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


class DiagnosticsWarning(UserWarning):
    """Base class of the warnings the diagnostics issue about a result they still return."""

    #: Short machine-readable identifier of the warning kind.
    code: str = "diagnostics-warning"


class ShortRecordWarning(DiagnosticsWarning):
    """The recording is shorter than the records behind the baseline's bands.

    Its components and indices carry more noise than the bands allow for, so a
    finding near its threshold may be noise (docs/diagnosis.md, "Record
    length"): record longer, or use a baseline built from records this short.
    """

    code = "short-record"
