"""Encoding and validating decoding of the data-plane messages (JSON, one schema per topic).

Every decoder validates and never raises on bad input: a message is either accepted as a
``Message`` or rejected as a ``Reject`` with one of the named reasons below, and counted.
Physical limits (WOB >= 0, |rpm| <= 1000, std >= 0, ...) live in the schemas as
``minimum``/``maximum``; a message breaking one is rejected as ``impossible``, any other
schema failure as ``schema``. Nothing is converted: a value in the wrong unit or type is
refused, not fixed.

Payloads are parsed by orjson, which takes strict JSON only (no NaN, no infinity, no number
beyond the float range), so what it returns needs no scan for non-finite values; a payload
it refuses is parsed again by the standard parser, which tells a non-finite value (named)
from a payload that is not JSON at all.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from types import MappingProxyType
from typing import Any

import fastjsonschema
import orjson

import schemas
from replay import MessageError
from replay.topics import TOPICS

# Reasons a message is rejected, in the order the checks run.
MALFORMED = "malformed"  # not UTF-8 / not JSON / not an object
UNKNOWN_TOPIC = "unknown_topic"
NON_FINITE = "non_finite"  # NaN or +-Inf anywhere
SCHEMA = "schema"  # missing field, wrong type, unknown field, bad enum
IMPOSSIBLE = "impossible"  # outside a physical limit of the schema
BACKWARDS = "backwards"  # t_ns before the last accepted sample of the stream
DUPLICATE = "duplicate"  # t_ns equal to the last accepted sample of the stream
FUTURE = "future"  # t_ns further ahead of the reference clock than allowed
REASONS = (MALFORMED, UNKNOWN_TOPIC, NON_FINITE, SCHEMA, IMPOSSIBLE, BACKWARDS, DUPLICATE, FUTURE)

_LIMIT_KEYWORDS = frozenset({"minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"})
DEFAULT_MAX_FUTURE_S = 300.0


@dataclass(frozen=True)
class Message:
    """An accepted message: topic, sample time (ns, source clock) and its fields (read-only)."""

    topic: str
    t_ns: int
    fields: Mapping[str, Any]

    def __getitem__(self, name: str) -> Any:
        return self.fields[name]

    def get(self, name: str, default: Any = None) -> Any:
        return self.fields.get(name, default)


@dataclass(frozen=True)
class Reject:
    """A refused message: topic, named reason (one of REASONS) and what was wrong."""

    topic: str
    reason: str
    detail: str


@cache
def _validator(topic: str) -> Callable[[Any], Any]:
    return fastjsonschema.compile(schemas.load(TOPICS[topic].schema_name))


def _non_finite_path(value: Any, path: str = "") -> str | None:
    if isinstance(value, float):
        return None if math.isfinite(value) else (path or "(value)")
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite_path(v, f"{path}.{k}" if path else str(k))
            if found:
                return found
    if isinstance(value, list):
        for i, v in enumerate(value):
            found = _non_finite_path(v, f"{path}[{i}]")
            if found:
                return found
    return None


def check_fields(topic: str, fields: Any, finite: bool = False) -> tuple[str, str] | None:
    """(reason, detail) of the first problem of a parsed message, or None when it is valid
    (``finite``: its floats are known finite, the scan for NaN and infinity is skipped)."""
    if topic not in TOPICS:
        return UNKNOWN_TOPIC, f"topic {topic!r} is not one of {', '.join(TOPICS)}"
    if not isinstance(fields, dict):
        return MALFORMED, f"a {topic} message must be a JSON object, got {type(fields).__name__}"
    try:
        bad = None if finite else _non_finite_path(fields)
    except RecursionError:
        return MALFORMED, f"{topic}: values nested too deeply"
    if bad:
        return NON_FINITE, f"{topic}.{bad} = {_lookup(fields, bad)!r}"
    try:
        _validator(topic)(fields)
    except fastjsonschema.JsonSchemaValueException as err:
        reason = IMPOSSIBLE if err.rule in _LIMIT_KEYWORDS else SCHEMA
        where = ".".join(str(p) for p in err.path[1:])
        text = err.message.removeprefix("data").removeprefix(f".{where}").strip()
        if not where:
            return reason, f"{topic}: message {text}"
        return reason, f"{topic}.{where} = {err.value!r}: {text}"
    if type(fields["t_ns"]) is not int:
        # JSON Schema counts 1.0 as an integer; a time stamp sent as a float lost precision.
        return SCHEMA, f"{topic}.t_ns = {fields['t_ns']!r}: must be an integer (ns)"
    return None


def _lookup(fields: dict[str, Any], path: str) -> Any:
    value: Any = fields
    for part in path.replace("[", ".").replace("]", "").split("."):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def dumps(fields: Mapping[str, Any]) -> bytes:
    """Compact JSON of already validated fields; ValueError for NaN or infinity.

    orjson writes NaN and infinity as ``null``, so a payload with a ``null`` in it (none of
    the topics has a null field), or with a type only the standard encoder takes (numpy
    scalars), is written again by the standard encoder, which refuses non-finite values.
    """
    try:
        out = orjson.dumps(fields)
        if b"null" not in out:
            return out
    except orjson.JSONEncodeError:
        pass
    return json.dumps(dict(fields), separators=(",", ":"), allow_nan=False).encode("utf-8")


def encode(topic: str, fields: Mapping[str, Any]) -> bytes:
    """Compact JSON of a valid message; raise MessageError naming the field otherwise."""
    problem = check_fields(topic, dict(fields))
    if problem:
        raise MessageError(f"cannot encode {topic} message ({problem[0]}): {problem[1]}")
    return dumps(fields)


def _parse_json(topic: str, data: bytes | str) -> tuple[Any, bool] | Reject:
    """The parsed payload and whether its floats are known finite, or why it is not JSON."""
    try:
        return orjson.loads(data), True
    except orjson.JSONDecodeError:
        pass
    try:
        return json.loads(data), False
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        return Reject(topic, MALFORMED, f"{topic}: not JSON: {err}")
    except RecursionError:
        return Reject(topic, MALFORMED, f"{topic}: not JSON: nested too deeply")


def _validated(topic: str, fields: Any, finite: bool = False) -> Message | Reject:
    problem = check_fields(topic, fields, finite)
    if problem:
        return Reject(topic, *problem)
    return Message(topic, fields["t_ns"], MappingProxyType(fields))


def parse(topic: str, data: bytes | str) -> Message | Reject:
    """Decode and validate one message without stream checks (time order, duplicates)."""
    parsed = _parse_json(topic, data)
    return parsed if isinstance(parsed, Reject) else _validated(topic, *parsed)


def future_reject(msg: Message, now_ns: int, max_future_ns: int) -> Reject | None:
    """The ``future`` reject of a message stamped more than ``max_future_ns`` after
    ``now_ns`` (the receiver's clock), else None."""
    ahead = msg.t_ns - now_ns
    if ahead <= max_future_ns:
        return None
    return Reject(msg.topic, FUTURE, f"{msg.topic}: t_ns {msg.t_ns} is {ahead / 1e9:.1f} s ahead")


class Decoder:
    """Validating decoder for the streams of one consumer, with counted rejects.

    A stream is a topic (per service for health). Within a stream sample times must
    increase; a time equal to the last accepted one is a ``duplicate``, an earlier one is
    ``backwards``. A time more than ``max_future_s`` ahead of ``clock_ns()`` is ``future``
    (``clock_ns=None`` switches that check off, e.g. for logs from another clock).
    """

    def __init__(
        self,
        *,
        max_future_s: float = DEFAULT_MAX_FUTURE_S,
        clock_ns: Callable[[], int] | None = time.time_ns,
    ) -> None:
        self._max_future_ns = int(max_future_s * 1e9)
        self._clock_ns = clock_ns
        self._last_ns: dict[tuple[str, str], int] = {}
        self._counts: dict[str, Counter[str]] = {}

    def decode(self, topic: str, data: bytes | str) -> Message | Reject:
        """Decode, validate and check one message of ``topic`` received as JSON."""
        parsed = _parse_json(topic, data)
        return self._count(parsed if isinstance(parsed, Reject) else self._checked(topic, *parsed))

    def accept(self, topic: str, fields: Any) -> Message | Reject:
        """Validate and check an already parsed message (importers, generators)."""
        return self._count(self._checked(topic, fields))

    def _checked(self, topic: str, fields: Any, finite: bool = False) -> Message | Reject:
        result = _validated(topic, fields, finite)
        return self._check_time(result) if isinstance(result, Message) else result

    def _count(self, result: Message | Reject) -> Message | Reject:
        self._counts.setdefault(result.topic, Counter())[
            "accepted" if isinstance(result, Message) else result.reason
        ] += 1
        return result

    def _check_time(self, msg: Message) -> Message | Reject:
        stream = (msg.topic, str(msg.get("service", "")))
        last = self._last_ns.get(stream)
        if last is not None and msg.t_ns == last:
            return Reject(msg.topic, DUPLICATE, f"{msg.topic}: t_ns {msg.t_ns} already delivered")
        if last is not None and msg.t_ns < last:
            return Reject(
                msg.topic,
                BACKWARDS,
                f"{msg.topic}: t_ns {msg.t_ns} is {(last - msg.t_ns) / 1e9:.6f} s before "
                f"the last accepted sample",
            )
        if self._clock_ns is not None:
            ahead = future_reject(msg, self._clock_ns(), self._max_future_ns)
            if ahead is not None:
                return ahead
        self._last_ns[stream] = msg.t_ns
        return msg

    def restart(self, topic: str, service: str = "") -> None:
        """Forget the last accepted time of a stream (its source's clock was reset)."""
        self._last_ns.pop((topic, service), None)

    def counts(self) -> dict[str, dict[str, int]]:
        """Per topic: accepted and each reject reason seen."""
        return {t: dict(c) for t, c in self._counts.items()}

    def rejected(self, topics: Iterable[str] | None = None) -> int:
        names = self._counts if topics is None else topics
        return sum(
            n for t in names for r, n in self._counts.get(t, Counter()).items() if r != "accepted"
        )


def format_counts(counts: Mapping[str, Mapping[str, int]]) -> str:
    """One line per topic: ``surface: 3000 accepted, 2 rejected (backwards 1, schema 1)``."""
    lines = []
    for topic, c in sorted(counts.items()):
        rejects = {r: n for r, n in c.items() if r != "accepted" and n}
        text = f"{topic}: {c.get('accepted', 0)} accepted"
        if rejects:
            detail = ", ".join(f"{r} {n}" for r, n in sorted(rejects.items()))
            text += f", {sum(rejects.values())} rejected ({detail})"
        lines.append(text)
    return "\n".join(lines)
