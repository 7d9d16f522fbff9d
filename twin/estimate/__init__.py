"""State estimation: a Kalman filter on the lumped string model fusing surface and downhole
streams, a fixed-lag smoother, filter health and the offline runner over MCAP logs."""

from __future__ import annotations

from twin.errors import TwinError


class EstimationError(TwinError):
    """The estimator was given something it cannot use (bad settings, missing channels)."""
