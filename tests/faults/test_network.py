"""Network faults of the fault matrix, with real processes on loopback: the router killed
with SIGKILL and restarted during a replay, the twin service's host paused with SIGSTOP, a
replay to nobody. Each records its row through ``fault_row``."""

from __future__ import annotations

import re
import signal
import time
from pathlib import Path
from typing import Any

from replay.mcaplog import read_log
from replay.topics import key
from replay.zenoh_io import open_session, service_settings
from twin.status.observer import SILENT_AFTER_S

RESUME_LIMIT_S = 10.0  # the router back: a replay's sample and an estimate again within
DOWN_S = 2.0  # the router is away this long (from the kill to the new one's start)
PAUSE_S = 10.0  # the twin's host paused with SIGSTOP
FINAL = re.compile(
    r"published (\d+) messages .* of which (\d+) while no router or subscriber was reachable"
)


def _keys(rig: str) -> dict[str, str]:
    return {
        "surface": key(rig, "surface"),
        "bit_state": key(rig, "bit_state"),
        **{s: key(rig, "health", service=s) for s in ("twin", "replay", "recorder")},
    }


def _data_topics(counters: dict[str, int], prefix: str) -> int:
    return sum(counters.get(f"{prefix}_{t}", 0) for t in ("surface", "downhole"))


def test_router_kill_and_restart_during_a_replay_every_loss_is_counted(
    fleet, closed_endpoint: str, outage_log: Path, tmp_path: Path, fault_row
) -> None:
    rig, endpoint = "netcut", closed_endpoint
    router = fleet.router(endpoint)
    twin = fleet.twin(rig, endpoint)
    rec = fleet.record(rig, endpoint, tmp_path / "rec")
    lst = fleet.listen(endpoint, _keys(rig))
    replay = fleet.replay(outage_log, rig, endpoint, "1.5", "--strict")

    lst.wait("surface flowing", lambda: len(lst.items("surface")) >= 150, 30)
    _, restart = fleet.restart_router(router, endpoint, DOWN_S)

    def after_restart(name: str, fresh: bool = False) -> list[Any]:
        """What arrived once the new router was up (none could before: it is the path)."""
        return [
            g
            for g in lst.items(name)
            if g.recv_s > restart.back_s and not (fresh and g.json().get("stale"))
        ]

    lst.wait("a replayed sample after the restart", lambda: bool(after_restart("surface")), 20)
    lst.wait(
        "a fresh estimate after the restart",
        lambda: bool(after_restart("bit_state", fresh=True)),
        20,
    )
    data_s = after_restart("surface")[0].recv_s - restart.back_s
    estimates_s = after_restart("bit_state", fresh=True)[0].recv_s - restart.back_s
    code = replay.proc.wait(timeout=90)
    assert code == 1 and "reached no subscriber (--strict)" in replay.output, replay.output

    # the replay said it was cut off and came back, and counted what it put meanwhile
    final = FINAL.search(replay.output)
    assert final, replay.output
    published, unreached = int(final.group(1)), int(final.group(2))
    assert "cut off from the router" in replay.output and "router back after" in replay.output
    lst.wait("the replay's final health", lambda: lst.last_json("replay") is not None, 10)
    r_health = lst.last_json("replay")["counters"]
    assert r_health["router_outages"] == 1 and r_health["router_down_ms"] > 0
    replay_cut = _data_topics(r_health, "cut_off")
    replay_nobody = _data_topics(r_health, "no_subscriber")
    assert unreached == replay_cut + replay_nobody > 0

    # the recorder lost at least what the replay put while cut off; the twin counts its gap
    assert rec.stop() == 0, rec.output
    lst.wait("the recorder's final health", lambda: lst.last_json("recorder") is not None, 10)
    rec_lost = _data_topics(lst.last_json("recorder")["counters"], "lost")
    recorded = sum(
        1
        for f in (tmp_path / "rec").glob("*.mcap")
        for m in read_log(f).messages
        if m.topic in ("surface", "downhole")
    )
    assert recorded + rec_lost == _data_topics(r_health, "published")
    assert rec_lost >= replay_cut
    lst.wait(
        "the twin's count of the gap",
        lambda: fleet.counters(lst.last_json("twin")).get("missed_surface", 0) > 0,
        10,
    )
    twin_missed = fleet.counters(lst.last_json("twin"))["missed_surface"]
    assert twin.proc.poll() is None, twin.output
    print(
        f"router restart: down {restart.down_s:.2f} s; samples again {data_s:.2f} s and "
        f"estimates {estimates_s:.2f} s after it listened; replay: {replay_cut} put while cut "
        f"off, {replay_nobody} to nobody; recorder lost {rec_lost}; twin missed {twin_missed} "
        f"surface samples"
    )
    fault_row(
        "router kill -9, restarted on its port "
        f"{restart.down_s:.1f} s later, during a replay into the twin and the recorder",
        f"replay: {replay_cut} of {published} put while cut off from the router, "
        f"{replay_nobody} before a subscriber was back; recorder: {rec_lost} "
        f"({rec_lost - replay_cut - replay_nobody:+d}: sent in the moments before a client "
        f"saw the link go or after the replay was back and the recorder not yet); twin: "
        f"{twin_missed} surface samples missed",
        "replay: warnings as it is cut off and back, the final line and health "
        f"(`cut_off_<topic>`, `no_subscriber_<topic>`, `router_down_ms`), exit {code} with "
        "--strict; recorder: `lost_<topic>` from sequence gaps; twin: `missed_surface`, "
        "stale estimates",
        f"samples through again {data_s:.2f} s and fresh estimates {estimates_s:.2f} s after "
        "the new router started",
    )


def test_twin_host_paused_for_10_s_catches_up_and_says_it_was_away(
    fleet, zenoh_router: str, outage_log: Path, fault_row, watch_status
) -> None:
    rig = "paused"
    n_surface = read_log(outage_log).counts()["surface"]
    twin = fleet.twin(rig, zenoh_router)
    lst = fleet.listen(zenoh_router, _keys(rig))
    # at 1x the 24 s log outlasts the pause with room to spare, however long it takes
    replay = fleet.replay(outage_log, rig, zenoh_router, "1")
    lst.wait("estimates flowing", lambda: len(lst.items("bit_state")) >= 50, 30)
    # the status observer watches from before the pause: a ``twin status`` started during it
    # would spend the pause importing on a busy machine, and past the session's lease the
    # router drops the paused twin's token
    viewer = open_session(service_settings([zenoh_router]))
    status_now = watch_status(viewer, rig)

    twin.proc.send_signal(signal.SIGSTOP)
    paused = time.monotonic()
    try:
        time.sleep(SILENT_AFTER_S + 1.5)
        during = status_now().get("twin")
        time.sleep(max(0.0, PAUSE_S - (time.monotonic() - paused)))
    finally:
        twin.proc.send_signal(signal.SIGCONT)
        viewer.close()
    resumed = time.monotonic()
    silent = [g for g in lst.items("twin") if paused + 1.5 < g.recv_s < resumed]
    assert not silent  # no health while paused: the age of the last one shows it

    def fresh_after() -> list[Any]:
        return [
            g for g in lst.items("bit_state") if g.recv_s > resumed and not g.json().get("stale")
        ]

    lst.wait("fresh estimates after SIGCONT", lambda: bool(fresh_after()), RESUME_LIMIT_S)
    back_s = fresh_after()[0].recv_s - resumed
    assert replay.proc.wait(timeout=90) == 0, replay.output
    final = FINAL.search(replay.output)
    assert final, replay.output
    lst.wait("the replay's final health", lambda: lst.last_json("replay") is not None, 10)
    # the twin is the only subscriber of downhole: a put to nobody there means the router
    # closed the twin's session (its lease ran out while it was paused)
    to_nobody = lst.last_json("replay")["counters"].get("no_subscriber_downhole", 0)
    session = (
        f"the router closed its session at the lease's end ({to_nobody} downhole samples "
        "went to nobody until it was back)"
        if to_nobody
        else "it kept its session"
    )

    def accounted() -> bool:
        c = fleet.counters(lst.last_json("twin"))
        return (
            c.get("published_bit_state", 0)
            - c.get("stale_bit_state", 0)
            + c.get("missed_surface", 0)
            + c.get("dropped_queue_full", 0)
            >= n_surface
        )

    lst.wait("every surface sample estimated or counted missed", accounted, 40)
    c = fleet.counters(lst.last_json("twin"))
    estimated = c["published_bit_state"] - c.get("stale_bit_state", 0)
    missed = c.get("missed_surface", 0)
    dropped = c.get("dropped_queue_full", 0)
    assert estimated + missed + dropped == n_surface  # every sample estimated or counted
    # at SIGCONT the twin either finds its input stale first (and says so when it returns) or
    # works off what its socket buffered first: both are right, the counts above hold either way
    back = re.search(r"surface input back after ([\d.]+) s stale", twin.output)
    stale_text = (
        f"says its input was stale {float(back.group(1)):.1f} s"
        if back
        else "works off what its socket buffered"
    )
    assert twin.proc.poll() is None, twin.output
    assert during is not None and during.alive and during.status == "silent", during
    during_text = f"alive, status silent ({during.message})"
    print(
        f"SIGSTOP {resumed - paused:.1f} s: twin status during it: {during_text}; estimates "
        f"{back_s:.2f} s after SIGCONT; estimated {estimated}, missed {missed}, dropped "
        f"{dropped} of {n_surface}; {session}; replay: {final.group(0)}"
    )
    fault_row(
        f"the twin service's host paused (SIGSTOP) for {resumed - paused:.0f} s during a replay",
        f"{missed} of {n_surface} surface samples missed (sent while it was paused), "
        f"{dropped} dropped from its queue, {estimated} estimated: each one counted; "
        f"{session}",
        f"twin status while paused: {during_text}; once resumed the twin {stale_text} "
        f"and counts `missed_surface`, `dropped_queue_full`",
        f"fresh estimates {back_s:.2f} s after SIGCONT, the service carries on",
    )


def test_replay_to_nobody_warns_and_strict_fails(
    start_service, zenoh_router: str, outage_log: Path, fault_row
) -> None:
    def replay(*extra: str) -> tuple[int, str]:
        svc = start_service(
            "replay",
            str(outage_log),
            "--rig-id",
            "nobody",
            "--connect",
            zenoh_router,
            "--rate",
            "max",
            "--no-progress",
            "--wait-subscriber",
            "0.5",
            *extra,
        )
        svc.proc.wait(timeout=60)
        return svc.stop(), svc.output

    code, out = replay()
    strict_code, strict_out = replay("--strict")
    total = read_log(outage_log).counts()
    n = total["surface"] + total["downhole"]
    for text in (out, strict_out):
        assert "warning: nothing subscribes to drill/nobody/*" in text, text
        assert f"published {n} messages" in text and f"of which {n} while" in text, text
    assert code == 0 and strict_code == 1
    assert "reached no subscriber (--strict)" in strict_out
    fault_row(
        "twin replay with nothing subscribed",
        f"all {n} samples (sent to nobody)",
        "a warning after the wait for subscribers, the final line and health "
        f"(`no_subscriber_<topic>`); exit {code}, with --strict exit {strict_code}",
        "nothing to recover: the samples went nowhere",
    )
