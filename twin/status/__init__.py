"""A rig's services as seen on the Zenoh network (``twin status``, ``twin up``): the observer
collects (``observer``), the view renders it as text or JSON (``view``)."""

from __future__ import annotations

from twin.status.observer import Observer, RigStatus, ServiceStatus, observe
from twin.status.view import alert_text, filter_text, rate_text, table, to_json

__all__ = [
    "Observer",
    "RigStatus",
    "ServiceStatus",
    "alert_text",
    "filter_text",
    "observe",
    "rate_text",
    "table",
    "to_json",
]
