"""Bad input on every subscribed topic (hypothesis): the twin, the alert node and the recorder
keep running, their state stays finite and every reject is counted with its reason.

Most examples run in-process against the service objects on an isolated Zenoh session
(fast, many examples); one test sends a drawn batch through a real router to the three
services as subprocesses."""

from __future__ import annotations

import json
import math
import re
import threading
import time
from collections import Counter
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from replay import codec
from replay.mcaplog import read_log
from replay.recorder import Recorder, RecordSettings
from replay.topics import encode_seq, key
from replay.zenoh_io import ZenohSettings, open_session
from twin.alerts.node import NodeConfig
from twin.alerts.service import AlertService
from twin.data import model_path, rig_path
from twin.estimate.config import FilterConfig
from twin.generator import GenerateSettings, generate
from twin.rig import load_rig
from twin.services.twin_service import TwinService

HUGE_BYTES = 2_000_000
DEEP = 100_000
FUTURE_NS = 10**9 * 10**6  # a million seconds ahead of the sender's clock
KINDS = (
    "valid",
    "bytes",
    "not_json",
    "wrong_schema",
    "wrong_type",
    "non_finite",
    "out_of_range",
    "duplicate",
    "backwards",
    "future",
    "huge",
    "deep",
    "extreme",
)
# the reason each kind must be rejected with (None: accepted, or depends on the bytes)
EXPECTED = {
    "not_json": codec.MALFORMED,
    "wrong_schema": codec.SCHEMA,
    "wrong_type": codec.SCHEMA,
    "non_finite": codec.NON_FINITE,
    "out_of_range": codec.IMPOSSIBLE,
    "duplicate": codec.DUPLICATE,
    "backwards": codec.BACKWARDS,
    "future": codec.FUTURE,
    "huge": codec.SCHEMA,
    "deep": codec.MALFORMED,
}
RANGE_FIELD = {"surface": "rpm", "downhole": "rpm", "bit_state": "bit_rpm"}


@pytest.fixture(scope="module")
def streams(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict[str, Any]]]:
    """Valid messages per input topic: a field log's surface and downhole samples, and
    bit_state estimates on the surface times."""
    path = tmp_path_factory.mktemp("fuzz") / "field.mcap"
    generate(GenerateSettings("field", duration_s=30.0, seed=2, surface_hz=50.0), path)
    log = read_log(path)
    out: dict[str, list[dict[str, Any]]] = {"surface": [], "downhole": []}
    for m in log.messages:
        if m.topic in out:
            out[m.topic].append(json.loads(m.data))
    out["bit_state"] = [
        {
            "t_ns": s["t_ns"],
            "bit_rpm": s["rpm"],
            "bit_rpm_std": 3.0,
            "tob_nm": 1500.0,
            "tob_nm_std": 200.0,
            "mode": "fused",
            "innovation": {"nis": 1.0, "dof": 2},
        }
        for s in out["surface"]
    ]
    return out


class Feed:
    """Turns drawn (topic, kind) items into payloads against the valid streams, in order."""

    def __init__(self, streams: dict[str, list[dict[str, Any]]]) -> None:
        self.streams = streams
        self.cursor: Counter[str] = Counter()
        self.last: dict[str, dict[str, Any]] = {}

    def payload(self, topic: str, kind: str, data: st.DataObject) -> bytes:
        if kind == "bytes":
            return data.draw(st.binary(max_size=300))
        if kind == "not_json":
            return b"{" + data.draw(st.text(max_size=50)).encode() + b"]"
        if kind in ("duplicate", "backwards") and topic in self.last:
            base = dict(self.last[topic])
            if kind == "backwards":
                base["t_ns"] -= data.draw(st.integers(1, 10**10))
            return json.dumps(base).encode()
        msg = self._next(topic)
        if kind in ("duplicate", "backwards"):  # nothing accepted yet: send it as valid
            self.last[topic] = msg
            return json.dumps(msg).encode()
        if kind == "valid":
            self.last[topic] = msg
        elif kind == "wrong_schema":
            msg.pop(data.draw(st.sampled_from(["t_ns", RANGE_FIELD[topic]])))
            msg["unknown_field"] = 1
        elif kind == "wrong_type":
            msg[RANGE_FIELD[topic]] = data.draw(st.sampled_from(["fast", None, [1.0], {}]))
        elif kind == "non_finite":
            msg[RANGE_FIELD[topic]] = data.draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        elif kind == "out_of_range":
            msg[RANGE_FIELD[topic]] = data.draw(st.sampled_from([1e6, -1e6, 1001.0]))
        elif kind == "future":
            msg["t_ns"] = time.time_ns() + FUTURE_NS
        elif kind == "huge":
            msg["padding"] = "x" * HUGE_BYTES
        elif kind == "deep":  # nested beyond any parser's depth, in a field or as a whole
            nest = b"[" * DEEP + b"]" * DEEP
            return data.draw(st.sampled_from([nest, b'{"t_ns": ' + nest + b"}"]))
        elif kind == "extreme":  # valid for the schema, physically wild: must stay finite
            msg[RANGE_FIELD[topic]] = data.draw(st.floats(-1000, 1000))
            self.last[topic] = msg
        return json.dumps(msg).encode()

    def _next(self, topic: str) -> dict[str, Any]:
        items = self.streams[topic]
        msg = dict(items[self.cursor[topic] % len(items)])
        # past the end of the log: carry on later in time
        msg["t_ns"] += (self.cursor[topic] // len(items)) * 10**11
        self.cursor[topic] += 1
        return msg


def items(topics: tuple[str, ...]) -> st.SearchStrategy[list[tuple[str, str]]]:
    # mostly valid samples (the stream goes on) with every kind of bad one mixed in
    kind = st.one_of(st.just("valid"), st.just("valid"), st.sampled_from(KINDS))
    return st.lists(st.tuples(st.sampled_from(topics), kind), min_size=1, max_size=40)


def isolated_session() -> zenoh.Session:
    """A peer of its own on loopback: samples it puts reach its own subscribers only."""
    return open_session(ZenohSettings("peer", listen=("tcp/127.0.0.1:0",)))


def assert_no_nan(obj: Any, path: str = "state") -> None:
    """No NaN anywhere in a (nested) dataclass state; +-inf only as 'never' time marks."""
    if isinstance(obj, float):
        assert not math.isnan(obj), path
    elif isinstance(obj, np.ndarray) and obj.dtype.kind == "f":
        assert not np.isnan(obj).any(), path
    elif is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            assert_no_nan(getattr(obj, f.name), f"{path}.{f.name}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            assert_no_nan(v, f"{path}[{i}]")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            assert_no_nan(v, f"{path}.{k}")


def missing_reasons(
    counts: dict[str, int], sent: list[tuple[str, str]], prefix: str
) -> dict[str, tuple[int, int]]:
    """Reason counters below the number of rejectable kinds sent: name -> (seen, sent)."""
    want: Counter[str] = Counter(
        f"{prefix}{EXPECTED[k]}_{t}"
        for t, k in sent
        if k in EXPECTED and k not in ("duplicate", "backwards")
    )
    return {name: (counts.get(name, 0), n) for name, n in want.items() if counts.get(name, 0) < n}


def check_reasons(counts: dict[str, int], sent: list[tuple[str, str]], prefix: str) -> None:
    """Every rejectable kind sent shows up in its reason counter."""
    missing = missing_reasons(counts, sent, prefix)
    assert not missing, (missing, counts)


@pytest.fixture(scope="module")
def twin_service(streams: dict[str, list[dict[str, Any]]]) -> Any:
    session = isolated_session()
    svc = TwinService(
        session,
        "fuzz",
        load_rig(rig_path("field-5200m")),
        model_path("field-model1"),
        FilterConfig(),
        say=lambda _: None,
        sensors_from_replay=False,
    )
    svc.start()
    yield svc, Feed(streams)  # one feed: the streams go on from example to example
    c = svc.health()["counters"]
    # the fuzzing reached the filter: estimates of accepted samples came out
    assert c.get("published_bit_state", 0) > 0 and c.get("errors", 0) == 0, c
    print("twin fuzz counters:", c)
    svc.stop()
    session.close()


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(batch=items(("surface", "downhole")), data=st.data())
def test_twin_service_survives_bad_input(twin_service, batch, data) -> None:
    svc, feed = twin_service
    sent = []
    for i, (topic, kind) in enumerate(batch):
        svc.receive(topic, feed.payload(topic, kind, data), encode_seq(i))
        sent.append((topic, kind))
        svc.process_pending()
    health = svc.health()
    codec.encode("health", health)  # a valid health message: integer counters, finite
    c = health["counters"]
    assert c.get("errors", 0) == 0, health.get("message")
    for topic in ("surface", "downhole"):
        got = sum(
            n
            for k, n in c.items()
            if k.endswith(f"_{topic}") and (k.startswith("received_") or k.startswith("rejected_"))
        )
        assert got >= sum(t == topic for t, _ in sent)
    check_reasons(c, sent, "rejected_")
    last = svc.estimator.last
    if last is not None:
        assert all(
            math.isfinite(v) for v in (last.bit_rpm, last.bit_rpm_std, last.tob_nm, last.tob_nm_std)
        )
    assert_no_nan(svc.estimator.state)


@pytest.fixture(scope="module")
def alert_service(streams: dict[str, list[dict[str, Any]]]) -> Any:
    session = isolated_session()
    svc = AlertService(session, "fuzz", NodeConfig(bit_radius_m=0.1), say=lambda _: None)
    pub = session.declare_publisher(key("fuzz", "alert"))
    yield svc, pub, Feed(streams)
    pub.undeclare()
    session.close()


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(batch=items(("bit_state", "surface", "downhole")), data=st.data())
def test_alert_service_survives_bad_input(alert_service, batch, data) -> None:
    svc, pub, feed = alert_service
    before = svc.health("ok")["counters"].get("received", 0)
    for topic, kind in batch:
        svc.handle(topic, feed.payload(topic, kind, data), pub)
    health = svc.health("ok")
    codec.encode("health", health)
    c = health["counters"]
    assert c.get("errors", 0) == 0
    assert c["received"] - before == len(batch)
    check_reasons(c, batch, "rejected_")
    assert_no_nan(svc.state)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(batch=items(("bit_state", "surface", "downhole")), data=st.data())
def test_recorder_records_and_counts_bad_input(streams, tmp_path_factory, batch, data) -> None:
    session = isolated_session()
    out = tmp_path_factory.mktemp("rec")
    rec = Recorder(session, RecordSettings("fuzz", out, meta_timeout_s=0.5), say=lambda _: None)
    stop = threading.Event()
    ready = threading.Event()
    result: list[Any] = []
    worker = threading.Thread(target=lambda: result.append(rec.run(stop, ready=ready.set)))
    worker.start()
    try:
        assert ready.wait(10)
        time.sleep(0.1)  # the subscription takes effect on Zenoh's threads
        feed = Feed(streams)
        for i, (topic, kind) in enumerate(batch):
            session.put(
                key("fuzz", topic), feed.payload(topic, kind, data), attachment=encode_seq(i)
            )
        # local delivery runs on Zenoh's threads: give it a moment, then stop (which drains)
        time.sleep(0.3)
    finally:
        stop.set()
        worker.join(timeout=20)
        session.close()
    report = result[0]
    assert sum(report.received.values()) == len(batch)  # everything is recorded, bad or not
    refused = Counter(
        {f"{r}_{t}": n for t, rs in report.quarantined.items() for r, n in rs.items()}
    )
    # duplicates and steps back are the consumers' to judge: recorded as data
    judged = {k: v for k, v in EXPECTED.items() if k not in ("duplicate", "backwards")}
    want = Counter(f"{judged[k]}_{t}" for t, k in batch if k in judged)
    assert all(refused[name] >= n for name, n in want.items()), (refused, want)
    logs = [read_log(f) for f in out.glob("*.mcap")]
    data = sum(log.counts().get(t, 0) for log in logs for t in ("surface", "downhole", "bit_state"))
    quarantined = sum(len(log.quarantined) for log in logs)
    assert quarantined == sum(refused.values())
    assert data + quarantined == len(batch)


def test_services_alive_and_counting_after_a_drawn_batch_through_the_router(
    fleet, zenoh_router: str, streams, tmp_path: Path
) -> None:
    rig = "fuzz-live"
    twin = fleet.twin(rig, zenoh_router)
    alerts = fleet.alerts(rig, zenoh_router)
    rec = fleet.record(rig, zenoh_router, tmp_path / "rec")
    lst = fleet.listen(zenoh_router, fleet.keys(rig))
    # a service's health comes through the router after its subscriber declarations (one
    # link, in order): from then on the router routes the batch to it, first sample too
    lst.wait("health of the twin", lambda: bool(lst.items("twin")), 20)
    lst.wait("health of the alert node", lambda: bool(lst.items("alerts")), 20)
    sent: list[tuple[str, str]] = []

    @settings(max_examples=1, deadline=None, database=None)
    @given(batch=items(("surface", "downhole", "bit_state")), data=st.data())
    def draw(batch, data) -> None:  # one drawn batch, with every bad kind appended
        feed = Feed(streams)
        full = [*batch, *((t, k) for t in ("surface", "downhole", "bit_state") for k in KINDS)]
        # blocking, as the replay: a 2 MB sample behind the twin's estimates must not be
        # dropped by the router on a busy link (it would be counted missed, not rejected)
        pubs = {
            t: lst.session.declare_publisher(
                key(rig, t),
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
            )
            for t in ("surface", "downhole", "bit_state")
        }
        for i, (topic, kind) in enumerate(full):
            pubs[topic].put(feed.payload(topic, kind, data), attachment=encode_seq(i))
            sent.append((topic, kind))
            time.sleep(0.002)

    draw()

    def twin_counted() -> bool:
        c = fleet.counters(lst.last_json("twin"))
        n = sum(
            v for k, v in c.items() if re.match(r"(received|rejected_\w+)_(surface|downhole)$", k)
        )
        return n >= sum(t != "bit_state" for t, _ in sent)

    def alerts_counted() -> bool:
        # the node also receives the twin's estimates (on the bit_state key): its received
        # count alone can pass the batch before the batch is through
        c = fleet.counters(lst.last_json("alerts"))
        return c.get("received", 0) >= len(sent) and not missing_reasons(c, sent, "rejected_")

    lst.wait("the twin's count of every input", twin_counted, 20)
    lst.wait("the alert node's count of every input", alerts_counted, 20)
    c_twin = fleet.counters(lst.last_json("twin"))
    c_alerts = fleet.counters(lst.last_json("alerts"))
    check_reasons(c_twin, [s for s in sent if s[0] != "bit_state"], "rejected_")
    check_reasons(c_alerts, sent, "rejected_")
    # the appended kinds come after a valid sample: the stream checks catch them too
    for topic in ("surface", "downhole"):
        for reason in (codec.DUPLICATE, codec.BACKWARDS):
            assert c_twin.get(f"rejected_{reason}_{topic}", 0) >= 1, c_twin
            assert c_alerts.get(f"rejected_{reason}_{topic}", 0) >= 1, c_alerts
    assert c_twin.get("errors", 0) == 0 and c_alerts.get("errors", 0) == 0
    for svc in (twin, alerts, rec):
        assert svc.proc.poll() is None, svc.output
    assert rec.stop() == 0
    recorded = int(re.search(r"recorded (\d+) messages", rec.output).group(1))  # type: ignore[union-attr]
    assert recorded >= len(sent)
    assert "quarantined " in rec.output
    assert twin.stop() == 0 and alerts.stop() == 0
