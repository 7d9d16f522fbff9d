"""``twin alerts`` as a Zenoh service against a real router: replayed log in, alerts out,
liveliness, health, and bad input that does not stop it (real subprocesses, loopback);
its worker under a backlog (in process, a Zenoh peer of its own on loopback)."""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from replay import codec
from replay.zenoh_io import ZenohSettings, open_session
from twin.alerts.node import NodeConfig
from twin.alerts.service import AlertService
from twin.data import rig_path

Service = Any  # tests/conftest.py's Service


def test_service_alerts_on_a_replayed_log(
    zenoh_router: str,
    start_service: Callable[..., Service],
    make_log: Callable[..., Path],
    run_replay: Callable[..., str],
) -> None:
    log = make_log("aberdeen-onoff", 3, (("formation_change", {"t": 100.0, "mu_scale": 1.25}),))
    rig = "alertrig"
    session = open_session(ZenohSettings("client", connect=(zenoh_router,)))
    got: list[dict] = []
    health: list[dict] = []
    lock = threading.Lock()

    def on_alert(sample: zenoh.Sample) -> None:
        msg = codec.parse("alert", sample.payload.to_bytes())
        with lock:
            got.append(dict(msg.fields) if isinstance(msg, codec.Message) else {"bad": msg})

    def on_health(sample: zenoh.Sample) -> None:
        with lock:
            health.append(json.loads(sample.payload.to_bytes()))

    subs = [
        session.declare_subscriber(f"drill/{rig}/alerts", on_alert),
        session.declare_subscriber(f"drill/{rig}/health/alerts", on_health),
    ]
    try:
        svc = start_service(
            "alerts",
            "--rig-id",
            rig,
            "--connect",
            zenoh_router,
            "--rig",
            str(rig_path("aberdeen-lab")),
            ready="alerts service ready",
        )
        alive: list[str] = []
        deadline = time.monotonic() + 10  # the token reaches us through the router
        while not alive and time.monotonic() < deadline:
            replies = session.liveliness().get(f"drill/{rig}/alive/**", timeout=1.0)
            alive = [str(r.ok.key_expr) for r in replies if r.ok]
        assert alive == [f"drill/{rig}/alive/alerts"]
        # bad input first: the service must count it and go on
        pub = session.declare_publisher(f"drill/{rig}/downhole")
        for payload in (b"\xff\xfe", b"[1, 2]", b'{"t_ns": 1, "rpm": NaN}'):
            pub.put(payload)
        run_replay(log, rig, zenoh_router, "--rate", "20", timeout_s=90)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            with lock:
                states = [(a.get("kind"), a.get("state")) for a in got]
            if ("formation_change", "cleared") in states:
                break
            time.sleep(0.2)
        with lock:
            alerts = list(got)
        deadline = time.monotonic() + 5  # health comes every second: wait for a current one
        while time.monotonic() < deadline:
            with lock:
                last_health = health[-1] if health else {"counters": {}}
            if last_health["counters"].get("published_alert") == len(alerts):
                break
            time.sleep(0.2)
        assert all("bad" not in a for a in alerts), alerts
        states = [(a["kind"], a["state"]) for a in alerts]
        assert states[0] == ("stick_slip", "raised") and ("stick_slip", "cleared") in states
        assert ("formation_change", "raised") in states
        raised = [a for a in alerts if a["state"] == "raised"]
        t0 = 1_704_067_200_000_000_000
        ss_t = (raised[0]["t_ns"] - t0) / 1e9
        fc_t = (raised[1]["t_ns"] - t0) / 1e9
        assert 52.0 < ss_t < 56.0 and 100.0 < fc_t <= 110.0
        assert raised[1]["changed"][0] == "mu" and "mu_before" in raised[1]["metrics"]
        c = last_health["counters"]
        assert (
            c["rejected_malformed"] >= 2 and c["rejected_non_finite"] + c["rejected_malformed"] >= 3
        )
        assert c["published_alert"] == len(alerts) and last_health["status"] == "ok"
        assert svc.stop(signal.SIGTERM) == 0
        assert "alerts service stopped" in svc.output
        deadline = time.monotonic() + 5
        while alive and time.monotonic() < deadline:
            replies = session.liveliness().get(f"drill/{rig}/alive/**", timeout=1.0)
            alive = [str(r.ok.key_expr) for r in replies if r.ok]
        assert alive == []  # the token went with the service
    finally:
        for s in subs:
            s.undeclare()
        session.close()


def _surface_payloads(n: int) -> list[bytes]:
    t0 = 1_704_067_200_000_000_000
    return [
        codec.dumps(
            {
                "t_ns": t0 + i * 20_000_000,
                "rpm": 60.0,
                "torque_nm": 10.0,
                "wob_n": 30.0,
                "bit_depth_m": 100.0,
                "rop_m_h": 5.0,
            },
        )
        for i in range(n)
    ]


def test_a_backlog_holds_off_neither_health_nor_a_stop() -> None:
    """The worker takes the queue a batch at a time: health goes out while a backlog is
    worked off, and a stop works off what is queued for a bounded time, counting the rest."""
    payloads = _surface_payloads(200_000)  # several seconds of work for the node
    session = open_session(ZenohSettings("peer", listen=("tcp/127.0.0.1:0",)))
    health: list[dict] = []
    sub = session.declare_subscriber(
        "drill/backlog/health/alerts", lambda s: health.append(json.loads(s.payload.to_bytes()))
    )
    said: list[str] = []
    svc = AlertService(
        session,
        "backlog",
        NodeConfig(),
        say=said.append,
        queue_size=len(payloads),
        stop_drain_s=0.2,
    )
    for p in payloads:
        svc.enqueue("surface", p)
    stop = threading.Event()
    worker = threading.Thread(target=lambda: svc.run(stop))
    try:
        worker.start()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            busy = [h for h in health if h["counters"].get("queue_len", 0) > 0]
            if len(busy) >= 2:
                break
            time.sleep(0.05)
        assert len(busy) >= 2, health  # health every second, the backlog still there
        t_stop = time.monotonic()
        stop.set()
        worker.join(timeout=10)
        assert not worker.is_alive()
        # the drain budget and a batch, with room for a busy machine: far less than the
        # backlog left (it is not worked off, below)
        assert time.monotonic() - t_stop < 0.2 + 4.0
        # the final report goes out at the stop; its delivery to the subscriber comes after
        deadline = time.monotonic() + 5
        while not [h for h in health if h["status"] == "finished"]:
            assert time.monotonic() < deadline, health[-3:]
            time.sleep(0.05)
        (final,) = [h for h in health if h["status"] == "finished"]
        c = final["counters"]
        assert c["unprocessed_at_stop"] > 0 and c["queue_len"] == c["unprocessed_at_stop"]
        assert c["received"] + c["unprocessed_at_stop"] == len(payloads)
        assert any("not worked off" in s for s in said)
    finally:
        stop.set()
        if worker.is_alive():
            worker.join(timeout=10)
        sub.undeclare()
        session.close()
