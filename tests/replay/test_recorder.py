"""The recorder's quarantine: its time rule and bounds, and the readers keeping it apart."""

from __future__ import annotations

import base64
import json
import threading
import time
from pathlib import Path
from typing import Any

from replay import codec
from replay.mcaplog import LogWriter, read_log, repair
from replay.player import ReplaySettings, replay_log
from replay.recorder import BEFORE_LOG, Recorder, RecordReport, RecordSettings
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


def _record(out: Path, payloads: list[bytes], **options: Any) -> tuple[RecordReport, dict]:
    """Record ``payloads`` put on the surface key of a peer session of its own; the report and
    the recorder's last health counters."""
    session = open_session(ZenohSettings("peer", listen=("tcp/127.0.0.1:0",)))
    rec_settings = RecordSettings("QR", out, meta_timeout_s=0.5, **options)
    rec = Recorder(session, rec_settings, say=lambda _: None)
    stop, ready = threading.Event(), threading.Event()
    result: list[RecordReport] = []
    worker = threading.Thread(target=lambda: result.append(rec.run(stop, ready=ready.set)))
    worker.start()
    try:
        assert ready.wait(10)
        time.sleep(0.1)  # the subscription takes effect on Zenoh's threads
        for i, p in enumerate(payloads):
            session.put(key("QR", "surface"), p, attachment=encode_seq(i))
        deadline = time.monotonic() + 10
        while rec.health("ok")["counters"].get("received_surface", 0) < len(payloads):
            assert time.monotonic() < deadline, "the recorder did not get every sample"
            time.sleep(0.02)
    finally:
        stop.set()
        worker.join(timeout=20)
        session.close()
    return result[0], rec.health("ok")["counters"]


def test_time_rule_and_its_bounds(tmp_path: Path) -> None:
    now = time.time_ns()
    t = [
        T0_NS,  # the first: the file's reference
        T0_NS + 10**9,
        T0_NS + 10**9,  # duplicate: data
        T0_NS - 99 * 10**9,  # within max_before_s: data
        T0_NS - 101 * 10**9,  # beyond it: quarantine
        now + 9 * 10**9,  # within max_future_s: data
        now + 11 * 10**9,  # beyond it: quarantine
    ]
    payloads = [codec.encode("surface", _surface(x)) for x in t]
    report, counters = _record(tmp_path, payloads, max_before_s=100.0, max_future_s=10.0)
    assert report.quarantined == {"surface": {BEFORE_LOG: 1, codec.FUTURE: 1}}
    assert counters["rejected_before_log_surface"] == counters["rejected_future_surface"] == 1
    assert "quarantined 2 (not on their data topic): surface before_log 1, future 1" in (
        report.text()
    )
    (path,) = tmp_path.glob("*.mcap")
    log = read_log(path)
    assert [m.data for m in log.of_topic("surface")] == [payloads[i] for i in (0, 1, 2, 3, 5)]
    q = [json.loads(m.data) for m in log.quarantined]
    assert [(x["reason"], base64.b64decode(x["payload_b64"])) for x in q] == [
        (BEFORE_LOG, payloads[4]),
        (codec.FUTURE, payloads[6]),
    ]
    assert "101.0 s before the file's first surface sample" in q[0]["detail"]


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
