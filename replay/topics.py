"""The data-plane contract in one place: topics, schema names, encodings, key expressions.

* An MCAP topic is the message name (``surface``, ``downhole``, ...); its schema is
  ``schemas/<name>.schema.json`` (schema encoding ``jsonschema``, message encoding ``json``).
* ``log_time`` of an MCAP message is its sample time ``t_ns`` (integer ns, source clock).
* Zenoh key expressions are ``drill/<rig-id>/<suffix>`` with the suffix of each topic below;
  health is published per service under ``drill/<rig-id>/health/<service>``.
* Replay attaches a per-key sequence number to every sample (Zenoh attachment, 8 bytes,
  unsigned little-endian, first sample 0); a recorder detects lost samples from its gaps.
* Rig and scenario descriptions travel as MCAP metadata records ``rig`` and ``scenario`` and,
  on Zenoh, as queryables on ``drill/<rig-id>/meta/<name>`` (YAML text); the scenario
  record is typed in ``replay.scenario`` (schema ``schemas/scenario.schema.json``).
* A recording also holds the ``quarantine`` topic: the samples the recorder refused (raw
  bytes, key, reason, receive time; ``replay.recorder``). It never travels on Zenoh.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

from replay import ReplayError

SCHEMA_VERSION = 1  # bumped with every incompatible change of a message schema
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
ZENOH_ENCODING = "application/json"
KEY_ROOT = "drill"
META_RIG = "rig"
META_SCENARIO = "scenario"
META_IMPORT = "import"
# An import record's clock entry for a file whose streams share one time axis (one
# acquisition): the downhole samples are on the surface clock.
IMPORT_CLOCK = "clock"
ONE_TIME_AXIS = "one time axis for every stream"
SEQ_ATTACHMENT = struct.Struct("<Q")

_RIG_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class Topic:
    """One message stream: MCAP topic and schema name, and its key suffix on Zenoh."""

    name: str
    key_suffix: str
    per_service: bool = False  # one key per publishing service (health)
    schema: str = ""  # schema name when it is another topic's (default: the topic name)

    @property
    def schema_name(self) -> str:
        return self.schema or self.name


SURFACE = Topic("surface", "surface")
DOWNHOLE = Topic("downhole", "downhole")
TRUTH = Topic("truth", "truth")
BIT_STATE = Topic("bit_state", "twin/bit_state")
BIT_STATE_SMOOTHED = Topic("bit_state_smoothed", "twin/bit_state_smoothed", schema="bit_state")
ALERT = Topic("alert", "alerts")
HEALTH = Topic("health", "health", per_service=True)

TOPICS: dict[str, Topic] = {
    t.name: t for t in (SURFACE, DOWNHOLE, TRUTH, BIT_STATE, BIT_STATE_SMOOTHED, ALERT, HEALTH)
}
# In recordings only (no key on Zenoh): what the recorder refused, kept apart from the data.
QUARANTINE = Topic("quarantine", "")
LOG_TOPICS: dict[str, Topic] = {**TOPICS, QUARANTINE.name: QUARANTINE}


def topic(name: str) -> Topic:
    try:
        return TOPICS[name]
    except KeyError:
        raise ReplayError(f"unknown topic {name!r} (known: {', '.join(TOPICS)})") from None


def check_rig_id(rig_id: str) -> str:
    """A rig id is one key chunk: letters, digits, '_', '-', '.'."""
    if not _RIG_ID.match(rig_id):
        raise ReplayError(f"rig id {rig_id!r} must be one key chunk of [A-Za-z0-9_.-]")
    return rig_id


def key(rig_id: str, topic_name: str, service: str | None = None) -> str:
    """Zenoh key expression of a topic, e.g. ``drill/R/twin/bit_state``."""
    t = topic(topic_name)
    base = f"{KEY_ROOT}/{check_rig_id(rig_id)}/{t.key_suffix}"
    if t.per_service:
        if not service:
            raise ReplayError(f"topic {t.name!r} is per service: a service name is needed")
        return f"{base}/{check_rig_id(service)}"
    return base


def rig_keys(rig_id: str) -> str:
    """Every key of a rig: ``drill/R/**``."""
    return f"{KEY_ROOT}/{check_rig_id(rig_id)}/**"


def alive_key(rig_id: str, service: str) -> str:
    """Liveliness token of a running service: ``drill/R/alive/<service>``."""
    return f"{KEY_ROOT}/{check_rig_id(rig_id)}/alive/{check_rig_id(service)}"


def meta_key(rig_id: str, name: str = "*") -> str:
    return f"{KEY_ROOT}/{check_rig_id(rig_id)}/meta/{name}"


def topic_of_key(rig_id: str, key_expr: str) -> Topic | None:
    """The topic a concrete key belongs to, or None for keys outside the contract."""
    prefix = f"{KEY_ROOT}/{rig_id}/"
    if not key_expr.startswith(prefix):
        return None
    rest = key_expr[len(prefix) :]
    for t in TOPICS.values():
        if rest == t.key_suffix and not t.per_service:
            return t
        if (
            t.per_service
            and rest.startswith(t.key_suffix + "/")
            and "/" not in rest[len(t.key_suffix) + 1 :]
        ):
            return t
    return None


def encode_seq(seq: int) -> bytes:
    return SEQ_ATTACHMENT.pack(seq)


def decode_seq(attachment: bytes | None) -> int | None:
    """Sequence number of a sample, or None when it carries none (or a foreign attachment)."""
    if attachment is None or len(attachment) != SEQ_ATTACHMENT.size:
        return None
    return int(SEQ_ATTACHMENT.unpack(attachment)[0])
