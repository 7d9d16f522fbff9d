"""Model diagnosis: compare a model with a log, show where it fails, find the missing
physical effect, add it and watch the error fall (``twin calibrate``, ``twin diagnose``,
``twin model add``)."""

from __future__ import annotations

from twin.errors import TwinError


class DiagnosisError(TwinError):
    """A log, window or fit request the diagnosis cannot serve; names what is wrong."""


__all__ = ["DiagnosisError"]
