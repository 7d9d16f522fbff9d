"""Alerting node: stick-slip severity and formation changes from the twin's streams.

Every detector is a pure step ``(state, message) -> (state, alerts)`` on frozen states
(``twin.alerts.node.step``); the offline run (``twin.alerts.offline``) and the Zenoh service
(``twin.alerts.service``) feed it the same messages. The README ("Alerts") documents the alert
schema, the thresholds and the options.
"""

from __future__ import annotations

from twin.errors import TwinError


class AlertError(TwinError):
    """Root of every error the alert node raises on purpose."""
