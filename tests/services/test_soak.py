"""Soak: two 50 Hz streams (surface and downhole) replayed through the router, the twin,
the alert node and the recorder. Nothing is lost without being counted, resident memory
does not grow, and the end-to-end latency (surface sample in, its estimate out, both as the
recorder received them) stays what it was at the start. Only health (1 Hz) goes to the
test itself, so the box carries the services and nothing else of size.

The default run replays ``TWIN_SOAK_S`` s of data (60 unless set) at ``TWIN_SOAK_RATE``x
(3 unless set: below what the twin sustains on a loaded two-core CI box, about 500
samples/s, its filter taking 0.5-2 ms a sample). The full hour at 20x (``TWIN_SOAK_RATE``
overrides) is ``pytest -m slow tests/services/test_soak.py``; where the twin cannot keep
up with 2000 samples/s its queue and latency grow and the test says so (on a two-core box
it passes at 10x, and at 20x with 15-30 % to spare, which a slow spell of the machine can
take away).
Measured figures, the cores each process used among them, are printed (``-s``). A
surface sample either gives an estimate or is counted by the filter (``stale_surface``:
behind the filter's time by more than the reorder window, which happens when the two
streams arrive skewed under load).
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from replay.mcaplog import read_log
from replay.topics import key
from twin.generator import GenerateSettings, generate

MEMORY_GROWTH_LIMIT_MB = 50.0
P99_GROWTH_LIMIT = 2.0  # last 10 % p99 latency vs first 10 %, with a floor below
P99_FLOOR_S = 0.05


def rss_mb(pid: int) -> float:
    """Resident memory of a service with its child processes (the twin's smoother)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            own = int(line.split()[1]) / 1024
            break
    else:
        raise AssertionError(f"no VmRSS for pid {pid}")
    return own + sum(rss_mb(c) for c in _children(pid))


def _own_cpu_s(pid: int) -> float:
    """CPU time (user + system) of a process so far, its children left out."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """CPU time of a process with its child processes so far."""
    return _own_cpu_s(pid) + sum(cpu_s(c) for c in _children(pid))


def cpu_by_process() -> dict[str, float]:
    """CPU time of this test (the listener) and of each ``twin`` command it started
    (router, run, alerts, record, replay), children included."""
    me = os.getpid()
    out = {"listener": _own_cpu_s(me)}
    for c in _children(me):
        argv = Path(f"/proc/{c}/cmdline").read_bytes().split(b"\0")
        if len(argv) > 3 and argv[1:3] == [b"-m", b"twin"]:
            out[argv[3].decode()] = cpu_s(c)
    return out


def _children(pid: int) -> list[int]:
    return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def counts_of(text: str, head: str) -> dict[str, int]:
    """``recorded 12 messages (alert 1, surface 11)`` -> {alert: 1, surface: 11}."""
    m = re.search(rf"{head} \d+ messages \(([^)]*)\)", text)
    assert m, text
    return {k: int(v) for k, v in (item.split() for item in m.group(1).split(", ") if item)}


def lost_of(text: str) -> dict[str, int]:
    m = re.search(r"^lost \d+ \([^)]*\)(?:: (.*))?$", text, re.M)
    assert m, text
    return {k: int(v) for k, v in (i.split() for i in (m.group(1) or "").split(", ") if i)}


def latencies_s(out: Path) -> np.ndarray:
    """End-to-end latency of each estimate in arrival order: its surface sample's receipt
    at the recorder to its own (the recorder writes the receive time as publish time and
    the message's stamp as log time); stale estimates, stamped later, are left out."""
    messages = [m for f in sorted(out.glob("*.mcap")) for m in read_log(f).messages]
    surface_at = {m.log_time_ns: m.publish_time_ns for m in messages if m.topic == "surface"}
    return 1e-9 * np.array(
        [
            m.publish_time_ns - surface_at[m.log_time_ns]
            for m in messages
            if m.topic == "bit_state"
            and m.log_time_ns in surface_at
            and not json.loads(m.data).get("stale")
        ]
    )


def soak(fleet, endpoint: str, tmp_path: Path, duration_s: float, rate: str) -> None:  # type: ignore[no-untyped-def]
    rig = "soak"
    log = tmp_path / "soak.mcap"
    generate(
        GenerateSettings(
            "field", duration_s=duration_s, seed=11, surface_hz=50.0, downhole_hz=50.0
        ),
        log,
    )
    twin = fleet.twin(rig, endpoint, "--queue-size", "1000000")
    alerts = fleet.alerts(rig, endpoint)
    rec = fleet.record(rig, endpoint, tmp_path / "rec")
    services = {"twin": twin, "alerts": alerts, "record": rec}
    # the listener takes health only (1 Hz): latency comes from the recording
    lst = fleet.listen(
        endpoint, {n: key(rig, "health", service=n) for n in ("twin", "alerts", "recorder")}
    )
    replay = fleet.replay(log, rig, endpoint, rate)

    def estimating() -> bool:
        return fleet.counters(lst.last_json("twin")).get("estimates", 0) > 0

    lst.wait("the first estimate", estimating, 30)
    first_s = time.monotonic()
    rss0 = {n: rss_mb(s.proc.pid) for n, s in services.items()}
    cpu0 = cpu_by_process()
    cpu1 = dict(cpu0)
    rss_max = dict(rss0)
    while replay.proc.poll() is None:
        for n, s in services.items():
            rss_max[n] = max(rss_max[n], rss_mb(s.proc.pid))
        cpu1.update(cpu_by_process())  # the replay's last figure before it exits
        time.sleep(0.5)
    assert replay.proc.returncode == 0, replay.output
    published = counts_of(replay.output, "published")

    def twin_done() -> bool:
        c = fleet.counters(lst.last_json("twin"))
        return c.get("received_surface", 0) + c.get("missed_surface", 0) >= published[
            "surface"
        ] and (c.get("queue_len", 1) == 0)

    lst.wait("the twin to take every surface sample", twin_done, 60 + duration_s / 10)
    twin_s = time.monotonic() - first_s
    health = [g.json() for g in lst.items("twin") if g.recv_s > first_s]
    rss1 = {n: rss_mb(s.proc.pid) for n, s in services.items()}
    cpu1.update(cpu_by_process())
    cores = {n: round((cpu1[n] - cpu0.get(n, 0.0)) / twin_s, 2) for n in cpu1}
    backlog = fleet.counters(lst.last_json("recorder")).get("queue_len")  # recorder, as rss1
    for n in ("twin", "alerts"):
        assert services[n].stop() == 0, services[n].output  # final health: published totals
    assert rec.stop() == 0, rec.output
    final = {n: lst.last_json(n) for n in ("twin", "alerts")}
    recorded, lost = counts_of(rec.output, "recorded"), lost_of(rec.output)

    lat = latencies_s(tmp_path / "rec")
    tenth = max(len(lat) // 10, 1)
    p99_first, p99_last = np.percentile(lat[:tenth], 99), np.percentile(lat[-tenth:], 99)
    # the twin's own processing time per sample (p99 over its last 2000), health by health
    proc = np.array([h["counters"]["processing_p99_us"] for h in health]) / 1e6
    htenth = max(len(proc) // 10, 1)
    proc_first, proc_last = proc[:htenth].max(), proc[-htenth:].max()
    growth = {n: rss1[n] - rss0[n] for n in services}
    print(
        f"soak {duration_s:.0f} s of data at {rate}x: published {published}; recorded {recorded}; "
        f"lost {lost}; twin {final['twin']['counters']}; RSS start {rss0} MB, end {rss1} MB, "
        f"max {rss_max} MB (recorder queue then {backlog}); end-to-end p99 first 10 % "
        f"{p99_first * 1e3:.1f} ms, last 10 % "
        f"{p99_last * 1e3:.1f} ms over {len(lat)} estimates; twin processing p99 first "
        f"{proc_first * 1e3:.2f} ms, last {proc_last * 1e3:.2f} ms; twin took {twin_s:.1f} s "
        f"({(published['surface'] + published['downhole']) / twin_s:.0f} samples/s) using "
        f"{cores} cores"
    )
    c_twin, c_alerts = final["twin"]["counters"], final["alerts"]["counters"]
    for t in ("surface", "downhole"):  # replay -> recorder: recorded + counted lost
        assert recorded.get(t, 0) + lost.get(t, 0) == published[t], (t, recorded, lost)
        assert lost.get(t, 0) == 0
        assert c_twin.get(f"received_{t}", 0) + c_twin.get(f"missed_{t}", 0) == published[t]
        assert c_alerts.get(f"missed_{t}", 0) == 0
    assert c_twin.get("dropped_queue_full", 0) == 0 and c_alerts.get("dropped", 0) == 0
    # twin -> recorder: every estimate it published was recorded or counted lost
    assert recorded["bit_state"] + lost.get("bit_state", 0) == c_twin["published_bit_state"]
    # the first samples start the filter; the others each give an estimate or are counted
    assert c_twin["estimates"] + c_twin.get("stale_surface", 0) >= published["surface"] - 5
    assert c_twin["estimates"] >= 0.9 * published["surface"]
    assert c_twin.get("errors", 0) == 0 and c_alerts.get("errors", 0) == 0
    assert max(growth.values()) < MEMORY_GROWTH_LIMIT_MB, growth
    assert p99_last <= max(P99_GROWTH_LIMIT * p99_first, P99_FLOOR_S), (p99_first, p99_last)
    assert proc_last <= max(P99_GROWTH_LIMIT * proc_first, P99_FLOOR_S), (proc_first, proc_last)


def test_soak_short(fleet, zenoh_router: str, tmp_path: Path) -> None:
    duration_s = float(os.environ.get("TWIN_SOAK_S", "60"))
    soak(fleet, zenoh_router, tmp_path, duration_s, os.environ.get("TWIN_SOAK_RATE", "3"))


@pytest.mark.slow
def test_soak_one_hour(fleet, zenoh_router: str, tmp_path: Path) -> None:
    soak(fleet, zenoh_router, tmp_path, 3600.0, os.environ.get("TWIN_SOAK_RATE", "20"))
