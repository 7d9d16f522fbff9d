"""Faults against real processes on loopback: router restart, downhole outage, slow consumer."""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

from replay.mcaplog import read_log
from replay.topics import key

RESUME_LIMIT_S = 10.0
JUMP_FACTOR = 2.0  # a step at a mode switch vs the measured bit speed's p99 step


def test_router_restart_mid_stream_services_reconnect_and_report_the_gap(
    fleet, closed_endpoint: str, outage_log: Path, tmp_path: Path
) -> None:
    rig, endpoint = "restart", closed_endpoint
    router = fleet.router(endpoint)
    twin = fleet.twin(rig, endpoint)
    alerts = fleet.alerts(rig, endpoint)
    rec = fleet.record(rig, endpoint, tmp_path / "rec")
    lst = fleet.listen(endpoint, fleet.keys(rig))
    replay = fleet.replay(outage_log, rig, endpoint, "2")

    lst.wait("bit_state flowing", lambda: len(lst.items("bit_state")) >= 150, 20)
    _, restart = fleet.restart_router(router, endpoint, 1.5)
    killed, restarted = restart.killed_s, restart.back_s

    def fresh_after_restart() -> list:  # type: ignore[type-arg]
        return [
            g for g in lst.items("bit_state") if g.recv_s > restarted and not g.json().get("stale")
        ]

    lst.wait(
        "fresh bit_state after the restart", lambda: bool(fresh_after_restart()), RESUME_LIMIT_S
    )
    resume_s = fresh_after_restart()[0].recv_s - restarted
    print(
        f"router restart: down {restarted - killed:.1f} s, data again {resume_s:.2f} s after "
        f"the restart ({resume_s + restarted - killed:.2f} s after the kill)"
    )
    assert replay.proc.wait(timeout=60) == 0, replay.output
    log_ended = time.monotonic()

    # the twin said it was stale during the gap and counts what it missed from the sequence
    twin.wait_for("no surface input for .* publishing stale estimates", 5)
    twin.wait_for("surface input back after", 5)
    lst.wait(
        "twin health with the gap",
        lambda: fleet.counters(lst.last_json("twin")).get("missed_surface", 0) > 0,
        5,
    )
    c_twin = fleet.counters(lst.last_json("twin"))
    assert c_twin["stale_episodes"] >= 1 and c_twin["stale_bit_state"] >= 1
    assert c_twin["gaps_surface"] >= 1

    # the alert node too, and it went on stepping after the restart
    lst.wait(
        "alerts health with the gap",
        lambda: fleet.counters(lst.last_json("alerts")).get("missed_surface", 0) > 0,
        5,
    )
    c_alerts = fleet.counters(lst.last_json("alerts"))
    assert c_alerts["received"] > c_alerts["missed_surface"] > 0

    # the recorder counts the gap, and the recording holds data on both sides of it
    assert rec.stop() == 0
    gaps = int(re.search(r"sequence gaps (\d+)", rec.output).group(1))  # type: ignore[union-attr]
    assert gaps > 0, rec.output
    files = sorted((tmp_path / "rec").glob("*.mcap"))
    surface = [m for f in files for m in read_log(f).messages if m.topic == "surface"]
    seqs = np.array([m.sequence for m in surface])
    jumps = np.diff(seqs)
    assert jumps.max() > 1 and (jumps > 0).all()
    missing_in_file = int(seqs[-1] - seqs[0] + 1 - len(seqs))
    assert 0 < missing_in_file <= gaps

    # after the log's end no input comes: stale estimates, flagged, with a growing spread
    # (those of this episode only, not the gap's)
    def stale() -> list[dict]:  # type: ignore[type-arg]
        items = lst.items("bit_state")
        return [g.json() for g in items if g.recv_s > log_ended and g.json().get("stale")]

    lst.wait("stale estimates after the end", lambda: len(stale()) >= 4, 10)
    tail = stale()[-4:]
    assert all(b["t_ns"] > a["t_ns"] for a, b in itertools.pairwise(tail))
    assert all(b["stale_s"] > a["stale_s"] for a, b in itertools.pairwise(tail))
    assert all(b["bit_rpm_std"] >= a["bit_rpm_std"] for a, b in itertools.pairwise(tail))
    assert tail[-1]["bit_rpm_std"] > fresh_after_restart()[-1].json()["bit_rpm_std"]
    assert lst.last_json("twin")["status"] == "degraded"
    assert resume_s < RESUME_LIMIT_S
    for svc in (twin, alerts):
        assert svc.proc.poll() is None, svc.output


def test_downhole_outage_switches_to_surface_only_and_back_without_a_jump(
    fleet, zenoh_router: str, outage_log: Path
) -> None:
    log = read_log(outage_log)
    downhole = [m for m in log.messages if m.topic == "downhole"]
    dh_t = np.array([m.log_time_ns for m in downhole])
    assert np.diff(dh_t).max() > 1.5e9, "the log must hold a downhole outage"
    dh_rpm = np.array([json.loads(m.data)["rpm"] for m in downhole])
    measured_step = float(np.percentile(np.abs(np.diff(dh_rpm)), 99))
    n_surface = log.counts()["surface"]

    rig = "outage"
    twin = fleet.twin(rig, zenoh_router)
    lst = fleet.listen(zenoh_router, fleet.keys(rig))
    replay = fleet.replay(outage_log, rig, zenoh_router, "4")
    assert replay.proc.wait(timeout=60) == 0, replay.output

    def fresh() -> list[dict]:  # type: ignore[type-arg]
        return [g.json() for g in lst.items("bit_state") if not g.json().get("stale")]

    def published() -> int:
        c = fleet.counters(lst.last_json("twin"))
        return c.get("published_bit_state", 0) - c.get("stale_bit_state", 0)

    lst.wait("the twin's estimate of every surface sample", lambda: published() >= n_surface, 40)
    lst.wait("the estimates", lambda: len(fresh()) >= n_surface, 5)
    est = sorted(fresh(), key=lambda m: m["t_ns"])
    modes = [m["mode"] for m in est]
    switches = [i for i in range(1, len(modes)) if modes[i] != modes[i - 1]]
    to_surface = [i for i in switches if modes[i] == "surface-only"]
    to_fused = [i for i in switches if modes[i] == "fused"]
    assert to_surface and to_fused and to_fused[-1] > to_surface[0], modes[:: len(modes) // 40]
    # the outage: surface-only while no downhole sample is fresh, fused again after it
    gap_start = dh_t[np.argmax(np.diff(dh_t))]
    inside = [m for m in est if gap_start + 0.7e9 < m["t_ns"] < gap_start + 1.4e9]
    assert inside and all(m["mode"] == "surface-only" for m in inside)
    rpm = np.array([m["bit_rpm"] for m in est])
    steps = np.abs(np.diff(rpm))
    at_switch = steps[np.array(switches) - 1]
    elsewhere = np.delete(steps, np.array(switches) - 1)
    print(
        f"{len(switches)} mode switches; largest bit_rpm step at a switch {at_switch.max():.2f} "
        f"rpm; elsewhere p99 {np.percentile(elsewhere, 99):.2f}, max {elsewhere.max():.2f}; "
        f"measured downhole p99 step {measured_step:.2f} rpm, range {np.ptp(dh_rpm):.0f} rpm"
    )
    # no jump: a switch moves the estimate no more than the bit itself moves in a step
    assert at_switch.max() <= JUMP_FACTOR * measured_step
    assert twin.proc.poll() is None and "Traceback" not in twin.output


SLOW_CONSUMER = textwrap.dedent(
    """
    import sys, time, zenoh
    from replay.topics import decode_seq
    endpoint, key_expr, sleep_s = sys.argv[1], sys.argv[2], float(sys.argv[3])
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", f'["{endpoint}"]')
    state = {"n": 0, "last": None, "missed": 0}

    def on_sample(sample):
        seq = decode_seq(sample.attachment.to_bytes())
        if state["last"] is not None and seq > state["last"] + 1:
            state["missed"] += seq - state["last"] - 1
        state["last"], state["n"] = seq, state["n"] + 1
        print(f"slow: received {state['n']} missed {state['missed']} last {seq}", flush=True)
        time.sleep(sleep_s)

    session = zenoh.open(cfg)
    sub = session.declare_subscriber(key_expr, on_sample)
    print("slow consumer ready", flush=True)
    sys.stdin.read()
    """
)


# A rig router bounds what it buffers for each client (the TCP send buffer of the link);
# beyond it, samples of a dropping publisher are dropped for that client alone.
BOUNDED_ROUTER = (
    "{scouting: {multicast: {enabled: false}}, transport: {link: {tcp: {so_sndbuf: 65536}}}}"
)


def test_a_slow_subscriber_does_not_stall_the_twin_and_its_losses_are_counted(
    fleet, closed_endpoint: str, outage_log: Path, tmp_path: Path
) -> None:
    rig, endpoint = "slow", closed_endpoint
    config = tmp_path / "router.json5"
    config.write_text(BOUNDED_ROUTER)
    fleet.router(endpoint, "--config", str(config))
    n_surface = read_log(outage_log).counts()["surface"]
    twin = fleet.twin(rig, endpoint)
    slow = subprocess.Popen(
        [sys.executable, "-c", SLOW_CONSUMER, endpoint, key(rig, "bit_state"), "0.01"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert slow.stdout is not None and "ready" in slow.stdout.readline()
        lst = fleet.listen(endpoint, fleet.keys(rig))
        started = time.monotonic()
        replay = fleet.replay(outage_log, rig, endpoint, "10")
        assert replay.proc.wait(timeout=60) == 0, replay.output

        def published() -> int:
            c = fleet.counters(lst.last_json("twin"))
            return c.get("published_bit_state", 0) - c.get("stale_bit_state", 0)

        lst.wait("the twin's estimates", lambda: published() >= n_surface, 40)
        took_s = time.monotonic() - started
        health = lst.last_json("twin")
        # a fast subscriber got every estimate in order while the slow one lagged
        seqs = [g.seq for g in lst.items("bit_state")][:n_surface]
        assert seqs == list(range(n_surface))
        assert health["counters"].get("dropped_queue_full", 0) == 0
        assert health["lag_s"] < 1.0
        # the slow side learns what it missed from the next sequence number it gets (the
        # twin's stale estimates after the end carry on the numbering)
        deadline = time.monotonic() + 20
        received = missed = last = 0
        while time.monotonic() < deadline and not missed:
            line = slow.stdout.readline()
            if line.startswith("slow:"):
                received, missed, last = (int(v) for v in re.findall(r"\d+", line))
    finally:
        slow.kill()
        slow.wait(timeout=5)
    print(
        f"twin: {n_surface} estimates in {took_s:.1f} s, lag {health['lag_s']:.3f} s; slow "
        f"subscriber: received {received}, missed {missed} (by sequence), last {last}"
    )
    assert missed > 0 and received < n_surface
    assert received + missed == last + 1  # everything it did not get is counted
    assert twin.proc.poll() is None
