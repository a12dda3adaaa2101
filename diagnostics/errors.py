"""Domain exceptions of the diagnostics package."""


class DiagnosticsError(Exception):
    """Base class of every error the diagnostics raise on bad input."""
