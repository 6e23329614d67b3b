"""Errors the runtime raises on untrusted input (artifacts, expressions)."""


class ArtifactError(ValueError):
    """An artifact file is missing, truncated, corrupt, tampered, foreign or unverified."""


class ExpressionError(ValueError):
    """An expression string is outside the safe expression language or cannot be evaluated."""


class MeasurementError(ValueError):
    """A control law refused one sample (a measurement field, the time, the scheduling region,
    or a non-finite result of its own arithmetic); the law's internal state is unchanged."""
