"""One hour of drilling per case, with WOB and RPM set-point steps, with and without
stick-slip: no formation alarm, and stick-slip alerts exactly where the schedule puts them.
The pure node runs on in-process simulated streams (the aberdeen rig, 25 Hz downhole)."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from replay.codec import Message
from twin.alerts.node import NodeConfig, NodeState, step

HOUR_S = 3600.0
STEP_S = 150.0  # a set-point step every 2.5 minutes


def _run(messages: list[Message]) -> list[dict]:
    st = NodeState(config=NodeConfig(bit_radius_m=0.01905))
    alerts: list[dict] = []
    for m in messages:
        st, out = step(st, m)
        alerts.extend(out)
    return alerts


def _schedule(levels: list[tuple[float, float]]) -> tuple[list[float], list[float], list[float]]:
    """Hold each (rpm, WOB) level for STEP_S, 1 s ramps, cycling through the hour."""
    t, rpm, wob = [0.0], [0.0], [levels[0][1]]
    k = 0
    while t[-1] < HOUR_S:
        r, w = levels[k % len(levels)]
        start = 2.0 if k == 0 else t[-1] + 1.0
        t += [start, start + STEP_S - (0 if k else 2.0)]
        rpm += [r, r]
        wob += [w, w]
        k += 1
    return t, rpm, wob


def _instances(alerts: list[dict], kind: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for a in alerts:
        if a["kind"] == kind:
            out.setdefault(a["id"], []).append(a["state"])
    return out


@pytest.mark.parametrize(
    ("name", "levels", "stick_slip"),
    [
        # stable: RPM 50-66 and WOB 200-260 N steps
        ("stable", [(54, 220), (60, 220), (60, 260), (66, 200), (50, 240), (54, 260)], False),
        # stick-slip throughout: RPM 18-24 and WOB 200-260 N steps
        ("stick-slip", [(20, 220), (24, 220), (24, 260), (18, 200), (20, 260)], True),
    ],
)
def test_an_hour_of_set_point_steps_raises_no_formation_alarm(
    simulate_streams: Callable[..., list[Message]],
    name: str,
    levels: list[tuple[float, float]],
    stick_slip: bool,
) -> None:
    t, rpm, wob = _schedule(levels)
    alerts = _run(simulate_streams(t, rpm, wob, HOUR_S, seed=11, rate_hz=25.0))
    assert _instances(alerts, "formation_change") == {}
    ss = _instances(alerts, "stick_slip")
    if stick_slip:
        (states,) = ss.values()  # one alert the whole hour: set-point steps do not flap it
        assert states[0] == "raised" and "cleared" not in states
    else:
        assert ss == {}


def test_an_hour_of_stick_slip_on_and_off(simulate_streams: Callable[..., list[Message]]) -> None:
    levels = [(54, 220), (20, 220), (54, 260), (20, 260)]
    t, rpm, wob = _schedule(levels)
    alerts = _run(simulate_streams(t, rpm, wob, HOUR_S, seed=12, rate_hz=25.0))
    assert _instances(alerts, "formation_change") == {}
    ss = _instances(alerts, "stick_slip")
    episodes = sum(1 for k in range(round(HOUR_S / STEP_S)) if k % 2 == 1)
    assert len(ss) == episodes
    *done, last = ss.values()  # the hour ends in stick-slip: the last one is still active
    assert all(s[0] == "raised" and s[-1] == "cleared" for s in done)
    assert last[0] == "raised" and "cleared" not in last
