"""The service runtime against a real router on loopback: the liveliness token, the health
ticks, a bad message counted while the service goes on, a stop that drains within its
budget."""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh

from replay import codec
from replay.inbox import Inbox
from replay.service import Runtime, ServiceSettings, Worker
from replay.topics import SURFACE, alive_key, key
from replay.zenoh_io import ZenohSettings, open_session

RIG = "runtime"
SERVICE = "probe"


class Probe(Worker):
    """Decodes surface samples and counts them; ``step_s`` of work per sample."""

    def __init__(self, step_s: float = 0.0) -> None:
        self.inbox: Inbox[bytes] = Inbox()
        self.counters: Counter[str] = Counter()
        self.step_s = step_s
        self.closed = False
        self._decoder = codec.Decoder(clock_ns=None)

    def declare(self, rt: Runtime) -> None:
        rt.payload_subscriber(rt.key(SURFACE.name), lambda payload, _: self.inbox.put(payload))

    def work(self, wait: bool) -> int:
        items = self.inbox.take(wait)
        for payload in items:
            msg = self._decoder.decode(SURFACE.name, payload)
            if isinstance(msg, codec.Reject):
                self.counters[f"rejected_{msg.reason}"] += 1
            else:
                self.counters["processed"] += 1
            time.sleep(self.step_s)
        return len(items)

    def pending(self) -> int:
        return len(self.inbox)

    def health(self, status: str) -> dict[str, object]:
        return {
            "t_ns": time.time_ns(),
            "service": SERVICE,
            "status": status,
            "counters": dict(self.counters),
        }

    def close(self) -> None:
        self.closed = True


def surface(i: int) -> bytes:
    return codec.dumps(
        {
            "t_ns": 1_000_000_000 + i * 20_000_000,
            "rpm": 60.0,
            "torque_nm": 10.0,
            "wob_n": 30.0,
            "bit_depth_m": 100.0,
            "rop_m_h": 5.0,
        }
    )


@pytest.fixture
def client(zenoh_router: str) -> Iterator[zenoh.Session]:
    session = open_session(ZenohSettings("client", connect=(zenoh_router,)))
    yield session
    session.close()


class Running:
    """A runtime serving in a thread of its own, on a session of its own."""

    def __init__(self, endpoint: str, worker: Worker, settings: ServiceSettings) -> None:
        self.session = open_session(ZenohSettings("client", connect=(endpoint,)))
        self.said: list[str] = []
        self.rt = Runtime(self.session, settings, worker, say=self.said.append)
        self.stop = threading.Event()
        ready = threading.Event()
        self.thread = threading.Thread(target=lambda: self.rt.run(self.stop, ready.set))
        self.thread.start()
        assert ready.wait(10)

    def close(self, timeout_s: float = 20.0) -> float:
        """Stop; how long the stop took."""
        t0 = time.monotonic()
        self.stop.set()
        self.thread.join(timeout=timeout_s)
        assert not self.thread.is_alive()
        took = time.monotonic() - t0
        self.session.close()
        return took


def alive(session: zenoh.Session) -> list[str]:
    replies = session.liveliness().get(f"drill/{RIG}/alive/*", timeout=2.0)
    return [str(r.ok.key_expr) for r in replies if r.ok is not None]


def wait_until(pred: Any, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline
        time.sleep(0.05)


@pytest.fixture
def health(client: zenoh.Session) -> list[dict[str, Any]]:
    """The probe's health messages as they arrive."""
    got: list[dict[str, Any]] = []
    client.declare_subscriber(
        key(RIG, "health", service=SERVICE), lambda s: got.append(json.loads(s.payload.to_bytes()))
    )
    return got


def test_token_health_and_a_bad_message_while_running_then_gone(
    zenoh_router: str, client: zenoh.Session, health: list[dict[str, Any]]
) -> None:
    pub = client.declare_publisher(key(RIG, SURFACE.name))
    probe = Probe()
    svc = Running(zenoh_router, probe, ServiceSettings(RIG, SERVICE, health_every_s=0.2))
    try:
        wait_until(lambda: alive(client) == [alive_key(RIG, SERVICE)])  # via the router
        wait_until(lambda: len(health) >= 3)  # ticks every health_every_s
        wait_until(lambda: pub.matching_status.matching)
        pub.put(b"{not json")
        pub.put(surface(0))
        pub.put(surface(1))
        wait_until(lambda: probe.counters["processed"] == 2)
        wait_until(lambda: health[-1]["counters"].get("processed") == 2)
        last = health[-1]
        assert last["status"] == "ok" and last["service"] == SERVICE
        assert last["counters"]["rejected_malformed"] == 1, last
        assert last["counters"]["queue_len"] == 0 and "uptime_s" in last
        assert svc.thread.is_alive()
    finally:
        svc.close()
    assert probe.closed
    # the final report is put at the stop; it reaches the subscriber through the router
    wait_until(lambda: health[-1]["status"] == "finished")
    wait_until(lambda: alive(client) == [])


def test_a_stop_works_off_the_queue_within_its_budget_and_counts_the_rest(
    zenoh_router: str, health: list[dict[str, Any]]
) -> None:
    probe = Probe(step_s=0.001)
    settings = ServiceSettings(RIG, SERVICE, health_every_s=0.5, stop_drain_s=0.3)
    svc = Running(zenoh_router, probe, settings)
    n = 20_000  # 20 s of work, queued at once
    for i in range(n):
        probe.inbox.put(surface(i))
    took = svc.close()
    # the budget and the batches under way, with room for a busy machine: far less than the
    # 20 s of work queued
    assert 0.3 <= took < 0.3 + 3.0
    wait_until(lambda: health[-1]["status"] == "finished")  # delivered after the stop
    final = health[-1]
    left = final["counters"]["unprocessed_at_stop"]
    assert final["status"] == "finished" and left == svc.rt.unprocessed_at_stop > 0
    assert final["counters"]["processed"] + left == n
    assert any("not worked off" in s for s in svc.said)


def test_without_token_nor_health_nothing_is_declared_on_the_network(
    zenoh_router: str, client: zenoh.Session
) -> None:
    health: list[bytes] = []
    client.declare_subscriber(
        f"drill/{RIG}/health/*", lambda s: health.append(s.payload.to_bytes())
    )
    settings = ServiceSettings(RIG, SERVICE, health_every_s=None, token=False)
    svc = Running(zenoh_router, Probe(), settings)
    try:
        time.sleep(0.5)
        assert alive(client) == []
    finally:
        svc.close()
    time.sleep(0.3)
    assert health == []
