"""Alerting node: stick-slip severity and formation changes from the twin's streams.

Every detector is a pure step ``(state, message) -> (state, alerts)`` on frozen states
(``twin.alerts.node.step``); the offline run (``twin.alerts.offline``) and the Zenoh service
(``twin.alerts.service``) feed it the same messages. The README ("Alerts") documents the alert
schema, the thresholds and the options.
"""

from __future__ import annotations

from typing import Any, TypeVar

from twin.errors import TwinError

T = TypeVar("T")


class AlertError(TwinError):
    """Root of every error the alert node raises on purpose."""


def evolve(obj: T, **changes: Any) -> T:
    """A copy of a frozen dataclass instance with ``changes``: ``dataclasses.replace``
    without its per-call field introspection (the node steps once per sample), and without
    ``__post_init__`` (states carry no checks)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(changes)
    return new
