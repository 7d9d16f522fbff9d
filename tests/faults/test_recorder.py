"""Faults of the recorder against a real router and a real ``twin record`` subprocess: a burst
of bad and implausibly stamped samples, a SIGKILL mid-recording, a full disk."""

from __future__ import annotations

import base64
import json
import math
import resource
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fastjsonschema
import pytest
import zenoh

import schemas
from replay import codec
from replay.mcaplog import read_log
from replay.recorder import BEFORE_LOG, DEFAULT_MAX_BEFORE_S
from replay.topics import QUARANTINE, encode_seq, key
from replay.zenoh_io import ZenohSettings, open_session

Service = Any  # tests/conftest.py's Service

RIG = "Q"
T0_NS = 1_704_067_200 * 10**9  # the generator's epoch: a replayed log is years old
STEP_NS = 10_000_000  # 100 Hz of data time
PACE_S = 0.01  # live pace of the source


def _fields(i: int) -> dict[str, Any]:
    return {
        "t_ns": T0_NS + i * STEP_NS,
        "rpm": 120.0,
        "torque_nm": 15e3,
        "wob_n": 245e3,
        "bit_depth_m": 5200.0,
        "rop_m_h": 12.0,
    }


def _surface(i: int) -> bytes:
    return codec.encode("surface", _fields(i))


class _Source:
    """A client publishing on the rig's surface key with per-key sequence numbers (as the
    replay does) and keeping the recorder's health reports."""

    def __init__(self, endpoint: str, rig: str) -> None:
        self.session = open_session(ZenohSettings("client", connect=(endpoint,)))
        self._pub = self.session.declare_publisher(
            key(rig, "surface"),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        self.sent: list[bytes] = []
        self.health: list[dict[str, Any]] = []
        self._sub = self.session.declare_subscriber(
            key(rig, "health", service="recorder"),
            lambda s: self.health.append(json.loads(s.payload.to_bytes())),
        )

    def put(self, payload: bytes) -> None:
        self._pub.put(payload, attachment=encode_seq(len(self.sent)))
        self.sent.append(payload)

    def counters(self) -> dict[str, int]:
        return dict(self.health[-1]["counters"]) if self.health else {}

    def wait(self, what: str, pred: Callable[[], bool], timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if pred():
                return
            time.sleep(0.05)
        raise AssertionError(f"no {what} within {timeout_s} s; last health {self.health[-1:]}")

    def pump(self, what: str, until: Callable[[], bool], timeout_s: float = 20.0) -> None:
        """Publish the next valid samples at the live pace until ``until`` holds."""
        deadline = time.monotonic() + timeout_s
        while not until():
            assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
            self.put(_surface(len(self.sent)))
            time.sleep(PACE_S)

    def close(self) -> None:
        self.session.close()


@dataclass(frozen=True)
class _Recording:
    recorder: Service
    src: _Source
    out: Path


@pytest.fixture
def recording(
    zenoh_router: str, start_service: Callable[..., Service], tmp_path: Path
) -> Iterator[_Recording]:
    """A ``twin record`` of rig RIG through a router and a source on its surface key."""
    out = tmp_path / "rec"
    recorder = start_service(
        "record", "--rig-id", RIG, "--out", str(out), "--connect", zenoh_router, ready="recording"
    )
    src = _Source(zenoh_router, RIG)
    try:
        # its health comes after its subscriber declarations on the one link: from then on
        # the router routes every sample to the recorder
        src.wait("health of the recorder", lambda: bool(src.health))
        yield _Recording(recorder, src, out)
    finally:
        src.close()


def _bad(i: int, last: dict[str, Any]) -> list[tuple[str | None, bytes]]:
    """One of each bad or odd sample after valid sample ``last`` (expected reason, payload;
    None: recorded as data, the consumers judge it)."""
    future = {**last, "t_ns": time.time_ns() + 10**6 * 10**9}  # a million seconds ahead
    early = {**last, "t_ns": T0_NS - 10 * int(DEFAULT_MAX_BEFORE_S * 1e9)}
    schema = {k: v for k, v in last.items() if k != "rpm"}
    return [
        (codec.MALFORMED, b'{"t_ns": ' + str(i).encode() + b", oops"),
        (codec.NON_FINITE, json.dumps({**last, "rpm": math.nan}).encode()),
        (codec.SCHEMA, json.dumps(schema).encode()),
        (codec.FUTURE, json.dumps(future).encode()),
        (BEFORE_LOG, json.dumps(early).encode()),
        (None, json.dumps(last).encode()),  # duplicate
        (None, json.dumps({**last, "t_ns": last["t_ns"] - STEP_NS // 2}).encode()),  # back
    ]


def test_burst_of_bad_and_future_samples_goes_to_quarantine(
    recording: _Recording, fault_row
) -> None:
    recorder, src, out = recording.recorder, recording.src, recording.out
    refused: list[tuple[str, bytes]] = []
    data: list[bytes] = []
    for i in range(300):
        src.put(payload := _surface(i))
        data.append(payload)
        if i % 10 == 9:
            for reason, bad in _bad(i, _fields(i)):
                src.put(bad)
                if reason is None:
                    data.append(bad)
                else:
                    refused.append((reason, bad))
    src.wait(
        "count of every sample", lambda: src.counters().get("received_surface") == len(src.sent)
    )
    counters, status = src.counters(), src.health[-1]["status"]
    assert recorder.stop(signal.SIGTERM) == 0, recorder.output

    by_reason = Counter(r for r, _ in refused)
    assert {k: v for k, v in counters.items() if k.startswith("rejected_")} == {
        f"rejected_{r}_surface": n for r, n in by_reason.items()
    }
    assert status == "ok"
    assert f"quarantined {len(refused)} (not on their data topic)" in recorder.output
    (path,) = out.glob("*.mcap")
    log = read_log(path)
    assert log.complete and not log.damage and not log.lost()
    assert [m.data for m in log.of_topic("surface")] == data  # every valid one, in order
    times = [m.log_time_ns for m in log.messages]
    span_s = (max(times) - min(times)) / 1e9
    assert span_s < 3.0
    check = fastjsonschema.compile(schemas.load(QUARANTINE.name))
    got = []
    for m in log.quarantined:
        q = json.loads(m.data)
        check(q)
        assert q["t_ns"] == m.log_time_ns and q["key"] == key(RIG, "surface")
        assert q["topic"] == "surface" and q["detail"]
        got.append((q["reason"], base64.b64decode(q["payload_b64"])))
    assert got == refused  # raw bytes exactly, in the order received
    fault_row(
        f"burst of {len(refused)} malformed, non-finite, wrong-schema, future and long-before "
        f"samples among {len(data)} recordable ones (incl. duplicates and steps back)",
        f"none: the surface topic holds the {len(log.of_topic('surface'))} recordable "
        f"samples (span {span_s:.2f} s), the quarantine channel all {len(log.quarantined)} "
        "refused ones as received",
        "recorder health and stop report: "
        + ", ".join(f"{r} {n}" for r, n in sorted(by_reason.items()))
        + f"; status {status}",
        "recorder running, exit 0 at SIGTERM; the file complete",
    )


def test_recorder_killed_mid_recording_loses_at_most_the_open_chunk(
    recording: _Recording, fault_row
) -> None:
    recorder, src = recording.recorder, recording.src
    # the stream goes on up to the kill: the recorder dies with a chunk open
    src.pump("300 samples counted", lambda: src.counters().get("received_surface", 0) >= 300)
    recorder.proc.send_signal(signal.SIGKILL)
    recorder.proc.wait(timeout=10)
    sent = len(src.sent)
    src.pump("samples after the kill", lambda: len(src.sent) >= sent + 50)
    (path,) = recording.out.glob("*.mcap")
    log = read_log(path)
    got = [m.data for m in log.of_topic("surface")]
    assert got == src.sent[: len(got)]  # an intact prefix of what was sent
    lost = sent - len(got)
    lost_s = lost * STEP_NS / 1e9
    assert len(got) > 0 and lost_s <= 3.0, (len(got), sent)  # a chunk is closed each second
    assert not log.complete
    fault_row(
        f"recorder SIGKILL after {sent} samples (100 Hz)",
        f"{lost} samples ({lost_s:.2f} s of data): the open chunk",
        f"read_log: {len(log.messages)} messages recovered, no footer, "
        f"{len(log.damage)} damaged parts",
        "the file readable up to its last closed chunk (repair completes it)",
    )


def test_full_disk_is_reported_counted_and_recording_resumes(
    recording: _Recording, fault_row
) -> None:
    recorder, src = recording.recorder, recording.src
    pid = recorder.proc.pid
    limit = resource.prlimit(pid, resource.RLIMIT_FSIZE)

    def status() -> str:
        return str(src.health[-1]["status"])

    src.pump("100 samples counted", lambda: src.counters().get("received_surface", 0) >= 100)
    # no file may grow any more (Python ignores SIGXFSZ: writes fail with EFBIG)
    resource.prlimit(pid, resource.RLIMIT_FSIZE, (0, limit[1]))
    src.pump("failed status", lambda: status() == "failed")
    failed = src.health[-1]
    resource.prlimit(pid, resource.RLIMIT_FSIZE, limit)  # room on the disk again
    src.pump("writing again", lambda: "writing again" in recorder.output)
    resumed_at = len(src.sent)
    src.pump("100 more samples", lambda: len(src.sent) >= resumed_at + 100)
    src.wait(
        "count of every sample", lambda: src.counters().get("received_surface") == len(src.sent)
    )
    after = src.health[-1]
    assert recorder.proc.poll() is None, recorder.output  # alive through it all
    code = recorder.stop(signal.SIGTERM)
    assert code == 1, recorder.output  # it could not write everything
    unwritten = after["counters"]["dropped_unwritten_surface"]
    assert failed["message"].startswith("not writing: ") and "File too large" in failed["message"]
    assert after["status"] == "degraded" and f"{unwritten} samples not written" in after["message"]
    assert "cannot write" in recorder.output and f"not written {unwritten}" in recorder.output
    files = sorted(recording.out.glob("*.mcap"))
    assert len(files) == 2, files
    logs = [read_log(f) for f in files]
    written = [m.data for log in logs for m in log.of_topic("surface")]
    # what is on disk is intact and in order; with what was counted unwritten it is all
    pos = {p: i for i, p in enumerate(src.sent)}
    assert [pos[p] for p in written] == sorted(pos[p] for p in written)
    assert len(written) + unwritten == len(src.sent)
    assert not logs[0].complete and logs[1].complete
    assert written[-1] == src.sent[-1]
    fault_row(
        "full disk for the recorder (RLIMIT_FSIZE 0: EFBIG) while 100 Hz flow, then room again",
        f"{unwritten} of {len(src.sent)} samples ({unwritten * STEP_NS / 1e9:.1f} s of data): "
        "the open chunk and what came until a new file could be written (tries every 5 s)",
        f"stderr 'cannot write'; health status {failed['status']} ('not writing: ...'), then "
        f"{after['status']} with dropped_unwritten_surface {unwritten}; exit code {code}",
        f"recorder alive, resumed in a new file ({len(logs[1].of_topic('surface'))} samples); "
        f"the first file readable without footer ({len(logs[0].of_topic('surface'))} samples)",
    )
