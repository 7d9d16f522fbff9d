"""Data plane of the twin: message schemas and topics, validating codec, units at the edges,
MCAP logs, importers, and replay/recording over Zenoh. It knows no physics and imports
nothing from ``twin`` (``tests/test_layers.py`` holds it to that).

The contract (topics, fields, units, key expressions) is in ``replay.topics`` and the JSON
Schemas of ``schemas/``, the names of each measured signal (wire field, model channel,
simulator output) in ``replay.channels``; the manual's data-plane page
(``docs/data-plane.md``) documents it.
"""

from __future__ import annotations


class ReplayError(Exception):
    """Root of every error the data plane raises on purpose."""


class MessageError(ReplayError):
    """A message cannot be encoded: names the topic, the field and the value."""


class LogError(ReplayError):
    """An MCAP log cannot be read or written: names the file."""


class ImporterError(ReplayError):
    """An input file cannot be imported: names the file, the column and the value."""


class TransportError(ReplayError):
    """Zenoh cannot be configured or reached: names the endpoint."""


__all__ = ["ImporterError", "LogError", "MessageError", "ReplayError", "TransportError"]
