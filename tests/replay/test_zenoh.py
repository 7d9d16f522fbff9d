"""Replay and recording over a real Zenoh router on loopback (real subprocesses)."""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from mcap.reader import make_reader

from replay.codec import Decoder, Message
from replay.mcaplog import Log, LogMessage, read_log
from replay.player import PACING_TICK_S
from replay.topics import rig_keys
from replay.zenoh_io import ZenohSettings, open_session
from twin.generator import GenerateSettings, generate

Service = Any  # tests/conftest.py's Service (conftest modules are not imported by name)


@pytest.fixture(scope="module")
def field_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "field.mcap"
    generate(GenerateSettings("field", duration_s=90.0, seed=7), path)
    return path


def _record(
    start: Callable[..., Service], rig: str, out: Path, endpoint: str, *extra: str
) -> Service:
    return start(
        "record",
        "--rig-id",
        rig,
        "--out",
        str(out),
        "--connect",
        endpoint,
        *extra,
        ready=f"recording drill/{rig}/",
    )


def _recorded(out: Path) -> list[Path]:
    return sorted(out.glob("*.mcap"))


def _wait_recorded(out: Path, want: dict[str, int], timeout_s: float = 20.0) -> None:
    """Wait until the (growing) recording holds at least ``want`` messages per topic."""
    deadline = time.monotonic() + timeout_s
    got: dict[str, int] = {}
    while time.monotonic() < deadline:
        got = {}
        for f in _recorded(out):
            for t, n in read_log(f).counts().items():
                got[t] = got.get(t, 0) + n
        if all(got.get(t, 0) >= n for t, n in want.items()):
            return
        time.sleep(0.2)
    raise AssertionError(f"recording holds {got}, want {want}")


def _by_topic(
    messages: list[LogMessage] | tuple[LogMessage, ...],
) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    for m in messages:
        out.setdefault(m.topic, []).append((m.log_time_ns, m.data))
    return out


def test_round_trip_is_lossless_and_faster_than_20x_real_time(
    field_log: Path,
    zenoh_router: str,
    start_service: Callable[..., Service],
    run_replay: Callable[..., str],
    tmp_path: Path,
) -> None:
    original = read_log(field_log)
    out = tmp_path / "rec"
    recorder = _record(start_service, "RT", out, zenoh_router)
    replay_out = run_replay(field_log, "RT", zenoh_router, "--rate", "max", "--with-truth")
    assert f"published {len(original.messages)} messages" in replay_out, replay_out
    _wait_recorded(out, original.counts())
    assert recorder.stop(signal.SIGTERM) == 0
    assert "lost 0 (" in recorder.output, recorder.output
    files = _recorded(out)
    assert len(files) == 1
    rec = read_log(files[0])
    assert rec.complete and not rec.damage
    # Same messages, same content, same order and times, per topic; plus the replay's end mark.
    want, got = _by_topic(original.messages), _by_topic(rec.messages)
    assert set(got) == set(want) | {"health"}
    for topic, msgs in want.items():
        assert got[topic] == msgs, f"{topic}: recorded messages differ"
    health = [json.loads(data) for _, data in got["health"]]
    finished = [h for h in health if h["service"] == "replay"][-1]
    assert finished["status"] == "finished"
    # every sample went out to a subscriber: none while cut off or to nobody
    sent = {f"published_{t}": n for t, n in original.counts().items()}
    assert finished["counters"] == {**sent, "router_outages": 0, "router_down_ms": 0}
    assert "of which 0 while no router or subscriber was reachable" in replay_out
    assert {h["service"] for h in health} == {"replay"}  # not the recorder's own reports
    assert rec.metadata == original.metadata, recorder.output + replay_out
    assert {t: rec.schemas[t] for t in want} == {t: original.schemas[t] for t in want}
    # Real-time factor measured on the receiving side: data span over receive span.
    data = [m for m in rec.messages if m.topic != "health"]
    log_span = (max(m.log_time_ns for m in data) - min(m.log_time_ns for m in data)) / 1e9
    recv_span = (max(m.publish_time_ns for m in data) - min(m.publish_time_ns for m in data)) / 1e9
    factor = log_span / recv_span
    print(
        f"\nround trip: {len(data)} messages, {log_span:.1f} s of log received in "
        f"{recv_span:.3f} s: {factor:.0f}x real time"
    )
    assert factor >= 20.0


def test_truncated_log_replays_what_it_holds(
    field_log: Path,
    zenoh_router: str,
    start_service: Callable[..., Service],
    run_replay: Callable[..., str],
    tmp_path: Path,
) -> None:
    data = field_log.read_bytes()
    with field_log.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 2
    last = summary.chunk_indexes[-1]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: last.chunk_start_offset + last.chunk_length // 2])
    held = read_log(cut)
    assert held.messages and not held.complete
    out = tmp_path / "rec"
    recorder = _record(start_service, "TR", out, zenoh_router)
    text = run_replay(cut, "TR", zenoh_router, "--rate", "max")
    assert "no footer" in text and "file ends inside this chunk" in text, text
    assert f"published {sum(n for t, n in held.counts().items() if t != 'truth')} " in text
    expected = {t: n for t, n in held.counts().items() if t != "truth"}
    _wait_recorded(out, expected)
    assert recorder.stop(signal.SIGINT) == 0
    rec = read_log(_recorded(out)[0])
    got = _by_topic(rec.messages)
    assert "truth" not in got  # not published without --with-truth
    for topic in expected:
        assert got[topic] == _by_topic(held.messages)[topic]


def _observe(endpoint: str, rig: str) -> tuple[zenoh.Session, list[tuple[float, str, int]]]:
    """A client in the test that notes (receive time, key, t_ns) of every sample."""
    session = open_session(ZenohSettings("client", connect=(endpoint,)))
    seen: list[tuple[float, str, int]] = []
    lock = threading.Lock()

    def note(sample: zenoh.Sample) -> None:
        t_ns = json.loads(sample.payload.to_bytes()).get("t_ns", -1)
        with lock:
            seen.append((time.monotonic(), str(sample.key_expr), t_ns))

    session.declare_subscriber(rig_keys(rig), note)
    return session, seen


def test_recorder_killed_loses_at_most_the_last_second(
    field_log: Path, zenoh_router: str, start_service: Callable[..., Service], tmp_path: Path
) -> None:
    original = read_log(field_log)
    observer, seen = _observe(zenoh_router, "KL")
    out = tmp_path / "rec"
    try:
        recorder = _record(start_service, "KL", out, zenoh_router)
        player = start_service(
            "replay",
            str(field_log),
            "--rig-id",
            "KL",
            "--connect",
            zenoh_router,
            "--rate",
            "1",
            "--start",
            "10",
            "--no-progress",
            "--wait-subscriber",
            "10",
        )
        player.wait_for("zenoh client")
        time.sleep(6.5)
        killed_at = time.monotonic()
        recorder.proc.send_signal(signal.SIGKILL)
        recorder.proc.wait(timeout=10)
        player.kill()
    finally:
        observer.close()
    before = [(k, t) for when, k, t in seen if when < killed_at]
    assert len(before) > 200
    files = _recorded(out)
    assert len(files) == 1
    log = read_log(files[0])  # a killed recorder leaves a readable file
    assert not log.complete
    want = _by_topic(original.messages)
    got = _by_topic(log.messages)
    for key_suffix, topic in (("surface", "surface"), ("downhole", "downhole")):
        last_seen = max(t for k, t in before if k.endswith("/" + key_suffix))
        recovered = got.get(topic, [])
        # What was recovered is intact and in order: a run of the original messages.
        start = want[topic].index(recovered[0])
        assert recovered == want[topic][start : start + len(recovered)]
        missing_s = (last_seen - recovered[-1][0]) / 1e9
        print(f"\n{topic}: recorder killed with {missing_s:.2f} s of received data unsaved")
        assert missing_s <= 1.2, f"{topic}: {missing_s:.2f} s of data lost"


def test_recording_rotates_files_and_closes_them_on_sigint(
    field_log: Path,
    zenoh_router: str,
    start_service: Callable[..., Service],
    run_replay: Callable[..., str],
    tmp_path: Path,
) -> None:
    original = read_log(field_log)
    out = tmp_path / "rec"
    recorder = _record(start_service, "RO", out, zenoh_router, "--rotate-s", "1")
    run_replay(field_log, "RO", zenoh_router, "--rate", "20", "--end", "40")
    window = [m for m in original.in_time_order() if m.topic != "truth"]
    first = original.in_time_order()[0].log_time_ns
    window = [m for m in window if m.log_time_ns <= first + 40e9]
    expected: dict[str, int] = {}
    for m in window:
        expected[m.topic] = expected.get(m.topic, 0) + 1
    _wait_recorded(out, expected)
    assert recorder.stop(signal.SIGINT) == 0
    files = _recorded(out)
    assert len(files) >= 2, recorder.output
    logs: list[Log] = [read_log(f) for f in files]
    assert all(lg.complete and not lg.damage for lg in logs)
    # Every file carries the rig and scenario the replay serves.
    assert all(lg.metadata == original.metadata for lg in logs), [
        (f.name, sorted(lg.metadata), lg.counts()) for f, lg in zip(files, logs, strict=True)
    ]
    merged = [m for lg in logs for m in lg.messages if m.topic != "health"]
    assert _by_topic(merged) == _by_topic(window)


def test_loop_replay_keeps_time_increasing(
    zenoh_router: str, start_service: Callable[..., Service], tmp_path: Path
) -> None:
    log = tmp_path / "short.mcap"
    generate(GenerateSettings("puc-lab", duration_s=2.0), log)
    one_pass = {t: n for t, n in read_log(log).counts().items() if t != "truth"}
    out = tmp_path / "rec"
    recorder = _record(start_service, "LP", out, zenoh_router)
    player = start_service(
        "replay",
        str(log),
        "--rig-id",
        "LP",
        "--connect",
        zenoh_router,
        "--rate",
        "4",
        "--loop",
        "--no-progress",
        "--wait-subscriber",
        "10",
    )
    _wait_recorded(out, {t: 2 * n + 1 for t, n in one_pass.items()})
    assert player.stop(signal.SIGINT) == 0
    assert "passes" in player.output
    assert recorder.stop(signal.SIGTERM) == 0
    assert "lost 0 (" in recorder.output, recorder.output
    rec = read_log(_recorded(out)[0])
    dec = Decoder(clock_ns=None)
    results = [dec.decode(m.topic, m.data) for m in rec.messages]
    assert all(isinstance(r, Message) for r in results), dec.counts()
    assert rec.counts()["surface"] > 2 * one_pass["surface"]


def test_recorder_joining_late_asks_for_the_metadata_it_missed(
    field_log: Path, zenoh_router: str, start_service: Callable[..., Service], tmp_path: Path
) -> None:
    original = read_log(field_log)
    player = start_service(
        "replay",
        str(field_log),
        "--rig-id",
        "LJ",
        "--connect",
        zenoh_router,
        "--rate",
        "5",
        "--no-progress",
        "--wait-subscriber",
        "0",
    )
    player.wait_for("zenoh client")
    time.sleep(1.0)  # the announcement ahead of the data is gone by now
    out = tmp_path / "rec"
    recorder = _record(start_service, "LJ", out, zenoh_router)
    _wait_recorded(out, {"surface": 3})
    assert recorder.stop(signal.SIGTERM) == 0
    player.kill()
    assert "lost" in recorder.output and "missed at start" in recorder.output
    (log,) = (read_log(f) for f in _recorded(out))
    assert log.metadata == original.metadata, recorder.output


def test_paced_replay_keeps_the_log_timing_and_sends_each_tick_in_one_burst(
    zenoh_router: str, run_replay: Callable[..., str], tmp_path: Path
) -> None:
    log = tmp_path / "paced.mcap"
    generate(GenerateSettings("field", duration_s=40.0, surface_hz=50.0, downhole_hz=50.0), log)
    rate = 10.0
    observer, seen = _observe(zenoh_router, "PC")
    try:
        run_replay(log, "PC", zenoh_router, "--rate", str(rate))
    finally:
        observer.close()
    data = sorted((when, t_ns) for when, k, t_ns in seen if k.endswith(("/surface", "/downhole")))
    counts = read_log(log).counts()
    assert len(data) == counts["surface"] + counts["downhole"]
    when = np.array([w for w, _ in data])
    due = np.array([t for _, t in data], dtype=float) / 1e9 / rate
    lateness = (when - when[0]) - (due - due[0])
    span_ratio = (when[-1] - when[0]) / (due[-1] - due[0])
    bursts = 1 + int(np.sum(np.diff(when) > 1e-3))
    print(
        f"\npaced at {rate:g}x: span ratio {span_ratio:.4f}, lateness min "
        f"{lateness.min() * 1e3:.2f} ms p50 {np.median(lateness) * 1e3:.2f} ms, "
        f"{bursts} bursts for {len(data)} samples"
    )
    # The observer sees each send time plus a delivery latency that a busy machine stretches
    # (a first sample held up 10 ms made every later one look early), so the schedule is
    # pinned by the least-delayed sample and the test reads the spread against it: half of
    # the samples within a tick of their due time, at the log's pace.
    assert np.median(lateness - lateness.min()) <= PACING_TICK_S + 2e-3
    assert abs(span_ratio - 1.0) < 0.02
    # one wake-up per tick, not per sample time (500 a second here against 200 ticks)
    assert bursts <= 1.5 * (when[-1] - when[0]) / PACING_TICK_S
