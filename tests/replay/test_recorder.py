"""The recorder's quarantine: its time rule and bounds, and the readers keeping it apart."""

from __future__ import annotations

import base64
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from replay import codec
from replay.mcaplog import LogWriter, read_log, repair
from replay.player import ReplaySettings, replay_log
from replay.recorder import BEFORE_LOG, DEFAULT_MAX_BEFORE_S
from replay.topics import QUARANTINE, encode_seq, key
from replay.zenoh_io import ZenohSettings, open_session

T0_NS = 1_704_067_200 * 10**9


def _surface(t_ns: int) -> dict[str, Any]:
    return {
        "t_ns": t_ns,
        "rpm": 120.0,
        "torque_nm": 15e3,
        "wob_n": 245e3,
        "bit_depth_m": 5200.0,
        "rop_m_h": 12.0,
    }


def test_time_rule_and_its_bounds(
    zenoh_router: str, start_service: Callable[..., Any], tmp_path: Path
) -> None:
    recorder = start_service(
        "record",
        "--rig-id",
        "QR",
        "--out",
        str(tmp_path),
        "--connect",
        zenoh_router,
        ready="recording",
    )
    bound = int(DEFAULT_MAX_BEFORE_S * 1e9)
    now = time.time_ns()
    t = [
        T0_NS,  # the first: the file's reference
        T0_NS + 10**9,
        T0_NS + 10**9,  # duplicate: data
        T0_NS - bound + 10**9,  # within max_before_s: data
        T0_NS - bound - 10**9,  # beyond it: quarantine
        now + int(codec.DEFAULT_MAX_FUTURE_S * 1e9) - 10 * 10**9,  # within max_future_s: data
        now + int(codec.DEFAULT_MAX_FUTURE_S * 1e9) + 10 * 10**9,  # beyond it: quarantine
    ]
    payloads = [codec.encode("surface", _surface(x)) for x in t]
    session = open_session(ZenohSettings("client", connect=(zenoh_router,)))
    health: list[dict[str, Any]] = []
    session.declare_subscriber(
        key("QR", "health", service="recorder"),
        lambda s: health.append(json.loads(s.payload.to_bytes())),
    )

    def counted(n: int) -> bool:  # the recorder's health comes after its subscription
        return bool(health) and health[-1]["counters"].get("received_surface", 0) >= n

    try:
        _wait("the recorder's health", lambda: bool(health))
        for i, p in enumerate(payloads):
            session.put(key("QR", "surface"), p, attachment=encode_seq(i))
        _wait("every sample counted", lambda: counted(len(payloads)))
    finally:
        session.close()
    assert recorder.stop() == 0, recorder.output
    counters = health[-1]["counters"]
    assert counters["rejected_before_log_surface"] == counters["rejected_future_surface"] == 1
    assert "quarantined 2 (not on their data topic): surface before_log 1, future 1" in (
        recorder.output
    )
    (path,) = tmp_path.glob("*.mcap")
    log = read_log(path)
    assert [m.data for m in log.of_topic("surface")] == [payloads[i] for i in (0, 1, 2, 3, 5)]
    q = [json.loads(m.data) for m in log.quarantined]
    assert [(x["reason"], base64.b64decode(x["payload_b64"])) for x in q] == [
        (BEFORE_LOG, payloads[4]),
        (codec.FUTURE, payloads[6]),
    ]
    assert f"{DEFAULT_MAX_BEFORE_S + 1:.1f} s before the file's first surface" in q[0]["detail"]


def _wait(what: str, pred: Callable[[], bool], timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
        time.sleep(0.05)


def test_quarantine_is_kept_apart_by_the_readers_and_not_replayed(tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    refused = {"t_ns": 5, "key": "drill/R/surface", "topic": "surface", "reason": "malformed"}
    with LogWriter(path) as w:
        for i in range(3):
            w.write_fields("surface", _surface(T0_NS + i * 10**8))
        # stamped with the receive clock, years after the data
        q = {**refused, "detail": "not JSON", "payload_b64": base64.b64encode(b"{").decode()}
        w.write(QUARANTINE.name, time.time_ns(), codec.dumps(q))
    log = read_log(path)
    assert log.counts() == {"surface": 3} and len(log.quarantined) == 1
    assert all(m.topic == "surface" for m in log.in_time_order())
    assert not log.lost() and "1 samples the recorder refused (quarantine)" in log.report()
    repair(path, tmp_path / "fixed.mcap")
    fixed = read_log(tmp_path / "fixed.mcap")
    assert fixed.counts() == {"surface": 3} and len(fixed.quarantined) == 1
    session = open_session(ZenohSettings("peer", listen=("tcp/127.0.0.1:0",)))
    try:
        settings = ReplaySettings("R", rate=None, wait_subscriber_s=0.0, progress=False)
        report = replay_log(log, session, settings)
    finally:
        session.close()
    assert report.published == {"surface": 3} and not report.skipped
    assert report.log_span_s < 1.0
