"""Message schemas, topics and the validating decoder."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import schemas
from replay import MessageError, ReplayError, codec, topics
from replay.codec import Decoder, Message, Reject

T0 = 1_704_067_200_000_000_000  # 2024-01-01T00:00:00Z

SAMPLES = {
    "surface": {
        "t_ns": T0,
        "rpm": 120.0,
        "torque_nm": 15e3,
        "wob_n": 245e3,
        "bit_depth_m": 5200.0,
        "rop_m_h": 12.0,
    },
    "downhole": {"t_ns": T0, "rpm": 80.5, "torque_nm": 9.9e3, "wob_n": 240e3},
    "truth": {"t_ns": T0, "bit_rpm": 0.0, "tob_nm": 9.9e3, "stick": True, "effects": []},
    "bit_state": {
        "t_ns": T0,
        "bit_rpm": 100.0,
        "bit_rpm_std": 3.0,
        "tob_nm": 1e4,
        "tob_nm_std": 500.0,
        "mode": "fused",
        "innovation": {"nis": 1.2, "dof": 2},
    },
    "alert": {
        "t_ns": T0,
        "id": "a1",
        "kind": "stick_slip",
        "severity": "warning",
        "state": "raised",
        "message": "stick-slip severity 120 %",
        "metrics": {"ss_pct": 120.0},
    },
    "health": {"t_ns": T0, "service": "twin", "status": "ok", "counters": {"received": 10}},
}


def test_every_topic_has_a_schema_and_a_key() -> None:
    assert {t.schema_name for t in topics.TOPICS.values()} <= set(schemas.names())
    assert {t.schema_name for t in topics.TOPICS.values()} == set(SAMPLES)
    assert topics.key("R1", "bit_state") == "drill/R1/twin/bit_state"
    assert topics.key("R1", "alert") == "drill/R1/alerts"
    assert topics.key("R1", "health", service="twin") == "drill/R1/health/twin"
    assert topics.rig_keys("R1") == "drill/R1/**"
    for name in topics.TOPICS:
        k = topics.key("R1", name, service="svc")
        assert topics.topic_of_key("R1", k) == topics.TOPICS[name]
    assert topics.topic_of_key("R1", "drill/R2/surface") is None
    assert topics.topic_of_key("R1", "drill/R1/meta/rig") is None
    with pytest.raises(ReplayError, match="one key chunk"):
        topics.key("a/b", "surface")
    with pytest.raises(ReplayError, match="per service"):
        topics.key("R1", "health")


def test_seq_attachment_round_trip() -> None:
    assert topics.decode_seq(topics.encode_seq(12345)) == 12345
    assert topics.decode_seq(None) is None
    assert topics.decode_seq(b"abc") is None


@pytest.mark.parametrize("topic", sorted(topics.TOPICS))
def test_valid_messages_round_trip(topic: str) -> None:
    sample = SAMPLES[topics.TOPICS[topic].schema_name]
    data = codec.encode(topic, sample)
    msg = Decoder().decode(topic, data)
    assert isinstance(msg, Message)
    assert msg.t_ns == T0
    assert dict(msg.fields) == sample


def _bad(topic: str, **changes: object) -> bytes:
    fields = {**SAMPLES[topic], **changes}
    return json.dumps({k: v for k, v in fields.items() if v is not ...}).encode()


@pytest.mark.parametrize(
    ("topic", "data", "reason", "where"),
    [
        ("surface", b"{not json", codec.MALFORMED, "not JSON"),
        ("surface", b"\xff\xfe", codec.MALFORMED, "not JSON"),
        ("surface", b"[1, 2]", codec.MALFORMED, "JSON object"),
        ("nonsense", _bad("surface"), codec.UNKNOWN_TOPIC, "nonsense"),
        ("surface", _bad("surface", rpm=float("nan")), codec.NON_FINITE, "surface.rpm"),
        ("downhole", _bad("downhole", torque_nm=float("inf")), codec.NON_FINITE, "torque_nm"),
        ("surface", b'{"t_ns": 1, "rpm": 1e999}', codec.NON_FINITE, "surface.rpm"),
        ("surface", b'{"t_ns": 1, "rpm": NaN}', codec.NON_FINITE, "surface.rpm = nan"),
        ("surface", b"[" * 100_000 + b"]" * 100_000, codec.MALFORMED, "nested too deeply"),
        ("surface", b'{"rpm": ' + b"[" * 10**5 + b"]" * 10**5 + b"}", codec.MALFORMED, "deeply"),
        (
            "surface",
            _bad("surface", rpm=...),
            codec.SCHEMA,
            "surface: message must contain ['rpm']",
        ),
        ("surface", _bad("surface", rpm="120"), codec.SCHEMA, "surface.rpm"),
        ("surface", _bad("surface", extra=1), codec.SCHEMA, "extra"),
        ("surface", _bad("surface", t_ns=1.7e18), codec.SCHEMA, "surface.t_ns"),
        ("bit_state", _bad("bit_state", mode="guess"), codec.SCHEMA, "bit_state.mode = 'guess'"),
        ("surface", _bad("surface", wob_n=-1.0), codec.IMPOSSIBLE, "surface.wob_n = -1.0"),
        ("downhole", _bad("downhole", rpm=1000.5), codec.IMPOSSIBLE, "downhole.rpm"),
        ("surface", _bad("surface", rpm=-1200.0), codec.IMPOSSIBLE, "surface.rpm"),
        ("bit_state", _bad("bit_state", tob_nm_std=-2.0), codec.IMPOSSIBLE, "tob_nm_std"),
    ],
)
def test_rejects_are_named_and_counted(topic: str, data: bytes, reason: str, where: str) -> None:
    dec = Decoder()
    result = dec.decode(topic, data)
    assert isinstance(result, Reject)
    assert result.reason == reason
    assert where in result.detail
    assert dec.counts() == {topic: {reason: 1}}
    assert dec.rejected() == 1


def test_time_order_duplicates_and_future() -> None:
    now = T0 + 10**9
    dec = Decoder(max_future_s=60.0, clock_ns=lambda: now)
    surf = SAMPLES["surface"]

    def at(t_ns: int, topic: str = "surface", **extra: object) -> Message | Reject:
        base = SAMPLES[topic] if topic != "surface" else surf
        return dec.decode(topic, codec.encode(topic, {**base, **extra, "t_ns": t_ns}))

    assert isinstance(at(T0), Message)
    assert at(T0).reason == codec.DUPLICATE  # type: ignore[union-attr]
    assert at(T0 - 1).reason == codec.BACKWARDS  # type: ignore[union-attr]
    assert isinstance(at(T0 + 1), Message)
    assert at(now + 61 * 10**9).reason == codec.FUTURE  # type: ignore[union-attr]
    assert isinstance(at(now + 59 * 10**9), Message)
    # Streams are separate: another topic and another service have their own clocks.
    assert isinstance(at(T0, "downhole"), Message)
    assert isinstance(at(T0, "health", service="a"), Message)
    assert isinstance(at(T0, "health", service="b"), Message)
    assert at(T0, "health", service="b").reason == codec.DUPLICATE  # type: ignore[union-attr]
    assert dec.counts()["surface"] == {
        "accepted": 3,
        codec.DUPLICATE: 1,
        codec.BACKWARDS: 1,
        codec.FUTURE: 1,
    }
    text = codec.format_counts(dec.counts())
    assert "surface: 3 accepted, 3 rejected (backwards 1, duplicate 1, future 1)" in text


def test_decoder_without_clock_accepts_any_epoch() -> None:
    dec = Decoder(clock_ns=None)
    far = {**SAMPLES["surface"], "t_ns": 2**62}
    assert isinstance(dec.decode("surface", codec.encode("surface", far)), Message)


def test_encode_refuses_invalid_messages_naming_the_field() -> None:
    with pytest.raises(MessageError, match=r"surface\.wob_n = -5\.0"):
        codec.encode("surface", {**SAMPLES["surface"], "wob_n": -5.0})
    with pytest.raises(MessageError, match="non_finite"):
        codec.encode("downhole", {**SAMPLES["downhole"], "rpm": float("nan")})


@settings(max_examples=300, deadline=None)
@given(
    fields=st.dictionaries(
        st.text(max_size=5),
        st.recursive(
            st.one_of(
                st.none(), st.booleans(), st.floats(), st.integers(-(2**63), 2**63), st.text()
            ),
            lambda inner: (
                st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3)
            ),
            max_leaves=8,
        ),
    )
)
def test_dumps_writes_what_the_standard_encoder_does(fields: dict) -> None:  # type: ignore[type-arg]
    """Two routes: the fast encoder's payload parses to what the standard encoder's does,
    and both refuse a NaN or infinity anywhere (the fast one would write it as null)."""
    try:
        reference = json.dumps(fields, allow_nan=False)
    except ValueError:
        with pytest.raises(ValueError, match="JSON compliant"):
            codec.dumps(fields)
        return
    assert json.loads(codec.dumps(fields)) == json.loads(reference)


def test_dumps_takes_numpy_floats() -> None:
    assert json.loads(codec.dumps({"rpm": np.float64(1.5), "n": 3})) == {"rpm": 1.5, "n": 3}
    with pytest.raises(ValueError):
        codec.dumps({"innovation": {"nis": np.float64("inf")}})


@settings(max_examples=300, deadline=None)
@given(
    topic=st.sampled_from(sorted(SAMPLES)),
    data=st.one_of(
        st.binary(max_size=200),
        st.dictionaries(
            st.sampled_from(["t_ns", "rpm", "torque_nm", "wob_n", "mode", "x"]),
            st.one_of(st.none(), st.floats(), st.integers(), st.text(max_size=5)),
        ).map(lambda d: json.dumps(d).encode()),
    ),
)
def test_decoder_never_raises(topic: str, data: bytes) -> None:
    result = Decoder().decode(topic, data)
    assert isinstance(result, Message | Reject)
    if isinstance(result, Reject):
        assert result.reason in codec.REASONS
